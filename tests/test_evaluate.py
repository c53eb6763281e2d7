"""``fuzzynav evaluate``: keys, Wilson intervals, pairing, and the report, at tiny sizes."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest
import yaml

from fuzzynav.cli import main
from fuzzynav.controller_file import ControllerFile, save_controller
from fuzzynav.controllers import paper_baseline
from fuzzynav.evaluation import (
    baseline_contender,
    evaluate_contenders,
    group_labels,
    pick_failures,
    split_scenarios,
    wilson_interval,
)
from fuzzynav.params import ControllerLimits
from tuning.config import load_config
from tuning.parallel import scenario_seeds
from tuning.simulation import rollout_config

KEYS = ("name", "episodes", "success_rate", "collision_rate", "timeout_rate", "path_ratio",
        "time_to_goal_s", "min_clearance_m")


@pytest.fixture
def setup(tmp_path: Path) -> tuple[Path, Path]:
    config = {
        "name": "tiny",
        "results_dir": str(tmp_path / "results"),
        "scenarios": {"generators": [{"type": "paper_a"}, {"type": "warehouse"}],
                      "train": {"count": 2, "seed": 1}, "validation": {"count": 2, "seed": 2},
                      "test": {"count": 5, "seed": 3}},
        "lidar": {"n_beams": 16},
        "simulation": {"max_time_s": 4.0, "perception": {"n_slots": 3}},
    }
    path = tmp_path / "tiny.yaml"
    path.write_text(yaml.safe_dump(config))
    controller = tmp_path / "paper_file.json"
    save_controller(controller, ControllerFile.from_params(paper_baseline(), ControllerLimits()))
    return path, controller


def test_wilson_interval_matches_a_hand_computation() -> None:
    # 3 of 10, z = 1.96: centre (0.3 + 0.19207) / 1.38415, half 1.96 sqrt(0.0306037) / 1.38415
    lo, hi = wilson_interval(3, 10)
    assert lo == pytest.approx(0.10779, abs=1e-4)
    assert hi == pytest.approx(0.60322, abs=1e-4)
    assert wilson_interval(0, 4)[0] == pytest.approx(0.0, abs=1e-12)
    assert wilson_interval(4, 4)[1] == pytest.approx(1.0, abs=1e-12)
    assert all(math.isnan(v) for v in wilson_interval(0, 0))


def test_group_labels_keep_few_values_and_bin_many() -> None:
    assert list(group_labels(np.array([5, 5, 3]))) == ["5", "5", "3"]
    labels = group_labels(np.linspace(0.0, 0.3, 9), " m/s")
    assert len(set(labels)) == 3


def test_evaluate_json_is_paired_and_its_intervals_are_wilson(setup, capsys) -> None:
    config, controller = setup
    code = main(["evaluate", str(controller), "--baseline", "dwa", "--baseline", "paper",
                 "--baseline", "straight", "--baseline", "mppi", "--config", str(config),
                 "--episodes", "4", "--json", "--no-report", "--no-progress"])
    assert code == 0
    table = json.loads(capsys.readouterr().out)
    assert [r["name"] for r in table] == ["paper_file", "dwa", "paper", "straight", "mppi"]
    for row in table:
        assert all(key in row for key in KEYS)
        assert row["compute_ms_per_step"] > 0 and row["single_ms_per_step"] > 0
        assert row["episodes"] == 4
        for key in ("success", "collision", "timeout"):
            k = round(row[f"{key}_rate"] * 4)
            assert row[f"{key}_ci95"] == pytest.approx(list(wilson_interval(k, 4)))
    assert len({r["scenario_digest"] for r in table}) == 1  # one set of scenarios for all
    file_row, paper_row = table[0], table[2]  # the same controller twice: the same episodes
    for key in KEYS[1:]:
        assert file_row[key] == paper_row[key]
    assert "vs_dwa" in file_row


def test_every_contender_meets_the_split_seeds_and_chunks_change_nothing(setup) -> None:
    config = load_config(setup[0])
    seeds, kinds = split_scenarios(config, "test", 4)
    assert np.array_equal(seeds, scenario_seeds(config.scenarios.test.seed, 4))
    generators = tuple((g.type, g.params) for g in config.scenarios.generators)
    settings = rollout_config(config)
    contenders = [baseline_contender(name, config.robot) for name in ("straight", "mppi")]
    whole = evaluate_contenders(contenders, generators, settings, seeds, kinds, chunk=4, show=0,
                                progress=False)
    pieces = evaluate_contenders(contenders, generators, settings, seeds, kinds, chunk=3,
                                 show=0, progress=False)
    assert np.array_equal(whole.seeds, seeds)
    for name in ("straight", "mppi"):
        for key, value in whole.metrics[name].items():
            np.testing.assert_array_equal(value, pieces.metrics[name][key], err_msg=key)


def test_a_root_seed_draws_another_set_of_scenarios(setup) -> None:
    """--seed N: the scenarios of root seed N instead of the split's; a bad seed is an error."""
    config = load_config(setup[0])
    split, _ = split_scenarios(config, "test", 5)
    other, kinds = split_scenarios(config, "test", 5, seed=5_000_000)
    np.testing.assert_array_equal(other, scenario_seeds(5_000_000, 5))
    assert not set(other) & set(split)
    np.testing.assert_array_equal(kinds, np.arange(5) % len(config.scenarios.generators))
    with pytest.raises(ValueError, match="seed"):
        split_scenarios(config, "test", 5, seed=-1)


