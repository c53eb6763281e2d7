"""Evasion: when a mover would reach the robot standing still, the robot drives straight on,
backs away or leaves on an arc, whichever touches anything latest (``FuzzyNavigator._evade``).

The robot stands at the origin heading +x (radius 0.2 m); obstacles are discs of 0.25 m, so
contact is at a centre distance of 0.45 m.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from fuzzynav.controllers import MODE_EVADE, MODE_OAFLC, MODE_TFLC, FuzzyNavigator, paper_baseline
from fuzzynav.controllers.navigator import (
    EVADE_MOVER_MPS,
    EVADE_SAMPLE_S,
    arc_contact_time,
    contact_time,
)
from fuzzynav.params import ParamCodec
from tests.controllers.test_navigator import _obstacles, _random_scene

LIMITS = ParamCodec().limits
POSE = np.array([[0.0, 0.0, 0.0]])
STILL = np.array([0.0])
TARGET = np.array([[5.0, 0.0]])
NOT_ARRIVED = np.array([False])
RADIUS = 0.25  # [m]


def _evading(time_s: float = 2.0, speed_mps: float = 0.3, brake_s: float = 1.0,
             turn: float = 0.0, spread: float = 0.0):
    params = dataclasses.replace(paper_baseline(), evade_time_s=np.array(time_s),
                                 evade_speed_mps=np.array(speed_mps),
                                 brake_time_s=np.array(brake_s), evade_turn=np.array(turn),
                                 evade_spread=np.array(spread))
    return FuzzyNavigator.from_params(params, LIMITS)


def _arc_contact_by_loop(p, u, reach, v, w, horizon_s, grow=0.0) -> float:
    """The arc's first grid time at which the discs touch and close, one time at a time; the
    reach grows by ``grow`` [m/s] and closing is read on the distance less that growth."""
    d_prev = math.hypot(*p)
    for j in range(1, max(math.ceil(horizon_s / EVADE_SAMPLE_S - 1e-9), 1) + 1):
        t = j * EVADE_SAMPLE_S
        if w == 0.0:
            x, y = v * t, 0.0
        else:
            x, y = v * math.sin(w * t) / w, v * (1.0 - math.cos(w * t)) / w
        d = math.hypot(p[0] + u[0] * t - x, p[1] + u[1] * t - y) - grow * t
        if d <= reach and d < d_prev:
            return t
        d_prev = d
    return math.inf


def _contact_by_marching(p, w, reach, grow=0.0, horizon_s=50.0, dt=1e-4) -> float:
    """The first t on a grid of dt with |p + w t| <= reach + grow t, or inf (the plain
    reference)."""
    t = np.arange(0.0, horizon_s, dt)
    gap = np.hypot(p[0] + w[0] * t, p[1] + w[1] * t) - grow * t
    touching = np.flatnonzero(gap <= reach)
    if not len(touching):
        return math.inf
    i = touching[0]
    if i == 0 and np.hypot(p[0] + w[0] * dt, p[1] + w[1] * dt) - grow * dt >= gap[0]:
        return math.inf  # overlapping but opening: no new contact
    return float(t[i])


def test_contact_time_equals_marching_along_the_relative_motion() -> None:
    rng = np.random.default_rng(0)
    hits = 0
    for _ in range(300):
        p = rng.uniform(-3, 3, 2)
        w = rng.uniform(-1, 1, 2)
        reach = rng.uniform(0.2, 1.0)
        exact = float(contact_time(p[0], p[1], w[0], w[1], reach))
        marched = _contact_by_marching(p, w, reach)
        if math.isinf(marched):
            assert math.isinf(exact) or exact > 50.0 - 1e-3, (p, w, reach)
        else:
            assert abs(exact - marched) <= 2e-4, (p, w, reach, exact, marched)
            hits += 1
    assert 20 < hits < 280  # both outcomes were exercised


def test_contact_time_with_a_growing_reach_equals_marching() -> None:
    """The reach grows by g t; where g outgrows the relative speed (q2 < 0) discs apart always
    touch, at the one positive root."""
    rng = np.random.default_rng(2)
    hits = outgrown = 0
    for _ in range(300):
        p, w = rng.uniform(-3, 3, 2), rng.uniform(-1, 1, 2)
        reach, grow = rng.uniform(0.2, 1.0), rng.uniform(0.0, 1.2)
        exact = float(contact_time(p[0], p[1], w[0], w[1], reach, grow))
        marched = _contact_by_marching(p, w, reach, grow)
        if math.isinf(marched):
            assert math.isinf(exact) or exact > 50.0 - 1e-3, (p, w, reach, grow)
        else:
            assert abs(exact - marched) <= 2e-4, (p, w, reach, grow, exact, marched)
            hits += 1
            outgrown += grow > math.hypot(*w) and math.hypot(*p) > reach
    assert 20 < hits < 280 and outgrown > 10  # both outcomes, and q2 < 0, were exercised


def test_arc_contact_time_equals_a_loop_and_on_a_straight_arc_the_exact_contact():
    """On random pairs the vectorised arc contact equals the loop; on an arc without a turn it
    is the exact contact time rounded up to the grid (or both never)."""
    rng = np.random.default_rng(1)
    p, u = rng.uniform(-2, 2, (400, 2)), rng.uniform(-0.4, 0.4, (400, 2))
    reach, v = rng.uniform(0.3, 0.8, 400), rng.uniform(-0.6, 0.6, 400)
    w = np.where(rng.random(400) < 0.25, 0.0, rng.uniform(-1.5, 1.5, 400))
    got = arc_contact_time(p[:, 0], p[:, 1], u[:, 0], u[:, 1], reach, v, w, 3.0)
    want = [_arc_contact_by_loop(p[i], u[i], reach[i], v[i], w[i], 3.0) for i in range(400)]
    np.testing.assert_array_equal(got, want)
    grow = rng.uniform(0.0, 0.4, 400)
    grown = arc_contact_time(p[:, 0], p[:, 1], u[:, 0], u[:, 1], reach, v, w, 3.0, grow)
    np.testing.assert_array_equal(grown, [_arc_contact_by_loop(p[i], u[i], reach[i], v[i], w[i],
                                                               3.0, grow[i]) for i in range(400)])
    assert np.all(grown <= got) and np.sum(grown < got) > 20  # growth brings contacts forward
    assert 40 < np.isfinite(got).sum() < 360  # both outcomes were exercised
    straight = (w == 0.0) & (np.hypot(p[:, 0], p[:, 1]) > reach)
    exact = contact_time(p[:, 0], p[:, 1], u[:, 0] - v, u[:, 1], reach)[straight]
    sampled = got[straight]
    soon = exact <= 3.0 - EVADE_SAMPLE_S
    assert np.all(sampled[soon] >= exact[soon] - 1e-12)
    assert np.all(sampled[soon] <= exact[soon] + EVADE_SAMPLE_S + 1e-12)
    assert np.all(np.isinf(sampled[np.isinf(exact)]))


def test_a_walker_coming_down_a_corridor_is_evaded_on_an_arc_away_from_the_wall() -> None:
    """A walker 1.3 m ahead comes at 0.3 m/s (it would reach the robot standing still in
    2.8 s); a box 0.55 m behind and a wall of boxes 0.55 m to the right. Driving on meets the
    walker, backing meets the box: with straight motions alone the robot keeps its command and
    is hit. With arcs it turns away to the left, the only side that is free, and its arc meets
    nothing within evade_time_s."""
    centres = [[1.3, 0.0], [-0.55, 0.0], [-0.3, -0.55], [0.2, -0.55], [0.7, -0.55]]
    moving = [[-0.3, 0.0]] + [[0.0, 0.0]] * 4
    obs = _obstacles(centres, moving, radius=RADIUS)
    straight = _evading(time_s=3.0, speed_mps=0.5).step(POSE, STILL, TARGET, NOT_ARRIVED, obs)
    assert straight.mode[0] != MODE_EVADE
    arcs = _evading(time_s=3.0, speed_mps=0.5, turn=0.7)
    out = arcs.step(POSE, STILL, TARGET, NOT_ARRIVED, obs)
    assert out.mode[0] == MODE_EVADE
    left, right = out.wheel_speeds_mps[0]
    assert right == 0.5 and left == pytest.approx(0.15)  # forward turning left, outer 0.5 m/s
    c, u = np.array(centres), np.array(moving)
    hit = arc_contact_time(c[:, 0], c[:, 1], u[:, 0], u[:, 1], RADIUS + 0.2, 0.5 * (left + right),
                           (right - left) / arcs.track_width_m, 3.0)
    assert np.all(np.isinf(hit))


def test_an_evasion_goes_on_while_its_walker_looks_still_and_ends_when_the_way_is_clear() -> None:
    """A walker 0.9 m ahead comes at 0.3 m/s: the robot backs away. On the next scan the
    walker's track has slowed to nothing (a jump in its fitted centre): a robot that begins to
    evade only for movers would drive on at it, one that evaded the step before backs on.
    With the walker gone the command touches nothing, and the evasion ends."""
    nav = _evading(time_s=2.5, speed_mps=0.4)
    coming = _obstacles([[0.9, 0.0]], [[-0.3, 0.0]], radius=RADIUS)
    first = nav.step(POSE, STILL, TARGET, NOT_ARRIVED, coming)
    assert first.mode[0] == MODE_EVADE and np.all(first.wheel_speeds_mps < 0)
    still = _obstacles([[0.9, 0.0]], [[0.0, 0.0]], radius=RADIUS)
    fresh = nav.step(POSE, STILL, TARGET, NOT_ARRIVED, still, first.mode)
    assert fresh.mode[0] == MODE_EVADE
    np.testing.assert_array_equal(fresh.wheel_speeds_mps, [[-0.4, -0.4]])
    again = nav.step(POSE, STILL, TARGET, NOT_ARRIVED, still, np.array([MODE_OAFLC]))
    assert again.mode[0] != MODE_EVADE and np.all(again.wheel_speeds_mps.sum() > 0)
    gone = _obstacles([[9.0, 9.0]], [[0.0, 0.0]], radius=RADIUS)
    clear = nav.step(POSE, STILL, TARGET, NOT_ARRIVED, gone, first.mode)
    assert clear.mode[0] == MODE_TFLC


def test_a_spread_ranks_a_motion_that_grazes_a_walkers_path_below_one_that_leaves_it_room():
    """A walker 1.5 m to the left and 0.2 m ahead crosses at 1 m/s: it would hit the robot
    standing still. The robot's command (0.55 m/s toward the target) passes 0.55 m from the
    walker's centre, 0.10 m clear of contact; backing at 0.4 m/s passes 0.74 m from it. Both
    are clear for the whole 2 s, and the command is kept. With the walker's reach growing by
    0.5 x 1 m/s a second, the command touches after 0.72 s and backing after 0.82 s: the robot
    backs away."""
    obs = _obstacles([[0.2, 1.5]], [[0.0, -1.0]], radius=RADIUS)
    command = _evading(time_s=0.0).step(POSE, STILL, TARGET, NOT_ARRIVED, obs)
    assert command.wheel_speeds_mps[0] == pytest.approx([0.55, 0.55], abs=1e-3)
    kept = _evading(speed_mps=0.4).step(POSE, STILL, TARGET, NOT_ARRIVED, obs)
    assert kept.mode[0] != MODE_EVADE
    np.testing.assert_array_equal(kept.wheel_speeds_mps, command.wheel_speeds_mps)
    spread = _evading(speed_mps=0.4, spread=0.5).step(POSE, STILL, TARGET, NOT_ARRIVED, obs)
    assert spread.mode[0] == MODE_EVADE
    np.testing.assert_array_equal(spread.wheel_speeds_mps, [[-0.4, -0.4]])
    assert contact_time(0.2, 1.5, -0.55, -1.0, 0.45, 0.5) == pytest.approx(0.7157, abs=1e-3)
    assert contact_time(0.2, 1.5, 0.4, -1.0, 0.45, 0.5) == pytest.approx(0.8209, abs=1e-3)


def test_contact_time_of_overlapping_discs_is_zero_while_closing_and_never_while_opening():
    assert contact_time(0.3, 0.0, -0.1, 0.0, 0.45) == 0.0
    assert math.isinf(contact_time(0.3, 0.0, 0.1, 0.0, 0.45))


def test_a_person_crossing_into_the_stopped_robot_is_evaded_backwards() -> None:
    """A walker 1.5 m to the left, coming at 1 m/s straight at the robot's side, would hit a
    robot standing still after (1.5 - 0.45) / 1 = 1.05 s < 2 s. With the way ahead free the
    navigator's own command (full speed toward the target) already gets out of its path: it is
    kept. With a box 0.7 m ahead the brake holds the robot to 0.25 m/s, which meets the box
    first; backing at 0.4 m/s clears both (the walker passes 0.56 m from the robot's centre):
    the robot backs up."""
    walker = ([0.0, 1.5], [0.0, -1.0])
    free = _obstacles([walker[0]], [walker[1]], radius=RADIUS)
    out = _evading(speed_mps=0.4).step(POSE, STILL, TARGET, NOT_ARRIVED, free)
    ref = _evading(time_s=0.0).step(POSE, STILL, TARGET, NOT_ARRIVED, free)
    assert out.mode[0] != MODE_EVADE
    np.testing.assert_array_equal(out.wheel_speeds_mps, ref.wheel_speeds_mps)
    box_ahead = _obstacles([walker[0], [0.7, 0.0]], [walker[1], [0.0, 0.0]], radius=RADIUS)
    out = _evading(speed_mps=0.4).step(POSE, STILL, TARGET, NOT_ARRIVED, box_ahead)
    assert out.mode[0] == MODE_EVADE
    np.testing.assert_allclose(out.wheel_speeds_mps, [[-0.4, -0.4]])


def test_of_motions_clear_for_the_whole_evade_time_the_robot_keeps_its_direction() -> None:
    """The walker from the left again, with a box 1.6 m ahead and a long brake time: the brake
    holds the command to ~0.1 m/s, which the walker meets. Forward and back at 0.4 m/s both
    clear the walker (it passes 0.56 m from the robot's centre) and the box (forward touches
    it after 2.9 s): both are clear for the whole 2 s. A robot at rest takes the first of them
    (forward); one already moving takes the one in its direction, so that an evasion does not
    reverse from step to step while the tie lasts."""
    obs = _obstacles([[0.0, 1.5], [1.6, 0.0]], [[0.0, -1.0], [0.0, 0.0]], radius=RADIUS)
    nav = _evading(speed_mps=0.4, brake_s=10.0)
    command = _evading(time_s=0.0, brake_s=10.0).step(POSE, STILL, TARGET, NOT_ARRIVED, obs)
    assert 0 < command.wheel_speeds_mps.mean() < 0.12
    for speed, wheels in [(0.0, 0.4), (0.2, 0.4), (-0.05, -0.4)]:
        out = nav.step(POSE, np.array([speed]), TARGET, NOT_ARRIVED, obs, np.array([MODE_EVADE]))
        assert out.mode[0] == MODE_EVADE
        np.testing.assert_array_equal(out.wheel_speeds_mps, [[wheels, wheels]], err_msg=speed)


def test_the_robot_never_backs_into_what_is_behind_it() -> None:
    """A walker coming head-on and a wall piece 0.6 m behind: backing would touch the wall in
    (0.6 - 0.45) / 0.3 = 0.5 s, before the walker (who reaches a robot standing still after
    (2 - 0.45) / 1 = 1.55 s) and later than its command (toward the target, faster than 0.3
    m/s) or forward at 0.3 m/s (1.55 / 1.3 = 1.19 s): the robot slows to 0.3 m/s, the latest
    contact, and does not back up."""
    obs = _obstacles([[2.0, 0.0], [-0.6, 0.0]], [[-1.0, 0.0], [0.0, 0.0]], radius=RADIUS)
    command = _evading(time_s=0.0).step(POSE, STILL, TARGET, NOT_ARRIVED, obs)
    assert command.wheel_speeds_mps.mean() > 0.3
    out = _evading().step(POSE, STILL, TARGET, NOT_ARRIVED, obs)
    assert out.mode[0] == MODE_EVADE
    np.testing.assert_allclose(out.wheel_speeds_mps, [[0.3, 0.3]])
    # without the wall, backing away delays the contact past 2 s: the robot backs up
    alone = _obstacles([[2.0, 0.0]], [[-1.0, 0.0]], radius=RADIUS)
    out = _evading().step(POSE, STILL, TARGET, NOT_ARRIVED, alone)
    assert out.mode[0] == MODE_EVADE
    np.testing.assert_allclose(out.wheel_speeds_mps, [[-0.3, -0.3]])


def test_no_evasion_when_off_far_static_or_slow() -> None:
    """evade_time_s = 0 (the paper's), a mover that would arrive after evade_time_s, a static
    box the robot stands next to, and one slower than EVADE_MOVER_MPS: the navigator's command."""
    walker = _obstacles([[0.0, 1.5]], [[0.0, -1.0]], radius=RADIUS)
    far = _obstacles([[0.0, 4.0]], [[0.0, -1.0]], radius=RADIUS)
    still_box = _obstacles([[0.5, 0.0]], [[0.0, 0.0]], radius=RADIUS)
    creeping = _obstacles([[0.0, 0.5]], [[0.0, -0.9 * EVADE_MOVER_MPS]], radius=RADIUS)
    plain = _evading(time_s=0.0)
    for nav, obs in ((plain, walker), (_evading(), far), (_evading(), still_box),
                     (_evading(), creeping)):
        out = nav.step(POSE, STILL, TARGET, NOT_ARRIVED, obs)
        ref = _evading(time_s=0.0).step(POSE, STILL, TARGET, NOT_ARRIVED, obs)
        assert out.mode[0] in (MODE_TFLC, MODE_OAFLC)
        np.testing.assert_array_equal(out.wheel_speeds_mps, ref.wheel_speeds_mps)


@pytest.mark.parametrize(("turn", "spread"), [(0.0, 0.0), (0.6, 0.0), (0.6, 0.5)])
def test_evasion_equals_a_scalar_reference_on_random_scenes(turn: float, spread: float) -> None:
    """Random poses, obstacles and commands, worked out one episode and one obstacle at a time:
    the threat test (exact: no growth), the three straight motions (and the four arcs) with
    each reach growing by spread x the obstacle's speed, and the latest first contact."""
    rng = np.random.default_rng(5)
    time_s, speed_mps = 2.5, 0.25
    nav = _evading(time_s, speed_mps, turn=turn, spread=spread)
    plain = _evading(0.0, speed_mps)
    inner = speed_mps * (1.0 - turn)
    arcs = [(speed_mps, inner), (inner, speed_mps), (-speed_mps, -inner), (-inner, -speed_mps)]
    moves = [(v, v) for v in (0.0, speed_mps, -speed_mps)] + (arcs if turn > 0 else [])
    evaded = arced = 0
    for _ in range(40):
        pose, _, target, _, obs = _random_scene(rng, 4, 5)
        speed = rng.uniform(0.0, 0.2, 4)
        arrived = np.zeros(4, bool)
        base = plain.step(pose, speed, target, arrived, obs).wheel_speeds_mps
        out = nav.step(pose, speed, target, arrived, obs)
        for i in range(4):
            x, y, th = pose[i]
            c, s = math.cos(th), math.sin(th)
            forward = base[i].mean()
            candidates = [(forward, forward)] + moves[1:]
            first = [math.inf] * len(candidates)
            still = math.inf
            for k in range(obs.valid.shape[1]):
                if not obs.valid[i, k]:
                    continue
                dx, dy = obs.centre_xy[i, k] - (x, y)
                ux, uy = obs.velocity_xy[i, k]
                p = (c * dx + s * dy, c * dy - s * dx)
                u = (c * ux + s * uy, c * uy - s * ux)
                reach = obs.radius_m[i, k] + 0.2
                speed_k = math.hypot(ux, uy)
                grow = spread * speed_k
                if speed_k >= EVADE_MOVER_MPS:
                    still = min(still, float(contact_time(*p, *u, reach)))
                for j, (lw, rw) in enumerate(candidates):
                    v, w = 0.5 * (lw + rw), (rw - lw) / nav.track_width_m
                    first[j] = min(first[j], float(contact_time(p[0], p[1], u[0] - v, u[1],
                                                                reach, grow)) if j < 3 else
                                   _arc_contact_by_loop(p, u, reach, v, w, time_s, grow))
            scores = [min(f, time_s) for f in first]
            best = max(range(len(candidates)), key=lambda j: (scores[j], -j))
            if still < time_s and best > 0:
                evaded += 1
                arced += best >= 3
                assert out.mode[i] == MODE_EVADE
                np.testing.assert_allclose(out.wheel_speeds_mps[i], candidates[best])
            else:
                assert out.mode[i] != MODE_EVADE
                np.testing.assert_allclose(out.wheel_speeds_mps[i], base[i], atol=1e-12)
    assert evaded > 5  # evasion was exercised
    assert (arced > 2) == (turn > 0)  # ... on arcs too, where there are arcs
