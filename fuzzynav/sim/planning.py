"""Occupancy grids and route planning on them: free space, clearance, shortest routes, waypoints.

One module shared by every scenario generator that needs a route through a floor: the ``map``
generator (a ROS map_server map, ``fuzzynav.sim.maps``) and procedural layouts made of walls and
rectangles (:meth:`OccupancyGrid.rasterise`).

The interface, in the order a generator uses it:

1. ``grid = OccupancyGrid(occupied, resolution_m, origin_xy, origin_yaw_rad)`` or
   ``OccupancyGrid.rasterise(bounds, resolution_m, segments=..., rectangles=...)``;
2. ``xy = sample_free_points(grid, n, clearance_m, rng)``: cell centres whose clearance (distance
   to the nearest occupied cell) is at least ``clearance_m``, e.g. robot radius + a margin;
3. ``waypoints = plan_route(grid, start_xy, goal_xy, clearance_m)``: the (N, 2) route after the
   start, the last point exactly the goal, every segment (start included) clear by
   ``clearance_m``; :class:`NoRouteError` (a ValueError) when there is none.

Conventions (those of ROS ``nav_msgs/OccupancyGrid``): cell (row i, column j) covers
``[j, j + 1) x [i, i + 1)`` resolutions along the grid's own x and y axes; the grid frame sits at
``origin_xy`` turned by ``origin_yaw_rad`` in the world; row 0 is the LOWEST y of the grid (a
map_server image's row 0 is its top, and the reader flips it). Everything outside the grid is
occupied. Shape letters: H rows, W columns, N points.

Planning is Dijkstra's algorithm (``scipy.sparse.csgraph.dijkstra``: A* with a zero heuristic;
scipy has no A* and networkx's pure-Python A* is ~100x slower on a 10^5-node grid) on a coarse
lattice of the fine grid's cells (one every ``plan_resolution_m``), 8-connected through cells
clear by ``clearance_m`` plus most of a lattice step (so the steps between them are clear);
each step costs its length times ``1 + centre_weight * shortfall``
where ``shortfall`` (0..1) is how far the cell's clearance falls below ``prefer_clearance_m``,
so routes keep to the middle of aisles rather than graze rack corners, as a warehouse's planner
would. The lattice path is then simplified by line of sight on the fine grid: from each kept
point, the farthest later path point that a straight segment reaches keeping ``clearance_m``
and as much clearance as the path kept on the way (up to ``prefer_clearance_m``).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

# scipy (distance transform, sparse graphs, Dijkstra) is imported where it is used: the
# simulator imports without it, and only maps and routes need it.

__all__ = [
    "NoRouteError",
    "OccupancyGrid",
    "line_of_sight",
    "plan_route",
    "sample_free_points",
]

_SQRT2 = float(np.sqrt(2.0))


class NoRouteError(ValueError):
    """No route clear by the required clearance joins the two points."""


@dataclass(frozen=True, eq=False)
class OccupancyGrid:
    """A 2-D occupancy grid in the world (module docstring for the frame conventions)."""

    occupied: np.ndarray  # (H, W) bool, True where the cell is an obstacle (or unknown)
    resolution_m: float  # edge of a square cell [m]
    origin_xy: tuple[float, float] = (0.0, 0.0)  # world position of cell (0, 0)'s outer corner
    origin_yaw_rad: float = 0.0  # rotation of the grid's axes in the world [rad]
    _cache: dict = field(default_factory=dict, repr=False, compare=False)

    def __post_init__(self) -> None:
        occ = np.asarray(self.occupied)
        if occ.ndim != 2 or occ.shape[0] < 1 or occ.shape[1] < 1:
            raise ValueError(f"grid.occupied must be a non-empty (H, W) array, got {occ.shape}")
        if not (np.isfinite(self.resolution_m) and self.resolution_m > 0):
            raise ValueError(f"grid.resolution_m must be > 0, got {self.resolution_m}")
        object.__setattr__(self, "occupied", occ.astype(bool))
        object.__setattr__(self, "origin_xy", (float(self.origin_xy[0]),
                                               float(self.origin_xy[1])))
        object.__setattr__(self, "origin_yaw_rad", float(self.origin_yaw_rad))

    def __getstate__(self) -> dict:
        # Derived arrays (clearance, lattices) are rebuilt where needed, not pickled to workers.
        state = dict(self.__dict__)
        state["_cache"] = {}
        return state

    # --- geometry ------------------------------------------------------------------------------

    @property
    def shape(self) -> tuple[int, int]:
        return self.occupied.shape  # (H, W)

    def _rot(self) -> tuple[float, float]:
        return float(np.cos(self.origin_yaw_rad)), float(np.sin(self.origin_yaw_rad))

    def world_to_local(self, xy: np.ndarray) -> np.ndarray:
        """(..., 2) world points [m] -> the grid frame [m] (x along columns, y along rows)."""
        c, s = self._rot()
        d = np.asarray(xy, float) - np.asarray(self.origin_xy)
        return np.stack([c * d[..., 0] + s * d[..., 1], -s * d[..., 0] + c * d[..., 1]], -1)

    def local_to_world(self, uv: np.ndarray) -> np.ndarray:
        """(..., 2) grid-frame points [m] -> world [m]."""
        c, s = self._rot()
        uv = np.asarray(uv, float)
        return np.stack([self.origin_xy[0] + c * uv[..., 0] - s * uv[..., 1],
                         self.origin_xy[1] + s * uv[..., 0] + c * uv[..., 1]], -1)

    def world_to_cell(self, xy: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(..., 2) world points -> ((..., 2) int (row, col), (...) bool inside the grid)."""
        uv = self.world_to_local(xy) / self.resolution_m
        rc = np.stack([np.floor(uv[..., 1]), np.floor(uv[..., 0])], -1)
        h, w = self.shape
        inside = (rc[..., 0] >= 0) & (rc[..., 0] < h) & (rc[..., 1] >= 0) & (rc[..., 1] < w)
        return np.where(np.isfinite(rc), rc, -1).astype(np.int64), inside

    def cell_to_world(self, rc: np.ndarray) -> np.ndarray:
        """(..., 2) (row, col) -> (..., 2) world position of the cells' centres [m]."""
        rc = np.asarray(rc, float)
        uv = np.stack([rc[..., 1] + 0.5, rc[..., 0] + 0.5], -1) * self.resolution_m
        return self.local_to_world(uv)

    def corners_world(self) -> np.ndarray:
        """(4, 2) the grid's outer corners in the world [m], counter-clockwise from the origin."""
        h, w = self.shape
        r = self.resolution_m
        return self.local_to_world(np.array([[0, 0], [w * r, 0], [w * r, h * r], [0, h * r]]))

    # --- clearance -----------------------------------------------------------------------------

    def clearance_m(self) -> np.ndarray:
        """(H, W) a lower bound of the distance from each cell centre to the nearest occupied
        cell [m] (0 on occupied cells); the grid's outside counts as occupied.

        ``distance_transform_edt`` gives centre-to-centre distances; the nearest point of an
        occupied cell is at most half a diagonal nearer, which is subtracted.
        """
        if "clearance" not in self._cache:
            from scipy import ndimage

            padded = np.pad(~self.occupied, 1, constant_values=False)  # outside: occupied
            edt = ndimage.distance_transform_edt(padded)[1:-1, 1:-1] * self.resolution_m
            self._cache["clearance"] = np.where(
                self.occupied, 0.0, np.maximum(edt - 0.5 * _SQRT2 * self.resolution_m, 0.0))
        return self._cache["clearance"]

    def clearance_at(self, xy: np.ndarray) -> np.ndarray:
        """(...) the clearance of the cell holding each world point (..., 2); 0 outside [m]."""
        rc, inside = self.world_to_cell(xy)
        h, w = self.shape
        value = self.clearance_m()[np.clip(rc[..., 0], 0, h - 1), np.clip(rc[..., 1], 0, w - 1)]
        return np.where(inside, value, 0.0)

    def is_free(self, xy: np.ndarray, clearance_m: float = 0.0) -> np.ndarray:
        """(...) bool: the point's cell is free with at least ``clearance_m`` clearance."""
        rc, inside = self.world_to_cell(xy)
        h, w = self.shape
        occ = self.occupied[np.clip(rc[..., 0], 0, h - 1), np.clip(rc[..., 1], 0, w - 1)]
        return inside & ~occ & (self.clearance_at(xy) >= clearance_m)

    def inflated(self, radius_m: float) -> np.ndarray:
        """(H, W) bool: cells closer than ``radius_m`` to an obstacle (or occupied)."""
        return self.occupied | (self.clearance_m() < radius_m)

    # --- construction from geometry ------------------------------------------------------------

    @staticmethod
    def rasterise(bounds: Sequence[float], resolution_m: float,
                  segments: np.ndarray | None = None, rectangles: np.ndarray | None = None,
                  wall_thickness_m: float = 0.0) -> OccupancyGrid:
        """A grid over ``bounds`` = [x_min, y_min, x_max, y_max] [m] with walls and solids.

        Args:
            segments: (S, 2, 2) wall segments; every cell a segment passes through is occupied
                (cells whose centre lies within half a diagonal, or ``wall_thickness_m / 2``
                if larger, of the segment), so no ray or route slips through a wall.
            rectangles: (N, 4) ``[x_min, y_min, x_max, y_max]`` solids (racks, shelves),
                occupied inside and on their edges.
        """
        x0, y0, x1, y1 = (float(v) for v in bounds)
        if not (x1 > x0 and y1 > y0):
            raise ValueError(f"grid bounds must have x_max > x_min and y_max > y_min, "
                             f"got {list(bounds)}")
        w = int(np.ceil((x1 - x0) / resolution_m - 1e-9))
        h = int(np.ceil((y1 - y0) / resolution_m - 1e-9))
        grid = OccupancyGrid(np.zeros((h, w), bool), resolution_m, (x0, y0), 0.0)
        occ = grid.occupied  # filled in place before anything is cached
        rects = np.zeros((0, 4)) if rectangles is None else np.asarray(rectangles, float)
        segs = np.zeros((0, 2, 2)) if segments is None else np.asarray(segments, float)
        for rx0, ry0, rx1, ry1 in rects.reshape(-1, 4):
            j0, j1 = _span(rx0 - x0, rx1 - x0, resolution_m, w)
            i0, i1 = _span(ry0 - y0, ry1 - y0, resolution_m, h)
            occ[i0:i1, j0:j1] = True
        edges = [segs.reshape(-1, 2, 2)]
        if rects.size:
            from fuzzynav.sim.world import rectangles_to_segments

            edges.append(rectangles_to_segments(rects))
        half = max(0.5 * _SQRT2 * resolution_m * (1 + 1e-9), 0.5 * wall_thickness_m)
        for (ax, ay), (bx, by) in np.concatenate(edges):
            _mark_segment(occ, grid, np.array([ax, ay]), np.array([bx, by]), half)
        return grid

    @staticmethod
    def from_segments(segments: np.ndarray, resolution_m: float, margin_m: float = 0.0,
                      rectangles: np.ndarray | None = None) -> OccupancyGrid:
        """:meth:`rasterise` over the bounding box of the segments (and rectangles) grown by
        ``margin_m`` on every side [m]."""
        pts = [np.asarray(segments, float).reshape(-1, 2)]
        if rectangles is not None:
            pts.append(np.asarray(rectangles, float).reshape(-1, 2))
        pts = np.concatenate(pts)
        if not pts.size:
            raise ValueError("from_segments needs at least one segment or rectangle")
        lo, hi = pts.min(axis=0) - margin_m, pts.max(axis=0) + margin_m
        return OccupancyGrid.rasterise([lo[0], lo[1], hi[0], hi[1]], resolution_m, segments,
                                       rectangles)


