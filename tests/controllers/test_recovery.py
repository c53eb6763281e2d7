"""Detours when progress stalls: the heading against a plain loop, the state machine's steps,
the navigator's RECOVER mode, and a trap that needs them."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest

from fuzzynav.controllers import (
    MODE_OAFLC,
    MODE_RECOVER,
    FuzzyNavigator,
    ObstacleEstimates,
    RecoveryParams,
    RecoveryState,
    paper_baseline,
    recover,
)
from fuzzynav.controllers.recovery import N_HEADINGS, detour_heading
from fuzzynav.params import ControllerLimits

R = 0.2  # robot radius [m]
ANGLES = np.linspace(0.0, 2 * np.pi, 64, endpoint=False)  # (R,) body frame [rad]


def _loop_detour(pose, target, ranges, angles, clearance, distance):
    """One episode, one heading, one return at a time."""
    bearing = math.atan2(target[1] - pose[1], target[0] - pose[0])
    found = []
    for h in range(N_HEADINGS):
        step = h - N_HEADINGS // 2 + 1
        phi = bearing + step * 2 * math.pi / N_HEADINGS
        room = math.inf
        for r, a in zip(ranges, angles, strict=True):
            if not (math.isfinite(r) and r > 0):
                continue
            px, py = r * math.cos(pose[2] + a), r * math.sin(pose[2] + a)  # world offsets
            along = px * math.cos(phi) + py * math.sin(phi)
            across = abs(py * math.cos(phi) - px * math.sin(phi))
            if along > 0 and across < clearance:
                room = min(room, max(along - math.sqrt(clearance ** 2 - across ** 2), 0.0))
        found.append((step, phi, room))
    clear = [f for f in found if f[2] >= distance]
    if clear:
        step, phi, room = min(clear, key=lambda f: (abs(f[0]), -min(f[2], 1e3)))
    else:
        step, phi, room = max(found, key=lambda f: f[2])
    return phi, room


@pytest.mark.parametrize("seed", range(4))
def test_detour_heading_equals_the_loop(seed: int) -> None:
    rng = np.random.default_rng(seed)
    b = 6
    pose = np.column_stack([rng.uniform(-2, 2, (b, 2)), rng.uniform(-np.pi, np.pi, b)])
    target = rng.uniform(-5, 5, (b, 2))
    ranges = rng.uniform(0.2, 3.0, (b, ANGLES.size))
    ranges[rng.random(ranges.shape) < 0.2] = np.inf  # no return
    ranges[rng.random(ranges.shape) < 0.05] = np.nan  # no beam
    distance = rng.uniform(0.3, 1.5, b)  # [m]
    heading, room = detour_heading(pose, target, ranges, ANGLES, R + 0.1, distance)
    for i in range(b):
        phi, r = _loop_detour(pose[i], target[i], ranges[i], ANGLES, R + 0.1, distance[i])
        assert math.isclose(math.remainder(heading[i] - phi, 2 * math.pi), 0.0, abs_tol=1e-12)
        assert r == pytest.approx(room[i], abs=1e-12) or r == room[i] == math.inf


def _wall_scan(pose: np.ndarray, wall_x: float) -> np.ndarray:
    """(1, R) ranges to a wall x = wall_x (infinitely long) from ``pose``; inf elsewhere."""
    c = np.cos(pose[2] + ANGLES)
    with np.errstate(divide="ignore"):
        r = (wall_x - pose[0]) / c
    return np.where((c > 1e-9) & (r > 0), r, np.inf)[None]


def test_a_wall_across_the_bearing_sends_the_detour_along_it() -> None:
    pose = np.array([[0.0, 0.0, 0.0]])
    heading, room = detour_heading(pose, np.array([[5.0, 0.0]]), _wall_scan(pose[0], 0.5),
                                   ANGLES, R + 0.1, np.array([1.0]))
    assert abs(math.cos(heading[0])) < 1e-9  # straight up or down the wall: first clear one
    assert room[0] >= 1.0


def _tracks(xy=(0.0, 2.0), velocity=(0.0, 0.0)) -> ObstacleEstimates:
    """One perceived obstacle of radius 0.25 m."""
    return ObstacleEstimates(centre_xy=np.array([[xy]], float), radius_m=np.array([[0.25]]),
                             velocity_xy=np.array([[velocity]], float),
                             valid=np.array([[True]]))


def _drive(params: RecoveryParams, xy_of_t, target=(5.0, 0.0), index_of_t=lambda t: 0,
           t_end: float = 30.0, tracks: ObstacleEstimates | None = None):
    """Run ``recover`` over time with the robot at ``xy_of_t(t)``, facing +x, before a wall at
    x = 0.5 (so the way to the target is blocked); the recovering flags and detour targets."""
    tracks = _tracks() if tracks is None else tracks
    state = RecoveryState.start(1)
    flags, targets = [], []
    for k in range(int(t_end / 0.1)):
        t = 0.1 * k
        pose = np.array([[*xy_of_t(t), 0.0]])
        state, tgt, on = recover(params, state, t, pose, np.array([index_of_t(t)]),
                                 np.array([target]), _wall_scan(pose[0], 0.5), ANGLES, tracks,
                                 R, 0.3, np.array([True]))
        flags.append(bool(on[0]))
        targets.append(tgt[0].copy())
    return np.array(flags), np.array(targets)


def test_a_stall_starts_a_detour_after_stall_time_and_it_ends_after_escape_time() -> None:
    params = RecoveryParams(stall_time_s=5.0, escape_time_s=3.0)
    flags, targets = _drive(params, lambda t: (0.0, 0.0))  # never moves
    first = int(np.argmax(flags))
    assert first == 50  # at t = 5.0 s, no earlier
    assert flags[50:80].all() and not flags[80]  # 3 s of detour, then progress counts afresh
    assert flags[130]  # ... and stalls again 5 s later
    np.testing.assert_allclose(np.hypot(*targets[first]), 1.0)  # the detour point, 1 m off
    assert abs(targets[first][0]) < 1e-9  # along the wall, not into it
    np.testing.assert_array_equal(targets[~flags], [[5.0, 0.0]] * int((~flags).sum()))


def test_progress_holds_the_detour_off() -> None:
    params = RecoveryParams(stall_time_s=5.0)
    flags, _ = _drive(params, lambda t: (-3.0 + 0.1 * t, 0.0))  # 0.5 m per stall time
    assert not flags.any()


def test_the_detour_ends_at_its_point_and_on_a_new_waypoint() -> None:
    params = RecoveryParams(stall_time_s=2.0, escape_time_s=20.0)
    _, targets = _drive(params, lambda t: (0.0, 0.0), t_end=3.0)
    side = np.sign(targets[20][1])  # the detour point is (0, side)

    def xy(t: float) -> tuple[float, float]:  # still, then along the detour at 1 m/s
        return (0.0, 0.0) if t < 4.0 else (0.0, side * min(t - 4.0, 1.0))

    flags, _ = _drive(params, xy, t_end=6.0)
    assert flags[20:47].all() and not flags[49:].any()  # within 0.3 m of it by t = 4.8 s
    flags, _ = _drive(params, lambda t: (0.0, 0.0), index_of_t=lambda t: int(t >= 3.0),
                      t_end=4.0)
    assert flags[20:30].all() and not flags[30:].any()  # a new waypoint ends it


def test_a_mover_near_holds_the_stall_clock() -> None:
    params = RecoveryParams(stall_time_s=5.0, mover_range_m=1.5)
    walker = _tracks((1.0, 1.0), (0.3, 0.0))  # ahead, 0.96 m from the disc, walking
    flags, _ = _drive(params, lambda t: (0.0, 0.0), tracks=walker)
    assert not flags.any()  # waiting for people is not a trap
    flags, _ = _drive(params, lambda t: (0.0, 0.0), tracks=_tracks((1.0, 1.0)))
    assert flags.any()  # a standing one is not a mover
    flags, _ = _drive(params, lambda t: (0.0, 0.0), tracks=_tracks((-1.0, 1.0), (0.3, 0.0)))
    assert flags.any()  # nor one behind the robot
    flags, _ = _drive(params, lambda t: (0.0, 0.0), tracks=_tracks((2.0, 2.0), (0.3, 0.0)))
    assert flags.any()  # nor is a walker farther off
    flags, _ = _drive(replace(params, mover_range_m=0.0), lambda t: (0.0, 0.0), tracks=walker)
    assert flags.any()  # 0: movers do not hold it


def test_stall_time_zero_passes_the_target_through() -> None:
    flags, targets = _drive(RecoveryParams(stall_time_s=0.0), lambda t: (0.0, 0.0))
    assert not flags.any()
    np.testing.assert_array_equal(targets, [[5.0, 0.0]] * len(targets))


def test_bad_params_name_the_field() -> None:
    with pytest.raises(ValueError, match=r"recovery\.escape_distance_m must be > 0"):
        RecoveryParams(escape_distance_m=0.0)
    with pytest.raises(ValueError, match=r"recovery\.stall_time_s must be >= 0"):
        RecoveryParams(stall_time_s=-1.0)


def test_recovering_turns_the_oaflc_off_and_keeps_the_brake() -> None:
    nav = FuzzyNavigator.from_params(paper_baseline(), ControllerLimits())
    obs = ObstacleEstimates(centre_xy=np.array([[[0.6, 0.05]]] * 2),
                            radius_m=np.full((2, 1), 0.2), velocity_xy=np.zeros((2, 1, 2)),
                            valid=np.ones((2, 1), bool))
    args = (np.zeros((2, 3)), np.zeros(2), np.array([[3.0, 0.0]] * 2), np.zeros(2, bool), obs)
    out = nav.step(*args, recovering=np.array([False, True]))
    assert out.mode.tolist() == [MODE_OAFLC, MODE_RECOVER]
    braked = replace(nav, brake_time_s=np.asarray(1.0), brake_margin_m=np.asarray(0.0))
    out = braked.step(*args, recovering=np.array([False, True]))
    forward = out.wheel_speeds_mps.mean(axis=1)
    free = 0.6 - math.sqrt(0.4 ** 2 - 0.05 ** 2)  # the travel before the discs touch [m]
    assert forward[1] == pytest.approx(free)  # the free travel over 1 s [m/s]
