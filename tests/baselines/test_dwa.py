"""DWA: the vectorised policy against a plain loop, weights files, and simple encounters."""

from __future__ import annotations

import dataclasses
import json
import math
from pathlib import Path

import numpy as np
import pytest

from fuzzynav.baselines import (
    DwaCodec,
    DwaParams,
    dwa_policy,
    get_baseline,
    load_dwa_weights,
    save_dwa_weights,
)
from fuzzynav.controllers.obstacles import ObstacleEstimates
from fuzzynav.robot import LidarParams, RobotParams
from fuzzynav.sim.perception import PerceptionParams
from fuzzynav.sim.rollout import Observation, RolloutConfig, rollout
from fuzzynav.sim.scenarios import ObstacleSpec, episode

ROBOT = RobotParams()


def _loop_dwa(robot: RobotParams, p: DwaParams, obs: Observation, n: int,
              n_points: int) -> np.ndarray:
    """DWA one episode, one candidate, one arc point and one obstacle at a time."""
    dt, vmax, amax = robot.control_period_s, robot.max_wheel_speed_mps, robot.max_wheel_accel_mps2
    out = np.zeros((obs.est_pose.shape[0], 2))
    for b in range(obs.est_pose.shape[0]):
        x0, y0, th0 = obs.est_pose[b]
        tx, ty = obs.target_xy[b]
        wl, wr = obs.est_wheel_speeds_mps[b]
        best, best_cmd = -math.inf, (0.0, 0.0)
        for i in range(n):
            for j in range(n):
                lo_l, hi_l = max(wl - amax * dt, -vmax), min(wl + amax * dt, vmax)
                lo_r, hi_r = max(wr - amax * dt, -vmax), min(wr + amax * dt, vmax)
                left = lo_l + (hi_l - lo_l) * i / (n - 1)
                right = lo_r + (hi_r - lo_r) * j / (n - 1)
                v, w = 0.5 * (left + right), (right - left) / robot.track_width_m
                free, hit = math.inf, False
                x = y = th = 0.0
                for k in range(1, n_points + 1):
                    t = p.horizon_s * k / n_points
                    th = th0 + w * t
                    if abs(w) > 1e-9:
                        x = x0 + v / w * (math.sin(th) - math.sin(th0))
                        y = y0 - v / w * (math.cos(th) - math.cos(th0))
                    else:
                        x, y = x0 + v * t * math.cos(th0), y0 + v * t * math.sin(th0)
                    gap = math.inf
                    for o in range(obs.obstacles.valid.shape[1]):
                        if not obs.obstacles.valid[b, o]:
                            continue
                        cx, cy = obs.obstacles.centre_xy[b, o] + obs.obstacles.velocity_xy[b, o] * t
                        gap = min(gap, math.hypot(x - cx, y - cy) - obs.obstacles.radius_m[b, o]
                                  - robot.radius_m - p.safety_margin_m)
                    if gap <= 0 and not hit:
                        hit = True
                        free = abs(v) * p.horizon_s * (k - 1) / n_points
                if not hit:
                    free = math.inf
                if abs(v) > math.sqrt(2 * amax * max(free - abs(v) * 2 * dt, 0.0)):
                    continue
                err = (math.atan2(ty - y, tx - x) - th + math.pi) % (2 * math.pi) - math.pi
                d_now = math.hypot(tx - x0, ty - y0)
                score = (p.heading_weight * (1 - abs(err) / math.pi)
                         + p.clearance_weight * min(free, p.clearance_cap_m) / p.clearance_cap_m
                         + p.velocity_weight * v / vmax
                         + p.progress_weight * (d_now - math.hypot(tx - x, ty - y))
                         / (vmax * p.horizon_s))
                if score > best:
                    best, best_cmd = score, (left, right)
        out[b] = best_cmd if not obs.arrived[b] else (0.0, 0.0)
    return out


def _observation(rng: np.random.Generator, b: int = 4, k: int = 3) -> Observation:
    return Observation(
        t_s=0.0, dt_s=ROBOT.control_period_s,
        est_pose=np.column_stack([rng.uniform(-1, 1, (b, 2)), rng.uniform(-np.pi, np.pi, b)]),
        est_wheel_speeds_mps=rng.uniform(-0.2, 0.6, (b, 2)),
        target_xy=rng.uniform(-4, 4, (b, 2)), target_is_goal=np.ones(b, bool),
        waypoint_index=np.zeros(b, int), arrived=np.arange(b) == b - 1,
        running=np.ones(b, bool),
        obstacles=ObstacleEstimates(
            centre_xy=rng.uniform(-2, 2, (b, k, 2)), radius_m=rng.uniform(0.1, 0.5, (b, k)),
            velocity_xy=rng.uniform(-0.3, 0.3, (b, k, 2)), valid=rng.random((b, k)) < 0.8),
        ranges_m=np.full((b, 16), np.inf), angles_rad=np.linspace(-np.pi, np.pi, 16,
                                                                  endpoint=False),
        prev_mode=np.zeros(b, np.int8), recovering=np.zeros(b, bool),
    )


def _episode(obs: Observation, b: int) -> Observation:
    """Episode ``b`` of an observation, as a batch of one."""
    o = obs.obstacles
    one = slice(b, b + 1)
    return dataclasses.replace(
        obs, est_pose=obs.est_pose[one], est_wheel_speeds_mps=obs.est_wheel_speeds_mps[one],
        target_xy=obs.target_xy[one], target_is_goal=obs.target_is_goal[one],
        waypoint_index=obs.waypoint_index[one], arrived=obs.arrived[one],
        running=obs.running[one], ranges_m=obs.ranges_m[one], prev_mode=obs.prev_mode[one],
        recovering=obs.recovering[one],
        obstacles=ObstacleEstimates(centre_xy=o.centre_xy[one], radius_m=o.radius_m[one],
                                    velocity_xy=o.velocity_xy[one], valid=o.valid[one]))