def _span(lo_m: float, hi_m: float, res: float, n: int) -> tuple[int, int]:
    """Cells [a, b) whose centres lie in [lo_m, hi_m] (grid-frame metres)."""
    a = int(np.ceil(lo_m / res - 0.5))
    b = int(np.floor(hi_m / res - 0.5)) + 1
    return max(a, 0), min(max(b, 0), n)


def _mark_segment(occ: np.ndarray, grid: OccupancyGrid, a: np.ndarray, b: np.ndarray,
                  half_m: float) -> None:
    """Occupy the cells whose centre is within ``half_m`` of segment ab (an axis-aligned grid)."""
    res, (ox, oy) = grid.resolution_m, grid.origin_xy
    h, w = occ.shape
    lo, hi = np.minimum(a, b) - half_m, np.maximum(a, b) + half_m
    j0, j1 = _span(lo[0] - ox, hi[0] - ox, res, w)
    i0, i1 = _span(lo[1] - oy, hi[1] - oy, res, h)
    if j0 >= j1 or i0 >= i1:
        return
    cx = ox + (np.arange(j0, j1) + 0.5) * res  # (w',) cell centres [m]
    cy = oy + (np.arange(i0, i1) + 0.5) * res  # (h',)
    e = b - a
    ee = float(e @ e)
    px, py = cx[None, :] - a[0], cy[:, None] - a[1]  # (h', w')
    u = np.clip((px * e[0] + py * e[1]) / ee, 0.0, 1.0) if ee > 0 else np.zeros_like(px + py)
    d2 = (px - u * e[0]) ** 2 + (py - u * e[1]) ** 2
    occ[i0:i1, j0:j1] |= d2 <= half_m * half_m


