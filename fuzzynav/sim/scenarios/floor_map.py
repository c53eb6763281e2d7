"""Episodes on the user's own floor: a ROS map_server map, planned routes, movers in free space.

The map (``fuzzynav.sim.maps``) is the world's :attr:`~fuzzynav.sim.world.World.grid`, and its
cell edges are the world's walls (``fuzzynav.sim.gridcast.cached_segments``): the lidar and the
contact check see the map cell for cell. Routes and movers are placed
on it with ``fuzzynav.sim.planning``:

- the robot's route: one of the user's ``routes`` (lists of named ``stations``), or, without
  routes, two stations drawn at random (every ordered pair is a route), or, without stations,
  a start and a goal drawn in free space at least ``min_route_m`` apart. Each leg is planned on
  the grid clear of obstacles by ``robot_radius_m + route_margin_m`` and simplified to
  waypoints by line of sight; the start faces the first waypoint. A route that cannot be
  planned is an error naming its stations.
- people walk back and forth between two free points along the shortest path clear of
  obstacles, at their own speed, without giving way (``KIND_PATROL``);
- forklifts drive back and forth along the main aisles: between points with at least
  ``forklift_aisle_clearance_m`` of clearance, on a path that keeps that clearance less half
  a metre, so they stay out of narrow aisles, each way in its right-hand lane
  ``forklift_lane_gap_m`` from the racks (vehicles keep to a lane; the robot sees them
  coming and has the rest of the aisle to pass);
- pallets appear (static, at random times) on free cells beside the route, off it by
  ``pallet_offset_m``, where the robot still has room to pass them on one side.

Walks and drives are planned once per map and setting (a pool of ``walk_pool`` each) and each
episode draws from the pool with its own phase and speed, so that thousands of episodes cost
a handful of plans. Without ``map`` the generator uses the built-in warehouse's layout
rasterised at 5 cm, so that it can be tried (and tested) without a file.
"""

from __future__ import annotations

import math
import os
from dataclasses import dataclass, replace
from functools import lru_cache
from pathlib import Path
from typing import Any

import numpy as np

from fuzzynav.sim.gridcast import cached_segments
from fuzzynav.sim.maps import MapError, MapOptions, load_map
from fuzzynav.sim.planning import (
    NoRouteError,
    OccupancyGrid,
    line_of_sight,
    plan_route,
    sample_free_points,
)
from fuzzynav.sim.scenarios._build import ObstacleSpec, episode, episode_rngs, validate_episode
from fuzzynav.sim.scenarios.warehouse import WarehouseParams
from fuzzynav.sim.world import KIND_PATROL, World, rectangles_to_segments, stack_worlds

__all__ = ["MapParams", "generate_map", "map_grid", "station_routes"]

_PREFIX = "scenarios.map"
_TRIES = 200  # draws before a placement is given up


