"""The peer simulator: worlds converted to ir-sim are the project's worlds (the same ranges on a
static world, the same walk of a non-yielding mover), the full-circle scan's doubled end beam is
dropped, and ``fuzzynav evaluate --simulator irsim`` drives a controller file there."""

from __future__ import annotations

import json
import os
from pathlib import Path

import numpy as np
import pytest
import yaml

os.environ.setdefault("MPLBACKEND", "Agg")
pytest.importorskip("irsim")

from fuzzynav.cli import main  # noqa: E402
from fuzzynav.controller_file import ControllerFile, save_controller  # noqa: E402
from fuzzynav.controllers import paper_baseline  # noqa: E402
from fuzzynav.evaluation.irsim import (  # noqa: E402
    make_env,
    run_episode,
    scan_from_irsim,
    world_document,
)
from fuzzynav.params import ControllerLimits  # noqa: E402
from fuzzynav.robot import LidarParams, RobotParams  # noqa: E402
from fuzzynav.runtime import Controller  # noqa: E402
from fuzzynav.sim.lidar import cast_rays  # noqa: E402
from fuzzynav.sim.obstacles import obstacle_state  # noqa: E402
from fuzzynav.sim.scenarios import get_scenario  # noqa: E402
from fuzzynav.sim.scenarios._build import ObstacleSpec, episode  # noqa: E402
from fuzzynav.sim.world import KIND_CONSTANT_VELOCITY, KIND_PATROL  # noqa: E402

ROBOT = RobotParams()
LIDAR = LidarParams(n_beams=90, range_noise_std_m=0.0, dropout_prob=0.0)


def _static_world():
    """A room with two racks, a pillar and a drum, and one loose wall segment."""
    world = episode(rects=np.array([[2.0, 1.0, 6.0, 1.6], [2.0, -1.6, 6.0, -1.0]]),
                    obstacles=[ObstacleSpec(xy=(7.5, 0.3), radius_m=0.35),
                               ObstacleSpec(xy=(1.0, -2.2), radius_m=0.2)],
                    start_pose=(0.5, 0.0, 0.3), waypoints=[(8.5, 0.0)],
                    boundary=(-1.0, -3.0, 10.0, 3.0))
    return world


def _ranges(env, lidar: LidarParams):
    return scan_from_irsim(env.robot.get_lidar_scan(), lidar.n_beams)


def test_a_static_world_gives_the_same_ranges_in_both():
    world = _static_world()
    env = make_env(world_document(world, 0, ROBOT, LIDAR, 10.0))
    try:
        ranges, angles = _ranges(env, LIDAR)
        obs = obstacle_state(world.obstacles, 0.0)
        ours = cast_rays(world.start_pose, angles, world.walls, world.wall_valid, obs.centre_xy,
                         obs.radius_m, obs.active)[0]
    finally:
        env.end(0)
    assert np.isfinite(ranges).all()  # the room closes every beam
    # Walls and racks exactly; discs to 1 mm (ir-sim's circles are polygons: 2e-4 m here), a
    # tenth of the lidar's 1 cm noise.
    np.testing.assert_allclose(ranges, ours, rtol=0, atol=1e-3)
    assert np.sum(np.abs(ranges - ours) > 1e-9) <= 10
    assert len(set(np.round(ranges, 3))) > 40  # racks, drum, pillar and walls: a varied scan


def test_range_noise_is_ir_sims_to_the_noise():
    lidar = LidarParams(n_beams=90, range_noise_std_m=0.01, dropout_prob=0.0)
    world = _static_world()
    env = make_env(world_document(world, 0, ROBOT, lidar, 10.0))
    try:
        ranges, angles = _ranges(env, lidar)
    finally:
        env.end(0)
    obs = obstacle_state(world.obstacles, 0.0)
    ours = cast_rays(world.start_pose, angles, world.walls, world.wall_valid, obs.centre_xy,
                     obs.radius_m, obs.active)[0]
    err = ranges - ours
    assert 0.005 < np.std(err) < 0.02 and abs(np.mean(err)) < 0.005


