"""A 2-D scanning lidar: exact ray casting against wall segments and obstacle discs.

The sensor sits at the robot's centre. Beam angles are counter-clockwise in the body frame (0 is
straight ahead). Ranges follow ROS REP 117: ``+inf`` for no return (nothing within range_max, a
dropout), ``-inf`` for a return closer than range_min. Exact ranges are float64 and equal a
per-beam analytic loop (``tests/sim/test_lidar.py``) to 1e-9 m.

Shape letters: B episodes, R beams, S wall segments, K obstacles.
"""

from __future__ import annotations

import numpy as np

from fuzzynav.robot import LidarParams

__all__ = ["beam_angles", "cast_rays", "scan"]

# Episodes per chunk are chosen so that a chunk's (chunk, R, S + K) temporaries stay near this
# many elements: big enough to amortise numpy's per-call cost, small enough to stay in cache.
_CHUNK_ELEMENTS = 1 << 16


def beam_angles(params: LidarParams) -> np.ndarray:
    """(R,) beam angles [rad], evenly spaced over a full turn starting straight ahead."""
    return np.arange(params.n_beams) * (2.0 * np.pi / params.n_beams)


def cast_rays(pose: np.ndarray, angles: np.ndarray, walls: np.ndarray, wall_valid: np.ndarray,
              centre_xy: np.ndarray, radius_m: np.ndarray, active: np.ndarray) -> np.ndarray:
    """Distance along each beam to the first wall or disc, +inf where nothing is hit.

    Args:
        pose: (B, 3) sensor pose x [m], y [m], theta [rad].
        angles: (R,) beam angles in the body frame [rad].
        walls: (B, S, 2, 2) segments; wall_valid: (B, S) bool.
        centre_xy: (B, K, 2) disc centres [m]; radius_m: (B, K) [m]; active: (B, K) bool.

    Returns:
        (B, R) float64 exact range [m] (no range limits, no noise).
    """
    batch = pose.shape[0]
    per_episode = max(1, angles.shape[0] * (walls.shape[1] + centre_xy.shape[1]))
    chunk = max(1, _CHUNK_ELEMENTS // per_episode)
    out = np.empty((batch, angles.shape[0]))
    for lo in range(0, batch, chunk):
        sl = slice(lo, lo + chunk)
        out[sl] = _cast_chunk(pose[sl], angles, walls[sl], wall_valid[sl], centre_xy[sl],
                              radius_m[sl], active[sl])
    return out


def _cast_chunk(pose, angles, walls, wall_valid, centre_xy, radius_m, active) -> np.ndarray:
    ox, oy = pose[:, 0:1], pose[:, 1:2]  # (b, 1)
    phi = pose[:, 2:3] + angles[None, :]  # (b, R) world-frame beam direction [rad]
    dx, dy = np.cos(phi)[:, :, None], np.sin(phi)[:, :, None]  # (b, R, 1)
    best = np.full(phi.shape, np.inf)
    with np.errstate(divide="ignore", invalid="ignore"):
        if walls.shape[1]:
            # Ray o + t d meets segment a + u e where t = (a' x e) / (d x e), u = (a' x d) / (d x e)
            # with a' = a - o; a' x e does not depend on the beam.
            ax = (walls[:, :, 0, 0] - ox)[:, None, :]  # (b, 1, S)
            ay = (walls[:, :, 0, 1] - oy)[:, None, :]
            ex = (walls[:, :, 1, 0] - walls[:, :, 0, 0])[:, None, :]
            ey = (walls[:, :, 1, 1] - walls[:, :, 0, 1])[:, None, :]
            num_t = ax * ey - ay * ex  # (b, 1, S)
            den = dx * ey - dy * ex  # (b, R, S)
            num_u = ax * dy - ay * dx  # (b, R, S)
            t = num_t / den
            u = num_u / den
            hit = (den != 0) & (t >= 0) & (u >= 0) & (u <= 1) & wall_valid[:, None, :]
            best = np.minimum(best, np.where(hit, t, np.inf).min(axis=2))
        if centre_xy.shape[1]:
            fx = (centre_xy[:, :, 0] - ox)[:, None, :]  # (b, 1, K)
            fy = (centre_xy[:, :, 1] - oy)[:, None, :]
            tca = fx * dx + fy * dy  # (b, R, K) distance to the point of closest approach [m]
            disc = (radius_m ** 2)[:, None, :] - (fx * fx + fy * fy - tca * tca)
            half = np.sqrt(np.maximum(disc, 0.0))
            near = tca - half
            t = np.where(near >= 0, near, tca + half)  # from inside a disc: its far side
            hit = (disc >= 0) & (t >= 0) & active[:, None, :]
            best = np.minimum(best, np.where(hit, t, np.inf).min(axis=2))
    return best


def scan(params: LidarParams, exact_m: np.ndarray, rng: np.random.Generator | None) -> np.ndarray:
    """The scan the sensor reports for exact ranges (B, R): noise, dropouts and range limits.

    With ``rng`` None the scan is noiseless and has no dropouts (range limits still apply).
    """
    ranges = exact_m
    if rng is not None:
        noise = rng.standard_normal(exact_m.shape) * params.range_noise_std_m  # (B, R) [m]
        drop = rng.random(exact_m.shape) < params.dropout_prob  # (B, R)
        ranges = np.where(drop, np.inf, exact_m + noise)
    ranges = np.where(ranges >= params.range_max_m, np.inf, ranges)
    return np.where(ranges < params.range_min_m, -np.inf, ranges)
