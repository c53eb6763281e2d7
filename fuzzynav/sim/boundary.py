"""A map's obstacle boundary as closed chains of wall segments, for the lidar.

:func:`fuzzynav.sim.gridcast.grid_segments` lists every occupied/free cell edge, merged along
a row or a column, in no particular order. :func:`boundary_segments` gives the same edges (the
same points of the plane, ``tests/sim/test_boundary.py``) as closed loops:

- each edge is directed with the occupied cell on its right, so an obstacle is walked
  clockwise and a free room counter-clockwise; where two occupied cells touch only at a
  corner, the loop turns right, around the cell it came along (any fixed rule closes every
  loop);
- where a loop goes straight on, the vertex is dropped: each straight run of edges is one side;
- the loop's sides follow each other in the array, each starting where the one before it ends.

The chain is what the compiled lidar uses (``fuzzynav.sim._numba``): a segment that starts at
the previous one's end shares that end's bearing, one bearing per segment instead of two.

A tolerance-bounded simplification (Douglas-Peucker on the loops) was tried and left out: on
the bench's scanned floor and ``configs/maps/floor.pgm``, a tolerance of half a cell (2.5 cm)
removed 1 % of the segments (818 to 810, 628 to 622), since their walls run along the grid
with one-cell bumps that any tolerance below a cell must keep.
"""

from __future__ import annotations

import numpy as np

from fuzzynav.sim.planning import OccupancyGrid

__all__ = ["boundary_loops", "boundary_segments"]

# Directions of a unit edge, counter-clockwise from +x: (du, dv) [cells].
_DIRS = np.array([[1, 0], [0, 1], [-1, 0], [0, -1]])


def _edges(occupied: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Every boundary edge of the (H, W) grid (its outside occupied) as (E, 2) start vertices
    [cells, grid frame: u along x, v along y] and (E,) direction codes (``_DIRS``), directed
    with the occupied cell on the right."""
    occ = np.pad(occupied, 1, constant_values=True)  # (H + 2, W + 2); padded cell (i, j)
    # covers u in [j - 1, j], v in [i - 1, i]
    starts, dirs = [], []
    # Horizontal edges at v = k between padded rows k and k + 1, u in [j - 1, j].
    below, above = occ[:-1, 1:-1], occ[1:, 1:-1]  # (H + 1, W)
    k, j = np.nonzero(below & ~above)  # occupied below: walk +u
    starts.append(np.stack([j, k], -1))
    dirs.append(np.full(len(k), 0))
    k, j = np.nonzero(~below & above)  # occupied above: walk -u from the right end
    starts.append(np.stack([j + 1, k], -1))
    dirs.append(np.full(len(k), 2))
    # Vertical edges at u = k between padded columns k and k + 1, v in [i - 1, i].
    left, right = occ[1:-1, :-1], occ[1:-1, 1:]  # (H, W + 1)
    i, k = np.nonzero(left & ~right)  # occupied on the left: walk -v from the top end
    starts.append(np.stack([k, i + 1], -1))
    dirs.append(np.full(len(i), 3))
    i, k = np.nonzero(~left & right)  # occupied on the right: walk +v
    starts.append(np.stack([k, i], -1))
    dirs.append(np.full(len(i), 1))
    return np.concatenate(starts), np.concatenate(dirs)


def boundary_loops(occupied: np.ndarray) -> list[np.ndarray]:
    """The boundary of the (H, W) grid's occupied cells (its outside occupied) as closed loops,
    each a (P, 2) array of its corner vertices [cells, grid frame], the first not repeated at
    the end; straight-on vertices dropped (module docstring)."""
    starts, dirs = _edges(np.asarray(occupied, bool))
    n = len(starts)
    if n == 0:
        return []
    h, w = occupied.shape
    width = w + 3  # vertex u in [0, W], v in [0, H]: a key per vertex
    key = starts[:, 1] * width + starts[:, 0]
    # Out-edges of each vertex, by direction: at most one edge leaves a vertex per direction.
    out = np.full(((h + 3) * width, 4), -1, np.int64)
    out[key, dirs] = np.arange(n)
    ends = starts + _DIRS[dirs]
    end_key = ends[:, 1] * width + ends[:, 0]
    # The next edge: turn right if that edge exists, else straight on, else left (a closed
    # boundary always continues; at a corner two cells share, right stays on the same cell).
    nxt = np.full(n, -1, np.int64)
    for turn in (3, 0, 1):  # right, straight, left: direction + turn mod 4
        cand = out[end_key, (dirs + turn) % 4]
        nxt = np.where((nxt < 0) & (cand >= 0), cand, nxt)
    loops = []
    seen = np.zeros(n, bool)
    for first in range(n):
        if seen[first]:
            continue
        chain = []
        e = first
        while not seen[e]:
            seen[e] = True
            chain.append(e)
            e = nxt[e]
        chain = np.array(chain)
        turning = dirs[chain] != dirs[np.roll(chain, 1)]  # the loop changes direction here
        loops.append(starts[chain[turning]].astype(float))
    return loops


def boundary_segments(grid: OccupancyGrid) -> np.ndarray:
    """(S, 2, 2) world-frame wall segments [m]: the sides of :func:`boundary_loops`, loop after
    loop, each starting where the one before it ends (but for a loop's first)."""
    segs = []
    for loop in boundary_loops(grid.occupied):
        corners = loop * grid.resolution_m  # grid frame [m]
        segs.append(np.stack([corners, np.roll(corners, -1, axis=0)], 1))
    if not segs:
        return np.zeros((0, 2, 2))
    return grid.local_to_world(np.concatenate(segs))