@dataclass(frozen=True)
class MapParams:
    """One ``type: map`` generator configuration (the tuning config maps YAML onto it)."""

    map: str | None = None  # the map's YAML file (map_server format); relative paths are
    # relative to the tuning config's folder; null: the built-in warehouse rasterised at 5 cm
    unknown_is_obstacle: bool = True  # unknown cells are walls (the robot never drives blind)
    speck_max_cells: int = 0  # drop occupied specks of at most this many cells; 0: keep them
    close_gaps_m: float = 0.0  # close gaps up to this wide between obstacles [m]; 0: off
    # Named points {name: [x, y]} [m] and routes through them (lists of station names); with
    # stations but no routes every ordered pair of stations is a route.
    stations: Any = None
    routes: tuple[tuple[str, ...], ...] | None = None
    min_route_m: float = 8.0  # random start-goal distance at least (no stations) [m]
    route_margin_m: float = 0.25  # routes keep robot_radius_m + this from obstacles [m]
    n_people: int = 2  # people walking between free points
    person_radius_m: float = 0.3  # [m]
    person_speed_min_mps: float = 0.15  # [m/s]
    person_speed_max_mps: float = 0.3  # [m/s]
    person_walk_min_m: float = 4.0  # a person's walk is at least this long [m]
    n_forklifts: int = 1  # forklifts on the main aisles
    forklift_radius_m: float = 0.6  # [m]
    forklift_speed_mps: float = 0.3  # [m/s]
    forklift_aisle_clearance_m: float = 1.2  # the main aisles: clearance at least this [m]
    forklift_lane_gap_m: float = 0.15  # forklifts keep right, this far from the racks [m]
    n_pallets: int = 2  # static pallets appearing beside the route
    pallet_radius_m: float = 0.4  # [m]
    pallet_appear_max_s: float = 30.0  # pallets appear uniformly in [0, this] [s]
    pallet_offset_m: tuple[float, float] = (0.5, 1.0)  # off the route by this much [m]
    obstacle_speed_max_mps: float = 0.3  # V_omax: no obstacle moves faster [m/s]
    keep_clear_m: float = 1.0  # obstacles start at least this far from the route's points [m]
    robot_radius_m: float = 0.2  # R_p [m]
    walk_pool: int = 16  # walks (and drives) planned per map, drawn from by each episode

    def __post_init__(self) -> None:
        for name in ("n_people", "n_forklifts", "n_pallets", "speck_max_cells"):
            value = getattr(self, name)
            if isinstance(value, bool) or int(value) != value or value < 0:
                raise ValueError(f"{_PREFIX}.{name} must be an integer >= 0")
        if self.walk_pool < 1:
            raise ValueError(f"{_PREFIX}.walk_pool must be >= 1")
        for name in ("min_route_m", "route_margin_m", "person_radius_m", "person_walk_min_m",
                     "forklift_radius_m", "forklift_speed_mps", "forklift_aisle_clearance_m",
                     "forklift_lane_gap_m",
                     "pallet_radius_m", "pallet_appear_max_s", "obstacle_speed_max_mps",
                     "keep_clear_m", "robot_radius_m", "person_speed_min_mps",
                     "person_speed_max_mps"):
            value = getattr(self, name)
            if not (isinstance(value, int | float) and math.isfinite(value) and value > 0):
                raise ValueError(f"{_PREFIX}.{name} must be a finite number > 0")
        if self.close_gaps_m < 0:
            raise ValueError(f"{_PREFIX}.close_gaps_m must be >= 0")
        if self.person_speed_min_mps > self.person_speed_max_mps:
            raise ValueError(f"{_PREFIX}.person_speed_min_mps must be <= person_speed_max_mps")
        for name in ("person_speed_max_mps", "forklift_speed_mps"):
            if getattr(self, name) > self.obstacle_speed_max_mps:
                raise ValueError(f"{_PREFIX}.{name} must be <= obstacle_speed_max_mps")
        lo, hi = self.pallet_offset_m
        if not 0 <= lo <= hi:
            raise ValueError(f"{_PREFIX}.pallet_offset_m must be [low, high] with "
                             "0 <= low <= high")
        if self.forklift_aisle_clearance_m <= self.forklift_radius_m:
            raise ValueError(f"{_PREFIX}.forklift_aisle_clearance_m must be more than "
                             "forklift_radius_m")
        object.__setattr__(self, "stations", _stations(self.stations))
        if self.routes is not None:
            if not self.stations:
                raise ValueError(f"{_PREFIX}.routes needs stations")
            if not self.routes:
                raise ValueError(f"{_PREFIX}.routes must name at least one route")
            for i, route in enumerate(self.routes):
                if len(route) < 2:
                    raise ValueError(f"{_PREFIX}.routes[{i}] must name at least two stations")
                for name in route:
                    if name not in self.stations:
                        raise ValueError(f"{_PREFIX}.routes[{i}]: unknown station {name!r}; "
                                         f"known: {', '.join(self.stations)}")
        elif self.stations is not None and len(self.stations) < 2:
            raise ValueError(f"{_PREFIX}.stations must name at least two stations")
        # Read the map and plan every route now, so that a bad map or an impossible route is
        # a config error, not a failure in the middle of tuning.
        grid = map_grid(self)
        if self.stations is not None:
            station_routes(self, grid)

    @property
    def route_clearance_m(self) -> float:
        """Clearance every route keeps from the map's obstacles [m]."""
        return self.robot_radius_m + self.route_margin_m

    @property
    def options(self) -> MapOptions:
        return MapOptions(unknown_is_obstacle=self.unknown_is_obstacle,
                          speck_max_cells=self.speck_max_cells, close_gaps_m=self.close_gaps_m)


