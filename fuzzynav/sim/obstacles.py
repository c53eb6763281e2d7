"""Obstacle motion: where each scripted obstacle is at time t, as a closed-form function of time.

Closed form (rather than integrating a velocity each step) keeps motion exact at any control
period and makes a rollout's obstacle positions independent of how the time axis is sampled.
Reactive pedestrians (``KIND_SOCIAL``) are the exception: their walk depends on the robot, and
:func:`advance_obstacles` integrates it one control period at a time (``fuzzynav.sim.social``);
``obstacle_state`` gives them the walk they would make alone, their position at t = 0.

Stop and go: where ``pause_s > 0`` the clock of the walk stops for ``pause_s`` after every
``go_s`` of walking, ``walked(e) = n go + min(e - n (go + pause), go)`` with
``n = floor(e / (go + pause))`` for ``e`` seconds since the obstacle appeared.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from fuzzynav.sim.backend import resolve_backend
from fuzzynav.sim.social import SocialForceParams, social_forces, social_step
from fuzzynav.sim.world import KIND_CONSTANT_VELOCITY, KIND_PATROL, KIND_SOCIAL, Obstacles

__all__ = ["ObstacleState", "advance_obstacles", "obstacle_state", "walked_time"]


@dataclass(frozen=True)
class ObstacleState:
    """The true obstacles at one instant."""

    t_s: float  # time [s]
    centre_xy: np.ndarray  # (B, K, 2) [m]
    velocity_xy: np.ndarray  # (B, K, 2) [m/s]
    radius_m: np.ndarray  # (B, K) [m]
    active: np.ndarray  # (B, K) bool: valid and already appeared
    goal_index: np.ndarray | None = None  # (B, K) int: a reactive pedestrian's current goal,
    # a point of its patrol polyline; None until the first step that moves one


def obstacle_state(obstacles: Obstacles, t_s: float, backend: str | None = None) -> ObstacleState:
    """Positions, velocities and visibility of every obstacle at time ``t_s``.

    ``backend``: ``"numpy"`` (the reference), ``"numba"`` (the same formulas compiled) or None
    for automatic (``fuzzynav.sim.backend``).
    """
    return OBSTACLE_STATE[resolve_backend(backend)](obstacles, t_s)


def _obstacle_state_numba(obstacles: Obstacles, t_s: float) -> ObstacleState:
    from fuzzynav.sim import _numba

    centre, velocity, active = _numba.obstacle_state(obstacles, t_s, KIND_CONSTANT_VELOCITY,
                                                     KIND_PATROL, KIND_SOCIAL)
    return ObstacleState(t_s=float(t_s), centre_xy=centre, velocity_xy=velocity,
                         radius_m=obstacles.radius_m, active=active)


def _obstacle_state_numpy(obstacles: Obstacles, t_s: float) -> ObstacleState:
    elapsed = np.maximum(t_s - obstacles.t_appear_s, 0.0)  # (B, K) [s]
    walked, walking = walked_time(elapsed, obstacles.go_s, obstacles.pause_s)
    active = obstacles.valid & (t_s >= obstacles.t_appear_s)
    moving = obstacles.kind == KIND_CONSTANT_VELOCITY  # (B, K)
    centre = obstacles.start_xy + np.where(moving[..., None],
                                           obstacles.velocity_xy * walked[..., None], 0.0)
    velocity = np.where(moving[..., None], obstacles.velocity_xy, 0.0)
    patrol = (obstacles.kind == KIND_PATROL) | (obstacles.kind == KIND_SOCIAL)
    if patrol.any():
        p_xy, p_vel, _ = _patrol(obstacles, walked)
        centre = np.where(patrol[..., None], p_xy, centre)
        velocity = np.where(patrol[..., None], p_vel, velocity)
    # Before it appears an obstacle is at rest at its start (it is inactive anyway).
    velocity = np.where(((elapsed > 0) & walking)[..., None], velocity, 0.0)
    return ObstacleState(t_s=float(t_s), centre_xy=centre, velocity_xy=velocity,
                         radius_m=obstacles.radius_m, active=active)


# backend -> :func:`obstacle_state` of that backend (``fuzzynav.sim.kernels``)
OBSTACLE_STATE = {"numpy": _obstacle_state_numpy, "numba": _obstacle_state_numba}


def walked_time(elapsed_s: np.ndarray, go_s: np.ndarray,
                pause_s: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(walking time [s], walking now) after ``elapsed_s`` of stop and go (module docstring);
    the walking time is ``elapsed_s`` itself where ``pause_s`` is 0."""
    stops = pause_s > 0
    cycle = np.where(stops, go_s + pause_s, 1.0)  # [s]
    n = np.floor(elapsed_s / cycle)
    into = elapsed_s - n * cycle  # [s] into the current cycle
    walked = np.where(stops, n * go_s + np.minimum(into, go_s), elapsed_s)
    return walked, ~stops | (into < go_s)


