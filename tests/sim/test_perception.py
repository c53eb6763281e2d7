"""Perception: the vectorised pipeline equals a per-episode plain-loop reference, and it finds,
sizes and tracks obstacles."""

from __future__ import annotations

import math

import numpy as np
import pytest

from fuzzynav.robot import LidarParams
from fuzzynav.sim.backend import numba_available
from fuzzynav.sim.lidar import beam_angles, cast_rays, scan
from fuzzynav.sim.perception import (
    PerceptionParams,
    TrackState,
    beam_step,
    detect,
    perceive,
)
from fuzzynav.sim.policies import go_to_target_policy
from fuzzynav.sim.rollout import RolloutConfig, init_state, step
from fuzzynav.sim.scenarios.paper import PaperParams, generate_paper_b, generate_paper_c
from fuzzynav.sim.world import rectangles_to_segments

P = PerceptionParams(n_slots=3)
_BACKENDS = ["numpy", pytest.param("numba", marks=pytest.mark.skipif(
    not numba_available(), reason="numba is not installed"))]


def _loop_detect(p: PerceptionParams, ranges, angles, pose):
    """One episode, one beam at a time."""
    n_beams = len(ranges)
    span = (angles[-1] - angles[0]) % (2 * math.pi)  # the real beam step, as beam_step gives it
    step = 2 * math.pi / n_beams if abs(span / (n_beams - 1) * n_beams / (2 * math.pi) - 1) \
        <= 1e-6 else span / (n_beams - 1)
    x0, y0, th = (float(v) for v in pose)
    ok = [math.isfinite(r) and p.range_min_m <= r < p.range_max_m for r in ranges]
    pts = [(x0 + r * math.cos(th + a), y0 + r * math.sin(th + a)) if o else None
           for r, a, o in zip(ranges, angles, ok, strict=True)]

    def linked(i):
        for s in range(1, p.max_gap_beams + 2):
            j = (i - s) % n_beams
            if j == i:
                return False
            if ok[j]:
                dang = abs((angles[i] - angles[j] + math.pi) % (2 * math.pi) - math.pi)
                if dang > (p.max_gap_beams + 1.5) * step:
                    return False
                dist = math.hypot(pts[i][0] - pts[j][0], pts[i][1] - pts[j][1])
                lim = p.break_distance_m + p.break_angle_factor * min(ranges[i], ranges[j]) * dang
                return dist <= lim
        return False

    starts = [i for i in range(n_beams) if ok[i] and not linked(i)]
    first = starts[0] if starts else 0
    clusters, current = [], None
    for m in range(n_beams):
        i = (first + m) % n_beams
        if not ok[i]:
            continue
        if current is None or i in starts:
            current = []
            clusters.append(current)
        current.append(i)
    pieces = []
    for cl in clusters:
        fx, fy = pts[cl[0]]
        reach, numbers = 0.0, []
        for i in cl:
            reach = max(reach, math.hypot(pts[i][0] - fx, pts[i][1] - fy))
            numbers.append(math.floor(reach / (2 * p.max_radius_m)))
        structure = reach > p.structure_extent_m
        if not structure:  # a short cluster is one piece
            numbers = [0] * len(cl)
        piece = [cl[0]]
        for a in range(1, len(cl)):
            if numbers[a] != numbers[a - 1]:
                pieces.append((piece, structure))
                piece = []
            piece.append(cl[a])
        pieces.append((piece, structure))
    circles = []
    for piece, structure in pieces:
        near = min(piece, key=lambda i: (ranges[i], piece.index(i)))
        rho = ranges[near]
        (ax, ay), (bx, by) = pts[piece[0]], pts[piece[-1]]
        h = 0.5 * math.hypot(bx - ax, by - ay) + 0.5 * rho * step
        cap = p.max_radius_m if structure else p.max_object_radius_m
        rad = min(max(h, p.min_radius_m), cap)
        for _ in range(3):
            rad = h * (rho + rad) / math.sqrt(rho * rho + 2 * rho * rad)
        if not structure:  # the tangents' angle, the end returns' and one beam step
            a = (ax - x0, ay - y0)
            b = (bx - x0, by - y0)
            phi = math.atan2(abs(a[0] * b[1] - a[1] * b[0]), a[0] * b[0] + a[1] * b[1]) + step
            s = math.sin(phi / 2)
            if s >= 1 or rho * s / (1 - s) > cap:
                rad = cap
            else:
                rad = max(rad, rho * s / (1 - s))
        rad = min(max(rad, p.min_radius_m), cap)
        ux, uy = (pts[near][0] - x0) / rho, (pts[near][1] - y0) / rho
        circles.append((rho, (pts[near][0] + rad * ux, pts[near][1] + rad * uy), rad, structure))
    circles = sorted(circles, key=lambda c: c[0])[: p.n_slots]  # sorted() is stable
    return circles


