"""The closed loop: a batch of N equals N single runs, seeds reproduce, episodes end right."""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from fuzzynav.robot import LidarParams
from fuzzynav.sim.perception import PerceptionParams
from fuzzynav.sim.policies import go_to_target_policy
from fuzzynav.sim.rollout import MODE_OAFLC, Action, Observation, RolloutConfig, rollout
from fuzzynav.sim.world import (
    KIND_CONSTANT_VELOCITY,
    Obstacles,
    World,
    rectangles_to_segments,
    stack_worlds,
    take_episodes,
)

CONFIG = RolloutConfig(lidar=LidarParams(n_beams=16), perception=PerceptionParams(n_slots=3),
                       max_time_s=20.0)


def _world(i: int) -> World:
    """Episode i: a room, a route of two waypoints, and i % 3 + 1 obstacles."""
    k = i % 3 + 1
    walls = rectangles_to_segments(np.array([[-2.0, -3.0, 8.0, 5.0]]))[None]
    obs = Obstacles.empty(1, k)
    start = np.array([[2.0 + 0.3 * j, 0.8 * (j - 1) + 0.1 * i] for j in range(k)])[None]
    obs = Obstacles(**{**obs.__dict__, "start_xy": start, "radius_m": np.full((1, k), 0.25),
                       "kind": np.full((1, k), KIND_CONSTANT_VELOCITY, np.int8),
                       "velocity_xy": np.tile([0.05, 0.1], (1, k, 1)),
                       "t_appear_s": np.linspace(0, 2, k)[None], "valid": np.ones((1, k), bool)})
    return World(walls=walls, wall_valid=np.ones((1, 4), bool), obstacles=obs,
                 start_pose=np.array([[0.0, 0.1 * i, 0.0]]),
                 waypoints=np.array([[[4.0, 0.0], [4.0, 3.0]]]), n_waypoints=np.array([2]))


def _avoiding_policy(obs: Observation) -> Action:
    """Go to target, but veer away from the nearest perceived obstacle closer than 1 m."""
    base = go_to_target_policy(0.4)(obs)
    rel = obs.obstacles.centre_xy - obs.est_pose[:, None, :2]
    dist = np.where(obs.obstacles.valid, np.hypot(rel[..., 0], rel[..., 1]), np.inf)
    k = np.argmin(dist, axis=1)
    near = dist[np.arange(len(k)), k] < 1.0
    side = np.sign(np.sin(np.arctan2(rel[np.arange(len(k)), k, 1], rel[np.arange(len(k)), k, 0])
                          - obs.est_pose[:, 2]))
    turn = np.stack([0.15 * side, -0.15 * side], axis=1)
    wheels = np.where(near[:, None], base.wheel_speeds_mps + turn, base.wheel_speeds_mps)
    mode = np.where(near, MODE_OAFLC, base.mode).astype(np.int8)
    return Action(wheel_speeds_mps=wheels, mode=mode)


def _fields(metrics):
    return {k: np.asarray(v) for k, v in metrics.__dict__.items()}


def test_batch_of_n_equals_n_single_runs():
    world = stack_worlds([_world(i) for i in range(4)])
    config = RolloutConfig(**{**CONFIG.__dict__, "sensor_noise": False, "end_on_collision": False})
    batch = _fields(rollout(world, _avoiding_policy, config).metrics)
    assert batch["oaflc_fraction"].max() > 0  # perception did drive the policy
    for b in range(4):
        single = _fields(rollout(take_episodes(world, [b]), _avoiding_policy, config).metrics)
        for name, value in single.items():
            np.testing.assert_allclose(batch[name][b], value[0], rtol=0, atol=1e-12,
                                       err_msg=name)


def test_same_seed_same_episode_and_different_seed_differs():
    world = stack_worlds([_world(i) for i in range(4)])
    config = RolloutConfig(**{**CONFIG.__dict__, "wheel_slip_std": 0.05, "record": True})
    a = rollout(world, _avoiding_policy, config, rng=7)
    b = rollout(world, _avoiding_policy, config, rng=7)
    c = rollout(world, _avoiding_policy, config, rng=8)
    assert np.array_equal(a.trajectory.pose, b.trajectory.pose)
    for name, value in _fields(a.metrics).items():
        np.testing.assert_array_equal(value, _fields(b.metrics)[name])
    assert not np.array_equal(a.trajectory.pose[:, -1], c.trajectory.pose[:, -1])


def test_empty_room_arrives_through_waypoints():
    world = take_episodes(stack_worlds([_world(0)]), [0])
    world = World(**{**world.__dict__, "obstacles": Obstacles.empty(1, 0)})
    out = rollout(world, go_to_target_policy(0.5), CONFIG, rng=0)
    m = out.metrics
    assert m.arrived[0] and not m.collided[0] and not m.timeout[0]
    assert m.waypoints_passed[0] == 1
    assert m.goal_error_m[0] < 0.25
    assert 0.9 < m.path_ratio[0] < 1.2
    assert 7.0 / 0.6 < m.time_to_goal_s[0] < 20.0  # 7 m at no more than 0.6 m/s
    assert m.min_clearance_m[0] > 1.0


