"""A 2-D scanning lidar: exact ray casting against wall segments and obstacle discs.

The sensor sits at the robot's centre. Beam angles are counter-clockwise in the body frame (0 is
straight ahead). Ranges follow ROS REP 117: ``+inf`` for no return (nothing within range_max, a
dropout), ``-inf`` for a return closer than range_min. Exact ranges are float64 and equal a
per-beam analytic loop (``tests/sim/test_lidar.py``) to 1e-9 m.

Angular culling: a disc or a segment can only be hit by the beams inside the wedge it subtends
from the sensor, so each primitive is intersected with those beams alone (plus one beam of margin
on each side, which absorbs rounding), not with all R. A disc that contains the sensor, a segment
through it, or beams that are not evenly spaced over a full turn fall back to all beams. The
per-beam test is the same formula either way, so culling changes which pairs are evaluated, never
a range. Back-face culling: a rectangle (four consecutive segments closing a convex quad, as
``rectangles_to_segments`` lays it out) seen from outside is only ever first hit on the faces
that face the sensor, so the others are skipped (:func:`_back_faces`). The numba kernel
(``fuzzynav.sim._numba``) is the same algorithm compiled; it finds the windows with a
polynomial atan2 (error 2e-7 rad, well inside the margin), so its ranges are the same.

Shape letters: B episodes, R beams, S wall segments, K obstacles, N (primitive, beam) candidates.
"""

from __future__ import annotations

import math
from functools import partial

import numpy as np

from fuzzynav.robot import LidarParams
from fuzzynav.sim._trig import cos_sin
from fuzzynav.sim.backend import resolve_backend
from fuzzynav.sim.noise import ScenarioNoise, range_perturbation

__all__ = ["SENSE", "beam_angles", "cast_rays", "scan", "sense"]

# Episodes per chunk of the numpy path: bounds the (N,) temporaries (about 1,500 candidates per
# episode in the warehouse at 400 beams) while amortising numpy's per-call cost.
_CHUNK_EPISODES = 256
# A noise std [m] and a dropout probability [-] per noise row, each (rows,): see :func:`scan`.
NoiseLevels = tuple[np.ndarray, np.ndarray]
# A disc whose centre is within (1 + this) * radius of the sensor is treated as containing it.
_INSIDE_MARGIN = 1e-9


def beam_angles(params: LidarParams) -> np.ndarray:
    """(R,) beam angles [rad], evenly spaced over a full turn starting straight ahead."""
    return np.arange(params.n_beams) * (2.0 * np.pi / params.n_beams)


def cast_rays(pose: np.ndarray, angles: np.ndarray, walls: np.ndarray, wall_valid: np.ndarray,
              centre_xy: np.ndarray, radius_m: np.ndarray, active: np.ndarray,
              backend: str | None = None) -> np.ndarray:
    """Distance along each beam to the first wall or disc, +inf where nothing is hit.

    Args:
        pose: (B, 3) sensor pose x [m], y [m], theta [rad].
        angles: (R,) beam angles in the body frame [rad].
        walls: (B, S, 2, 2) segments; wall_valid: (B, S) bool.
        centre_xy: (B, K, 2) disc centres [m]; radius_m: (B, K) [m]; active: (B, K) bool.
        backend: ``"numpy"``, ``"numba"`` or None for automatic (``fuzzynav.sim.backend``).

    Returns:
        (B, R) float64 exact range [m] (no range limits, no noise).
    """
    angles = np.asarray(angles, dtype=float)
    if resolve_backend(backend) == "numba":
        from fuzzynav.sim import _numba

        return _numba.cast_rays(pose, angles, walls, wall_valid, centre_xy, radius_m, active,
                                _evenly_spaced(angles))
    return _cast_rays_numpy(pose, angles, walls, wall_valid, centre_xy, radius_m, active)


def _cast_rays_numpy(pose: np.ndarray, angles: np.ndarray, walls: np.ndarray,
                     wall_valid: np.ndarray, centre_xy: np.ndarray, radius_m: np.ndarray,
                     active: np.ndarray) -> np.ndarray:
    angles = np.asarray(angles, dtype=float)
    n_beams = angles.shape[0]
    even = _evenly_spaced(angles)
    batch = pose.shape[0]
    out = np.empty((batch, n_beams))
    for lo in range(0, batch, _CHUNK_EPISODES):
        sl = slice(lo, lo + _CHUNK_EPISODES)
        out[sl] = _cast_chunk(pose[sl], angles, even, walls[sl], wall_valid[sl],
                              centre_xy[sl], radius_m[sl], active[sl])
    return out