def test_the_json_names_where_the_scenarios_came_from(setup, capsys) -> None:
    config, _ = setup
    common = ["evaluate", "--baseline", "straight", "--config", str(config), "--episodes", "2",
              "--json", "--no-report", "--no-progress"]
    assert main(common) == 0
    row = json.loads(capsys.readouterr().out)[0]
    assert row["split"] == "test" and row["root_seed"] == load_config(config).scenarios.test.seed
    assert main([*common, "--seed", "5000000"]) == 0
    row = json.loads(capsys.readouterr().out)[0]
    assert row["split"] is None and row["root_seed"] == 5_000_000


def test_evaluate_writes_the_report(setup, tmp_path: Path) -> None:
    config, _ = setup
    out = tmp_path / "report"
    code = main(["evaluate", "--baseline", "straight", "--config", str(config), "--episodes", "2",
                 "--show", "2", "--out", str(out), "--no-progress"])
    assert code == 0
    assert (out / "evaluation.png").stat().st_size > 0
    assert json.loads((out / "evaluation.json").read_text())[0]["name"] == "straight"


def test_per_family_sets_and_rates_by_family(setup, capsys) -> None:
    """--per-family N: N scenarios of each family, its own seeds; rows report each family, the
    held-out one marked, and the difficulty bins of movers and free width."""
    path, _ = setup
    data = yaml.safe_load(path.read_text())
    data["scenarios"]["held_out"] = ["warehouse"]
    path.write_text(yaml.safe_dump(data))
    config = load_config(path)
    seeds, kinds = split_scenarios(config, "test", per_family=3)
    assert kinds.tolist() == [0, 0, 0, 1, 1, 1]
    assert len(set(seeds.tolist())) == 6
    assert config.scenarios.kinds("train", 4).tolist() == [0, 0, 0, 0]  # warehouse held out
    assert config.scenarios.kinds("validation", 4).tolist() == [0, 1, 0, 1]
    assert main(["evaluate", "--baseline", "straight", "--config", str(path), "--per-family",
                 "3", "--json", "--no-report", "--no-progress"]) == 0
    row = json.loads(capsys.readouterr().out)[0]
    assert row["episodes"] == 6
    fam = row["by_family"]
    assert set(fam) == {"paper_a", "warehouse"}
    assert fam["warehouse"]["held_out"] and not fam["paper_a"]["held_out"]
    assert fam["paper_a"]["episodes"] == fam["warehouse"]["episodes"] == 3
    overall = round(row["success_rate"] * 6)
    assert round(fam["paper_a"]["success_rate"] * 3) + round(
        fam["warehouse"]["success_rate"] * 3) == overall
    assert sum(g["episodes"] for g in row["by_difficulty"]["free_width"]) == 6
    assert sum(g["episodes"] for g in row["by_difficulty"]["movers"]) == 6


def test_held_out_must_name_a_generator(setup) -> None:
    from tuning.config import ConfigError

    path, _ = setup
    data = yaml.safe_load(path.read_text())
    data["scenarios"]["held_out"] = ["moon"]
    path.write_text(yaml.safe_dump(data))
    with pytest.raises(ConfigError, match="scenarios.held_out"):
        load_config(path)
    data["scenarios"]["held_out"] = ["paper_a", "warehouse"]
    path.write_text(yaml.safe_dump(data))
    with pytest.raises(ConfigError, match="no generator"):
        load_config(path)


def test_least_free_width_is_the_aisle_width_down_an_aisle() -> None:
    from fuzzynav.evaluation.stats import difficulty
    from fuzzynav.sim.scenarios import AislesParams, get_scenario

    p = AislesParams(aisle_width_m=(1.5, 1.5), cross_aisle_width_m=(2.0, 2.0), n_pillars=(0, 0))
    world = get_scenario("aisles").generate(p, 4, 0)
    np.testing.assert_allclose(difficulty(world)["least_free_width_m"], 1.5, atol=1e-9)