# --- free space and routes --------------------------------------------------------------------


def sample_free_points(grid: OccupancyGrid, n: int, clearance_m: float,
                       rng: np.random.Generator) -> np.ndarray:
    """(n, 2) cell centres drawn uniformly among the cells clear by ``clearance_m`` [m].

    Raises ValueError when no cell is that clear.
    """
    key = ("free_cells", float(clearance_m))
    if key not in grid._cache:
        grid._cache[key] = np.argwhere(grid.clearance_m() >= clearance_m)  # (F, 2) (row, col)
    cells = grid._cache[key]
    if not len(cells):
        raise ValueError(f"no free cell of the map has {clearance_m:.2f} m clearance")
    return grid.cell_to_world(cells[rng.integers(len(cells), size=n)])


def line_of_sight(grid: OccupancyGrid, a_xy: np.ndarray, b_xy: np.ndarray,
                  clearance_m: float) -> np.ndarray:
    """(...) bool: every cell the segment(s) a -> b (..., 2) passes through is clear by
    ``clearance_m`` (at the cell's centre; a point of the segment may be up to half a cell
    diagonal nearer an obstacle)."""
    ua = grid.world_to_local(a_xy) / grid.resolution_m
    ub = grid.world_to_local(b_xy) / grid.resolution_m
    return _clear_segments(_clear_mask(grid, clearance_m), ua, ub)


