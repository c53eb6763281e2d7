from __future__ import annotations

import re
import time
from pathlib import Path

import pytest
import yaml
from conftest import DummyGeneratorParams, base_data

from tuning.config import (
    CmaesSampler,
    ConfigError,
    Nsga2Sampler,
    TpeSampler,
    config_from_data,
    dump_config,
    get_sampler_config,
    load_config,
)


def test_defaults_fill_every_section(tmp_path: Path) -> None:
    config = config_from_data(base_data(tmp_path))
    (generator,) = config.scenarios.generators
    assert generator.type == "dummy"
    assert isinstance(generator.params, DummyGeneratorParams)
    assert isinstance(config.search.sampler, CmaesSampler)
    assert config.search.sampler.sigma0 == 0.2
    assert config.robot.radius_m == 0.2 and config.lidar.n_beams == 400
    assert config.search.budget == 1 + 4 * 6
    assert config.run_dir == tmp_path / "results" / "sphere"
    assert config.study_name == "sphere"


def test_resolved_config_round_trips(tmp_path: Path) -> None:
    config = config_from_data(base_data(tmp_path, cost={"smoothness": 0.5},
                                        search={"sampler": "tpe"}))
    path = tmp_path / "resolved.yaml"
    dump_config(config, path)
    data = yaml.safe_load(path.read_text())
    assert data["search"]["sampler"]["type"] == "tpe"
    assert data["scenarios"]["generators"] == [
        {"type": "dummy", "n_obstacles": 3, "obstacle_speed_mps": 0.2}]
    assert load_config(path) == config


def test_out_overrides_move_the_run_and_keep_the_study(tmp_path: Path) -> None:
    path = tmp_path / "c.yaml"
    path.write_text(yaml.safe_dump(base_data(tmp_path)))
    base = load_config(path)
    moved = load_config(path, base.out_overrides(tmp_path / "elsewhere" / "run7"))
    assert moved.run_dir == tmp_path / "elsewhere" / "run7"
    assert moved.study_name == base.study_name == "sphere"


def test_sampler_shorthand_and_registry() -> None:
    assert get_sampler_config("tpe") is TpeSampler
    assert get_sampler_config("nsga2") is Nsga2Sampler
    with pytest.raises(KeyError, match="known"):
        get_sampler_config("nope")


def test_overrides_are_validated_like_the_file(tmp_path: Path) -> None:
    path = tmp_path / "c.yaml"
    path.write_text(yaml.safe_dump(base_data(tmp_path)))
    config = load_config(path, {"search.seed": 7, "storage.url": "postgresql://u@h/db"})
    assert config.search.seed == 7 and config.storage.url == "postgresql://u@h/db"
    with pytest.raises(ConfigError, match="n_jobs must be >= 1, got 0"):
        load_config(path, {"n_jobs": 0})