def _stations(value: Any) -> dict[str, tuple[float, float]] | None:
    if value is None:
        return None
    if not isinstance(value, dict):
        raise ValueError(f"{_PREFIX}.stations must be a mapping of name: [x, y]")
    out = {}
    for name, xy in value.items():
        ok = (isinstance(xy, list | tuple) and len(xy) == 2
              and all(isinstance(v, int | float) and not isinstance(v, bool)
                      and math.isfinite(v) for v in xy))
        if not ok:
            raise ValueError(f"{_PREFIX}.stations.{name} must be [x, y] in metres, got {xy!r}")
        out[str(name)] = (float(xy[0]), float(xy[1]))
    return out


# --- the map ----------------------------------------------------------------------------------


def map_grid(params: MapParams) -> OccupancyGrid:
    """The params' map as an obstacle grid, read once per file version and options."""
    if params.map is None:
        return _builtin_grid()
    path = Path(params.map).resolve()
    try:
        mtime = os.stat(path).st_mtime_ns
    except OSError:
        raise ValueError(f"{_PREFIX}.map: no such file {str(params.map)!r}") from None
    try:
        return _read(str(path), mtime, params.options)
    except MapError as e:
        raise ValueError(f"{_PREFIX}.map: {e}") from None


@lru_cache(maxsize=8)
def _read(path: str, mtime_ns: int, options: MapOptions) -> OccupancyGrid:
    return load_map(path, options)


@lru_cache(maxsize=1)
def _builtin_grid() -> OccupancyGrid:
    """The default warehouse's racks and outer walls rasterised at 5 cm."""
    p = WarehouseParams()
    a, d, c = p.aisle_width_m, p.rack_depth_m, p.cross_aisle_width_m
    racks = np.array([[c, j * (d + a), c + p.rack_length_m, j * (d + a) + d]
                      for j in range(p.n_aisles + 1)])
    length, top = 2 * c + p.rack_length_m, racks[-1, 3]
    walls = rectangles_to_segments(np.array([[0.0, -a, length, top + a]]))
    return OccupancyGrid.rasterise([-0.5, -a - 0.5, length + 0.5, top + a + 0.5], 0.05,
                                   segments=walls, rectangles=racks,
                                   wall_thickness_m=0.1)


# --- routes -----------------------------------------------------------------------------------


def station_routes(params: MapParams, grid: OccupancyGrid) -> list[tuple[tuple[str, ...],
                                                                         np.ndarray]]:
    """Every route of the params: (station names, (W, 2) waypoints after the first station)."""
    names = params.routes
    if names is None:
        keys = list(params.stations)
        names = tuple((s, g) for s in keys for g in keys if s != g)
    clear = params.route_clearance_m
    for name, xy in params.stations.items():
        gap = float(grid.clearance_at(np.array(xy)))
        if gap < clear:
            raise ValueError(f"{_PREFIX}.stations.{name}: {tuple(xy)} has {gap:.2f} m clearance "
                             f"on the map, a route needs {clear:.2f} m (robot_radius_m + "
                             "route_margin_m)")
    out = []
    for i, route in enumerate(names):
        legs = []
        for a, b in zip(route[:-1], route[1:], strict=True):
            try:
                legs.append(_leg(grid, params.stations[a], params.stations[b], clear))
            except NoRouteError as e:
                where = f"routes[{i}]" if params.routes is not None else "stations"
                raise ValueError(f"{_PREFIX}.{where}: no route from station {a!r} to station "
                                 f"{b!r} ({e})") from None
        out.append((tuple(route), np.concatenate(legs)))
    return out