def test_collision_ends_episode_or_is_counted():
    world = stack_worlds([_world(0)])
    obs = world.obstacles
    world = World(**{**world.__dict__, "obstacles": Obstacles(**{
        **obs.__dict__, "start_xy": np.array([[[2.0, 0.0]]]),
        "kind": np.zeros((1, 1), np.int8), "t_appear_s": np.zeros((1, 1))})})
    ended = rollout(world, go_to_target_policy(0.5), CONFIG, rng=0).metrics
    assert ended.collided[0] and ended.n_collisions[0] == 1 and not ended.arrived[0]
    # The robot's front reaches the disc at x = 2 - 0.25 - 0.2 = 1.55 m.
    assert 1.55 / 0.6 <= ended.first_collision_s[0] <= ended.end_time_s[0] < 6.0
    config = RolloutConfig(**{**CONFIG.__dict__, "end_on_collision": False})
    counted = rollout(world, go_to_target_policy(0.5), config, rng=0).metrics
    assert counted.n_collisions[0] >= 1 and counted.arrived[0]
    assert counted.first_collision_s[0] == ended.first_collision_s[0]


def test_timeout():
    config = RolloutConfig(**{**CONFIG.__dict__, "max_time_s": 2.0})
    m = rollout(stack_worlds([_world(1)]), go_to_target_policy(0.5), config, rng=0).metrics
    assert m.timeout[0] and not m.arrived[0]
    np.testing.assert_allclose(m.end_time_s[0], 2.0)


def test_an_obstacle_does_not_appear_on_top_of_the_robot():
    """A pallet due to appear where the robot stands waits until the robot has moved on."""
    from fuzzynav.sim.policies import go_to_target_policy
    from fuzzynav.sim.rollout import RolloutConfig, rollout
    from fuzzynav.sim.scenarios import ObstacleSpec, episode

    # The robot drives along y = 0; the pallet is due at t = 1 s right where it then is.
    pallet = ObstacleSpec((0.5, 0.0), 0.3, t_appear_s=1.0)
    world = episode(np.zeros((0, 4)), [pallet], (0.0, 0.0, 0.0), [(6.0, 0.0)],
                    (-2.0, -3.0, 8.0, 3.0))
    config = RolloutConfig(max_time_s=4.0, record=True, sensor_noise=False)
    result = rollout(world, go_to_target_policy(speed_mps=0.5), config, rng=0)
    assert not result.metrics.collided[0]
    active = result.trajectory.obstacle_active[0, :, 0]
    first = int(np.argmax(active))
    assert active.any() and first * 0.1 > 1.0  # it did appear, later than due
    gap = np.hypot(*(result.trajectory.pose[0, first, :2] - np.array([0.5, 0.0])))
    assert gap > 0.3 + 0.2  # clear of the robot when it appeared


def test_an_obstacle_does_not_appear_inside_the_robots_stopping_distance():
    """A box due 3 cm from the disc of a robot driving at 0.5 m/s: no controller could stop in
    time, so it appears only once the robot's disc is its stopping distance away."""
    from fuzzynav.robot import RobotParams
    from fuzzynav.sim.policies import go_to_target_policy
    from fuzzynav.sim.rollout import RolloutConfig, rollout
    from fuzzynav.sim.scenarios import ObstacleSpec, episode

    robot = RobotParams()
    box = ObstacleSpec((1.05, 0.5), 0.3, t_appear_s=2.0)  # beside the path, just ahead then
    world = episode(np.zeros((0, 4)), [box], (0.0, 0.0, 0.0), [(6.0, 0.0)],
                    (-2.0, -3.0, 8.0, 3.0))
    config = RolloutConfig(max_time_s=6.0, record=True, sensor_noise=False)
    result = rollout(world, go_to_target_policy(speed_mps=0.5), config, rng=0)
    active = result.trajectory.obstacle_active[0, :, 0]
    first = int(np.argmax(active))
    assert active.any() and first * 0.1 > 2.0 + 1e-9  # it did appear, later than due
    v = 0.5  # the policy's cruise speed, reached long before [m/s]
    stopping = v * 0.1 + v * v / (2 * robot.max_wheel_accel_mps2)  # [m]
    was = np.hypot(*(result.trajectory.pose[0, 20, :2] - np.array([1.05, 0.5])))
    assert 0.3 + 0.2 < was < 0.3 + 0.2 + stopping  # when due: clear, but too close to stop
    gap = np.hypot(*(result.trajectory.pose[0, first, :2] - np.array([1.05, 0.5])))
    assert gap > 0.3 + 0.2 + stopping - 0.06  # one period of travel at most inside it


def test_the_backend_is_resolved_once_per_rollout(monkeypatch):
    """A rollout picks its kernel table once; no kernel resolves the backend again per call."""
    import fuzzynav.sim.kernels as kernels
    from fuzzynav.sim import lidar, metrics, obstacles, perception

    world = stack_worlds([_world(i) for i in range(2)])
    expected = {b: _fields(rollout(world, _avoiding_policy, replace(CONFIG, backend=b),
                                   rng=3).metrics) for b in ("numpy", None)}

    def refuse(backend=None):
        raise AssertionError("a kernel resolved the backend inside the rollout")

    for module in (lidar, metrics, obstacles, perception):
        monkeypatch.setattr(module, "resolve_backend", refuse)
    calls = []
    real = kernels.resolve_backend
    monkeypatch.setattr(kernels, "resolve_backend", lambda b=None: calls.append(b) or real(b))
    for backend, want in expected.items():
        got = _fields(rollout(world, _avoiding_policy, replace(CONFIG, backend=backend),
                              rng=3).metrics)
        assert got.keys() == want.keys()
        for key in want:
            np.testing.assert_array_equal(got[key], want[key], err_msg=key)
    assert calls == ["numpy", None]  # one resolution per rollout