@pytest.mark.parametrize(
    ("sections", "message"),
    [
        ({"search": {"population": 2}}, "search.population must be >= 4, got 2"),
        ({"search": {"generations": 1.5}}, "search.generations must be an integer, got 1.5"),
        ({"search": {"sampler": {"type": "bayes"}}},
         "search.sampler.type must be one of cmaes, nsga2, sep-cmaes, tpe, got 'bayes'"),
        ({"scenarios": {"generators": [{"type": "moon"}]}},
         "scenarios.generators[0].type must be one of aisles, clutter, corridor, dummy"),
        ({"search": {"sampler": {"type": "cmaes", "sigma0": 0}}},
         "search.sampler.sigma0 must be > 0.0, got 0.0"),
        ({"search": {"sampler": {"type": "cmaes", "popsize": 3}}},
         "search.sampler.popsize is not a known field; allowed: sigma0, separable"),
        ({"search": {"sampler": "nsga2"}}, "nsga2 needs at least two objectives"),
        ({"search": {"objectives": ["cost", "path_ratio"]}}, "CMA-ES minimises one objective"),
        ({"search": {"objectives": ["speed"]}}, "'speed' is not one of cost, path_ratio"),
        ({"robot": {"radius_m": -0.1}}, "robot.radius_m must be a finite number > 0"),
        ({"robot": {"wheels": 3}}, "robot.wheels is not a known field"),
        ({"lidar": {"n_beams": "many"}}, "lidar.n_beams must be an integer, got 'many'"),
        ({"cost": {"collision": -1}}, "cost.collision must be >= 0.0, got -1"),
        ({"scenarios": {"generators": [{"type": "dummy", "n_obstacles": -2}]}},
         "scenarios.generators[0]: n_obstacles must be >= 0, got -2"),
        ({"scenarios": {"generators": [{"type": "dummy"}, {"type": "dummy", "n_obstacle": 2}]}},
         "scenarios.generators[1].n_obstacle is not a known field; allowed: n_obstacles"),
        ({"scenarios": {"generators": [{"n_obstacles": 2}]}},
         "scenarios.generators[0] must be a mapping with a 'type' key"),
        ({"scenarios": {"generators": []}}, "scenarios.generators must be a non-empty list"),
        ({"scenarios": {"generators": [{"type": "dummy"}], "train": {"count": 0}}},
         "scenarios.train.count must be >= 1, got 0"),
        ({"scenarios": {"generators": [{"type": "dummy"}], "validation": {"seed": 0},
                        "train": {"seed": 0}}}, "need different seeds"),
        ({"controller": {"start": "baseline"}}, "controller.start must be 'paper' or a path"),
        ({"controller": {"start": "missing.json"}}, "controller.start: no such file"),
        ({"storage": {"url": "redis://h"}}, "storage.url must be a file path or a postgresql"),
        ({"name": "a b"}, "name must be letters"),
        ({"n_jobs": True}, "n_jobs must be an integer, got True"),
        ({"colour": "red"}, "colour is not a known field"),
    ],
)
def test_bad_values_name_the_dotted_field(tmp_path: Path, sections: dict, message: str) -> None:
    with pytest.raises(ConfigError) as info:
        config_from_data(base_data(tmp_path, **sections))
    assert message in str(info.value)


def test_missing_required_section(tmp_path: Path) -> None:
    data = base_data(tmp_path)
    del data["scenarios"]
    with pytest.raises(ConfigError, match="^scenarios is required$"):
        config_from_data(data)


def test_controller_start_path_is_relative_to_the_config(tmp_path: Path) -> None:
    (tmp_path / "start.json").write_text("{}")
    path = tmp_path / "c.yaml"
    path.write_text(yaml.safe_dump(base_data(tmp_path, controller={"start": "start.json"})))
    assert load_config(path).controller.start == str(tmp_path / "start.json")


def test_yaml_is_read_safely(tmp_path: Path) -> None:
    path = tmp_path / "c.yaml"
    path.write_text("!!python/object/apply:os.system ['true']\n")
    with pytest.raises(ConfigError, match=r"c\.yaml:1: could not determine a constructor"):
        load_config(path)


def test_the_simulator_generators_are_found_by_name(tmp_path: Path) -> None:
    scenarios = pytest.importorskip("fuzzynav.sim.scenarios")
    names = sorted(scenarios.SCENARIOS)
    data = base_data(tmp_path, scenarios={"generators": [{"type": n} for n in names]})
    config = config_from_data(data)
    for name, entry in zip(names, config.scenarios.generators, strict=True):
        assert entry.type == name
        assert isinstance(entry.params, scenarios.get_scenario(name).params_type)
    path = tmp_path / "resolved.yaml"
    dump_config(config, path)
    assert load_config(path) == config  # paper_a/b/c share one Params type, yet keep their names


@pytest.mark.parametrize("path", sorted(Path(__file__).parents[2].glob("configs/*.yaml")),
                         ids=lambda p: p.stem)
def test_every_shipped_config_loads(path: Path) -> None:
    pytest.importorskip("fuzzynav.sim.scenarios")
    config = load_config(path)
    assert config.name == path.stem
    # every family the search sees has the same share of each generation's scenarios
    trained = [g for g in config.scenarios.generators if g.type not in config.scenarios.held_out]
    assert config.scenarios.train.count % len(trained) == 0