def _leg(grid: OccupancyGrid, a: tuple[float, float], b: tuple[float, float],
         clear: float) -> np.ndarray:
    key = ("leg", a, b, clear)
    if key not in grid._cache:
        grid._cache[key] = plan_route(grid, a, b, clear)
    return grid._cache[key]


def _random_route(p: MapParams, grid: OccupancyGrid, rng: np.random.Generator
                  ) -> tuple[np.ndarray, np.ndarray]:
    clear = p.route_clearance_m
    for _ in range(_TRIES):
        start, goal = sample_free_points(grid, 2, clear, rng)
        if np.hypot(*(goal - start)) < p.min_route_m:
            continue
        try:
            return start, plan_route(grid, start, goal, clear)
        except NoRouteError:
            continue  # the two points lie in parts of the floor that do not connect
    raise ValueError(f"{_PREFIX}: no two connected free points {p.min_route_m} m apart with "
                     f"{clear:.2f} m clearance (min_route_m, route_margin_m)")


# --- movers -----------------------------------------------------------------------------------


def _walk_pool(grid: OccupancyGrid, n: int, end_clear_m: float, path_clear_m: float,
               min_length_m: float, seed: int, lane_gap_m: float | None = None
               ) -> list[np.ndarray]:
    """``n`` closed patrol loops (P, 2) between free points at least ``min_length_m`` apart.

    Without ``lane_gap_m`` (people) a loop walks the shortest clear path there and back. With
    it (vehicles) the path keeps to the aisles' middle and each way is driven in its own
    right-hand lane, ``lane_gap_m`` from the obstacles on that side.
    """
    key = ("walks", n, end_clear_m, path_clear_m, min_length_m, seed, lane_gap_m)
    if key in grid._cache:
        return grid._cache[key]
    rng = np.random.default_rng(seed)
    loops = []
    for _ in range(_TRIES * n):
        if len(loops) == n:
            break
        a, b = sample_free_points(grid, 2, end_clear_m, rng)
        if np.hypot(*(b - a)) < min_length_m:
            continue
        try:
            # People: the plain shortest path (no pull to the aisles' middle), so they keep to
            # no lane and their straight stretches lie anywhere across an aisle.
            weight = 0.0 if lane_gap_m is None else 2.0
            walk = np.concatenate([a[None], plan_route(grid, a, b, path_clear_m,
                                                       centre_weight=weight)])
        except NoRouteError:
            continue
        if lane_gap_m is None:
            loops.append(np.concatenate([walk, walk[-2:0:-1]]) if len(walk) > 2 else walk)
        else:
            there = _keep_right(grid, walk, path_clear_m, lane_gap_m)
            back = _keep_right(grid, walk[::-1], path_clear_m, lane_gap_m)
            loops.append(np.concatenate([there, back]))
    grid._cache[key] = loops
    return loops


def _keep_right(grid: OccupancyGrid, walk: np.ndarray, radius_m: float, gap_m: float
                ) -> np.ndarray:
    """The polyline with each leg moved to its right, as far as leaves ``gap_m`` between a
    disc of ``radius_m`` and the nearest obstacle (a leg that cannot move stays put)."""
    out = []
    for a, b in zip(walk[:-1], walk[1:], strict=True):
        d = (b - a) / max(np.hypot(*(b - a)), 1e-12)
        right = np.array([d[1], -d[0]])
        t = np.linspace(0.0, 1.0, 32)[:, None]
        near = float(np.min(grid.clearance_at(a + t * (b - a))))
        shift = max(0.0, near - radius_m - gap_m) * right
        if shift.any() and line_of_sight(grid, a + shift, b + shift, radius_m + gap_m):
            a, b = a + shift, b + shift
        out += [a, b]
    return np.array(out)


