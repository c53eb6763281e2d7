"""The switch between TFLC and OAFLC (Section IV): which controller drives, fed with what.

Geometry used throughout (the paper baseline, robot at the origin heading +x at 0.6 m/s,
obstacles of the paper's radius R_o = 0.8 m): R1 = 0.8 + 0.2 + 0.2 = 1.2 m, X = 0.6 * 2 = 1.2 m,
the safe zone's far disc R2 = 0.3 * 2 = 0.6 m, reaching 1.8 m ahead. A static obstacle's
avoiding zone (R2' = 0) is the disc (P, 1.2 m); a moving one's at 0.3 m/s equals the safe zone.
"""

from __future__ import annotations

import math

import numpy as np

from fuzzynav.controllers import (
    MODE_ARRIVED,
    MODE_OAFLC,
    MODE_TFLC,
    FuzzyNavigator,
    ObstacleEstimates,
    oaflc_inputs,
    paper_baseline,
    tflc_inputs,
)
from fuzzynav.fis import evaluate
from fuzzynav.params import ParamCodec

CODEC = ParamCodec()
LIMITS = CODEC.limits
NAV = FuzzyNavigator.from_params(paper_baseline(), LIMITS)
POSE = np.array([[0.0, 0.0, 0.0]])  # (1, 3) x, y [m], heading [rad]
SPEED = np.array([0.6])  # [m/s]
R_O = 0.8  # [m]
TARGET = np.array([[3.0, 1.0]])  # [m]
NOT_ARRIVED = np.array([False])


def _obstacles(centres, velocities, radius: float = R_O, valid=None) -> ObstacleEstimates:
    c = np.asarray(centres, dtype=float)[None]  # (1, K, 2)
    k = c.shape[1]
    return ObstacleEstimates(
        centre_xy=c,
        radius_m=np.full((1, k), radius),
        velocity_xy=np.asarray(velocities, dtype=float)[None],
        valid=np.ones((1, k), dtype=bool) if valid is None else np.asarray(valid)[None],
    )


def _tflc_wheels(nav: FuzzyNavigator = NAV, pose=POSE, target=TARGET) -> np.ndarray:
    return evaluate(nav.tflc, tflc_inputs(pose, target))


def _passing_input(centre, velocity, nav: FuzzyNavigator = NAV, pose=POSE, speed=SPEED):
    """(1, 3) OAFLC inputs of one obstacle, the passing side worked out with scalars."""
    x, y, th = (float(v) for v in pose[0])
    o = oaflc_inputs(pose, np.asarray(centre, float)[None], np.asarray(velocity, float)[None])
    rx, ry = centre[0] - x, centre[1] - y
    along = math.cos(th) * rx + math.sin(th) * ry
    lateral = -math.sin(th) * rx + math.cos(th) * ry
    wx = math.cos(th) * velocity[0] + math.sin(th) * velocity[1] - max(float(speed[0]), 0.0)
    wy = -math.sin(th) * velocity[0] + math.cos(th) * velocity[1]
    t = 0.0 if wx == wy == 0 else -(along * wx + lateral * wy) / (wx * wx + wy * wy)
    t = min(max(t, 0.0), float(nav.horizon_s))
    side = 1.0 if lateral + wy * t + float(nav.pass_bias_m) >= 0 else -1.0
    bearing = float(o[0, 1])
    if abs(bearing) <= math.pi / 2:
        o[0, 1] = side * max(abs(bearing), float(nav.pass_bearing_rad))
    return o


def _oaflc_wheels(centre, velocity, nav: FuzzyNavigator = NAV, pose=POSE) -> np.ndarray:
    return evaluate(nav.oaflc, _passing_input(centre, velocity, nav, pose))


def test_safe_but_not_avoiding_zone_keeps_tflc() -> None:
    """A static obstacle 1.5 m ahead is inside the safe zone but outside its avoiding zone."""
    obs = _obstacles([[1.5, 0.0]], [[0.0, 0.0]])
    out = NAV.step(POSE, SPEED, TARGET, NOT_ARRIVED, obs)
    assert out.in_safe_zone.tolist() == [[True]]
    assert out.in_avoiding_zone.tolist() == [[False]]
    assert out.mode.tolist() == [MODE_TFLC] and out.obstacle.tolist() == [-1]
    np.testing.assert_array_equal(out.wheel_speeds_mps, _tflc_wheels())