def _loop_associate(p: PerceptionParams, tracks, circles, t):
    """tracks: list of K dicts or None; returns the new list."""
    k = p.n_slots
    pairs = []
    for ti, tr in enumerate(tracks):
        if tr is None:
            continue
        dt = max(t - tr["t"], 0.0)
        pred = (tr["c"][0] + tr["v"][0] * dt, tr["c"][1] + tr["v"][1] * dt)
        for di, c in enumerate(circles):
            cost = math.hypot(pred[0] - c[1][0], pred[1] - c[1][1])
            if cost <= p.gate_m:
                pairs.append((cost, ti * k + di, ti, di))
    match, used_t, used_d = {}, set(), set()
    for _, _, ti, di in sorted(pairs):
        if ti not in used_t and di not in used_d:
            match[di] = ti
            used_t.add(ti)
            used_d.add(di)
    free = [s for s in range(k) if s not in used_t]
    out = [None] * k
    q, r_meas = p.accel_noise_mps2 ** 2, p.centre_noise_std_m ** 2
    for di, (_, centre, rad, structure) in enumerate(circles):
        cov = (r_meas, 0.0, p.initial_speed_std_mps ** 2)
        if di in match and not structure:
            tr = tracks[match[di]]
            slot, dt = match[di], max(t - tr["t"], 0.0)
            (pp, pv, vv), n = tr["P"], tr["n"] + 1
            pp, pv, vv = (pp + 2 * dt * pv + dt * dt * vv + q * dt ** 4 / 4,
                          pv + dt * vv + q * dt ** 3 / 2, vv + q * dt * dt)
            kp, kv = pp / (pp + r_meas), pv / (pp + r_meas)
            innov = [centre[a] - (tr["c"][a] + tr["v"][a] * dt) for a in (0, 1)]
            centre = tuple(centre[a] - (1 - kp) * innov[a] for a in (0, 1))
            v = tuple(tr["v"][a] + kv * innov[a] for a in (0, 1))
            cov = ((1 - kp) * pp, (1 - kp) * pv, vv - kv * pv)
            speed = math.hypot(*v)
            if speed > p.max_speed_mps:
                v = (v[0] * p.max_speed_mps / speed, v[1] * p.max_speed_mps / speed)
        elif di in match:
            slot, v, n = match[di], (0.0, 0.0), tracks[match[di]]["n"] + 1
        else:
            slot, v, n = free.pop(0), (0.0, 0.0), 1
        out[slot] = {"c": centre, "r": rad, "v": v, "t": t, "n": n, "s": structure, "P": cov}
    return out


