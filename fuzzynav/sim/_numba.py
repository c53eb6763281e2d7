"""Compiled kernels (numba, the optional ``fast`` extra): the numpy algorithms of
``fuzzynav.sim.lidar`` and ``fuzzynav.sim.perception`` written as per-episode loops.

Imported only when the numba backend is selected (``fuzzynav.sim.backend``). Every kernel does
the same floating-point operations in the same order as its numpy reference, and
``tests/sim/test_numba.py`` asserts that the two agree to 1e-12. Compiled with ``cache=True``,
so the compilation cost (a few seconds) is paid once per machine, not once per process.
"""

from __future__ import annotations

import math

import numba
import numpy as np

__all__ = ["cast_rays"]

_INSIDE_MARGIN = 1e-9  # as fuzzynav.sim.lidar._INSIDE_MARGIN


@numba.njit(cache=True, inline="always")
def _window(lo: float, hi: float, full: bool, n_beams: int):
    lo_f = math.floor(lo) - 1.0
    count = math.ceil(hi) + 1.0 - lo_f + 1.0
    if full or not count < n_beams:
        return 0, n_beams
    return int(lo_f), int(count)


@numba.njit(cache=True)
def _cast(pose, ca, sa, even, walls, wall_valid, centre_xy, radius_m, active, out):
    batch, n_beams = out.shape
    step = 2.0 * math.pi / max(n_beams, 1)
    dx = np.empty(n_beams)
    dy = np.empty(n_beams)
    for b in range(batch):
        ox, oy, th = pose[b, 0], pose[b, 1], pose[b, 2]
        ct, st = math.cos(th), math.sin(th)
        best = out[b]
        for i in range(n_beams):
            dx[i] = ca[i] * ct - sa[i] * st
            dy[i] = sa[i] * ct + ca[i] * st
            best[i] = np.inf
        for s in range(walls.shape[1]):
            if not wall_valid[b, s]:
                continue
            ax = walls[b, s, 0, 0] - ox
            ay = walls[b, s, 0, 1] - oy
            bx = walls[b, s, 1, 0] - ox
            by = walls[b, s, 1, 1] - oy
            b0 = math.atan2(ay, ax) - th
            span = (math.atan2(by, bx) - th - b0 + math.pi) % (2.0 * math.pi) - math.pi
            full = (abs(span) > math.pi - 1e-6 or math.hypot(ax, ay) < 1e-9
                    or math.hypot(bx, by) < 1e-9 or not even)
            start, count = _window(min(b0, b0 + span) / step, max(b0, b0 + span) / step, full,
                                   n_beams)
            ex = walls[b, s, 1, 0] - walls[b, s, 0, 0]
            ey = walls[b, s, 1, 1] - walls[b, s, 0, 1]
            num_t = ax * ey - ay * ex
            first = start % n_beams
            for j in range(count):
                i = first + j if first + j < n_beams else first + j - n_beams
                den = dx[i] * ey - dy[i] * ex
                if den == 0:
                    continue
                t = num_t / den
                u = (ax * dy[i] - ay * dx[i]) / den
                if t >= 0 and u >= 0 and u <= 1 and t < best[i]:
                    best[i] = t
        for k in range(centre_xy.shape[1]):
            if not active[b, k]:
                continue
            fx = centre_xy[b, k, 0] - ox
            fy = centre_xy[b, k, 1] - oy
            r = radius_m[b, k]
            r2 = r ** 2
            d2 = fx * fx + fy * fy
            half_width = math.asin(min(r / math.sqrt(d2), 1.0)) if d2 > 0 else math.pi
            bearing = math.atan2(fy, fx) - th
            full = d2 <= r2 * (1.0 + _INSIDE_MARGIN) or not even
            start, count = _window((bearing - half_width) / step, (bearing + half_width) / step,
                                   full, n_beams)
            first = start % n_beams
            for j in range(count):
                i = first + j if first + j < n_beams else first + j - n_beams
                tca = fx * dx[i] + fy * dy[i]
                disc = r2 - (fx * fx + fy * fy - tca * tca)
                if disc < 0:
                    continue
                half = math.sqrt(disc)
                near = tca - half
                t = near if near >= 0 else tca + half
                if t >= 0 and t < best[i]:
                    best[i] = t


def cast_rays(pose, angles, walls, wall_valid, centre_xy, radius_m, active, even) -> np.ndarray:
    """``fuzzynav.sim.lidar.cast_rays`` compiled; same arguments, (B, R) ranges [m]."""
    out = np.empty((pose.shape[0], angles.shape[0]))
    _cast(np.ascontiguousarray(pose, dtype=np.float64), np.cos(angles), np.sin(angles),
          bool(even), np.ascontiguousarray(walls, dtype=np.float64),
          np.ascontiguousarray(wall_valid, dtype=np.bool_),
          np.ascontiguousarray(centre_xy, dtype=np.float64),
          np.ascontiguousarray(radius_m, dtype=np.float64),
          np.ascontiguousarray(active, dtype=np.bool_), out)
    return out