def test_the_randomized_warehouse_is_the_warehouse_plus_beams_slip_and_encoder_noise() -> None:
    pytest.importorskip("fuzzynav.sim.scenarios")
    root = Path(__file__).parents[2] / "configs"
    plain = yaml.safe_load((root / "warehouse.yaml").read_text())
    randomized = yaml.safe_load((root / "warehouse-randomized.yaml").read_text())
    extra = {"n_beams": [360, 720], "wheel_slip_std": [0.0, 0.05],
             "encoder_jitter_ticks": [0.0, 1.0]}
    for key, value in extra.items():
        assert randomized["simulation"]["randomize"].pop(key) == value, key
    assert randomized.pop("name") == "warehouse-randomized" and plain.pop("name") == "warehouse"
    assert randomized == plain  # the tuning config's randomisation, and those three ranges
    config = load_config(root / "warehouse-randomized.yaml")
    assert config.simulation.randomize.n_beams == (360, 720)
    tuned = load_config(root / "warehouse.yaml").simulation.randomize
    assert tuned.n_beams is None and tuned.wheel_slip_std is None
    assert tuned.encoder_jitter_ticks is None


def test_randomize_ranges_round_trip_and_name_their_field(tmp_path: Path) -> None:
    pytest.importorskip("fuzzynav.sim.scenarios")
    ranges = {"range_noise_std_m": [0.0, 0.03], "mount_offset_deg": [-2, 2],
              "command_latency_s": [0.0, 0.1]}
    config = config_from_data(base_data(tmp_path, simulation={"randomize": ranges}))
    assert config.simulation.randomize.mount_offset_deg == (-2.0, 2.0)
    path = tmp_path / "resolved.yaml"
    dump_config(config, path)
    assert load_config(path) == config
    for key, value, message in [
        ("range_noise_std_m", [0.03, 0.0], r"^simulation\.randomize\.range_noise_std_m must be "
         r"\[low, high\] with 0 <= low <= high <= 1, got \[0\.03, 0\]$"),
        ("dropout_prob", [0.0, 1.0], r"^simulation\.randomize\.dropout_prob must be .* < 1"),
        ("mount_offset_deg", [-20, 2], r"^simulation\.randomize\.mount_offset_deg must be"),
        ("command_latency_s", [0.0, 0.5],
         r"^simulation\.randomize\.command_latency_s must be at most robot\.control_period_s"),
        ("wheel_slip_std", [0.1], r"^simulation\.randomize\.wheel_slip_std must be a list of 2"),
        ("latency", [0, 1], r"^simulation\.randomize\.latency is not a known field"),
        ("n_beams", [360.0, 720], r"^simulation\.randomize\.n_beams(\[0\])? must be an integer"),
        ("n_beams", [720, 360], r"^simulation\.randomize\.n_beams must be \[low, high\] of "
         r"whole numbers with 4 <= low"),
    ]:
        with pytest.raises(ConfigError, match=message):
            config_from_data(base_data(tmp_path, simulation={"randomize": {key: value}}))


def test_configs_load_without_the_heavy_dependencies() -> None:
    import subprocess
    import sys

    code = ("import sys, tuning, tuning.config, tuning.objective\n"
            "heavy = {'optuna', 'joblib', 'matplotlib', 'cvxpy'} & set(sys.modules)\n"
            "assert not heavy, heavy\n")
    subprocess.run([sys.executable, "-c", code], check=True)


def test_search_ranges_are_set_from_yaml_and_validated() -> None:
    from fuzzynav.params import SearchRanges
    from tuning.objective import controller_limits

    base = {"name": "x", "scenarios": {"generators": [{"type": "warehouse"}]}}
    assert config_from_data(base).controller.ranges == SearchRanges()  # the declared defaults
    config = config_from_data({**base, "controller": {"ranges": {"brake_time_s": [0.5, 2.0]}}})
    assert config.controller.ranges.brake_time_s == (0.5, 2.0)
    assert controller_limits(config).ranges.brake_time_s == (0.5, 2.0)
    assert load_config_text(dump_config(config)).controller.ranges == config.controller.ranges
    for bad, message in (({"brake_time_s": [2.0, 1.0]}, "controller.ranges.brake_time_s must be"),
                         ({"gamma_m": [0.0, 0.1]}, "controller.ranges.gamma_m must have low > 0"),
                         ({"kappa": [0, 1]}, "controller.ranges.kappa is not a known field"),
                         ({"swept_fraction": [0.0, 2.0]}, "controller.ranges.swept_fraction")):
        with pytest.raises(ConfigError, match=message):
            config_from_data({**base, "controller": {"ranges": bad}})