def test_a_controller_file_runs_under_its_own_robot(setup, tmp_path: Path) -> None:
    """The file's robot, lidar and perception, not the config's, drive its episodes; the
    config gives the scenarios, the time limit and the noise."""
    from fuzzynav.evaluation import controller_contender
    from fuzzynav.robot import LidarParams, RobotParams

    config_path, _ = setup
    config = load_config(config_path)
    robot = RobotParams(radius_m=0.25, track_width_m=0.4, max_wheel_speed_mps=0.7)
    lidar = LidarParams(n_beams=24)
    own = tmp_path / "own_robot.json"
    save_controller(own, ControllerFile.from_params(
        paper_baseline(), ControllerLimits(max_wheel_speed_mps=0.7), robot=robot, lidar=lidar,
        perception={"n_slots": 5}))
    base = rollout_config(config)
    settings = controller_contender(own).settings(base)
    assert settings.robot == robot and settings.lidar == lidar
    assert settings.perception.n_slots == 5 and settings.perception.range_max_m == 12.0
    assert settings.max_time_s == base.max_time_s and settings.sensor_noise == base.sensor_noise
    assert base.robot == RobotParams()  # the config's robot differs
    # the inverse: the settings a file records give back the same rollout settings
    file = ControllerFile.from_params(paper_baseline(), ControllerLimits(),
                                      **ControllerFile.settings_of(settings))
    assert file.rollout_config(base) == settings
    seeds, kinds = split_scenarios(config, "test", 2)
    gens = tuple((g.type, g.params) for g in config.scenarios.generators)
    run = evaluate_contenders([controller_contender(own)], gens, base, seeds, kinds, show=1,
                              progress=False)
    _, trajectory = run.shown["own_robot"]
    assert trajectory.perceived[0].valid.shape[1] == 5  # its own perception's slots


def test_evaluate_writes_files_only_where_told(setup, tmp_path: Path, capsys) -> None:
    config, _ = setup
    before = sorted(p for p in tmp_path.rglob("*"))
    code = main(["evaluate", "--baseline", "straight", "--config", str(config), "--episodes", "2",
                 "--no-progress"])
    assert code == 0 and "straight" in capsys.readouterr().out
    assert sorted(p for p in tmp_path.rglob("*")) == before  # no run dir, no evaluation/


def test_evaluate_prints_progress_lines_off_a_terminal(setup, capsys, monkeypatch) -> None:
    config, _ = setup
    monkeypatch.setenv("FUZZYNAV_PROGRESS_S", "0")
    assert main(["evaluate", "--baseline", "straight", "--baseline", "paper", "--config",
                 str(config), "--episodes", "2", "--json"]) == 0
    lines = capsys.readouterr().err.splitlines()
    assert lines[0] == "evaluate: 0/4 episodes (0%), elapsed 0s"
    assert any(line.startswith("evaluate: 2/4 episodes (50%), controller straight")
               for line in lines)
    assert lines[-1].startswith("evaluate: 4/4 episodes (100%)")


def test_failures_are_picked_one_family_at_a_time() -> None:
    arrived = np.array([True, False, False, True, False, False, True])
    kinds = np.array([0, 0, 0, 1, 1, 1, 2])
    assert pick_failures(arrived, kinds, 3).tolist() == [1, 4, 2]
    assert pick_failures(arrived, kinds, 10).tolist() == [1, 4, 2, 5]
    assert pick_failures(np.ones(7, bool), kinds, 3).tolist() == []


def test_the_failures_drawn_are_the_evaluated_ones_driven_again(setup, tmp_path: Path) -> None:
    """The first contender's failures are driven again, recorded, and end as they did in the
    evaluation (the same collisions and timeouts); the CLI draws them in failures.png, and
    --failures 0 draws none."""
    path, _ = setup
    config = load_config(path)
    seeds, kinds = split_scenarios(config, "test", per_family=4)
    straight = baseline_contender("straight", config.robot)
    generators = tuple((g.type, g.params) for g in config.scenarios.generators)
    result = evaluate_contenders([straight], generators, rollout_config(config), seeds, kinds,
                                 show=0, progress=False, failures=3)
    index, world, trajectory, again = result.failed
    ran = result.metrics["straight"]
    assert len(index) == min(3, int((~ran["arrived"]).sum())) and len(index) > 0
    assert not ran["arrived"][index].any() and world.batch == len(index)
    np.testing.assert_array_equal(again["collided"], ran["collided"][index])
    np.testing.assert_array_equal(again["timeout"], ran["timeout"][index])
    assert trajectory.pose.shape[0] == len(index)
    out = tmp_path / "report"
    common = ["evaluate", "--baseline", "straight", "--config", str(path), "--per-family", "4",
              "--no-progress", "--out"]
    assert main([*common, str(out), "--failures", "2"]) == 0
    assert (out / "failures.png").stat().st_size > 0
    assert main([*common, str(tmp_path / "none"), "--failures", "0"]) == 0
    assert not (tmp_path / "none" / "failures.png").exists()
