"""MPPI: the vectorised step against a plain loop, numba against numpy, the policy's contract."""

from __future__ import annotations

import dataclasses
import json
import math
from pathlib import Path

import numpy as np
import pytest

from fuzzynav.baselines import (
    MppiCodec,
    MppiParams,
    get_baseline,
    load_mppi_weights,
    mppi_policy,
    save_mppi_weights,
)
from fuzzynav.baselines.mppi import (
    _F,
    COLLISION_COST,
    GOAL_THRESHOLD_M,
    MAX_ANGLE_TO_FURTHEST_RAD,
    NEAR_GOAL_M,
    _packed,
    mppi_update,
)
from fuzzynav.controllers.obstacles import ObstacleEstimates
from fuzzynav.robot import LidarParams, RobotParams
from fuzzynav.sim.backend import numba_available
from fuzzynav.sim.perception import PerceptionParams
from fuzzynav.sim.rollout import RolloutConfig, rollout
from fuzzynav.sim.scenarios import ObstacleSpec, episode, get_scenario

ROBOT = RobotParams()
needs_numba = pytest.mark.skipif(not numba_available(), reason="numba is not installed "
                                 "(the optional 'fast' extra)")


def _wrap(a: float) -> float:
    return (a + math.pi) % (2 * math.pi) - math.pi


def _loop_update(robot: RobotParams, p: MppiParams, pose, wheels, target, is_goal, start, U,
                 noise, obstacles: ObstacleEstimates, b: int) -> np.ndarray:
    """One MPPI iteration for episode ``b``: one sample, one period and one obstacle at a time."""
    dt, vmax, track = robot.control_period_s, robot.max_wheel_speed_mps, robot.track_width_m
    dv = robot.max_wheel_accel_mps2 * dt
    n_k, n_t = noise.shape[0], noise.shape[1]
    x0, y0, th0 = pose[b]
    gx, gy = target[b]
    sx, sy = start[b]
    length = math.hypot(gx - sx, gy - sy)
    ux, uy = ((gx - sx) / length, (gy - sy) / length) if length > 1e-9 else (0.0, 0.0)

    def on_path(px: float, py: float) -> float:
        return min(max((px - sx) * ux + (py - sy) * uy, 0.0), length)

    s_ahead = min(on_path(x0, y0) + vmax * n_t * dt, length)
    hx, hy = sx + s_ahead * ux, sy + s_ahead * uy
    to_goal = math.hypot(gx - x0, gy - y0)
    near_goal = bool(is_goal[b]) and to_goal < GOAL_THRESHOLD_M
    at_goal = bool(is_goal[b]) and to_goal < NEAR_GOAL_M
    facing = abs(_wrap(math.atan2(hy - y0, hx - x0) - th0))
    costs, sequences = [], []
    rho = p.noise_correlation
    for k in range(n_k):
        e = [noise[k, 0, 0], noise[k, 0, 1]]
        pl, pr = wheels[b]
        x, y, th = x0, y0, th0
        terms = {n: 0.0 for n in ("excess", "critical", "repulsive", "goal", "align", "angle",
                                  "backward", "twirl")}
        collided = False
        seq = []
        for t in range(n_t):
            if t > 0:
                e = [rho * e[i] + math.sqrt(1 - rho * rho) * noise[k, t, i] for i in range(2)]
            v_cmd = 0.5 * (U[b, t, 0] + U[b, t, 1]) + p.v_std_mps * e[0]
            w_cmd = (U[b, t, 1] - U[b, t, 0]) / track + p.omega_std_radps * e[1]
            raw = (v_cmd - 0.5 * track * w_cmd, v_cmd + 0.5 * track * w_cmd)
            terms["excess"] += sum(max(abs(r) - vmax, 0.0) for r in raw)
            pl += min(max(min(max(raw[0], -vmax), vmax) - pl, -dv), dv)
            pr += min(max(min(max(raw[1], -vmax), vmax) - pr, -dv), dv)
            seq.append((pl, pr))
            d = 0.5 * (pl + pr) * dt
            x, y = x + d * math.cos(th), y + d * math.sin(th)
            th += (pr - pl) * dt / track
            gap = math.inf
            for s in range(obstacles.valid.shape[1]):
                if obstacles.valid[b, s]:
                    cx, cy = obstacles.centre_xy[b, s] + obstacles.velocity_xy[b, s] * dt * (t + 1)
                    gap = min(gap, math.hypot(x - cx, y - cy) - obstacles.radius_m[b, s]
                              - robot.radius_m)
            collided = collided or gap <= 0
            terms["critical"] += max(p.collision_margin_m - gap, 0.0)
            terms["repulsive"] += max(p.inflation_radius_m - gap, 0.0) / n_t
            terms["goal"] += math.hypot(x - gx, y - gy) / n_t
            sp = on_path(x, y)
            terms["align"] += math.hypot(x - (sx + sp * ux), y - (sy + sp * uy)) / n_t
            terms["angle"] += abs(_wrap(math.atan2(hy - y, hx - x) - th)) / n_t
            terms["backward"] += max(-0.5 * (pl + pr), 0.0) / n_t
            terms["twirl"] += abs((pr - pl) / track) / n_t
        cost = (COLLISION_COST * collided + p.critical_weight * terms["critical"]
                + p.repulsion_weight * terms["repulsive"]
                + p.constraint_weight * terms["excess"] / n_t
                + p.twirling_weight * terms["twirl"])
        if near_goal:
            cost += p.goal_weight * terms["goal"]
        else:
            cost += p.path_follow_weight * math.hypot(x - hx, y - hy)
        if not at_goal:
            cost += (p.path_align_weight * terms["align"]
                     + p.prefer_forward_weight * terms["backward"])
            if facing > MAX_ANGLE_TO_FURTHEST_RAD:
                cost += p.path_angle_weight * terms["angle"]
        costs.append(cost)
        sequences.append(seq)
    low = min(costs)
    weights = [math.exp(-(c - low) / p.temperature) for c in costs]
    total = sum(weights)
    return np.array([[sum(w / total * sequences[k][t][i] for k, w in enumerate(weights))
                      for i in range(2)] for t in range(n_t)])