def load_config_text(text: str):
    return config_from_data(yaml.safe_load(text))


def test_a_generator_laid_out_for_another_robot_is_refused() -> None:
    base = {"name": "x", "scenarios": {"generators": [{"type": "paper_a"}, {"type": "warehouse"}]}}
    with pytest.raises(ConfigError, match=r"scenarios.generators\[0\].robot_radius_m is 0.2 but "
                                          r"robot.radius_m is 0.25"):
        config_from_data({**base, "robot": {"radius_m": 0.25}})
    both = {"name": "x", "robot": {"radius_m": 0.25}, "scenarios": {"generators": [
        {"type": "paper_a", "robot_radius_m": 0.25},
        {"type": "warehouse", "robot_radius_m": 0.25}]}}
    assert config_from_data(both).robot.radius_m == 0.25


# --- reading YAML: file:line errors, no aliases bomb, no duplicate keys, bounds -------------


def _write(tmp_path: Path, text: str | bytes) -> Path:
    path = tmp_path / "c.yaml"
    if isinstance(text, bytes):
        path.write_bytes(text)
    else:
        path.write_text(text, encoding="utf-8")
    return path


@pytest.mark.parametrize(("text", "where", "what"), [
    ("name: x\nscenarios: [a,\n  b: c\n", ":4:", "expected ',' or ']'"),
    ("name: x\n  bad: indent\n", ":2:", "mapping values are not allowed"),
    ("name: x\nname: y\n", ":2:", "found the key 'name' twice"),
    ("search:\n  seed: 1\n  seed: 2\n", ":3:", "found the key 'seed' twice"),
    (b"name: x\n# caf\xe9\n", ":2:", "not UTF-8 text (byte 0xe9)"),
])
def test_yaml_errors_are_one_line_with_file_and_line(tmp_path: Path, text, where: str,
                                                     what: str) -> None:
    path = _write(tmp_path, text)
    with pytest.raises(ConfigError) as err:
        load_config(path)
    message = str(err.value)
    assert message.startswith(f"{path}{where}") and what in message
    assert "\n" not in message


def test_a_billion_laughs_is_refused_at_once(tmp_path: Path) -> None:
    lines = ['a0: &a0 ["lol", "lol", "lol", "lol", "lol", "lol", "lol", "lol", "lol", "lol"]']
    for i in range(1, 10):
        lines.append(f"a{i}: &a{i} [" + ", ".join([f"*a{i - 1}"] * 10) + "]")
    lines.append("name: *a9")
    path = _write(tmp_path, "\n".join(lines) + "\n")
    start = time.monotonic()
    with pytest.raises(ConfigError, match="expands to more than 100000 values"):
        load_config(path)
    assert time.monotonic() - start < 5


def test_echoed_values_are_bounded(tmp_path: Path) -> None:
    data = base_data(tmp_path)
    data["name"] = [["x" * 1000] * 1000] * 50  # 50k strings, no aliases needed
    start = time.monotonic()
    with pytest.raises(ConfigError) as err:
        config_from_data(data)
    assert len(str(err.value)) < 300 and time.monotonic() - start < 5
    with pytest.raises(ConfigError) as err:
        config_from_data(base_data(tmp_path, search={"population": 10**400}))
    assert "search.population must be <= 10000" in str(err.value) and len(str(err.value)) < 200


def test_anchors_and_merge_keys_still_work(tmp_path: Path) -> None:
    data = base_data(tmp_path)
    text = yaml.safe_dump(data).replace("scenarios:", "split: &split {count: 4, seed: 1}\n"
                                        "scenarios:", 1)
    data_back = yaml.safe_load(text)
    assert data_back["split"] == {"count": 4, "seed": 1}
    path = _write(tmp_path, "defaults: &d {count: 6, seed: 2}\n" + yaml.safe_dump(
        base_data(tmp_path)).replace("  validation:\n    count: 6\n    seed: 2\n",
                                      "  validation: {<<: *d}\n"))
    with pytest.raises(ConfigError, match="defaults is not a known field"):
        load_config(path)  # the anchor and the merge parsed; the unknown key is the config's


