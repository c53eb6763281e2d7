"""Open floors: an open hall with a few pillars, and a clutter field of boxes and cylinders.

Both are a rectangular room of ``room_length_m`` x ``room_width_m``. The robot starts near the
left wall and drives to a goal near the right wall, straight or through one waypoint drawn in
the room. Pillars (hall) and boxes (clutter, square solids of ``clutter_box_m``) are walls kept
off the route's line by the robot's radius and ``route_clear_m``, so the route stays a line
through free space; the clutter's cylinders (static circles of ``cylinder_radius_m``, 0.05 to
0.8 m) may stand on the route, each leaving the robot room to pass it (a gap of the robot's
diameter + 0.2 m to every wall and every other cylinder). People walk lanes across the room
between random points that see each other.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from fuzzynav.sim.scenarios._build import ObstacleSpec, episode_rngs
from fuzzynav.sim.scenarios._family import FamilyParams, populate
from fuzzynav.sim.scenarios._movers import Lane, check_range, draw, draw_int
from fuzzynav.sim.world import World, rectangles_to_segments, stack_worlds

__all__ = ["ClutterParams", "HallParams", "generate_clutter", "generate_hall"]


@dataclass(frozen=True)
class HallParams(FamilyParams):
    """An open hall (module docstring); ranges are drawn per scenario."""

    room_length_m: tuple[float, float] = (10.0, 20.0)  # along the drive [m]
    room_width_m: tuple[float, float] = (6.0, 14.0)  # [m]
    n_pillars: tuple[int, int] = (0, 6)  # square pillars
    pillar_size_m: tuple[float, float] = (0.3, 0.8)  # [m]
    route_clear_m: float = 0.3  # solids keep this far beyond the robot from the route [m]
    n_lanes: int = 6  # lanes people may walk, drawn across the room

    def __post_init__(self) -> None:
        self._check_room("scenarios.hall")
        check_range(self.n_pillars, "scenarios.hall.n_pillars", integer=True)
        check_range(self.pillar_size_m, "scenarios.hall.pillar_size_m", lo=0.05)

    def _check_room(self, prefix: str) -> None:
        self._check_common(prefix)
        check_range(self.room_length_m, f"{prefix}.room_length_m", lo=6.0)
        check_range(self.room_width_m, f"{prefix}.room_width_m", lo=3.0)
        if not (self.route_clear_m >= 0 and self.n_lanes >= 1):
            raise ValueError(f"{prefix}: route_clear_m must be >= 0 and n_lanes >= 1")


@dataclass(frozen=True)
class ClutterParams(HallParams):
    """A clutter field: a hall without pillars, with boxes and cylinders standing about."""

    n_pillars: tuple[int, int] = (0, 0)  # [-] none: the clutter is the obstacle here
    n_clutter_boxes: tuple[int, int] = (2, 10)  # square solids
    clutter_box_m: tuple[float, float] = (0.3, 1.2)  # side of a clutter box [m]
    n_cylinders: tuple[int, int] = (3, 12)  # static circles
    cylinder_radius_m: tuple[float, float] = (0.05, 0.8)  # [m]

    def __post_init__(self) -> None:
        prefix = "scenarios.clutter"
        self._check_room(prefix)
        for name in ("n_pillars", "n_clutter_boxes", "n_cylinders"):
            check_range(getattr(self, name), f"{prefix}.{name}", integer=True)
        check_range(self.clutter_box_m, f"{prefix}.clutter_box_m", lo=0.05)
        check_range(self.cylinder_radius_m, f"{prefix}.cylinder_radius_m", lo=0.01)
        check_range(self.pillar_size_m, f"{prefix}.pillar_size_m", lo=0.05)


def generate_hall(params: HallParams, n_episodes: int,
                  rng: np.random.Generator | int | None = None) -> World:
    """``n_episodes`` open halls; a seed gives the same batch bit for bit."""
    return stack_worlds([_one(params, g, clutter=False) for g in episode_rngs(n_episodes, rng)])


def generate_clutter(params: ClutterParams, n_episodes: int,
                     rng: np.random.Generator | int | None = None) -> World:
    """``n_episodes`` clutter fields; a seed gives the same batch bit for bit."""
    return stack_worlds([_one(params, g, clutter=True) for g in episode_rngs(n_episodes, rng)])


def _line_gap(path: np.ndarray, xy: np.ndarray) -> float:
    """Least distance from ``xy`` to the polyline ``path`` (N, 2) [m]."""
    a, b = path[:-1], path[1:]
    e = b - a
    u = np.clip(np.sum((xy - a) * e, axis=1) / np.maximum(np.sum(e * e, axis=1), 1e-12), 0, 1)
    return float(np.min(np.hypot(*(xy - a - u[:, None] * e).T)))


def _one(p: HallParams, rng: np.random.Generator, clutter: bool) -> World:
    length, width = draw(rng, p.room_length_m), draw(rng, p.room_width_m)
    room = (0.0, 0.0, length, width)
    edge = p.robot_radius_m + 0.6
    start = (edge, rng.uniform(edge, width - edge), 0.0)
    goal = (length - edge, rng.uniform(edge, width - edge))
    route = [goal]
    if rng.random() < 0.5:
        route.insert(0, (rng.uniform(0.35, 0.65) * length, rng.uniform(edge, width - edge)))
    route = np.array(route)
    path = np.vstack([np.array(start[:2])[None], route])
    start_heading = np.arctan2(*(path[1] - path[0])[::-1])
    start = (start[0], start[1], float(start_heading))
    solids: list[list[float]] = []
    keep = p.robot_radius_m + p.route_clear_m

    def add_squares(count: int, size: tuple[float, float]) -> None:
        for _ in range(count):
            for _ in range(50):
                s = draw(rng, size)
                xy = np.array([rng.uniform(s, length - s), rng.uniform(s, width - s)])
                if _line_gap(path, xy) >= keep + s * 0.7072 + 0.05:  # half-diagonal of the square
                    solids.append([xy[0] - s / 2, xy[1] - s / 2, xy[0] + s / 2, xy[1] + s / 2])
                    break

    add_squares(draw_int(rng, p.n_pillars), p.pillar_size_m)
    statics: list[ObstacleSpec] = []
    if clutter:
        add_squares(draw_int(rng, p.n_clutter_boxes), p.clutter_box_m)
        walls = rectangles_to_segments(np.vstack([np.array(room).reshape(1, 4),
                                                  np.array(solids).reshape(-1, 4)]))
        need = 2 * p.robot_radius_m + 0.2
        for _ in range(draw_int(rng, p.n_cylinders)):
            for _ in range(50):
                r = draw(rng, p.cylinder_radius_m)
                xy = np.array([rng.uniform(r, length - r), rng.uniform(r, width - r)])
                gap_wall = _line_gap_segments(walls, xy) - r
                apart = all(np.hypot(*(xy - np.array(o.xy))) - o.radius_m - r >= need
                            for o in statics)
                off_points = all(np.hypot(*(xy - q)) >= r + p.keep_clear_m for q in path)
                if gap_wall >= need and apart and off_points:
                    statics.append(ObstacleSpec(tuple(xy), r))
                    break
    walls = rectangles_to_segments(np.vstack([np.array(room).reshape(1, 4),
                                              np.array(solids).reshape(-1, 4)]))
    lanes = []
    margin = p.person_radius_m[1] + 0.1
    for _ in range(p.n_lanes):
        for _ in range(20):
            a, b = rng.uniform([margin, margin], [length - margin, width - margin], (2, 2))
            if np.hypot(*(b - a)) > 3.0 and _sees(walls, a, b, margin):
                lanes.append(Lane(tuple(a), tuple(b), 0.5))
                break
    fork = [Lane(lane.a, lane.b, p.forklift_width_m / 2) for lane in lanes
            if _sees(walls, np.array(lane.a), np.array(lane.b), p.forklift_width_m / 2 + 0.1)]
    return populate(rng, p, np.array(solids).reshape(-1, 4), room, start, route, lanes, fork,
                    box_side_m=1.0, statics=statics)


def _line_gap_segments(walls: np.ndarray, xy: np.ndarray) -> float:
    return float(_gaps(walls, np.asarray(xy, float).reshape(1, 2))[0])


def _gaps(walls: np.ndarray, xy: np.ndarray) -> np.ndarray:
    """(N,) least distance of each point (N, 2) to the segments (S, 2, 2) [m]."""
    a = walls[None, :, 0]  # (1, S, 2)
    e = walls[None, :, 1] - a
    rel = xy[:, None, :] - a  # (N, S, 2)
    u = np.clip(np.sum(rel * e, axis=2) / np.maximum(np.sum(e * e, axis=2), 1e-12), 0, 1)
    d = rel - u[..., None] * e
    return np.sqrt(np.min(np.sum(d * d, axis=2), axis=1))


def _sees(walls: np.ndarray, a: np.ndarray, b: np.ndarray, clear_m: float) -> bool:
    """The segment a-b stays ``clear_m`` from every wall (sampled every 0.1 m)."""
    n = max(int(np.hypot(*(b - a)) / 0.1), 1)
    t = np.linspace(0.0, 1.0, n + 1)[:, None]
    return bool(np.all(_gaps(walls, a + (b - a) * t) >= clear_m))