def _problem(rng: np.random.Generator, a: int = 4, s: int = 3, k: int = 6, t: int = 5):
    """A random MPPI step: A episodes near S obstacles, K samples, T periods."""
    pose = np.column_stack([rng.uniform(-1, 1, (a, 2)), rng.uniform(-np.pi, np.pi, a)])
    target = rng.uniform(-3, 3, (a, 2))
    target[0] = pose[0, :2] + [0.3, 0.2]  # within NEAR_GOAL_M of the goal
    target[1] = pose[1, :2] + [1.0, -0.5]  # within GOAL_THRESHOLD_M
    noise = rng.standard_normal((k, t, 2))
    noise[0] = 0.0
    obstacles = ObstacleEstimates(
        centre_xy=rng.uniform(-1.5, 1.5, (a, s, 2)), radius_m=rng.uniform(0.1, 0.4, (a, s)),
        velocity_xy=rng.uniform(-0.4, 0.4, (a, s, 2)), valid=rng.random((a, s)) < 0.8)
    return dict(pose=pose, wheels=rng.uniform(-0.3, 0.6, (a, 2)), target=target,
                is_goal=np.array([True, True, False, True][:a]),
                path_start=pose[:, :2] + rng.uniform(-0.5, 0.5, (a, 2)),
                U=rng.uniform(-0.6, 0.6, (a, t, 2)), noise=noise, obstacles=obstacles)


@pytest.mark.parametrize("seed", range(3))
def test_vectorised_step_equals_the_loop(seed: int) -> None:
    rng = np.random.default_rng(seed)
    params = MppiCodec().decode(rng.random(len(MppiCodec.names)))
    problem = _problem(rng)
    fast = mppi_update(ROBOT, _packed(params, 4), **problem)
    for b in range(4):
        slow = _loop_update(ROBOT, params, *problem.values(), b=b)
        np.testing.assert_allclose(fast[b], slow, rtol=0, atol=1e-12)


def test_per_episode_weights_equal_each_set_alone() -> None:
    rng = np.random.default_rng(7)
    X = rng.random((4, len(MppiCodec.names)))
    weights = MppiCodec().decode(X)
    problem = _problem(rng)
    fast = mppi_update(ROBOT, _packed(weights, 4), **problem)
    for b in range(4):
        slow = _loop_update(ROBOT, MppiCodec().decode(X[b]), *problem.values(), b=b)
        np.testing.assert_allclose(fast[b], slow, rtol=0, atol=1e-12)


@needs_numba
@pytest.mark.parametrize("seed", range(3))
def test_numba_step_equals_numpy(seed: int) -> None:
    from fuzzynav.baselines import _mppi_numba

    rng = np.random.default_rng(seed)
    weights = MppiCodec().decode(rng.random((6, len(MppiCodec.names))))
    problem = _problem(rng, a=4, s=5, k=16, t=8)
    problem["is_goal"] = np.array([True, True, False, True])
    packed = _packed(weights.take(np.arange(4)), 4)
    np.testing.assert_allclose(_mppi_numba.update(ROBOT, packed, **problem),
                               mppi_update(ROBOT, packed, **problem), rtol=0, atol=1e-9)


