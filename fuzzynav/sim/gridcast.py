"""An occupancy grid in the batch simulator: its walls as segments, and a grid ray march.

Two ways for the lidar and the contact check to see a map (``fuzzynav.sim.planning``'s
:class:`~fuzzynav.sim.planning.OccupancyGrid`):

- :func:`grid_segments`: the boundary between occupied and free cells as wall segments, each the
  exact cell edges (the binary form of marching squares: an edge wherever an occupied cell meets
  a free one, or a free cell meets the grid's border), consecutive collinear edges merged into
  one segment. The ``map`` generator puts the same edges, chained into closed loops
  (:func:`cached_segments`, ``fuzzynav.sim.boundary``), into
  :class:`~fuzzynav.sim.world.World`'s walls, so the existing exact segment caster and
  clearance (``fuzzynav.sim.lidar``, ``fuzzynav.sim.metrics``) see the map cell for cell, with
  nothing else to change.
- :func:`march_rays`: a grid ray march compiled with numba: each beam jumps through open floor
  by the distance transform's bound (sphere tracing) and steps cell by cell near obstacles
  (Amanatides & Woo 1987, "A fast voxel traversal algorithm"), returning the distance to the
  edge of the first occupied cell; :func:`map_clearance` is the matching exact distance to the
  nearest occupied cell.

Both give the same range for every beam (to rounding, away from exact cell corners):
``tests/sim/test_gridcast.py`` holds them to each other and to a plain loop. The simulator uses
the segments, the faster of the two: at 400 beams on a 30 x 30 m warehouse floor scanned at
5 cm (918 segments with the specks kept) the compiled segment caster, which tests each segment
against the beams inside its angular span alone, took 42 us of CPU per scan of exact ranges
where the march took 78 us (one core, numba both, one ``fuzzynav bench`` run on a loaded
2-core machine); the simulator's scans, which also skip the segments beyond the lidar's
range, take about 25 us on that floor (818 segments with single-cell specks dropped).
"""

from __future__ import annotations

import math

import numpy as np

from fuzzynav.sim.backend import resolve_backend
from fuzzynav.sim.boundary import boundary_segments
from fuzzynav.sim.lidar import cast_rays
from fuzzynav.sim.planning import OccupancyGrid

__all__ = ["cached_segments", "grid_segments", "map_clearance", "march_rays"]

# Within this of the nearest obstacle the clearance is exact; farther, a lower bound [m].
EXACT_WITHIN_M = 1.0


