"""The Social Force Model's wall force compiled (``fuzzynav.sim.social._wall_force`` is the
reference): the same sample points, generated on the fly, and segments whose nearest point is
out of reach skipped (none of their points can be nearer than it)."""

from __future__ import annotations

import math

import numba
import numpy as np

__all__ = ["wall_force"]


@numba.njit(cache=True, error_model="numpy")
def _wall_force(walls, wall_valid, rows, r_a, radius, resolution, threshold, sigma, factor,
                out):
    for i in range(rows.shape[0]):
        b = rows[i]
        px, py = r_a[i, 0], r_a[i, 1]
        reach = threshold + 2.0 * radius[i]  # |p - q| below this counts: w_eff < thr + r
        fx, fy = 0.0, 0.0
        for s in range(walls.shape[1]):
            if not wall_valid[b, s]:
                continue
            x0, y0 = walls[b, s, 0, 0], walls[b, s, 0, 1]
            x1, y1 = walls[b, s, 1, 0], walls[b, s, 1, 1]
            ex, ey = x1 - x0, y1 - y0
            ee = ex * ex + ey * ey
            u = min(max(((px - x0) * ex + (py - y0) * ey) / (ee if ee > 0 else 1.0), 0.0), 1.0)
            gx, gy = px - x0 - u * ex, py - y0 - u * ey
            if math.sqrt(gx * gx + gy * gy) >= reach + 1e-9:
                continue
            n = int(math.sqrt((x0 - x1) ** 2 + (y0 - y1) ** 2) * resolution)
            if n == 0:
                continue
            sx = (x1 - x0) / (n - 1) if n > 1 else 0.0  # np.linspace: start + i * step ...
            sy = (y1 - y0) / (n - 1) if n > 1 else 0.0
            for j in range(n):
                qx = x1 if (j == n - 1 and n > 1) else j * sx + x0  # ... and the end exactly
                qy = y1 if (j == n - 1 and n > 1) else j * sy + y0
                wx, wy = px - qx, py - qy
                w = math.sqrt(wx * wx + wy * wy)
                eff = w - radius[i]
                if eff < threshold + radius[i] and w > 0:
                    k = math.exp(-eff / sigma) / w
                    fx += wx * k
                    fy += wy * k
        out[i, 0] = factor * fx
        out[i, 1] = factor * fy


def wall_force(p, walls, wall_valid, rows, r_a, radius):
    """(N, 2) the wall force on N pedestrians of episodes ``rows``."""
    out = np.zeros((rows.shape[0], 2))
    f64, c = np.float64, np.ascontiguousarray
    _wall_force(c(walls, f64), c(wall_valid, np.bool_), c(rows, np.int64), c(r_a, f64),
                c(radius, f64), float(p.wall_resolution_per_m), float(p.obstacle_threshold_m),
                float(p.obstacle_sigma_m), float(p.obstacle_factor), out)
    return out
