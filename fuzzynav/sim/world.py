"""The simulated world of a batch of episodes: walls, circular obstacles and the robot's route.

Everything is an array with the episode axis first; variable counts are padded and masked, so
episodes of different sizes share one batch. Obstacles are circles whose motion is a closed-form
function of time (``fuzzynav.sim.obstacles``), so the world itself never changes during a rollout.

Obstacle kinds (``Obstacles.kind``):

- ``KIND_STATIC``: stays at ``start_xy``.
- ``KIND_CONSTANT_VELOCITY``: ``start_xy + velocity_xy * (t - t_appear)`` once it has appeared.
- ``KIND_PATROL``: walks the closed polyline ``patrol_xy[:n_patrol]`` at ``speed_mps``, starting
  at its first point when it appears (append the reversed points for a back-and-forth walk).
- ``KIND_SOCIAL``: a reactive pedestrian of the Social Force Model (``fuzzynav.sim.social``): it
  heads for the points of ``patrol_xy[:n_patrol]`` in turn at the desired speed ``speed_mps`` and
  gives way to the robot, the other movers and the walls. Its motion depends on the robot, so it
  is integrated step by step in the rollout; ``obstacle_state`` gives the walk it would make
  alone (that of ``KIND_PATROL``), which is where it is at t = 0.

Constant-velocity and patrol walkers may stop and go: with ``pause_s > 0`` they walk for
``go_s``, stand for ``pause_s``, and so on (the walk is the same, with the clock stopped).
``group`` ties reactive pedestrians that walk together (the group forces of the extended model);
-1 for none.

Any kind can appear suddenly: before ``t_appear_s`` an obstacle is invisible to the lidar and
does not collide. Shape letters: B episodes, S wall segments, K obstacles, P patrol points,
W waypoints.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, fields, replace
from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:
    from fuzzynav.sim.planning import OccupancyGrid

__all__ = [
    "KIND_CONSTANT_VELOCITY",
    "KIND_PATROL",
    "KIND_SOCIAL",
    "KIND_STATIC",
    "Obstacles",
    "World",
    "rectangles_to_segments",
    "stack_worlds",
    "take_episodes",
    "tile_world",
]

KIND_STATIC = 0
KIND_CONSTANT_VELOCITY = 1
KIND_PATROL = 2
KIND_SOCIAL = 3


@dataclass(frozen=True)
class Obstacles:
    """K circular obstacle slots per episode; padding slots have ``valid`` False."""

    start_xy: np.ndarray  # (B, K, 2) position at appearance [m]
    radius_m: np.ndarray  # (B, K) disc radius [m]
    kind: np.ndarray  # (B, K) int8, one of KIND_*
    velocity_xy: np.ndarray  # (B, K, 2) velocity of KIND_CONSTANT_VELOCITY [m/s]
    t_appear_s: np.ndarray  # (B, K) time it appears; 0 means present from the start [s]
    patrol_xy: np.ndarray  # (B, K, P, 2) closed patrol polyline of KIND_PATROL [m]
    n_patrol: np.ndarray  # (B, K) int, patrol points in use (>= 2 for KIND_PATROL)
    speed_mps: np.ndarray  # (B, K) walking speed of KIND_PATROL, desired one of KIND_SOCIAL [m/s]
    valid: np.ndarray  # (B, K) bool
    go_s: np.ndarray  # (B, K) walking time between pauses [s] (used where pause_s > 0)
    pause_s: np.ndarray  # (B, K) standing time between walks [s]; 0: never stops
    group: np.ndarray  # (B, K) int, reactive pedestrians with the same id walk together; -1 none

    @staticmethod
    def empty(batch: int, slots: int = 0, patrol_points: int = 1) -> Obstacles:
        """No obstacle in any of ``slots`` slots."""
        return Obstacles(
            start_xy=np.zeros((batch, slots, 2)),
            radius_m=np.zeros((batch, slots)),
            kind=np.zeros((batch, slots), dtype=np.int8),
            velocity_xy=np.zeros((batch, slots, 2)),
            t_appear_s=np.zeros((batch, slots)),
            patrol_xy=np.zeros((batch, slots, patrol_points, 2)),
            n_patrol=np.zeros((batch, slots), dtype=np.int64),
            speed_mps=np.zeros((batch, slots)),
            valid=np.zeros((batch, slots), dtype=bool),
            go_s=np.zeros((batch, slots)),
            pause_s=np.zeros((batch, slots)),
            group=np.full((batch, slots), -1, dtype=np.int64),
        )


@dataclass(frozen=True)
class World:
    """A batch of episodes: static walls, obstacles, and the start pose and route of the robot."""

    walls: np.ndarray  # (B, S, 2, 2) segment endpoints [[x0, y0], [x1, y1]] [m]
    wall_valid: np.ndarray  # (B, S) bool
    obstacles: Obstacles
    start_pose: np.ndarray  # (B, 3) x [m], y [m], theta [rad]
    waypoints: np.ndarray  # (B, W, 2) route; waypoint n_waypoints - 1 is the goal [m]
    n_waypoints: np.ndarray  # (B,) int >= 1
    # The floor map the walls were taken from, shared by the batch (the walls hold its cell
    # edges, fuzzynav.sim.gridcast.grid_segments); for pictures and planners. None: no map.
    grid: OccupancyGrid | None = None

    @property
    def batch(self) -> int:
        return int(self.start_pose.shape[0])

    @property
    def goal_xy(self) -> np.ndarray:
        """(B, 2) the last waypoint of each route [m]."""
        return self.waypoints[np.arange(self.batch), self.n_waypoints - 1]


def rectangles_to_segments(rects: np.ndarray) -> np.ndarray:
    """Axis-aligned rectangles (N, 4) as ``[x_min, y_min, x_max, y_max]`` -> (4N, 2, 2) segments."""
    rects = np.asarray(rects, dtype=float).reshape(-1, 4)
    x0, y0, x1, y1 = rects.T
    corners = [(x0, y0), (x1, y0), (x1, y1), (x0, y1)]
    segs = []
    for i in range(4):
        (ax, ay), (bx, by) = corners[i], corners[(i + 1) % 4]
        segs.append(np.stack([np.stack([ax, ay], -1), np.stack([bx, by], -1)], -2))  # (N, 2, 2)
    return np.stack(segs, axis=1).reshape(-1, 2, 2)


def _pad(a: np.ndarray, axis: int, size: int, value: float = 0) -> np.ndarray:
    widths = [(0, 0)] * a.ndim
    widths[axis] = (0, size - a.shape[axis])
    return np.pad(a, widths, constant_values=value)


def stack_worlds(worlds: Sequence[World]) -> World:
    """Concatenate batches along the episode axis, padding S, K, P and W with masked entries."""
    if not worlds:
        raise ValueError("stack_worlds needs at least one world")
    s = max(w.walls.shape[1] for w in worlds)
    k = max(w.obstacles.valid.shape[1] for w in worlds)
    p = max(w.obstacles.patrol_xy.shape[2] for w in worlds)
    n_w = max(w.waypoints.shape[1] for w in worlds)
    grids = {id(w.grid): w.grid for w in worlds}
    obstacle_fields = {}
    for f in fields(Obstacles):
        parts = []
        for w in worlds:
            a = _pad(getattr(w.obstacles, f.name), 1, k, -1 if f.name == "group" else 0)
            if f.name == "patrol_xy":
                a = _pad(a, 2, p)
            parts.append(a)
        obstacle_fields[f.name] = np.concatenate(parts)
    return World(
        walls=np.concatenate([_pad(w.walls, 1, s) for w in worlds]),
        wall_valid=np.concatenate([_pad(w.wall_valid, 1, s) for w in worlds]),
        obstacles=Obstacles(**obstacle_fields),
        start_pose=np.concatenate([w.start_pose for w in worlds]),
        waypoints=np.concatenate([_pad_route(w, n_w) for w in worlds]),
        n_waypoints=np.concatenate([w.n_waypoints for w in worlds]),
        grid=worlds[0].grid if len(grids) == 1 else None,  # one map for all, or none
    )


def _pad_route(world: World, size: int) -> np.ndarray:
    # Pad with the goal itself so that a padded entry is never a spurious target.
    extra = size - world.waypoints.shape[1]
    if extra == 0:
        return world.waypoints
    goal = world.goal_xy[:, None, :]  # (B, 1, 2)
    return np.concatenate([world.waypoints, np.repeat(goal, extra, axis=1)], axis=1)


def take_episodes(world: World, index: np.ndarray | Sequence[int] | slice) -> World:
    """The episodes ``index`` of a batch (fancy or slice indexing on the episode axis)."""
    obstacles = Obstacles(**{f.name: getattr(world.obstacles, f.name)[index]
                             for f in fields(Obstacles)})
    return replace(
        world,
        walls=world.walls[index],
        wall_valid=world.wall_valid[index],
        obstacles=obstacles,
        start_pose=world.start_pose[index],
        waypoints=world.waypoints[index],
        n_waypoints=world.n_waypoints[index],
    )


def tile_world(world: World, repeats: int) -> World:
    """``repeats`` copies of the batch, copy index outer: episode ``r * B + b`` is ``b``.

    This is the population x scenarios layout: candidate ``r`` runs every scenario ``b``.
    """
    return take_episodes(world, np.tile(np.arange(world.batch), repeats))