@pytest.mark.parametrize(("sections", "message"), [
    ({"search": {"population": 1_000_000_000}}, "search.population must be <= 10000"),
    ({"search": {"generations": 10**9}}, "search.generations must be <= 100000"),
    ({"scenarios": {"generators": [{"type": "dummy"}], "train": {"count": 10**12, "seed": 1},
                    "validation": {"count": 6, "seed": 2}, "test": {"count": 8, "seed": 3}}},
     "scenarios.train.count must be <= 100000"),
    ({"lidar": {"n_beams": 100_000_000}}, "lidar.n_beams must be <= 20000"),
    ({"simulation": {"perception": {"n_slots": 10**9}}},
     "simulation.perception.n_slots must be <= 256"),
    ({"robot": {"ticks_per_rev": 1600.7}}, "robot.ticks_per_rev must be an integer"),
    ({"n_jobs": 10**6}, "n_jobs must be <= 1024"),
])
def test_sizes_have_upper_bounds_that_the_message_names(tmp_path: Path, sections: dict,
                                                        message: str) -> None:
    with pytest.raises(ConfigError, match=re.escape(message)):
        config_from_data(base_data(tmp_path, **sections))


def test_a_batch_too_large_for_the_machine_is_refused_up_front(tmp_path: Path) -> None:
    data = base_data(tmp_path, search={"population": 10_000},
                     scenarios={"generators": [{"type": "dummy"}],
                                "train": {"count": 100_000, "seed": 1},
                                "validation": {"count": 6, "seed": 2},
                                "test": {"count": 8, "seed": 3}},
                     lidar={"n_beams": 20_000})
    with pytest.raises(ConfigError, match=r"the largest batch needs about \d+\.\d GiB per "
                                          r"process, more than this machine's"):
        config_from_data(data)


def test_out_dot_names_the_run_after_the_folder(tmp_path: Path, monkeypatch) -> None:
    base = config_from_data(base_data(tmp_path))
    monkeypatch.chdir(tmp_path)
    overrides = base.out_overrides(".")
    assert overrides["name"] == tmp_path.name and overrides["results_dir"] == str(tmp_path.parent)
    bad = tmp_path / "has space"
    bad.mkdir()
    monkeypatch.chdir(bad)
    with pytest.raises(ConfigError, match="--out .*has space.*the folder's name must be"):
        base.out_overrides(".")


def test_runs_go_to_an_ignored_folder_and_results_stays_the_reference() -> None:
    import subprocess

    root = Path(__file__).parents[2]
    config = load_config(root / "configs" / "warehouse.yaml")
    assert config.run_dir == Path("runs") / "warehouse"
    if not (root / ".git").exists():
        pytest.skip("not a git checkout")
    for name in ("controller.json", "journal.log"):
        ignored = subprocess.run(["git", "-C", str(root), "check-ignore", "-q",
                                  f"runs/warehouse/{name}"])
        assert ignored.returncode == 0, name
    tracked = subprocess.run(["git", "-C", str(root), "ls-files", "runs"], capture_output=True,
                             text=True, check=True).stdout
    assert tracked == ""


def test_social_force_parameters_reach_the_simulator_and_name_their_field(tmp_path: Path) -> None:
    from fuzzynav.sim.social import SocialForceParams
    from tuning.simulation import rollout_config

    assert config_from_data(base_data(tmp_path)).simulation.social == SocialForceParams()
    chosen = {"social_factor": 2.5, "obstacle_sigma_m": 0.3, "relaxation_time_s": 1.0}
    config = config_from_data(base_data(tmp_path, simulation={"social": chosen}))
    assert rollout_config(config).social == SocialForceParams(**chosen)
    path = tmp_path / "resolved.yaml"
    dump_config(config, path)
    assert load_config(path) == config
    for key, value, message in [
        ("gamma", 0.0, r"^simulation\.social\.gamma must be a finite number > 0$"),
        ("tau", 0.5, r"^simulation\.social\.tau is not a known field; allowed: relaxation_time_s"),
    ]:
        with pytest.raises(ConfigError, match=message):
            config_from_data(base_data(tmp_path, simulation={"social": {key: value}}))