@needs_numba
def test_numba_policy_drives_as_numpy_does() -> None:
    world = get_scenario("warehouse")(3, rng=1)
    config = RolloutConfig(lidar=LidarParams(n_beams=90), perception=PerceptionParams(n_slots=4),
                           max_time_s=3.0)
    paths = [rollout(world, mppi_policy(ROBOT, n_samples=16, horizon_steps=8, backend=b),
                     dataclasses.replace(config, record=True), 0).trajectory.pose
             for b in ("numpy", "numba")]
    np.testing.assert_allclose(paths[0], paths[1], rtol=0, atol=1e-9)


def _corridor(obstacle_xy: tuple[float, float]):
    return episode(rects=np.zeros((0, 4)), obstacles=[ObstacleSpec(xy=obstacle_xy, radius_m=0.3)],
                   start_pose=(0.0, 0.0, 0.0), waypoints=[(6.0, 0.0)],
                   boundary=(-2.0, -4.0, 8.0, 4.0))


SHORT = RolloutConfig(lidar=LidarParams(n_beams=90), perception=PerceptionParams(n_slots=4),
                      max_time_s=25.0, sensor_noise=False)


def test_mppi_passes_a_static_obstacle_on_the_line() -> None:
    m = rollout(_corridor((3.0, 0.0)), get_baseline("mppi").policy(ROBOT), SHORT).metrics
    assert m.arrived[0] and not m.collided[0]
    assert m.path_ratio[0] > 1.0


def test_the_same_seed_gives_the_same_episode_and_another_seed_another() -> None:
    world = get_scenario("warehouse")(2, rng=3)
    config = dataclasses.replace(SHORT, max_time_s=4.0, record=True)

    def poses(seed: int, batch_world=world) -> np.ndarray:
        policy = mppi_policy(ROBOT, n_samples=16, horizon_steps=8, seed=seed, backend="numpy")
        return rollout(batch_world, policy, config, 0).trajectory.pose

    first = poses(0)
    np.testing.assert_array_equal(first, poses(0))
    assert not np.allclose(first, poses(1))
    from fuzzynav.sim.world import take_episodes

    alone = poses(0, take_episodes(world, slice(1, 2)))  # an episode alone drives as in a batch
    np.testing.assert_allclose(alone[0], first[1], rtol=0, atol=1e-12)


def test_policy_reuse_restarts_at_time_zero() -> None:
    world = get_scenario("warehouse")(2, rng=4)
    config = dataclasses.replace(SHORT, max_time_s=2.0, record=True)
    policy = mppi_policy(ROBOT, n_samples=8, horizon_steps=6, backend="numpy")
    first = rollout(world, policy, config, 0).trajectory.pose
    np.testing.assert_array_equal(first, rollout(world, policy, config, 0).trajectory.pose)


def test_params_are_validated_with_field_names(tmp_path: Path) -> None:
    with pytest.raises(ValueError, match=r"mppi\.temperature must be a number in \[0.01, 2.0\]"):
        MppiParams(temperature=0.0)
    with pytest.raises(ValueError, match=r"mppi\.inflation_radius_m"):
        MppiParams(inflation_radius_m=np.array([0.5, 9.0]))
    with pytest.raises(ValueError, match="disagree"):
        MppiParams(goal_weight=np.ones(2), twirling_weight=np.ones(3))
    with pytest.raises(ValueError, match="unknown weight"):
        MppiParams.from_mapping({"heading_weight": 1.0})
    with pytest.raises(dataclasses.FrozenInstanceError):
        MppiParams().temperature = 1.0  # type: ignore[misc]
    with pytest.raises(ValueError, match="weights for 2 episodes"):
        world = get_scenario("warehouse")(3, rng=0)
        rollout(world, mppi_policy(ROBOT, MppiCodec().decode(np.zeros((2, len(_F))))), SHORT)
    with pytest.raises(ValueError, match="one weight set"):
        save_mppi_weights(tmp_path / "m.json", MppiParams().take(np.arange(2)))


def test_codec_and_weights_file_round_trip(tmp_path: Path) -> None:
    codec = MppiCodec()
    assert codec.names == tuple(_F)
    p = MppiParams(temperature=0.5, goal_weight=3.0)
    np.testing.assert_allclose(codec.encode(codec.decode(codec.encode(p))), codec.encode(p))
    assert codec.decode(np.zeros(len(codec.names))).temperature == 0.01
    path = tmp_path / "mppi.json"
    save_mppi_weights(path, p, {"seed": 0})
    assert load_mppi_weights(path) == p
    assert get_baseline("mppi").load_weights(path) == p
    doc = json.loads(path.read_text())
    doc["weights"]["v_std_mps"] = -1.0
    path.write_text(json.dumps(doc))
    with pytest.raises(ValueError, match="mppi.v_std_mps"):
        load_mppi_weights(path)
    doc["format"] = "fuzzynav-dwa/1"
    path.write_text(json.dumps(doc))
    with pytest.raises(ValueError, match="format must be 'fuzzynav-mppi/1'"):
        load_mppi_weights(path)