def test_inside_both_zones_switches_to_oaflc_fed_with_the_obstacles_in_both() -> None:
    """Slot 0 is the nearest obstacle but only in the safe zone; slots 1 and 2 are in both; slot 3
    would be nearest of all but is not valid. OAFLC drives on slots 1 and 2 (the blend is
    checked below), and slot 2, the nearer, is the one reported."""
    centres = [[1.4, 0.4], [1.7, 0.0], [1.5, -0.3], [0.5, 0.0]]
    velocities = [[0.0, 0.0], [-0.3, 0.0], [-0.3, 0.0], [-0.3, 0.0]]
    obs = _obstacles(centres, velocities, valid=[True, True, True, False])
    out = NAV.step(POSE, SPEED, TARGET, NOT_ARRIVED, obs)
    assert out.in_safe_zone.tolist() == [[True, True, True, False]]
    assert out.in_avoiding_zone.tolist() == [[False, True, True, False]]
    assert out.mode.tolist() == [MODE_OAFLC] and out.obstacle.tolist() == [2]
    fed = NAV.inputs(POSE, SPEED, TARGET, obs)
    assert fed.weight[0, 0] == fed.weight[0, 3] == 0 and fed.weight[0, 2] > fed.weight[0, 1] > 0
    np.testing.assert_array_equal(fed.oaflc, _passing_input(centres[2], velocities[2]))
    expected = (fed.weight[0, 1] * _oaflc_wheels(centres[1], velocities[1])
                + fed.weight[0, 2] * _oaflc_wheels(centres[2], velocities[2])) / fed.weight.sum()
    np.testing.assert_allclose(out.wheel_speeds_mps, expected, atol=1e-12)
    assert not np.allclose(expected, _tflc_wheels())


def test_back_to_tflc_when_no_obstacle_is_in_both_zones_any_longer() -> None:
    """The same obstacle, step by step: approaching fast (OAFLC), then stopped (its avoiding
    zone shrinks to the robot's disc: TFLC), then gone behind and far (TFLC)."""
    steps = [
        ([[1.5, 0.0]], [[-0.3, 0.0]], MODE_OAFLC),
        ([[1.5, 0.0]], [[0.0, 0.0]], MODE_TFLC),
        ([[-3.0, 0.0]], [[-0.3, 0.0]], MODE_TFLC),
    ]
    for centres, velocities, mode in steps:
        out = NAV.step(POSE, SPEED, TARGET, NOT_ARRIVED, _obstacles(centres, velocities))
        assert out.mode.tolist() == [mode]
        if mode == MODE_TFLC:
            np.testing.assert_array_equal(out.wheel_speeds_mps, _tflc_wheels())
        else:
            np.testing.assert_array_equal(
                out.wheel_speeds_mps, _oaflc_wheels(centres[0], velocities[0])
            )


def test_no_obstacles_is_tflc() -> None:
    out = NAV.step(POSE, SPEED, TARGET, NOT_ARRIVED, ObstacleEstimates.empty(1, 3))
    assert out.mode.tolist() == [MODE_TFLC]
    np.testing.assert_array_equal(out.wheel_speeds_mps, _tflc_wheels())


def test_arrived_gives_zero_wheels_and_mode_arrived_even_with_an_obstacle_engaged() -> None:
    obs = _obstacles([[1.5, 0.0]], [[-0.3, 0.0]])
    assert NAV.step(POSE, SPEED, TARGET, NOT_ARRIVED, obs).mode.tolist() == [MODE_OAFLC]
    out = NAV.step(POSE, SPEED, TARGET, np.array([True]), obs)
    assert out.mode.tolist() == [MODE_ARRIVED]
    np.testing.assert_array_equal(out.wheel_speeds_mps, [[0.0, 0.0]])