def _clear_mask(grid: OccupancyGrid, clearance_m: float) -> np.ndarray:
    key = ("clear", float(clearance_m))
    if key not in grid._cache:
        grid._cache[key] = grid.clearance_m() >= clearance_m
    return grid._cache[key]


def _clear_segments(clear: np.ndarray, ua: np.ndarray, ub: np.ndarray,
                    need: np.ndarray | None = None) -> np.ndarray:
    """(...) bool: the grid-frame segments ua -> ub (..., 2) [cells] pass through ``clear``
    cells only (the grid's outside is not clear). With ``need`` (...), ``clear`` is the
    clearance [m] and segment k needs at least ``need[k]`` of it in every cell."""
    shape = ua.shape[:-1]
    a2, b2 = ua.reshape(-1, 2), ub.reshape(-1, 2)
    levels = [None] * len(a2) if need is None else np.broadcast_to(need, shape).ravel()
    out = np.array([_clear_segment(clear, a, b, n) for a, b, n in zip(a2, b2, levels,
                                                                       strict=True)], bool)
    return out.reshape(shape)


def _clear_segment(clear: np.ndarray, ua: np.ndarray, ub: np.ndarray,
                   need: float | None = None) -> bool:
    """Every cell one grid-frame segment [cells] passes through is clear: the segment is cut
    where it crosses a grid line, and the midpoint of each piece (and each end) names a cell."""
    d = ub - ua
    cuts = [np.array([0.0, 1.0])]
    for axis in (0, 1):
        if d[axis] != 0:
            lo, hi = sorted((ua[axis], ub[axis]))
            lines = np.arange(np.floor(lo) + 1, np.ceil(hi))
            cuts.append((lines - ua[axis]) / d[axis])
    t = np.unique(np.concatenate(cuts))
    t = np.concatenate([t, 0.5 * (t[:-1] + t[1:])])
    pts = ua + t[:, None] * d  # (T, 2)
    col, row = np.floor(pts[:, 0]).astype(np.int64), np.floor(pts[:, 1]).astype(np.int64)
    h, w = clear.shape
    inside = (row >= 0) & (row < h) & (col >= 0) & (col < w)
    cells = clear[np.clip(row, 0, h - 1), np.clip(col, 0, w - 1)]
    return bool(np.all(inside & (cells if need is None else cells >= need)))


@dataclass(frozen=True)
class _Lattice:
    """The coarse planning lattice of one grid and clearance."""

    cells: np.ndarray  # (L, 2) fine (row, col) of each lattice node
    index: np.ndarray  # (h, w) node id of each lattice position, -1 where blocked
    stride: int  # fine cells between lattice nodes
    graph: Any  # (L, L) scipy.sparse.csr_matrix of step costs