@pytest.mark.parametrize("seed", range(3))
def test_vectorised_dwa_equals_the_loop(seed: int) -> None:
    rng = np.random.default_rng(seed)
    params = DwaCodec().decode(rng.random(len(DwaCodec.names)))
    obs = _observation(rng)
    fast = dwa_policy(ROBOT, params, samples_per_wheel=5, n_points=6)(obs).wheel_speeds_mps
    slow = _loop_dwa(ROBOT, params, obs, 5, 6)
    np.testing.assert_allclose(fast, slow, atol=1e-12)


@pytest.mark.parametrize("seed", range(3))
def test_per_episode_weights_equal_the_loop_and_each_set_alone(seed: int) -> None:
    rng = np.random.default_rng(seed)
    codec = DwaCodec()
    X = rng.random((4, len(codec.names)))  # (B, D): one weight set per episode
    weights = codec.decode(X)
    assert weights.batch == 4
    obs = _observation(rng)
    fast = dwa_policy(ROBOT, weights, samples_per_wheel=5, n_points=6)(obs).wheel_speeds_mps
    for b in range(4):
        alone = dwa_policy(ROBOT, codec.decode(X[b]), samples_per_wheel=5, n_points=6)
        np.testing.assert_allclose(fast[b], alone(_episode(obs, b)).wheel_speeds_mps[0],
                                   atol=1e-12)
        slow = _loop_dwa(ROBOT, codec.decode(X[b]), _episode(obs, b), 5, 6)
        np.testing.assert_allclose(fast[b], slow[0], atol=1e-12)


def test_per_episode_weights_repeat_and_are_validated(tmp_path: Path) -> None:
    codec = DwaCodec()
    X = np.stack([np.zeros(len(codec.names)), np.ones(len(codec.names))])
    repeated = codec.decode(X).take(np.repeat(np.arange(2), 3))  # 2 sets x 3 scenarios
    np.testing.assert_array_equal(repeated.horizon_s, [0.5, 0.5, 0.5, 4.0, 4.0, 4.0])
    assert DwaParams().take(np.arange(2)).batch == 2
    assert DwaParams().batch is None
    assert codec.decode(X[1]) == DwaParams(**{n: getattr(codec.decode(X), n)[1]
                                              for n in codec.names})
    with pytest.raises(ValueError, match="disagree"):
        DwaParams(horizon_s=np.ones(2), heading_weight=np.ones(3))
    with pytest.raises(ValueError, match=r"dwa.horizon_s"):
        DwaParams(horizon_s=np.array([1.0, 9.0]))
    with pytest.raises(ValueError, match="weights for 2 episodes"):
        dwa_policy(ROBOT, codec.decode(X))(_observation(np.random.default_rng(0)))
    with pytest.raises(ValueError, match="one weight set"):
        save_dwa_weights(tmp_path / "dwa.json", codec.decode(X))


def _corridor_world(obstacle_xy: tuple[float, float]):
    return episode(rects=np.zeros((0, 4)), obstacles=[ObstacleSpec(xy=obstacle_xy, radius_m=0.3)],
                   start_pose=(0.0, 0.0, 0.0), waypoints=[(6.0, 0.0)],
                   boundary=(-2.0, -4.0, 8.0, 4.0))


SHORT = RolloutConfig(lidar=LidarParams(n_beams=90), perception=PerceptionParams(n_slots=4),
                      max_time_s=25.0, sensor_noise=False)


def test_dwa_passes_a_static_obstacle_on_the_line() -> None:
    world = _corridor_world((3.0, 0.0))
    m = rollout(world, get_baseline("dwa").policy(ROBOT), SHORT).metrics
    assert m.arrived[0] and not m.collided[0]
    assert m.path_ratio[0] > 1.0


def test_straight_to_goal_hits_an_obstacle_on_the_line() -> None:
    world = _corridor_world((3.0, 0.0))
    m = rollout(world, get_baseline("straight").policy(ROBOT), SHORT).metrics
    assert m.collided[0]


def test_codec_round_trips_and_decodes_the_whole_box() -> None:
    codec = DwaCodec()
    p = DwaParams()
    np.testing.assert_allclose(codec.encode(codec.decode(codec.encode(p))), codec.encode(p))
    assert codec.decode(np.zeros(len(codec.names))).horizon_s == 0.5
    assert codec.decode(np.ones(len(codec.names))).horizon_s == 4.0


def test_weights_file_round_trips_and_is_validated(tmp_path: Path) -> None:
    path = tmp_path / "dwa.json"
    params = DwaParams(heading_weight=2.0, horizon_s=1.5)
    save_dwa_weights(path, params, {"seed": 0})
    assert load_dwa_weights(path) == params
    doc = json.loads(path.read_text())
    doc["weights"]["horizon_s"] = 40.0
    path.write_text(json.dumps(doc))
    with pytest.raises(ValueError, match="dwa.horizon_s"):
        load_dwa_weights(path)
    doc["weights"] = {"heading_weight": 1.0}
    path.write_text(json.dumps(doc))
    with pytest.raises(ValueError, match="missing"):
        load_dwa_weights(path)
    doc["weights"] = {**DwaParams().__dict__, "extra": 1.0}
    path.write_text(json.dumps(doc))
    with pytest.raises(ValueError, match="unknown"):
        load_dwa_weights(path)