def _random_scene(rng: np.random.Generator, b: int, k: int):
    pose = np.concatenate([rng.uniform(-1, 1, (b, 2)), rng.uniform(-np.pi, np.pi, (b, 1))], 1)
    speed = rng.uniform(0, 0.6, b)
    target = rng.uniform(-4, 4, (b, 2))
    arrived = np.array([False, False, True, False][:b])
    centre = pose[:, None, :2] + rng.uniform(-1.5, 1.5, (b, k, 2))
    obs = ObstacleEstimates(
        centre_xy=centre,
        radius_m=rng.uniform(0.1, 1.2, (b, k)),  # either side of R_o [m]
        velocity_xy=rng.uniform(-0.4, 0.4, (b, k, 2)),
        valid=rng.uniform(size=(b, k)) < 0.8,
    )
    return pose, speed, target, arrived, obs


def _row(obs: ObstacleEstimates, i: int) -> ObstacleEstimates:
    return ObstacleEstimates(
        obs.centre_xy[i : i + 1],
        obs.radius_m[i : i + 1],
        obs.velocity_xy[i : i + 1],
        obs.valid[i : i + 1],
    )


def test_batched_params_equal_running_each_row_alone() -> None:
    """B = 4 controllers (one per row: random, the corners, the baseline) in one step equal four
    single-controller steps."""
    rng = np.random.default_rng(5)
    b, k = 4, 3
    u = np.stack(
        [
            rng.uniform(size=CODEC.dim),
            np.zeros(CODEC.dim),
            np.ones(CODEC.dim),
            CODEC.encode(paper_baseline()),
        ]
    )
    params = CODEC.decode(u)
    nav = FuzzyNavigator.from_params(params, LIMITS)
    seen = set()
    for trial in range(6):
        pose, speed, target, arrived, obs = _random_scene(rng, b, k)
        out = nav.step(pose, speed, target, arrived, obs)
        seen.update(out.mode.tolist())
        for i in range(b):
            alone = FuzzyNavigator.from_params(params.row(i), LIMITS)
            one = alone.step(
                pose[i : i + 1],
                speed[i : i + 1],
                target[i : i + 1],
                arrived[i : i + 1],
                _row(obs, i),
            )
            np.testing.assert_allclose(
                out.wheel_speeds_mps[i],
                one.wheel_speeds_mps[0],
                atol=1e-12,
                err_msg=f"trial {trial} row {i}",
            )
            assert out.mode[i] == one.mode[0]
            assert out.obstacle[i] == one.obstacle[0]
            np.testing.assert_array_equal(out.in_safe_zone[i], one.in_safe_zone[0])
            np.testing.assert_array_equal(out.in_avoiding_zone[i], one.in_avoiding_zone[0])
    assert {MODE_TFLC, MODE_OAFLC, MODE_ARRIVED} <= seen  # every branch was exercised


def test_swept_fraction_catches_an_obstacle_off_the_line_earlier():
    """kappa = 0 (the paper's zone) narrows to the predicted point for a static obstacle;
    kappa = 1 carries the R1 disc forward and catches an obstacle just off the robot's line."""
    import dataclasses

    from fuzzynav.controllers import ObstacleEstimates, paper_baseline
    from fuzzynav.params import ControllerLimits

    obstacle = ObstacleEstimates(
        centre_xy=np.array([[[1.9, 0.6]]]),
        radius_m=np.array([[0.3]]),
        velocity_xy=np.zeros((1, 1, 2)),
        valid=np.array([[True]]),
    )
    args = (np.zeros((1, 3)), np.array([0.5]), np.array([[5.0, 0.0]]), np.array([False]), obstacle)
    modes = []
    for kappa in (0.0, 1.0):
        params = dataclasses.replace(paper_baseline(), swept_fraction=np.array(kappa))
        nav = FuzzyNavigator.from_params(params, ControllerLimits())
        out = nav.step(*args)
        modes.append(int(out.mode[0]))
    assert modes == [MODE_TFLC, MODE_OAFLC]


def _turn(wheels: np.ndarray) -> float:
    """RV - LV: > 0 turns left [m/s]."""
    return float(wheels[0, 1] - wheels[0, 0])


