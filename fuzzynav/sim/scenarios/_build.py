"""Building one episode from plain geometry, and refusing impossible ones."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from fuzzynav.sim.obstacles import obstacle_state
from fuzzynav.sim.world import (
    KIND_CONSTANT_VELOCITY,
    KIND_PATROL,
    KIND_SOCIAL,
    KIND_STATIC,
    Obstacles,
    World,
    rectangles_to_segments,
)

__all__ = ["ObstacleSpec", "episode", "episode_rngs", "segment_distances", "validate_episode"]


@dataclass(frozen=True)
class ObstacleSpec:
    """One circular obstacle of one episode."""

    xy: tuple[float, float]  # start position [m] (the first patrol point for patrols)
    radius_m: float  # [m]
    kind: int = KIND_STATIC  # KIND_*
    t_appear_s: float = 0.0  # [s]; negative: it was already walking for that long at t = 0
    velocity_xy: tuple[float, float] = (0.0, 0.0)  # KIND_CONSTANT_VELOCITY [m/s]
    patrol_xy: tuple[tuple[float, float], ...] = ()  # KIND_PATROL closed polyline [m]
    speed_mps: float = 0.0  # KIND_PATROL, desired speed of KIND_SOCIAL [m/s]
    go_s: float = 0.0  # stop and go: walks this long [s] ...
    pause_s: float = 0.0  # ... then stands this long [s]; 0: never stops
    group: int = -1  # KIND_SOCIAL pedestrians with the same id walk together; -1: alone

    @property
    def speed_max_mps(self) -> float:
        if self.kind == KIND_CONSTANT_VELOCITY:
            return float(np.hypot(*self.velocity_xy))
        return self.speed_mps if self.kind in (KIND_PATROL, KIND_SOCIAL) else 0.0


def episode(rects: np.ndarray, obstacles: Sequence[ObstacleSpec], start_pose: Sequence[float],
            waypoints: Sequence[Sequence[float]], boundary: Sequence[float]) -> World:
    """A World of one episode (B = 1).

    Args:
        rects: (N, 4) racks and shelves as ``[x_min, y_min, x_max, y_max]`` [m].
        obstacles: the circular obstacles.
        start_pose: x [m], y [m], theta [rad].
        waypoints: (W, 2) route, the last one is the goal [m].
        boundary: ``[x_min, y_min, x_max, y_max]`` of the outer walls [m].
    """
    segs = rectangles_to_segments(np.vstack([np.asarray(boundary, float).reshape(1, 4),
                                             np.asarray(rects, float).reshape(-1, 4)]))
    k = len(obstacles)
    p = max([len(o.patrol_xy) for o in obstacles] + [1])
    patrol = np.zeros((1, k, p, 2))
    for i, o in enumerate(obstacles):
        if o.patrol_xy:
            patrol[0, i, : len(o.patrol_xy)] = o.patrol_xy
    obs = Obstacles(
        start_xy=np.array([[o.xy for o in obstacles]], float).reshape(1, k, 2),
        radius_m=np.array([[o.radius_m for o in obstacles]], float).reshape(1, k),
        kind=np.array([[o.kind for o in obstacles]], np.int8).reshape(1, k),
        velocity_xy=np.array([[o.velocity_xy for o in obstacles]], float).reshape(1, k, 2),
        t_appear_s=np.array([[o.t_appear_s for o in obstacles]], float).reshape(1, k),
        patrol_xy=patrol,
        n_patrol=np.array([[len(o.patrol_xy) for o in obstacles]], np.int64).reshape(1, k),
        speed_mps=np.array([[o.speed_mps for o in obstacles]], float).reshape(1, k),
        valid=np.ones((1, k), bool),
        go_s=np.array([[o.go_s for o in obstacles]], float).reshape(1, k),
        pause_s=np.array([[o.pause_s for o in obstacles]], float).reshape(1, k),
        group=np.array([[o.group for o in obstacles]], np.int64).reshape(1, k),
    )
    wps = np.asarray(waypoints, float).reshape(1, -1, 2)
    return World(walls=segs[None], wall_valid=np.ones((1, segs.shape[0]), bool), obstacles=obs,
                 start_pose=np.asarray(start_pose, float).reshape(1, 3), waypoints=wps,
                 n_waypoints=np.array([wps.shape[1]]))


def validate_episode(world: World, robot_radius_m: float, margin_m: float = 0.1) -> None:
    """Raise ValueError if an episode of ``world`` cannot be driven at all.

    Refused: a start, waypoint or goal outside the outer walls (the bounding box of all walls),
    inside a closed shape (an odd number of walls crossed on the way out to infinity is free
    space: inside the room, outside every rack), or closer than ``robot_radius_m + margin_m``
    to a wall; an obstacle on the start pose at t = 0; a static obstacle on a waypoint or the
    goal.
    """
    need = robot_radius_m + margin_m
    rows = np.arange(world.batch)
    for b in rows:
        walls = world.walls[b][world.wall_valid[b]].reshape(-1, 2)
        n_w = int(world.n_waypoints[b])
        points = {"start": world.start_pose[b, :2]}
        for i in range(n_w):
            points["goal" if i == n_w - 1 else f"waypoint {i}"] = world.waypoints[b, i]
        if walls.size:
            lo, hi = walls.min(axis=0), walls.max(axis=0)
            for name, xy in points.items():
                if np.any(xy < lo) or np.any(xy > hi):
                    raise ValueError(f"episode {b}: the {name} {tuple(xy)} is outside the walls")
        single = World(walls=world.walls[b:b + 1], wall_valid=world.wall_valid[b:b + 1],
                       obstacles=_row(world.obstacles, b), start_pose=world.start_pose[b:b + 1],
                       waypoints=world.waypoints[b:b + 1], n_waypoints=world.n_waypoints[b:b + 1])
        for name, xy in points.items():
            if walls.size and _crossings(single, xy) % 2 == 0:
                raise ValueError(f"episode {b}: the {name} {tuple(xy)} is inside a rack or a "
                                 "shelf, or outside the walls")
            gap = _wall_gap(single, xy)
            if gap < need:
                raise ValueError(f"episode {b}: the {name} {tuple(xy)} is {gap:.2f} m from a "
                                 f"wall, needs {need:.2f} m")
        at0 = obstacle_state(single.obstacles, 0.0)
        o = single.obstacles
        for k in np.flatnonzero(o.valid[0]):
            r = o.radius_m[0, k] + need
            if at0.active[0, k] and np.hypot(*(at0.centre_xy[0, k] - points["start"])) < r:
                raise ValueError(f"episode {b}: obstacle {k} is on the start")
            if o.kind[0, k] == KIND_STATIC:
                for name, xy in points.items():
                    if name != "start" and np.hypot(*(o.start_xy[0, k] - xy)) < r:
                        raise ValueError(f"episode {b}: static obstacle {k} is on the {name}")


def _row(o: Obstacles, b: int) -> Obstacles:
    return Obstacles(**{name: getattr(o, name)[b:b + 1] for name in o.__dataclass_fields__})


def _crossings(world: World, xy: np.ndarray) -> int:
    """How many wall segments a ray from ``xy`` crosses (slightly tilted off +x so that it
    misses the corners of axis-aligned shapes)."""
    d = np.array([1.0, 1e-6 * np.pi])
    a = world.walls[0, :, 0] - xy
    e = world.walls[0, :, 1] - world.walls[0, :, 0]
    den = d[0] * e[:, 1] - d[1] * e[:, 0]
    with np.errstate(divide="ignore", invalid="ignore"):
        t = (a[:, 0] * e[:, 1] - a[:, 1] * e[:, 0]) / den
        u = (a[:, 0] * d[1] - a[:, 1] * d[0]) / den
    hit = (den != 0) & (t > 0) & (u >= 0) & (u < 1) & world.wall_valid[0]
    return int(hit.sum())


def segment_distances(walls: np.ndarray, xy: np.ndarray) -> np.ndarray:
    """(S,) distances [m] from the point ``xy`` to each wall segment (S, 2, 2)."""
    a = walls[:, 0]
    e = walls[:, 1] - a
    rel = xy[None, :] - a
    u = np.clip(np.sum(rel * e, axis=1) / np.maximum(np.sum(e * e, axis=1), 1e-300), 0.0, 1.0)
    return np.hypot(*(rel - u[:, None] * e).T)


def _wall_gap(world: World, xy: np.ndarray) -> float:
    d = segment_distances(world.walls[0], xy)
    return float(np.min(np.where(world.wall_valid[0], d, np.inf), initial=np.inf))


def episode_rngs(n_episodes: int, rng: np.random.Generator | int | None) -> list:
    """One independent Generator per episode; episode i does not depend on ``n_episodes``."""
    if n_episodes < 1:
        raise ValueError("n_episodes must be >= 1")
    if isinstance(rng, np.random.Generator):
        return rng.spawn(n_episodes)
    return [np.random.default_rng(s) for s in np.random.SeedSequence(rng).spawn(n_episodes)]