def _patrol(loop: np.ndarray, radius_m: float, speed_mps: float, rng: np.random.Generator
            ) -> ObstacleSpec:
    """Round the closed ``loop`` at ``speed_mps``, from a random point of it at t = 0."""
    if rng.random() < 0.5 and len(loop) > 2:
        loop = loop[::-1].copy()
    length = np.sum(np.hypot(*np.diff(np.concatenate([loop, loop[:1]]), axis=0).T))
    phase = rng.uniform(0.0, length / speed_mps)  # [s]
    return ObstacleSpec(tuple(loop[0]), radius_m, kind=KIND_PATROL, t_appear_s=-phase,
                        patrol_xy=tuple(map(tuple, loop)), speed_mps=speed_mps)


def _position_at(spec: ObstacleSpec, t_s: float) -> np.ndarray:
    """Where a patrol is at time ``t_s`` (the closed polyline walked at its speed)."""
    pts = np.asarray(spec.patrol_xy)
    closed = np.concatenate([pts, pts[:1]])
    seg = np.hypot(*np.diff(closed, axis=0).T)
    s = ((t_s - spec.t_appear_s) * spec.speed_mps) % seg.sum()
    k = int(np.searchsorted(np.cumsum(seg), s, side="right"))
    k = min(k, len(seg) - 1)
    f = (s - (np.cumsum(seg)[k] - seg[k])) / max(seg[k], 1e-12)
    return closed[k] + f * (closed[k + 1] - closed[k])


def _passable_beside(grid: OccupancyGrid, xy: np.ndarray, normal: np.ndarray, radius_m: float,
                     need_m: float) -> bool:
    """Along the line through ``xy`` in direction ``normal``, free space reaches ``need_m``
    beyond the disc of ``radius_m`` on at least one side."""
    for side in (1.0, -1.0):
        t = np.arange(radius_m, radius_m + need_m + 1e-9, 0.5 * grid.resolution_m)
        pts = xy + side * t[:, None] * normal
        if np.all(grid.is_free(pts)):
            return True
    return False


def _pallets(p: MapParams, grid: OccupancyGrid, route: np.ndarray, rng: np.random.Generator
             ) -> list[ObstacleSpec]:
    seg = np.diff(route, axis=0)  # (W, 2) legs of start -> ... -> goal
    length = np.hypot(*seg.T)
    out: list[ObstacleSpec] = []
    need = 2 * p.robot_radius_m + 0.2  # the robot's width and a margin to pass [m]
    for _ in range(int(p.n_pallets)):
        for _ in range(_TRIES):
            k = rng.choice(len(seg), p=length / length.sum())
            along = rng.uniform(0.0, length[k])
            d = seg[k] / length[k]
            normal = np.array([-d[1], d[0]]) * rng.choice([-1.0, 1.0])
            xy = route[k] + along * d + rng.uniform(*p.pallet_offset_m) * normal
            r = p.pallet_radius_m
            if float(grid.clearance_at(xy)) < r:
                continue
            if min(np.hypot(*(xy - route[0])), np.hypot(*(xy - route[-1]))) < r + p.keep_clear_m:
                continue
            if np.min(np.hypot(*(route - xy).T)) < r + p.keep_clear_m:
                continue  # not on a corner of the route
            apart = all(np.hypot(*(xy - np.array(o.xy))) >= o.radius_m + r + need
                        for o in out)
            if apart and _passable_beside(grid, xy, normal, r, need):
                out.append(ObstacleSpec(tuple(xy), r,
                                        t_appear_s=rng.uniform(0, p.pallet_appear_max_s)))
                break
        else:
            raise ValueError(f"{_PREFIX}: could not place a pallet beside the route with room "
                             "to pass (n_pallets, pallet_offset_m, keep_clear_m)")
    return out