def test_the_doubled_end_beam_of_a_full_circle_is_dropped():
    world = _static_world()
    env = make_env(world_document(world, 0, ROBOT, LIDAR, 10.0))
    try:
        raw = env.robot.get_lidar_scan()
        ranges, angles = scan_from_irsim(raw, LIDAR.n_beams)
    finally:
        env.end(0)
    assert len(raw["ranges"]) == LIDAR.n_beams + 1
    assert raw["ranges"][0] == pytest.approx(raw["ranges"][-1])  # the same direction twice
    assert ranges.shape == angles.shape == (LIDAR.n_beams,)
    np.testing.assert_allclose(np.diff(angles), 2 * np.pi / LIDAR.n_beams)
    with pytest.raises(ValueError, match="expected 91"):
        scan_from_irsim({**raw, "ranges": raw["ranges"][:-1]}, LIDAR.n_beams)


def test_non_yielding_movers_walk_as_in_the_project():
    """A constant-velocity walker and a patrol (ir-sim's dash) are where the project's closed
    forms put them, to a centimetre, after 3 s."""
    world = episode(rects=np.zeros((0, 4)), obstacles=[
        ObstacleSpec(xy=(3.0, 2.0), radius_m=0.25, kind=KIND_CONSTANT_VELOCITY,
                     velocity_xy=(0.0, -0.5)),
        ObstacleSpec(xy=(6.0, 0.0), radius_m=0.25, kind=KIND_PATROL, speed_mps=0.8,
                     patrol_xy=((6.0, 0.0), (6.0, 4.0))),
    ], start_pose=(0.0, 0.0, 0.0), waypoints=[(8.0, 0.0)], boundary=(-2.0, -4.0, 10.0, 6.0))
    env = make_env(world_document(world, 0, ROBOT, LIDAR, 10.0))
    try:
        for _ in range(30):
            env.step(action=np.zeros((2, 1)))
        where = np.array([np.asarray(o.state, float).ravel()[:2] for o in env.obstacle_list
                          if not o.static])
    finally:
        env.end(0)
    ours = obstacle_state(world.obstacles, 3.0).centre_xy[0]
    np.testing.assert_allclose(where, ours, atol=0.01)


def test_the_runtime_reaches_the_goal_in_ir_sim_as_in_the_batch_simulator(tmp_path: Path):
    from fuzzynav.sim.policies import navigator_policy
    from fuzzynav.sim.rollout import RolloutConfig, rollout

    path = tmp_path / "paper.json"
    save_controller(path, ControllerFile.from_params(paper_baseline(), ControllerLimits(),
                                                     lidar=LIDAR))
    world = get_scenario("paper_b")(1)
    ctrl = Controller.load(path)
    peer = run_episode(ctrl, world, 0, 60.0, np.random.default_rng(0)).metrics
    ours = rollout(world, navigator_policy(ctrl.navigator),
                   RolloutConfig(lidar=LIDAR, max_time_s=60.0, sensor_noise=False)).metrics
    assert peer.arrived[0] and ours.arrived[0] and not peer.collided[0]
    assert abs(peer.time_to_goal_s[0] - ours.time_to_goal_s[0]) < 2.0
    assert abs(peer.path_ratio[0] - ours.path_ratio[0]) < 0.05


def test_evaluate_with_the_irsim_simulator(tmp_path: Path, capsys):
    config = {
        "name": "tiny",
        "results_dir": str(tmp_path / "results"),
        "scenarios": {"generators": [{"type": "warehouse"}],
                      "train": {"count": 2, "seed": 1}, "validation": {"count": 2, "seed": 2},
                      "test": {"count": 3, "seed": 3}},
        "lidar": {"n_beams": 32},
        "simulation": {"max_time_s": 2.0},
    }
    cfg = tmp_path / "tiny.yaml"
    cfg.write_text(yaml.safe_dump(config), encoding="utf-8")
    ctrl = tmp_path / "paper.json"
    save_controller(ctrl, ControllerFile.from_params(paper_baseline(), ControllerLimits(),
                                                     lidar=LidarParams(n_beams=32)))
    code = main(["evaluate", str(ctrl), "--simulator", "irsim", "--config", str(cfg),
                 "--episodes", "2", "--json", "--no-report", "--no-progress"])
    assert code == 0
    (row,) = json.loads(capsys.readouterr().out)
    assert row["simulator"] == "irsim" and row["episodes"] == 2
    assert row["timeout_rate"] == 1.0 and row["success_ci95"][1] > 0  # 2 s: nobody arrives
    assert row["irsim_ms_per_step"] > 0
    assert main(["evaluate", str(ctrl), "--simulator", "irsim", "--config", str(cfg),
                 "--baseline", "dwa", "--no-report"]) == 2
