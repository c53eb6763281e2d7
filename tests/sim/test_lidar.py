"""Vectorised ray casting equals a per-beam analytic loop; scan conventions follow REP 117."""

from __future__ import annotations

import math

import numpy as np

from fuzzynav.robot import LidarParams
from fuzzynav.sim.lidar import _back_faces, beam_angles, cast_rays, scan
from fuzzynav.sim.world import rectangles_to_segments


def _loop_cast(pose, angles, walls, wall_valid, centre, radius, active) -> np.ndarray:
    """One beam, one primitive at a time, in plain Python floats."""
    out = np.full((pose.shape[0], angles.shape[0]), math.inf)
    for b in range(pose.shape[0]):
        ox, oy, th = (float(v) for v in pose[b])
        for i, a in enumerate(angles):
            dx, dy = math.cos(th + a), math.sin(th + a)
            best = math.inf
            for s in range(walls.shape[1]):
                if not wall_valid[b, s]:
                    continue
                (x0, y0), (x1, y1) = walls[b, s]
                ax, ay, ex, ey = x0 - ox, y0 - oy, x1 - x0, y1 - y0
                den = dx * ey - dy * ex
                if den == 0:
                    continue
                t = (ax * ey - ay * ex) / den
                u = (ax * dy - ay * dx) / den
                if t >= 0 and 0 <= u <= 1:
                    best = min(best, t)
            for k in range(centre.shape[1]):
                if not active[b, k]:
                    continue
                fx, fy = centre[b, k, 0] - ox, centre[b, k, 1] - oy
                tca = fx * dx + fy * dy
                disc = radius[b, k] ** 2 - (fx * fx + fy * fy - tca * tca)
                if disc < 0:
                    continue
                near = tca - math.sqrt(disc)
                t = near if near >= 0 else tca + math.sqrt(disc)
                if t >= 0:
                    best = min(best, t)
            out[b, i] = best
    return out


def _random_scene(rng, batch=4, n_segments=6, n_circles=3):
    pose = np.column_stack([rng.uniform(-1, 1, batch), rng.uniform(-1, 1, batch),
                            rng.uniform(-np.pi, np.pi, batch)])
    room = rectangles_to_segments(np.array([[-5.0, -4.0, 6.0, 5.0]]))  # (4, 2, 2)
    extra = rng.uniform(-4, 4, (batch, n_segments - 4, 2, 2))
    walls = np.concatenate([np.broadcast_to(room, (batch, 4, 2, 2)), extra], axis=1)
    wall_valid = rng.random((batch, n_segments)) < 0.9
    centre = rng.uniform(-3, 3, (batch, n_circles, 2))
    radius = rng.uniform(0.1, 0.8, (batch, n_circles))
    active = rng.random((batch, n_circles)) < 0.8
    return pose, walls, wall_valid, centre, radius, active


def test_cast_rays_equals_per_beam_loop():
    rng = np.random.default_rng(0)
    angles = beam_angles(LidarParams(n_beams=16))
    for _ in range(5):
        scene = _random_scene(rng)
        fast = cast_rays(scene[0], angles, *scene[1:], backend="numpy")
        slow = _loop_cast(scene[0], angles, *scene[1:])
        assert np.array_equal(np.isinf(fast), np.isinf(slow))
        finite = np.isfinite(slow)
        assert finite.any()
        np.testing.assert_allclose(fast[finite], slow[finite], rtol=0, atol=1e-9)


def test_cast_rays_hand_computed():
    # Robot at the origin facing +y; a disc of radius 1 centred 3 m ahead; a wall 2 m behind.
    pose = np.array([[0.0, 0.0, np.pi / 2]])
    angles = np.array([0.0, np.pi, np.pi / 2])
    walls = np.array([[[[-5.0, -2.0], [5.0, -2.0]]]])
    ranges = cast_rays(pose, angles, walls, np.ones((1, 1), bool), np.array([[[0.0, 3.0]]]),
                       np.array([[1.0]]), np.ones((1, 1), bool))
    np.testing.assert_allclose(ranges[0, :2], [2.0, 2.0], atol=1e-12)
    # Beam to the left (body +y is world -x) hits nothing.
    assert ranges[0, 2] == np.inf