def _patrol(obstacles: Obstacles,
            elapsed_s: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Position, velocity and segment index along each closed patrol polyline after
    ``elapsed_s`` of walking."""
    pts = obstacles.patrol_xy  # (B, K, P, 2)
    n = np.maximum(obstacles.n_patrol, 1)  # (B, K)
    n_pts = pts.shape[2]
    idx = np.arange(n_pts)  # (P,)
    nxt = (idx[None, None, :] + 1) % n[..., None]  # (B, K, P) next point on the closed loop
    nxt_xy = np.take_along_axis(pts, nxt[..., None], axis=2)  # (B, K, P, 2)
    seg = nxt_xy - pts  # (B, K, P, 2)
    in_use = idx[None, None, :] < n[..., None]  # (B, K, P)
    length = np.where(in_use, np.sqrt(seg[..., 0] ** 2 + seg[..., 1] ** 2), 0.0)  # (B, K, P) [m]
    end = np.cumsum(length, axis=2)  # (B, K, P) arc length at each segment's end [m]
    perimeter = end[..., -1]  # (B, K) [m]
    safe_perimeter = np.where(perimeter > 0, perimeter, 1.0)
    s = np.where(perimeter > 0, np.mod(obstacles.speed_mps * elapsed_s, safe_perimeter), 0.0)
    j = np.minimum(np.sum(end <= s[..., None], axis=2), n - 1)  # (B, K) current segment
    start = np.take_along_axis(end - length, j[..., None], axis=2)[..., 0]  # (B, K)
    seg_len = np.take_along_axis(length, j[..., None], axis=2)[..., 0]  # (B, K)
    p0 = np.take_along_axis(pts, j[..., None, None], axis=2)[:, :, 0]  # (B, K, 2)
    d = np.take_along_axis(seg, j[..., None, None], axis=2)[:, :, 0]  # (B, K, 2)
    safe_len = np.where(seg_len > 0, seg_len, 1.0)
    frac = np.where(seg_len > 0, (s - start) / safe_len, 0.0)
    xy = p0 + d * frac[..., None]
    velocity = d / safe_len[..., None] * np.where(seg_len > 0, obstacles.speed_mps, 0.0)[..., None]
    return xy, velocity, j


def _goal_index(obstacles: Obstacles, t_s: float) -> np.ndarray:
    """(B, K) the patrol point each walker heads for at ``t_s`` in closed form."""
    elapsed = np.maximum(t_s - obstacles.t_appear_s, 0.0)
    walked, _ = walked_time(elapsed, obstacles.go_s, obstacles.pause_s)
    _, _, j = _patrol(obstacles, walked)
    return (j + 1) % np.maximum(obstacles.n_patrol, 1)


def advance_obstacles(obstacles: Obstacles, walls: np.ndarray, wall_valid: np.ndarray,
                      state: ObstacleState, t_next_s: float, dt_s: float, robot_xy: np.ndarray,
                      robot_velocity_xy: np.ndarray, social: SocialForceParams,
                      backend: str | None = None) -> ObstacleState:
    """The obstacles at ``t_next_s``, one period ``dt_s`` after ``state``.

    Scripted obstacles are where ``obstacle_state`` puts them. A reactive pedestrian that was
    out at ``state.t_s`` takes one Social Force step (``fuzzynav.sim.social``) among the walls
    (B, S, 2, 2), every other obstacle that is out and the robot, at ``robot_xy`` (B, 2) with
    ``robot_velocity_xy`` (B, 2) [m/s]; one not out yet keeps its closed form (its start), so it
    appears where its walk begins.
    """
    name = resolve_backend(backend)
    return ADVANCE[name](obstacles, walls, wall_valid, state, t_next_s, dt_s, robot_xy,
                         robot_velocity_xy, social)


def _advance_with(backend: str) -> Callable[..., ObstacleState]:
    """:func:`advance_obstacles` of one resolved backend (``ADVANCE``)."""
    state_at = OBSTACLE_STATE[backend]

    def advance(obstacles: Obstacles, walls: np.ndarray, wall_valid: np.ndarray,
                state: ObstacleState, t_next_s: float, dt_s: float, robot_xy: np.ndarray,
                robot_velocity_xy: np.ndarray, social: SocialForceParams) -> ObstacleState:
        return _advance(state_at, backend, obstacles, walls, wall_valid, state, t_next_s, dt_s,
                        robot_xy, robot_velocity_xy, social)

    return advance


def _advance(state_at: Callable[[Obstacles, float], ObstacleState], backend: str,
             obstacles: Obstacles, walls: np.ndarray, wall_valid: np.ndarray,
             state: ObstacleState, t_next_s: float, dt_s: float, robot_xy: np.ndarray,
             robot_velocity_xy: np.ndarray, social: SocialForceParams) -> ObstacleState:
    t_next = t_next_s
    nxt = state_at(obstacles, t_next)
    reactive = obstacles.valid & (obstacles.kind == KIND_SOCIAL)
    if not reactive.any():
        return nxt
    walking = reactive & state.active  # (B, K)
    index = state.goal_index if state.goal_index is not None else \
        _goal_index(obstacles, state.t_s)
    n = np.maximum(obstacles.n_patrol, 1)
    rows, slots = np.indices(index.shape)

    def goal_of(i: np.ndarray) -> np.ndarray:
        return obstacles.patrol_xy[rows, slots, i]  # (B, K, 2)

    goal = goal_of(index)
    reached = walking & (np.hypot(*np.moveaxis(goal - state.centre_xy, -1, 0))
                         < social.goal_switch_m)
    index = np.where(reached, (index + 1) % n, index)
    goal = goal_of(index)
    pos = np.concatenate([state.centre_xy, robot_xy[:, None]], axis=1)  # (B, A, 2)
    vel = np.concatenate([state.velocity_xy, robot_velocity_xy[:, None]], axis=1)
    agent = np.concatenate([state.active, np.ones((index.shape[0], 1), bool)], axis=1)
    force = social_forces(social, pos, vel, agent, walking, goal, obstacles.speed_mps,
                          obstacles.radius_m, obstacles.group, walls, wall_valid, backend)
    moved, velocity = social_step(social, state.centre_xy, state.velocity_xy, force, goal,
                                  obstacles.speed_mps, dt_s)
    appearing = reactive & ~walking & nxt.active
    fresh = _goal_index(obstacles, t_next) if appearing.any() else index
    return ObstacleState(
        t_s=float(t_next),
        centre_xy=np.where(walking[..., None], moved, nxt.centre_xy),
        velocity_xy=np.where(walking[..., None], velocity, nxt.velocity_xy),
        radius_m=nxt.radius_m, active=nxt.active,
        goal_index=np.where(walking, index, fresh))


# backend -> :func:`advance_obstacles` of that backend (``fuzzynav.sim.kernels``)
ADVANCE = {name: _advance_with(name) for name in OBSTACLE_STATE}