def _lattice(grid: OccupancyGrid, clearance_m: float, plan_resolution_m: float,
             prefer_clearance_m: float, centre_weight: float) -> _Lattice:
    from scipy import sparse

    key = ("lattice", float(clearance_m), float(plan_resolution_m), float(prefer_clearance_m),
           float(centre_weight))
    if key in grid._cache:
        return grid._cache[key]
    stride = max(1, int(round(plan_resolution_m / grid.resolution_m)))
    off = stride // 2
    clear = grid.clearance_m()[off::stride, off::stride]  # (h, w) at the lattice nodes
    # Nodes keep a margin of most of a lattice step, so that the points between two
    # neighbours (and their cells' quantised clearance) are clear too.
    ok = clear >= clearance_m + 0.75 * stride * grid.resolution_m
    index = np.full(ok.shape, -1, np.int64)
    index[ok] = np.arange(int(ok.sum()))
    ii, jj = np.nonzero(ok)
    cells = np.stack([ii * stride + off, jj * stride + off], -1)
    step_m = stride * grid.resolution_m
    shortfall = np.clip(1.0 - clear / max(prefer_clearance_m, 1e-9), 0.0, 1.0)
    penalty = 1.0 + centre_weight * shortfall  # (h, w)
    rows, cols, costs = [], [], []
    h, w = ok.shape
    for di, dj in ((0, 1), (1, 0), (1, 1), (1, -1)):
        src = ok[max(0, -di):h - max(0, di), max(0, -dj):w - max(0, dj)]
        dst = ok[max(0, di):h - max(0, -di) or None, max(0, dj):w - max(0, -dj) or None]
        both = src & dst
        if di and dj:  # a diagonal step needs both side cells free (no corner cutting)
            side_a = ok[max(0, di):h - max(0, -di) or None, max(0, -dj):w - max(0, dj)]
            side_b = ok[max(0, -di):h - max(0, di), max(0, dj):w - max(0, -dj) or None]
            both &= side_a & side_b
        si, sj = np.nonzero(both)
        si0, sj0 = si + max(0, -di), sj + max(0, -dj)
        ti, tj = si0 + di, sj0 + dj
        length = step_m * (np.sqrt(2.0) if di and dj else 1.0)
        cost = length * 0.5 * (penalty[si0, sj0] + penalty[ti, tj])
        rows.append(index[si0, sj0])
        cols.append(index[ti, tj])
        costs.append(cost)
    r, c, v = np.concatenate(rows), np.concatenate(cols), np.concatenate(costs)
    n = len(cells)
    graph = sparse.csr_matrix((np.concatenate([v, v]), (np.concatenate([r, c]),
                                                         np.concatenate([c, r]))), shape=(n, n))
    lattice = _Lattice(cells, index, stride, graph)
    grid._cache[key] = lattice
    return lattice