def _evenly_spaced(angles: np.ndarray) -> bool:
    """The (R,) angles are ``beam_angles``' full turn (angular culling applies)."""
    n_beams = angles.shape[0]
    return bool(n_beams) and np.array_equal(angles, np.arange(n_beams) * (2.0 * np.pi / n_beams))


def beam_directions(pose: np.ndarray, angles: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(B, R) world-frame unit beam directions: the body-frame ones rotated by the heading."""
    ca, sa = (v[None, :] for v in cos_sin(angles))  # (1, R)
    ct, st = np.cos(pose[:, 2:3]), np.sin(pose[:, 2:3])  # (B, 1)
    return ca * ct - sa * st, sa * ct + ca * st


def _windows(lo: np.ndarray, hi: np.ndarray, full: np.ndarray, keep: np.ndarray,
             n_beams: int) -> tuple[np.ndarray, np.ndarray]:
    """First beam (may be negative) and beam count of each primitive's window (b, P)."""
    lo = np.floor(lo) - 1.0
    count = np.ceil(hi) + 1.0 - lo + 1.0
    full = full | ~(count < n_beams)  # also catches nan
    start = np.where(full, 0, lo).astype(np.int64)
    count = np.where(keep, np.where(full, n_beams, count), 0).astype(np.int64)
    return start, count


def _candidates(start: np.ndarray, count: np.ndarray, n_beams: int
                ) -> tuple[np.ndarray, np.ndarray]:
    """Flat primitive index and flat (episode * R + beam) index of every candidate pair."""
    count = count.ravel()
    prim = np.repeat(np.arange(count.shape[0]), count)  # (N,)
    first = np.cumsum(count) - count
    offs = np.arange(prim.shape[0]) - first[prim]
    per_ep = start.shape[1]
    beam = (start.ravel()[prim] + offs) % n_beams
    return prim, (prim // per_ep) * n_beams + beam


def _quad_turns(walls: np.ndarray, wall_valid: np.ndarray) -> np.ndarray:
    """(b, S // 4) +1 (-1) where segments 4q..4q+3 are valid and close a convex quad turning
    left (right) at every corner, each segment ending where the next begins; else 0. This is
    how :func:`fuzzynav.sim.world.rectangles_to_segments` lays out a rectangle."""
    batch, n_quads = walls.shape[0], walls.shape[1] // 4
    quad = walls[:, :4 * n_quads].reshape(batch, n_quads, 4, 2, 2)  # (b, Q, face, end, xy)
    after = np.roll(quad, -1, axis=2)  # the next face of each face
    closed = (np.all(quad[:, :, :, 1] == after[:, :, :, 0], axis=(2, 3))
              & wall_valid[:, :4 * n_quads].reshape(batch, n_quads, 4).all(axis=2))
    e = quad[:, :, :, 1] - quad[:, :, :, 0]  # (b, Q, 4, 2)
    e_next = after[:, :, :, 1] - after[:, :, :, 0]
    cross = e[..., 0] * e_next[..., 1] - e[..., 1] * e_next[..., 0]  # (b, Q, 4) turn at the end
    turn = np.where((cross > 0).all(axis=2), 1.0, np.where((cross < 0).all(axis=2), -1.0, 0.0))
    return np.where(closed, turn, 0.0)


def _back_faces(walls: np.ndarray, wall_valid: np.ndarray, num_t: np.ndarray) -> np.ndarray:
    """(b, S) faces of closed convex quads that face away from a sensor outside the quad.

    ``num_t`` (b, S) is a' x e: its sign times the quad's turn is negative where the sensor is
    on the outer side of a face. From outside a convex shape a ray enters it through such a
    front face before it can leave through a back face, so no back face is ever a first hit
    and skipping them leaves every range as it is. From inside (no front face) none is skipped.
    """
    batch, n_quads = num_t.shape[0], num_t.shape[1] // 4
    side = (_quad_turns(walls, wall_valid)[:, :, None]
            * num_t[:, :4 * n_quads].reshape(batch, n_quads, 4))  # (b, Q, 4)
    outside = (side < 0).any(axis=2, keepdims=True)
    back = np.zeros(num_t.shape, dtype=bool)
    back[:, :4 * n_quads] = (outside & (side > 0)).reshape(batch, 4 * n_quads)
    return back


def _cast_chunk(pose, angles, even, walls, wall_valid, centre_xy, radius_m, active) -> np.ndarray:
    batch, n_beams = pose.shape[0], angles.shape[0]
    ox, oy, th = pose[:, 0:1], pose[:, 1:2], pose[:, 2:3]  # (b, 1)
    dx, dy = beam_directions(pose, angles)  # (b, R)
    dx, dy = dx.ravel(), dy.ravel()
    best = np.full(batch * n_beams, np.inf)
    step = 2.0 * math.pi / max(n_beams, 1)  # [rad]
    with np.errstate(divide="ignore", invalid="ignore"):
        if walls.shape[1]:
            ax = walls[:, :, 0, 0] - ox  # (b, S) first end point from the sensor [m]
            ay = walls[:, :, 0, 1] - oy
            bx = walls[:, :, 1, 0] - ox  # (b, S) second end point
            by = walls[:, :, 1, 1] - oy
            b0 = np.arctan2(ay, ax) - th  # (b, S) bearings in the body frame [rad]
            span = (np.arctan2(by, bx) - th - b0 + math.pi) % (2.0 * math.pi) - math.pi
            lo = np.minimum(b0, b0 + span) / step
            hi = np.maximum(b0, b0 + span) / step
            full = ((np.abs(span) > math.pi - 1e-6) | (np.hypot(ax, ay) < 1e-9)
                    | (np.hypot(bx, by) < 1e-9) | (not even))
            # Ray o + t d meets segment a + u e where t = (a' x e) / (d x e),
            # u = (a' x d) / (d x e) with a' = a - o; a' x e does not depend on the beam.
            ex_s = walls[:, :, 1, 0] - walls[:, :, 0, 0]  # (b, S)
            ey_s = walls[:, :, 1, 1] - walls[:, :, 0, 1]
            num_t_s = ax * ey_s - ay * ex_s  # (b, S)
            keep = wall_valid & ~_back_faces(walls, wall_valid, num_t_s)
            start, count = _windows(lo, hi, full, keep, n_beams)
            prim, flat = _candidates(start, count, n_beams)
            ex, ey = ex_s.ravel()[prim], ey_s.ravel()[prim]  # (N,)
            axn, ayn = ax.ravel()[prim], ay.ravel()[prim]
            dxn, dyn = dx[flat], dy[flat]
            num_t = num_t_s.ravel()[prim]
            den = dxn * ey - dyn * ex
            num_u = axn * dyn - ayn * dxn
            t = num_t / den
            # 0 <= u <= 1 without the division: num_u between 0 and den.
            hit = ((den != 0) & (t >= 0) & (num_u >= np.minimum(den, 0.0))
                   & (num_u <= np.maximum(den, 0.0)))
            np.minimum.at(best, flat[hit], t[hit])
        if centre_xy.shape[1]:
            fx = centre_xy[:, :, 0] - ox  # (b, K) [m]
            fy = centre_xy[:, :, 1] - oy
            r2 = radius_m ** 2
            d2 = fx * fx + fy * fy
            half_width = np.arcsin(np.minimum(radius_m / np.sqrt(d2), 1.0))  # [rad]
            bearing = np.arctan2(fy, fx) - th
            full = (d2 <= r2 * (1.0 + _INSIDE_MARGIN)) | (not even)
            start, count = _windows((bearing - half_width) / step,
                                    (bearing + half_width) / step, full, active, n_beams)
            prim, flat = _candidates(start, count, n_beams)
            fxn, fyn = fx.ravel()[prim], fy.ravel()[prim]  # (N,)
            tca = fxn * dx[flat] + fyn * dy[flat]  # distance to the point of closest approach
            disc = r2.ravel()[prim] - (fxn * fxn + fyn * fyn - tca * tca)
            half = np.sqrt(np.maximum(disc, 0.0))
            near = tca - half
            t = np.where(near >= 0, near, tca + half)  # from inside a disc: its far side
            hit = (disc >= 0) & (t >= 0)
            np.minimum.at(best, flat[hit], t[hit])
    return best.reshape(batch, n_beams)


def scan(params: LidarParams, exact_m: np.ndarray,
         rng: np.random.Generator | ScenarioNoise | None, backend: str | None = None,
         levels: NoiseLevels | None = None) -> np.ndarray:
    """The scan the sensor reports for exact ranges (B, R): noise, dropouts and range limits.

    With ``rng`` None the scan is noiseless and has no dropouts (range limits still apply). The
    error is :func:`fuzzynav.sim.noise.range_perturbation`; a ScenarioNoise draws it once per
    scenario and it is broadcast over the candidates that share the scenario. Both backends
    draw the same error; the numba one adds it and applies the limits in one pass. ``levels``:
    a noise std [m] and a dropout probability per noise row (per scenario of a ScenarioNoise,
    per episode otherwise) instead of ``params``' (domain randomisation).
    """
    error = _range_error(params, exact_m.shape, rng, levels)
    if resolve_backend(backend) == "numba":
        from fuzzynav.sim import _numba

        return _numba.scan(exact_m, error, params.range_min_m, params.range_max_m)
    return _limited(params, exact_m, error)


def _limited(params: LidarParams, exact_m: np.ndarray, error: np.ndarray | None) -> np.ndarray:
    """:func:`scan`'s numpy path: the exact (B, R) ranges plus the drawn error, limited."""
    batch, n_beams = exact_m.shape
    if error is None:
        ranges = np.array(exact_m, dtype=float)  # a copy: the limits apply in place
    else:
        rows = error.shape[0]
        ranges = (exact_m.reshape(batch // rows, rows, n_beams) + error).reshape(batch, n_beams)
    with np.errstate(invalid="ignore"):
        np.copyto(ranges, np.inf, where=ranges >= params.range_max_m)
        np.copyto(ranges, -np.inf, where=ranges < params.range_min_m)
    return ranges


def sense(params: LidarParams, pose: np.ndarray, angles: np.ndarray, walls: np.ndarray,
          wall_valid: np.ndarray, centre_xy: np.ndarray, radius_m: np.ndarray,
          active: np.ndarray, rng: np.random.Generator | ScenarioNoise | None,
          backend: str | None = None, levels: NoiseLevels | None = None,
          live: np.ndarray | None = None) -> np.ndarray:
    """``scan(params, cast_rays(...), rng)``: the (B, R) scan [m] from the pose (arguments as
    for :func:`cast_rays` and :func:`scan`).

    The same draw and the same ranges as the two calls; the numba backend casts, perturbs and
    limits each episode's row in one kernel while the row is in cache, and keeps no exact
    ranges. ``live`` (B,) bool: the rows wanted (a rollout's running episodes); the others
    read +inf, no return, and the numba backend casts nothing for them. None: every row. The
    draw is the same either way."""
    return SENSE[resolve_backend(backend)](params, pose, angles, walls, wall_valid, centre_xy,
                                           radius_m, active, rng, levels, live)


def _sense_numpy(params: LidarParams, pose: np.ndarray, angles: np.ndarray, walls: np.ndarray,
                 wall_valid: np.ndarray, centre_xy: np.ndarray, radius_m: np.ndarray,
                 active: np.ndarray, rng: np.random.Generator | ScenarioNoise | None,
                 levels: NoiseLevels | None = None, live: np.ndarray | None = None
                 ) -> np.ndarray:
    exact = _cast_rays_numpy(pose, angles, walls, wall_valid, centre_xy, radius_m, active)
    ranges = _limited(params, exact, _range_error(params, exact.shape, rng, levels))
    return ranges if live is None else np.where(np.asarray(live)[:, None], ranges, np.inf)


def _sense_numba(params: LidarParams, pose: np.ndarray, angles: np.ndarray, walls: np.ndarray,
                 wall_valid: np.ndarray, centre_xy: np.ndarray, radius_m: np.ndarray,
                 active: np.ndarray, rng: np.random.Generator | ScenarioNoise | None,
                 levels: NoiseLevels | None = None, live: np.ndarray | None = None
                 ) -> np.ndarray:
    from fuzzynav.sim import _numba

    angles = np.asarray(angles, dtype=float)
    error = _range_error(params, (pose.shape[0], angles.shape[0]), rng, levels)
    return _numba.sense(pose, angles, walls, wall_valid, centre_xy, radius_m, active,
                        _evenly_spaced(angles), error, params.range_min_m, params.range_max_m,
                        live)


def _perturbation(rng: np.random.Generator, shape: tuple[int, ...], std_m: float,
                  dropout_prob: float) -> np.ndarray:
    return range_perturbation(rng, shape, float(std_m), float(dropout_prob))


# backend -> :func:`sense` of that backend (``fuzzynav.sim.kernels`` picks one per rollout)
SENSE = {"numpy": _sense_numpy, "numba": _sense_numba}


def _range_error(params: LidarParams, shape: tuple[int, int],
                 rng: np.random.Generator | ScenarioNoise | None,
                 levels: NoiseLevels | None = None) -> np.ndarray | None:
    """The draw of :func:`scan`: (B, R) error, or (S, R) for a ScenarioNoise (episode b takes
    row b % S); None without an rng. With ``levels`` each row has its own std and dropout
    probability (the same draws, row by row, as ``params`` with that row's levels)."""
    std, p = params.range_noise_std_m, params.dropout_prob
    if rng is None:
        return None
    if levels is not None:
        if isinstance(rng, ScenarioNoise):
            return rng.per_scenario_rows(_perturbation, shape, *levels)
        return np.stack([_perturbation(rng, shape[1:], s, q) for s, q in zip(*levels,
                                                                            strict=True)])
    if isinstance(rng, ScenarioNoise):
        return rng.per_scenario(partial(range_perturbation, std_m=std, dropout_prob=p), shape)
    return range_perturbation(rng, shape, std, p)  # inf: dropout