def _scene(rng, batch, t):
    """A room with a pillar and three moving discs; poses drift with time."""
    room = rectangles_to_segments(np.array([[-4.0, -3.0, 5.0, 4.0], [2.0, 2.0, 2.6, 2.6]]))
    walls = np.broadcast_to(room, (batch, 8, 2, 2))
    base = np.array([[1.5, 0.0], [-1.5, 1.0], [0.0, -1.8]])
    vel = np.array([[0.0, 0.3], [0.25, 0.0], [-0.2, 0.1]])
    offs = np.linspace(0.0, 0.5, batch)[:, None, None]
    centre = base[None] + offs + vel[None] * t
    radius = np.broadcast_to(np.array([0.25, 0.3, 0.2]), (batch, 3))
    pose = np.column_stack([0.1 * t + np.linspace(0, 0.3, batch), np.zeros(batch),
                            0.2 * t + np.linspace(-1, 1, batch)])
    return pose, walls, np.ones((batch, 8), bool), centre, radius, np.ones((batch, 3), bool)


def _run_both(params, batch=4, n_beams=64, steps=6, noisy=True):
    lidar = LidarParams(n_beams=n_beams, dropout_prob=0.05)
    angles = beam_angles(lidar)
    rng = np.random.default_rng(5)
    state = TrackState.empty(batch, params.n_slots)
    loops = [[None] * params.n_slots for _ in range(batch)]
    times = np.cumsum(rng.uniform(0.05, 0.2, steps))  # irregular scan intervals
    for t in times:
        pose, *rest = _scene(rng, batch, t)
        ranges = scan(lidar, cast_rays(pose, angles, *rest), rng if noisy else None)
        ranges[0, 3] = np.nan  # a driver's invalid reading
        state, est = perceive(params, state, ranges, angles, pose, t)
        for b in range(batch):
            circles = _loop_detect(params, list(ranges[b]), list(angles), pose[b])
            loops[b] = _loop_associate(params, loops[b], circles, float(t))
            for s, tr in enumerate(loops[b]):
                assert est.valid[b, s] == (tr is not None)
                if tr is None:
                    continue
                np.testing.assert_allclose(est.centre_xy[b, s], tr["c"], atol=1e-9)
                np.testing.assert_allclose(est.radius_m[b, s], tr["r"], atol=1e-9)
                np.testing.assert_allclose(est.velocity_xy[b, s], tr["v"], atol=1e-9)
                np.testing.assert_allclose(state.cov[b, s], tr["P"], rtol=1e-9, atol=1e-15)
                assert state.n_updates[b, s] == tr["n"]
                assert state.structure[b, s] == tr["s"]
    return state


def test_perceive_equals_loop_reference():
    state = _run_both(P)
    assert state.valid.sum() >= 4 and (state.n_updates > 1).any()


def test_perceive_equals_loop_reference_more_slots_and_beams():
    state = _run_both(PerceptionParams(n_slots=8, max_gap_beams=1), n_beams=120, steps=4)
    assert state.structure.any() and (~state.structure & state.valid).any()


def test_detects_single_disc_centre_radius_and_velocity():
    lidar = LidarParams(n_beams=400, range_noise_std_m=0.0)
    angles = beam_angles(lidar)
    params = PerceptionParams(n_slots=3)
    state = TrackState.empty(1, 3)
    empty_walls, no_walls = np.zeros((1, 0, 2, 2)), np.zeros((1, 0), bool)
    for k in range(12):
        t = 0.1 * k
        pose = np.array([[0.05 * k, 0.0, 0.3]])  # the robot drives and turns a little
        centre = np.array([[[2.0, 0.5 + 0.3 * t]]])  # 0.3 m/s across
        ranges = scan(lidar, cast_rays(pose, angles, empty_walls, no_walls, centre,
                                       np.array([[0.3]]), np.ones((1, 1), bool)), None)
        state, est = perceive(params, state, ranges, angles, pose, t)
    slot = int(np.argmax(est.valid[0]))
    assert est.valid[0].sum() == 1
    np.testing.assert_allclose(est.centre_xy[0, slot], centre[0, 0], atol=0.02)
    np.testing.assert_allclose(est.radius_m[0, slot], 0.3, atol=0.03)
    np.testing.assert_allclose(est.velocity_xy[0, slot], [0.0, 0.3], atol=0.03)


