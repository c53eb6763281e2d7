from __future__ import annotations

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
    with pytest.raises(yaml.YAMLError):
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