def _runs(mask: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Runs of True along axis 1 of (N, M) ``mask``: (line index, first, one past last)."""
    padded = np.pad(mask.astype(np.int8), ((0, 0), (1, 1)))
    d = np.diff(padded, axis=1)  # +1 where a run starts, -1 one past where it ends
    line, start = np.nonzero(d == 1)
    _, stop = np.nonzero(d == -1)
    return line, start, stop


def grid_segments(grid: OccupancyGrid) -> np.ndarray:
    """(S, 2, 2) world-frame wall segments along every occupied/free cell boundary [m].

    The outside of the grid counts as occupied, so a free cell on the border has a wall there.
    Edges of one row (column) boundary that follow on from each other are one segment.
    """
    occ = np.pad(grid.occupied, 1, constant_values=True)  # (H + 2, W + 2)
    res = grid.resolution_m
    # Horizontal edges: between padded rows k and k + 1, i.e. at grid y = k * res.
    horiz = occ[:-1, 1:-1] != occ[1:, 1:-1]  # (H + 1, W)
    k, j0, j1 = _runs(horiz)
    h_uv = np.stack([np.stack([j0, k], -1), np.stack([j1, k], -1)], 1)  # (Sh, 2, 2) [cells]
    # Vertical edges: between padded columns k and k + 1, i.e. at grid x = k * res.
    vert = (occ[1:-1, :-1] != occ[1:-1, 1:]).T  # (W + 1, H)
    k, i0, i1 = _runs(vert)
    v_uv = np.stack([np.stack([k, i0], -1), np.stack([k, i1], -1)], 1)  # (Sv, 2, 2)
    uv = np.concatenate([h_uv, v_uv]).astype(float) * res  # grid frame [m]
    return grid.local_to_world(uv)


def cached_segments(grid: OccupancyGrid) -> np.ndarray:
    """The walls the simulator casts against: :func:`grid_segments`' edges chained into closed
    loops (``fuzzynav.sim.boundary.boundary_segments``), computed once per grid."""
    if "segments" not in grid._cache:
        grid._cache["segments"] = boundary_segments(grid)
    return grid._cache["segments"]


def _free_cells(grid: OccupancyGrid) -> np.ndarray:
    """(H, W) uint8 a lower bound of the distance [cells] from ANY point of each cell to the
    nearest occupied one: the clearance of its centre less half a cell diagonal, in whole cells
    (0 when occupied, at most 255)."""
    if "free_cells" not in grid._cache:
        lower = grid.clearance_m() / grid.resolution_m - 0.5 * math.sqrt(2.0)
        # Whole cells in a byte: the march reads it per step, and a byte array stays in cache.
        grid._cache["free_cells"] = np.clip(np.floor(lower), 0, 255).astype(np.uint8)
    return grid._cache["free_cells"]


def march_rays(grid: OccupancyGrid, pose: np.ndarray, angles: np.ndarray,
               max_range_m: float, backend: str | None = None) -> np.ndarray:
    """(B, R) distance from each pose along each beam to the first occupied cell [m], +inf
    when none is within ``max_range_m`` (0 from inside an occupied cell; outside the grid is
    occupied).

    Args:
        pose: (B, 3) sensor pose x [m], y [m], theta [rad] in the world.
        angles: (R,) beam angles in the body frame [rad].
        backend: numba marches the grid; numpy (numba not installed) casts the same rays
            against :func:`grid_segments` with the exact segment caster, which agrees.
    """
    if resolve_backend(backend) != "numba":
        segs = cached_segments(grid)
        b = pose.shape[0]
        walls = np.broadcast_to(segs[None], (b, *segs.shape))
        none = np.zeros((b, 0))
        exact = cast_rays(pose, angles, walls, np.ones((b, segs.shape[0]), bool),
                          np.zeros((b, 0, 2)), none, none.astype(bool), backend="numpy")
        return np.where(exact <= max_range_m, exact, np.inf)
    from fuzzynav.sim import _numba_grid

    local = grid.world_to_local(pose[:, :2]) / grid.resolution_m  # (B, 2) [cells]
    heading = pose[:, 2] - grid.origin_yaw_rad  # (B,) in the grid frame [rad]
    out = np.empty((pose.shape[0], np.asarray(angles).shape[0]))
    _numba_grid.march(grid.occupied, _free_cells(grid), local, heading,
                      np.asarray(angles, float), max_range_m / grid.resolution_m, out)
    return out * grid.resolution_m


def map_clearance(grid: OccupancyGrid, xy: np.ndarray, backend: str | None = None
                  ) -> np.ndarray:
    """(B,) distance from each point (B, 2) to the nearest occupied cell (the grid's outside
    included) [m]: exact within ``EXACT_WITHIN_M``, beyond it a lower bound that is at least
    that; 0 inside an occupied cell.

    The numba kernel searches rings of cells outwards from the point's cell, stopping once no
    farther ring can be nearer; numpy takes the distance to :func:`grid_segments`, the same
    boundary.
    """
    xy = np.asarray(xy, float)
    if resolve_backend(backend) == "numba":
        from fuzzynav.sim import _numba_grid

        local = grid.world_to_local(xy) / grid.resolution_m
        out = np.empty(xy.shape[0])
        _numba_grid.clearance(grid.occupied, grid.clearance_m() / grid.resolution_m, local,
                              int(math.ceil(EXACT_WITHIN_M / grid.resolution_m)), out)
        return out * grid.resolution_m
    segs = cached_segments(grid)
    best = np.full(xy.shape[0], np.inf)
    a, e = segs[:, 0], segs[:, 1] - segs[:, 0]  # (S, 2)
    ee = np.sum(e * e, axis=1)
    for lo in range(0, xy.shape[0], 64):
        rel = xy[lo:lo + 64, None, :] - a[None]  # (b, S, 2)
        u = np.clip(np.sum(rel * e, axis=-1) / ee, 0.0, 1.0)
        g = rel - u[..., None] * e
        best[lo:lo + 64] = np.sqrt(np.min(g[..., 0] ** 2 + g[..., 1] ** 2, axis=1))
    rc, inside = grid.world_to_cell(xy)
    h, w = grid.shape
    occ = grid.occupied[np.clip(rc[:, 0], 0, h - 1), np.clip(rc[:, 1], 0, w - 1)]
    return np.where(inside & ~occ, best, 0.0)


def march_rays_loop(grid: OccupancyGrid, x_m: float, y_m: float, theta_rad: float,
                    max_range_m: float) -> float:
    """One beam of :func:`march_rays`, written out plainly (the tests' reference)."""
    u, v = grid.world_to_local(np.array([x_m, y_m])) / grid.resolution_m
    a = theta_rad - grid.origin_yaw_rad
    dx, dy = math.cos(a), math.sin(a)
    h, w = grid.occupied.shape
    i, j = math.floor(v), math.floor(u)
    t = 0.0
    limit = max_range_m / grid.resolution_m
    while t <= limit:
        if not (0 <= i < h and 0 <= j < w) or grid.occupied[i, j]:
            return t * grid.resolution_m
        # Distance along the beam to the next vertical and horizontal cell edge.
        tx = ((j + 1 - u) / dx if dx > 0 else (j - u) / dx) if dx != 0 else math.inf
        ty = ((i + 1 - v) / dy if dy > 0 else (i - v) / dy) if dy != 0 else math.inf
        if tx < ty:
            t = tx
            j += 1 if dx > 0 else -1
        else:
            t = ty
            i += 1 if dy > 0 else -1
    return math.inf