def test_no_returns_and_invalid_values():
    params = PerceptionParams(n_slots=3)
    ranges = np.array([[np.inf, -np.inf, np.nan, 0.05, 12.0, 50.0, np.inf, np.inf]] * 2)
    state, est = perceive(params, TrackState.empty(2, 3), ranges, beam_angles(LidarParams(8)),
                          np.zeros((2, 3)), 0.0)
    assert not est.valid.any() and not state.valid.any()
    det = detect(params, ranges, beam_angles(LidarParams(8)), np.zeros((2, 3)))
    assert np.all(np.isinf(det.range_m))


def test_wall_becomes_chain_of_bounded_static_circles():
    lidar = LidarParams(n_beams=200, range_noise_std_m=0.0)
    angles = beam_angles(lidar)
    params = PerceptionParams(n_slots=10, max_radius_m=0.4)
    walls = np.array([[[[1.0, -3.0], [1.0, 3.0]]]])  # a 6 m wall 1 m ahead
    state = TrackState.empty(1, 10)
    for k in range(3):
        pose = np.array([[0.02 * k, 0.0, 0.0]])
        ranges = scan(lidar, cast_rays(pose, angles, walls, np.ones((1, 1), bool),
                                       np.zeros((1, 0, 2)), np.zeros((1, 0)),
                                       np.zeros((1, 0), bool)), None)
        state, est = perceive(params, state, ranges, angles, pose, 0.1 * k)
    assert est.valid.sum() >= 5
    assert np.all(est.radius_m[est.valid] <= 0.4)
    assert np.all(est.velocity_xy == 0.0)
    assert np.all(est.centre_xy[est.valid][:, 0] >= 1.0)  # circles sit on or behind the wall


def _tracked_velocities(generate, min_scans: int, batch: int = 8):
    """Estimated and true velocities of every true obstacle matched (within 0.3 m) to a track
    seen in at least ``min_scans`` scans, along go-to-target runs with sensor noise on."""
    world = generate(PaperParams(), batch)
    config = RolloutConfig(max_time_s=30.0)
    rng = np.random.default_rng(1)
    state, est, true = init_state(config, world), [], []
    policy = go_to_target_policy()
    while state.running.any():
        running, obstacles = state.running, state.obstacles
        state, _, _ = step(config, world, state, policy, rng)
        tr = state.tracks
        for b, k in zip(*np.nonzero(obstacles.active & running[:, None]), strict=True):
            d = np.hypot(*(tr.centre_xy[b] - obstacles.centre_xy[b, k]).T)
            s = int(np.argmin(np.where(tr.valid[b] & ~tr.structure[b], d, np.inf)))
            if d[s] <= 0.3 and tr.n_updates[b, s] >= min_scans:
                est.append(tr.velocity_xy[b, s])
                true.append(obstacles.velocity_xy[b, k])
    return np.array(est), np.array(true)


def test_static_obstacles_look_static():
    """paper_b: the two static discs, once tracked for 1 s (10 scans), read < 0.05 m/s."""
    est, true = _tracked_velocities(generate_paper_b, min_scans=10)
    assert len(est) > 100 and np.all(true == 0.0)
    speed = np.hypot(est[:, 0], est[:, 1])
    assert speed.mean() < 0.05
    assert np.percentile(speed, 95) < 0.1


def test_head_on_mover_speed_and_heading():
    """paper_c: the other robot at 0.15 m/s, once tracked for 2 s: speed within 0.05 m/s and
    heading within 20 deg, on average and for 90 % of the scans."""
    est, true = _tracked_velocities(generate_paper_c, min_scans=20)
    assert len(est) > 100
    err = np.abs(np.hypot(est[:, 0], est[:, 1]) - np.hypot(true[:, 0], true[:, 1]))
    heading = np.arctan2(est[:, 1], est[:, 0]) - np.arctan2(true[:, 1], true[:, 0])
    heading = np.degrees(np.abs((heading + np.pi) % (2 * np.pi) - np.pi))
    assert err.mean() < 0.05 and np.percentile(err, 90) < 0.05
    assert heading.mean() < 20 and np.percentile(heading, 90) < 20