# --- episodes ---------------------------------------------------------------------------------


def generate_map(params: MapParams, n_episodes: int,
                 rng: np.random.Generator | int | None = None) -> World:
    """``n_episodes`` episodes on the params' map; a seed gives the same batch bit for bit."""
    grid = map_grid(params)
    routes = station_routes(params, grid) if params.stations is not None else None
    return stack_worlds([_one(params, grid, routes, g) for g in episode_rngs(n_episodes, rng)])


def _one(p: MapParams, grid: OccupancyGrid, routes, rng: np.random.Generator) -> World:
    if routes is not None:
        names, waypoints = routes[rng.integers(len(routes))]
        start = np.array(p.stations[names[0]])
    else:
        start, waypoints = _random_route(p, grid, rng)
    route = np.concatenate([start[None], waypoints])  # (W + 1, 2)
    heading = math.atan2(*(waypoints[0] - start)[::-1])

    def clear_of_route(spec: ObstacleSpec) -> bool:
        """At t = 0 the mover is ``keep_clear_m`` from every point of the route."""
        xy = _position_at(spec, 0.0)
        return bool(np.min(np.hypot(*(route - xy).T)) >= spec.radius_m + p.keep_clear_m)

    obstacles: list[ObstacleSpec] = []
    movers = [("people", p.n_people, p.person_radius_m,
               lambda: rng.uniform(p.person_speed_min_mps, p.person_speed_max_mps),
               p.person_radius_m + 0.1, p.person_radius_m + 0.05, p.person_walk_min_m),
              ("forklifts", p.n_forklifts, p.forklift_radius_m, lambda: p.forklift_speed_mps,
               p.forklift_aisle_clearance_m,
               max(p.forklift_radius_m + 0.1, p.forklift_aisle_clearance_m - 0.5), 6.0)]
    for i, (kind, count, radius, speed, end_clear, path_clear, min_len) in enumerate(movers):
        if not count:
            continue
        lane = p.forklift_lane_gap_m if kind == "forklifts" else None
        pool = _walk_pool(grid, p.walk_pool, end_clear, path_clear, min_len, seed=i,
                          lane_gap_m=lane)
        if not pool:
            raise ValueError(f"{_PREFIX}: no walk for the {kind} on this map "
                             f"({end_clear:.2f} m clearance, {min_len} m long)")
        for _ in range(int(count)):
            for _ in range(_TRIES):
                spec = _patrol(pool[rng.integers(len(pool))], radius, speed(), rng)
                if clear_of_route(spec):
                    obstacles.append(spec)
                    break
            else:
                raise ValueError(f"{_PREFIX}: could not place the {kind} clear of the route's "
                                 "points (keep_clear_m)")
    obstacles += _pallets(p, grid, route, rng)
    one = episode(np.zeros((0, 4)), obstacles, (*start, heading), waypoints,
                  (-1.0, -1.0, 1.0, 1.0))
    walls = cached_segments(grid)  # the map's cell edges (fuzzynav.sim.gridcast)
    world = replace(one, walls=walls[None], wall_valid=np.ones((1, len(walls)), bool),
                    grid=grid)
    validate_episode(world, p.robot_radius_m)
    _check_route(grid, route, p.route_clearance_m)
    return world


def _check_route(grid: OccupancyGrid, route: np.ndarray, clear_m: float) -> None:
    ok = line_of_sight(grid, route[:-1], route[1:], clear_m)
    if not ok.all():
        raise ValueError(f"{_PREFIX}: a leg of the route passes closer than {clear_m:.2f} m to "
                         "the map's obstacles")

