"""The compiled grid ray march of ``fuzzynav.sim.gridcast.march_rays`` (numba)."""

from __future__ import annotations

import math

import numba
import numpy as np

__all__ = ["clearance", "march"]


@numba.njit(cache=True, error_model="numpy")
def march(occupied: np.ndarray, free_cells: np.ndarray, local: np.ndarray, heading: np.ndarray,
          angles: np.ndarray, limit: float, out: np.ndarray) -> None:
    """out[b, r] = cells along beam r of sensor b to its first occupied cell, inf beyond
    ``limit``; ``local`` (B, 2) the sensors in grid cells, ``heading`` (B,) in the grid frame.

    ``free_cells`` (H, W) is a lower bound of the distance [cells] from anywhere in a cell to
    the nearest occupied cell: where it is 2 or more the beam jumps that far at once (nothing
    can be hit on the way: sphere tracing), then steps cell by cell again (Amanatides & Woo)
    near obstacles, so the range is the exact distance to the edge of the first occupied cell
    either way.
    """
    h, w = occupied.shape
    for b in range(local.shape[0]):
        for r in range(angles.shape[0]):
            a = heading[b] + angles[r]
            dx, dy = math.cos(a), math.sin(a)
            out[b, r] = _march_beam(occupied, free_cells, local[b, 0], local[b, 1], dx, dy,
                                    limit, h, w)


@numba.njit(cache=True, inline="always", error_model="numpy")
def _march_beam(occupied, free_cells, u, v, dx, dy, limit, h, w) -> float:
    step_j = 1 if dx > 0 else -1
    step_i = 1 if dy > 0 else -1
    dtx = abs(1.0 / dx) if dx != 0 else math.inf
    dty = abs(1.0 / dy) if dy != 0 else math.inf
    t = 0.0
    restart = True
    i = j = 0
    tx = ty = 0.0
    while t <= limit:
        if restart:
            # (Re)start the traversal at the point t along the beam.
            pu, pv = u + t * dx, v + t * dy
            i, j = math.floor(pv), math.floor(pu)
            tx = t + ((j + 1 - pu) if dx > 0 else (j - pu)) / dx if dx != 0 else math.inf
            ty = t + ((i + 1 - pv) if dy > 0 else (i - pv)) / dy if dy != 0 else math.inf
            restart = False
        if i < 0 or i >= h or j < 0 or j >= w or occupied[i, j]:
            return t
        jump = free_cells[i, j]
        if jump >= 2:
            t += jump - 1.0  # well inside the free disc around this cell: skip ahead
            restart = True
            continue
        if tx < ty:
            t = tx
            j += step_j
            tx += dtx
        else:
            t = ty
            i += step_i
            ty += dty
    return math.inf


@numba.njit(cache=True, inline="always")
def _square_distance(u: float, v: float, i: int, j: int) -> float:
    """Distance [cells] from the point (u, v) to the unit square of cell (row i, col j)."""
    gx = max(j - u, 0.0, u - (j + 1))
    gy = max(i - v, 0.0, v - (i + 1))
    return math.sqrt(gx * gx + gy * gy)


@numba.njit(cache=True, error_model="numpy")
def clearance(occupied: np.ndarray, lower: np.ndarray, local: np.ndarray, rings: int,
              out: np.ndarray) -> None:
    """out[b] = distance [cells] from ``local[b]`` (grid cells) to the nearest occupied cell
    (outside the grid counts), exact within ``rings`` rings of cells around the point's cell;
    beyond, the larger of ``rings`` and the cell's lower bound ``lower`` [cells] less half a
    diagonal (the point may sit anywhere in its cell)."""
    h, w = occupied.shape
    for b in range(local.shape[0]):
        u, v = local[b, 0], local[b, 1]
        i0, j0 = math.floor(v), math.floor(u)
        best = math.inf
        for k in range(rings + 1):
            # A cell of ring k is at least k - 1 cells from any point of the centre cell.
            if k > 0 and best <= k - 1:
                break
            for i in range(i0 - k, i0 + k + 1):
                step = 1 if (i == i0 - k or i == i0 + k) else 2 * k
                for j in range(j0 - k, j0 + k + 1, step):
                    if i < 0 or i >= h or j < 0 or j >= w or occupied[i, j]:
                        d = _square_distance(u, v, i, j)
                        if d < best:
                            best = d
        if best == math.inf:
            best = max(float(rings), lower[i0, j0] - 0.7071067811865476)
        out[b] = best