def test_an_obstacle_slightly_off_the_line_is_passed_on_its_wide_side() -> None:
    """Head-on, 10 cm to the right of the robot's line: it passes on the right, so the robot
    turns left; 3 cm to the right, within the keep-right bias (5 cm), the robot keeps right."""
    for lateral, turns_left in ((-0.10, True), (-0.03, False), (0.10, False)):
        obs = _obstacles([[1.5, lateral]], [[-0.3, 0.0]], radius=0.3)
        out = NAV.step(POSE, SPEED, TARGET, NOT_ARRIVED, obs)
        assert out.mode.tolist() == [MODE_OAFLC]
        assert (_turn(out.wheel_speeds_mps) > 0) == turns_left, lateral
        fed = NAV.inputs(POSE, SPEED, TARGET, obs)
        assert abs(fed.oaflc[0, 1]) >= float(NAV.pass_bearing_rad) - 1e-12


def test_a_person_crossing_in_front_is_passed_behind() -> None:
    """Ahead-left at 22 degrees and walking right across the line of a robot at 0.3 m/s: at the
    closest approach it is on the robot's right, so the OAFLC reads it there (and the robot
    turns left, behind it); a static obstacle at the same place reads on the left."""
    centre, slow = [1.0, 0.4], np.array([0.3])
    obs = _obstacles([centre, centre], [[0.0, -0.3], [0.0, 0.0]], radius=0.3)
    fed = NAV.inputs(POSE, slow, TARGET, obs)
    assert fed.in_avoiding_zone.tolist() == [[True, True]]
    bearing = math.atan2(0.4, 1.0)
    np.testing.assert_allclose(fed.oaflc_slots[0, :, 1], [-bearing, bearing], atol=1e-12)
    for j in range(2):
        np.testing.assert_allclose(
            fed.oaflc_slots[:, j], _passing_input(centre, obs.velocity_xy[0, j], speed=slow),
            atol=1e-12)


def test_behind_the_robot_the_bearing_is_fed_as_it_is() -> None:
    obs = _obstacles([[-0.8, 0.5]], [[0.3, -0.2]], radius=0.3)
    fed = NAV.inputs(POSE, SPEED, TARGET, obs)
    direct = oaflc_inputs(POSE, obs.centre_xy[:, 0], obs.velocity_xy[:, 0])
    np.testing.assert_array_equal(fed.oaflc_slots[:, 0], direct)


def test_two_obstacles_blend_by_nearness_and_a_mirror_pair_goes_straight_between() -> None:
    """Each slot in both zones is evaluated and weighed by 1 / clearance (a loop here); two
    obstacles mirrored about the robot's line give equal wheels: straight between them."""
    centres = [[0.9, 0.6], [1.0, -0.5], [4.0, 3.0]]
    velocities = [[0.0, 0.0], [-0.2, 0.1], [0.0, 0.0]]
    obs = _obstacles(centres, velocities, radius=0.3)
    out = NAV.step(POSE, SPEED, TARGET, NOT_ARRIVED, obs)
    fed = NAV.inputs(POSE, SPEED, TARGET, obs)
    assert fed.in_avoiding_zone.tolist() == [[True, True, False]]
    num, den = np.zeros((1, 2)), 0.0
    for j in range(2):
        gap = math.hypot(*centres[j]) - max(0.3, float(NAV.obstacle_radius_m))
        weight = 1.0 / max(gap, 0.05)
        num += weight * _oaflc_wheels(centres[j], velocities[j])
        den += weight
    np.testing.assert_allclose(out.wheel_speeds_mps, num / den, atol=1e-12)
    mirror = _obstacles([[0.9, 0.6], [0.9, -0.6]], [[0.0, 0.0], [0.0, 0.0]], radius=0.3)
    wheels = NAV.step(POSE, SPEED, TARGET, NOT_ARRIVED, mirror).wheel_speeds_mps
    assert NAV.step(POSE, SPEED, TARGET, NOT_ARRIVED, mirror).mode.tolist() == [MODE_OAFLC]
    np.testing.assert_allclose(wheels[0, 0], wheels[0, 1], atol=1e-12)


def _braked(time_s: float, margin_m: float = 0.0) -> FuzzyNavigator:
    import dataclasses

    params = dataclasses.replace(
        paper_baseline(), brake_time_s=np.array(time_s), brake_margin_m=np.array(margin_m)
    )
    return FuzzyNavigator.from_params(params, LIMITS)