def _oncoming_disc(params: PerceptionParams, radius_m: float):
    """A disc coming head-on at 0.5 m/s from 5 m, tracked for 2 s; the last estimates."""
    lidar = LidarParams(n_beams=400, range_noise_std_m=0.0)
    angles = beam_angles(lidar)
    state = TrackState.empty(1, params.n_slots)
    empty_walls, no_walls = np.zeros((1, 0, 2, 2)), np.zeros((1, 0), bool)
    pose = np.zeros((1, 3))
    for k in range(20):
        t = 0.1 * k
        centre = np.array([[[5.0 - 0.5 * t, 0.0]]])
        ranges = scan(lidar, cast_rays(pose, angles, empty_walls, no_walls, centre,
                                       np.array([[radius_m]]), np.ones((1, 1), bool)), None)
        state, est = perceive(params, state, ranges, angles, pose, t)
    return est, detect(params, ranges, angles, pose), centre[0, 0]


def test_an_oncoming_large_obstacle_is_perceived_at_its_size():
    """0.58 m (above the wall pieces' 0.5 m): one detection, its radius and centre within 4 cm
    (at 3.5 m half a beam step of the tangents' angle moves the radius by 3.7 cm); one track of
    that size, moving toward the robot."""
    for radius in (0.58, 0.7):  # 0.75 m and more spans structure_extent_m: a chain
        est, det, centre = _oncoming_disc(PerceptionParams(n_slots=3), radius)
        assert det.valid[0].sum() == 1 and not det.structure[0].any(), radius
        np.testing.assert_allclose(det.radius_m[0, 0], radius, atol=0.04)
        np.testing.assert_allclose(det.centre_xy[0, 0], centre, atol=0.04)
        assert est.valid[0].sum() == 1
        slot = int(np.argmax(est.valid[0]))
        np.testing.assert_allclose(est.radius_m[0, slot], radius, atol=0.04)
        assert est.velocity_xy[0, slot, 0] < -0.3


@pytest.mark.parametrize("backend", _BACKENDS)
def test_a_near_disc_is_sized_from_its_tangents_not_its_chord(backend):
    """Discs of 0.25 and 0.6 m, their centres 1-2 m from the sensor, at 16 bearings across one
    beam step: the fitted radius is unbiased to 1 cm and within 2.5 cm every time (the chord of
    the end returns alone read a 0.6 m disc 0.525 m at 1 m)."""
    angles = beam_angles(LidarParams(n_beams=400))
    no_walls = np.zeros((1, 0, 2, 2)), np.zeros((1, 0), bool)
    for radius in (0.25, 0.6):
        for distance in (1.0, 1.5, 2.0):
            fitted = []
            for bearing in np.linspace(0.0, 2 * np.pi / 400, 16, endpoint=False):
                centre = distance * np.array([[[np.cos(bearing), np.sin(bearing)]]])
                ranges = cast_rays(np.zeros((1, 3)), angles, *no_walls, centre,
                                   np.array([[radius]]), np.ones((1, 1), bool))
                det = detect(PerceptionParams(), ranges, angles, np.zeros((1, 3)),
                             backend=backend)
                assert det.valid[0].sum() == 1
                fitted.append(det.radius_m[0][det.valid[0]][0])
            err = np.array(fitted) - radius
            assert abs(err.mean()) < 0.01 and np.abs(err).max() < 0.025, (radius, distance, err)


def test_object_radius_cap_is_configurable():
    est, _, _ = _oncoming_disc(PerceptionParams(n_slots=3, max_object_radius_m=0.4), 0.58)
    assert est.valid[0].sum() == 1
    np.testing.assert_allclose(est.radius_m[0][est.valid[0]], 0.4)
    try:
        PerceptionParams(max_object_radius_m=0.01)
    except ValueError as err:
        assert "perception.max_object_radius_m" in str(err)
    else:
        raise AssertionError("a cap below min_radius_m was accepted")