def test_scan_limits_noise_and_dropouts():
    params = LidarParams(n_beams=16, range_noise_std_m=0.0, dropout_prob=0.5)
    exact = np.array([[0.1, 1.0, 11.99, 12.0, np.inf] * 200])
    clean = scan(params, exact, None)
    assert clean[0, 0] == -np.inf and clean[0, 1] == 1.0 and clean[0, 2] == 11.99
    assert clean[0, 3] == np.inf and clean[0, 4] == np.inf
    noisy = scan(params, exact, np.random.default_rng(1))
    dropped = np.isposinf(noisy[0, 1::5])
    assert 0.3 < dropped.mean() < 0.7
    assert np.all((noisy[0, 1::5] == 1.0) | dropped)
    again = scan(params, exact, np.random.default_rng(1))
    assert np.array_equal(noisy, again)


def test_culled_cast_rays_equals_loop_at_full_resolution():
    """400 beams: each primitive meets only the beams of its wedge, and nothing is missed."""
    rng = np.random.default_rng(3)
    angles = beam_angles(LidarParams(n_beams=400))
    for _ in range(2):
        scene = _random_scene(rng, batch=2, n_segments=8, n_circles=4)
        fast = cast_rays(scene[0], angles, *scene[1:], backend="numpy")
        slow = _loop_cast(scene[0], angles, *scene[1:])
        assert np.array_equal(np.isinf(fast), np.isinf(slow))
        np.testing.assert_allclose(fast[np.isfinite(slow)], slow[np.isfinite(slow)], rtol=0,
                                   atol=1e-9)


def test_back_face_culling_leaves_ranges_unchanged():
    """Racks seen from outside lose their back faces; a sensor inside a rack loses none of it."""
    rects = np.array([[-6.0, -5.0, 7.0, 6.0], [1.0, -1.0, 2.0, 1.0], [-3.0, 2.0, -1.0, 3.0],
                      [3.0, 3.0, 4.0, 5.0]])
    segs = rectangles_to_segments(rects)  # (16, 2, 2), each rectangle counter-clockwise
    segs[12:] = segs[12:][::-1, ::-1]  # the last one clockwise
    pose = np.array([[0.0, 0.0, 0.3], [-2.0, -3.0, 2.0], [1.5, 0.2, -1.0]])  # the last: in a rack
    batch = pose.shape[0]
    walls = np.broadcast_to(segs, (batch, 16, 2, 2))
    valid = np.ones((batch, 16), bool)
    a = walls[:, :, 0] - pose[:, None, :2]
    e = walls[:, :, 1] - walls[:, :, 0]
    back = _back_faces(walls, valid, a[..., 0] * e[..., 1] - a[..., 1] * e[..., 0])
    assert not back[:, :4].any()  # the room, from inside
    per_rack = back[:, 4:].reshape(batch, 3, 4).sum(axis=2)  # from outside: 2 or 3 faces
    assert np.isin(per_rack[:2], [2, 3]).all()
    assert per_rack[2, 0] == 0 and np.isin(per_rack[2, 1:], [2, 3]).all()  # inside the first
    angles = beam_angles(LidarParams(n_beams=400))
    none = np.zeros((batch, 0), bool)
    args = (walls, valid, np.zeros((batch, 0, 2)), np.zeros((batch, 0)), none)
    fast = cast_rays(pose, angles, *args, backend="numpy")
    slow = _loop_cast(pose, angles, *args)
    assert np.array_equal(np.isinf(fast), np.isinf(slow))
    np.testing.assert_allclose(fast, slow, rtol=0, atol=1e-9)