def _nearest_node(grid: OccupancyGrid, lattice: _Lattice, xy: np.ndarray,
                  clearance_m: float) -> int:
    """The lattice node nearest ``xy`` that a straight segment clear by ``clearance_m``
    reaches, or -1."""
    rc, _ = grid.world_to_cell(xy)
    centre = (rc - lattice.stride // 2) / lattice.stride
    h, w = lattice.index.shape
    for radius in (2, 4, 8, 16):
        i0, j0 = np.floor(centre - radius).astype(int)
        sub = lattice.index[max(i0, 0):max(i0 + 2 * radius + 2, 0),
                            max(j0, 0):max(j0 + 2 * radius + 2, 0)]
        nodes = sub[sub >= 0]
        if not nodes.size:
            continue
        pts = grid.cell_to_world(lattice.cells[nodes])
        order = np.argsort(np.hypot(*(pts - xy).T))
        for k in order[:32]:
            if line_of_sight(grid, xy, pts[k], clearance_m):
                return int(nodes[k])
    return -1


def plan_route(grid: OccupancyGrid, start_xy: Sequence[float], goal_xy: Sequence[float],
               clearance_m: float, plan_resolution_m: float = 0.1,
               prefer_clearance_m: float | None = None, centre_weight: float = 2.0
               ) -> np.ndarray:
    """(N, 2) waypoints from ``start_xy`` to ``goal_xy`` [m]: the route after the start, its last
    point the goal, each straight leg (the first from the start) clear by ``clearance_m``
    (as :func:`line_of_sight` measures it).

    Args:
        grid: the floor.
        clearance_m: the least distance from the route to any occupied cell, e.g. the robot's
            radius plus a margin [m].
        plan_resolution_m: spacing of the planning lattice [m] (a multiple of the grid's cell).
        prefer_clearance_m: clearance below which a step costs more (module docstring) [m];
            None: twice ``clearance_m``.
        centre_weight: how much more a step at zero clearance costs than one at
            ``prefer_clearance_m`` or more [-]; 0 plans the plain shortest route.

    Raises:
        NoRouteError: the start or the goal is not clear by ``clearance_m``, or no route joins
            them.
    """
    start = np.asarray(start_xy, float).reshape(2)
    goal = np.asarray(goal_xy, float).reshape(2)
    for name, xy in (("start", start), ("goal", goal)):
        gap = float(grid.clearance_at(xy))
        if gap < clearance_m:
            raise NoRouteError(f"the {name} {tuple(np.round(xy, 3))} has {gap:.2f} m clearance, "
                               f"needs {clearance_m:.2f} m")
    if line_of_sight(grid, start, goal, clearance_m):
        return goal[None, :].copy()
    prefer = 2.0 * clearance_m if prefer_clearance_m is None else prefer_clearance_m
    lattice = _lattice(grid, clearance_m, plan_resolution_m, prefer, centre_weight)
    s = _nearest_node(grid, lattice, start, clearance_m)
    g = _nearest_node(grid, lattice, goal, clearance_m)
    if s < 0 or g < 0:
        which = "start" if s < 0 else "goal"
        raise NoRouteError(f"the {which} is cut off from the free space of the map")
    from scipy.sparse import csgraph

    # Search out to a cost that covers any sensible detour first (most routes), then all of it.
    detour = (1.0 + centre_weight) * (2.0 * float(np.hypot(*(goal - start))) + 10.0)
    dist, pred = csgraph.dijkstra(lattice.graph, indices=s, return_predecessors=True,
                                  limit=detour)
    if not np.isfinite(dist[g]):
        dist, pred = csgraph.dijkstra(lattice.graph, indices=s, return_predecessors=True)
    if not np.isfinite(dist[g]):
        raise NoRouteError(f"no route clear by {clearance_m:.2f} m joins "
                           f"{tuple(np.round(start, 2))} and {tuple(np.round(goal, 2))}")
    nodes = [g]
    while nodes[-1] != s:
        nodes.append(int(pred[nodes[-1]]))
    path = np.concatenate([start[None], grid.cell_to_world(lattice.cells[nodes[::-1]]),
                           goal[None]])  # (P, 2)
    return _simplify(grid, path, clearance_m, prefer)[1:]


def _simplify(grid: OccupancyGrid, path: np.ndarray, clearance_m: float,
              prefer_clearance_m: float, chunk: int = 32) -> np.ndarray:
    """Line-of-sight simplification: from each kept point, go on along the path while the
    straight segment from it stays clear; keep the last point so reached (a lattice step is
    always kept, so this terminates). A shortcut must keep the clearance the path itself kept
    on the way it replaces (up to ``prefer_clearance_m``, and never less than
    ``clearance_m``), so that simplifying does not pull a route in to graze the corners the
    planner kept it away from. Candidates are tested ``chunk`` at a time."""
    clear = grid.clearance_m()
    uv = grid.world_to_local(path) / grid.resolution_m  # (P, 2) [cells]
    # Clearance of the path at its points, one cell's worth of slack for the quantisation.
    along = np.minimum(grid.clearance_at(path) - grid.resolution_m, prefer_clearance_m)
    kept = [0]
    i, last = 0, len(path) - 1
    while i < last:
        j = i + 1
        while j < last:
            hi = min(j + 1 + chunk, last + 1)
            cand = uv[j + 1:hi]
            # The least clearance the path keeps from i to each candidate.
            need = np.maximum(np.minimum.accumulate(along[i:hi])[j + 1 - i:], clearance_m)
            ok = _clear_segments(clear, np.broadcast_to(uv[i], cand.shape), cand, need)
            if ok.all():
                j += len(cand)
                continue
            j += int(np.argmin(ok))  # the candidates before the first blocked one
            break
        kept.append(j)
        i = j
    return path[kept]