def _disc_scan(angles: np.ndarray, dropout: int | None = None) -> np.ndarray:
    """(1, R) exact ranges to a 0.4 m disc 2 m ahead; beam ``dropout`` reports no return."""
    ranges = cast_rays(np.zeros((1, 3)), angles, np.zeros((1, 0, 2, 2)), np.zeros((1, 0), bool),
                       np.array([[[2.0, 0.0]]]), np.array([[0.4]]), np.ones((1, 1), bool))
    if dropout is not None:
        ranges[0, dropout] = np.inf
    return ranges


@pytest.mark.parametrize("backend", _BACKENDS)
def test_a_lidar_covering_part_of_a_turn_uses_its_real_beam_step(backend):
    """A 180-degree lidar sees a disc as a 360-degree lidar with the same beam spacing does: one
    circle of the same size, a dropout bridged (assuming 2 pi / R would halve the step)."""
    full = beam_angles(LidarParams(n_beams=128))  # step 2 pi / 128
    half = np.concatenate([full[96:] - 2 * np.pi, full[:33]])  # [-pi/2, pi/2], same step
    np.testing.assert_allclose(beam_step(half), [2 * np.pi / 128])
    params = PerceptionParams(n_slots=3, max_gap_beams=1)
    for dropout in (None, 32 + 1):  # beam 1 of the disc's returns in the half scan
        ref = detect(params, _disc_scan(full, None if dropout is None else 1), full,
                     np.zeros((1, 3)), backend=backend)
        got = detect(params, _disc_scan(half, dropout), half, np.zeros((1, 3)), backend=backend)
        assert got.valid.sum() == ref.valid.sum() == 1
        np.testing.assert_allclose(got.radius_m, ref.radius_m, atol=1e-12)
        np.testing.assert_allclose(got.centre_xy, ref.centre_xy, atol=1e-12)
        loop = _loop_detect(params, list(_disc_scan(half, dropout)[0]), list(half), [0, 0, 0])
        assert len(loop) == 1


@pytest.mark.parametrize("backend", _BACKENDS)
def test_a_partial_scan_does_not_wrap_from_its_last_beam_to_its_first(backend):
    """A 300-degree scan (its blind sector behind) with returns at both ends: two obstacles, not
    one cluster across the blind sector."""
    angles = np.linspace(-np.radians(150), np.radians(150), 101)
    ranges = np.full((1, 101), np.inf)
    ranges[0, :3] = ranges[0, -3:] = 1.0  # near the blind sector's edges, 1 m away
    det = detect(PerceptionParams(n_slots=4), ranges, angles, np.zeros((1, 3)), backend=backend)
    assert det.valid.sum() == 2


@pytest.mark.parametrize("backend", _BACKENDS)
def test_empty_scans_and_bad_angles_are_refused(backend):
    params, pose = PerceptionParams(n_slots=3), np.zeros((1, 3))
    with pytest.raises(ValueError, match="R >= 1"):
        detect(params, np.zeros((1, 0)), np.zeros(0), pose, backend=backend)
    angles = beam_angles(LidarParams(n_beams=8))
    with pytest.raises(ValueError, match="finite"):
        detect(params, np.ones((1, 8)), np.where(np.arange(8) == 3, np.nan, angles), pose,
               backend=backend)
    with pytest.raises(ValueError, match="counter-clockwise"):
        detect(params, np.ones((1, 8)), angles[::-1], pose, backend=backend)
    with pytest.raises(ValueError, match="more than one direction"):
        detect(params, np.ones((1, 8)), np.zeros(8), pose, backend=backend)


def test_beam_step_of_full_turns_is_exactly_two_pi_over_r():
    for n in (4, 90, 360, 400, 1000):
        angles = beam_angles(LidarParams(n_beams=n))
        assert beam_step(angles)[0] == 2.0 * math.pi / n
        assert beam_step(angles - math.pi)[0] == 2.0 * math.pi / n
        assert beam_step((angles + 1.3) % (2 * math.pi))[0] == 2.0 * math.pi / n