def _free_travel(centre, radius: float, margin: float = 0.0) -> float:
    """How far the robot at the origin heading +x drives, stopping ``margin`` short of where its
    disc would touch a disc at ``centre``: the nearer d of (x - d)^2 + l^2 = (R + R_p)^2."""
    reach = radius + 0.2
    return centre[0] - math.sqrt(reach**2 - centre[1] ** 2) - margin


def test_the_brake_caps_the_forward_speed_at_the_free_travel_ahead_and_keeps_the_turn() -> None:
    """brake_time_s = 2 s and an obstacle (r 0.3 m) at (0.6, 0.3): the robot's disc touches it
    after 0.6 - sqrt(0.5^2 - 0.3^2) = 0.2 m, so the forward speed is at most 0.1 m/s; the turning
    part (R - L) / 2 is as without the brake. A margin of 0.1 m leaves 0.1 m: 0.05 m/s."""
    ahead = _obstacles([[0.6, 0.3]], [[0.0, 0.0]], radius=0.3)
    free = NAV.step(POSE, SPEED, TARGET, NOT_ARRIVED, ahead).wheel_speeds_mps
    for margin in (0.0, 0.1):
        capped = _braked(2.0, margin).step(POSE, SPEED, TARGET, NOT_ARRIVED, ahead)
        capped = capped.wheel_speeds_mps
        cap = _free_travel((0.6, 0.3), 0.3, margin) / 2.0
        np.testing.assert_allclose(capped.mean(), min(free.mean(), cap), atol=1e-12)
        np.testing.assert_allclose(capped[0, 1] - capped[0, 0], free[0, 1] - free[0, 0],
                                   atol=1e-12)
    np.testing.assert_allclose(_free_travel((0.6, 0.3), 0.3), 0.2, atol=1e-12)
    assert capped.mean() < free.mean()


def test_the_brake_ignores_obstacles_behind_beside_the_path_or_with_the_brake_off() -> None:
    """Behind the robot, beside its path (0.55 m aside: the discs would pass 0.05 m apart, and a
    margin of 0.1 m does not widen the path), or brake_time_s = 0: the same wheels as the paper's
    navigator."""
    for centre in ([-0.6, 0.3], [0.6, 0.55], [0.3, -0.55]):
        obs = _obstacles([centre], [[0.0, 0.0]], radius=0.3)
        for nav in (_braked(2.0), _braked(2.0, 0.1), _braked(0.0, 0.1)):
            np.testing.assert_allclose(
                nav.step(POSE, SPEED, TARGET, NOT_ARRIVED, obs).wheel_speeds_mps,
                NAV.step(POSE, SPEED, TARGET, NOT_ARRIVED, obs).wheel_speeds_mps,
                atol=1e-12,
                err_msg=str(centre),
            )


def test_the_brake_equals_a_scalar_reference_on_random_scenes() -> None:
    """Random poses and obstacles: the cap is the least free travel (less the margin) over the
    obstacles across the path, worked out one obstacle at a time."""
    rng = np.random.default_rng(3)
    time_s, margin = 1.5, 0.08
    nav = _braked(time_s, margin)
    capped = 0
    for _ in range(30):
        pose, speed, target, _, obs = _random_scene(rng, 4, 5)
        arrived = np.zeros(4, bool)
        free = NAV.step(pose, speed, target, arrived, obs).wheel_speeds_mps
        out = nav.step(pose, speed, target, arrived, obs).wheel_speeds_mps
        for i in range(4):
            x, y, th = pose[i]
            travel = math.inf
            for k in range(obs.valid.shape[1]):
                dx, dy = obs.centre_xy[i, k] - (x, y)
                along = math.cos(th) * dx + math.sin(th) * dy
                lateral = -math.sin(th) * dx + math.cos(th) * dy
                reach = obs.radius_m[i, k] + 0.2
                if obs.valid[i, k] and along > 0 and abs(lateral) < reach:
                    travel = min(travel, along - math.sqrt(reach**2 - lateral**2) - margin)
            forward = min(free[i].mean(), max(travel, 0.0) / time_s)
            turn = (free[i, 1] - free[i, 0]) / 2
            np.testing.assert_allclose(out[i], [forward - turn, forward + turn], atol=1e-12)
            capped += forward < free[i].mean()
    assert capped > 0  # the cap was exercised
