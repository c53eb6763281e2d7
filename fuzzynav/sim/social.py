"""Reactive pedestrians: the extended Social Force Model, vectorised over episodes.

Helbing and Molnar (1995) move a pedestrian by the sum of a force towards its goal and repulsive
forces from other people and from walls; the extended model (Moussaid et al. 2009, 2010) shapes
the force between two people by their relative velocity and adds the forces that keep a group
together. This module computes exactly the forces of PyPI ``pysocialforce`` 1.1.2
(``pysocialforce.Simulator`` with its default config), which the tests hold it to, on a batch
of episodes at once:

- desired force ``(v0 e - v) / tau`` towards the current goal (``-v / tau`` within
  ``goal_threshold_m`` of it), v0 the pedestrian's desired speed (``Obstacles.speed_mps``);
- social force from every other agent (``SocialForce``): with ``d = r_a - r_b`` and the
  interaction vector ``t = lambda (v_b - v_a) + d / |d|``, ``B = gamma |t|`` and ``theta`` the
  angle from ``d`` to ``t`` (a plain difference of ``atan2`` values, unwrapped, as there),
  ``exp(-|d| / B - (n' B theta)^2) t^ - sign(theta) exp(-|d| / B - (n B theta)^2) n_left(t^)``;
- obstacle force from walls (``ObstacleForce``): the walls sampled as points,
  ``int(length * resolution)`` per segment (``np.linspace`` of its ends), and every point closer
  than ``threshold + radius`` pushes with ``exp(-(|p - q| - radius) / sigma)`` along ``p - q``;
- group forces among the members of a group (``GroupCoherenceForceAlt``, ``GroupRepulsiveForce``,
  ``GroupGazeForceAlt``, which ``Simulator`` uses; their factors are 1: the default config has
  no ``*_alt`` sections, so pysocialforce reads none; and the coherence's softening sees a
  distance of 0, as pysocialforce's does, see ``_group_forces``);
- the step (``PedState.step``): ``v <- cap(v + dt F, v0)``, zero within 0.5 m of the goal,
  ``r <- r + dt v``, with the control period as the step width.

Every other obstacle (people who do not give way, forklifts, boxes) and the robot itself are
agents of the social force, at their positions with their velocities (the robot's along its
heading): the pedestrians give way to the robot. Departures from pysocialforce, both outside the
force it computes: a pedestrian's goals are the points of its patrol polyline in turn, the next
one taken when it comes within ``goal_switch_m`` of the current one (pysocialforce has one goal
per pedestrian, where it stops); and each pedestrian has its own radius (pysocialforce one
``agent_radius`` for all; the tests give all the same).

Shape letters: B episodes, K obstacle slots, A = K + 1 agents (the robot last), S wall segments.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from fuzzynav.sim.backend import resolve_backend

__all__ = ["SocialForceParams", "social_forces", "social_step", "wall_points"]


@dataclass(frozen=True)
class SocialForceParams:
    """pysocialforce 1.1.2's default config, as its ``Simulator`` reads it."""

    relaxation_time_s: float = 0.5  # tau of the desired force [s]
    goal_threshold_m: float = 0.2  # within this of its goal the desired force only brakes [m]
    social_factor: float = 5.1  # [-]
    lambda_importance: float = 2.0  # weight of the relative velocity in t [s/m]
    gamma: float = 0.35  # B = gamma |t| [m]
    n: float = 2.0  # angular decay of the turning part [-]
    n_prime: float = 3.0  # angular decay of the decelerating part [-]
    obstacle_factor: float = 10.0  # [-]
    obstacle_sigma_m: float = 0.2  # decay length of the wall force [m]
    obstacle_threshold_m: float = 3.0  # wall points beyond this (+ the radius) are ignored [m]
    wall_resolution_per_m: float = 10.0  # wall sample points per metre [1/m]
    group_repulsive_threshold_m: float = 0.55  # members closer than this push apart [m]
    arrive_m: float = 0.5  # within this of its goal a pedestrian stops (PedState.step) [m]
    goal_switch_m: float = 0.6  # ... so the next patrol point becomes its goal before [m]

    def __post_init__(self) -> None:
        for name, value in self.__dict__.items():
            if not (np.isfinite(value) and value > 0):
                raise ValueError(f"social.{name} must be a finite number > 0")


def _normalize(v: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(unit vectors, norms) along the last axis; zero vectors stay zero (stateutils)."""
    norm = np.sqrt(np.sum(v * v, axis=-1))
    safe = np.where(norm > 0, norm, 1.0)
    return np.where(norm[..., None] > 0, v / safe[..., None], 0.0), norm


def wall_points(walls: np.ndarray, wall_valid: np.ndarray,
                resolution_per_m: float) -> tuple[np.ndarray, np.ndarray]:
    """(B, Q, 2) the walls sampled as pysocialforce's ``EnvState`` samples its lines, and (B, Q)
    which are real (episodes have different walls)."""
    batch = walls.shape[0]
    per_episode = []
    for b in range(batch):
        pts = []
        for s in np.flatnonzero(wall_valid[b]):
            (x0, y0), (x1, y1) = walls[b, s]
            n = int(np.linalg.norm((x0 - x1, y0 - y1)) * resolution_per_m)
            pts.append(np.stack([np.linspace(x0, x1, n), np.linspace(y0, y1, n)], axis=-1))
        per_episode.append(np.concatenate(pts) if pts else np.zeros((0, 2)))
    q = max([len(p) for p in per_episode] + [1])
    out, mask = np.zeros((batch, q, 2)), np.zeros((batch, q), bool)
    for b, p in enumerate(per_episode):
        out[b, :len(p)], mask[b, :len(p)] = p, True
    return out, mask


def social_forces(params: SocialForceParams, pos: np.ndarray, vel: np.ndarray,
                  agent: np.ndarray, social: np.ndarray, goal: np.ndarray,
                  desired_mps: np.ndarray, radius_m: np.ndarray, group: np.ndarray,
                  walls: np.ndarray, wall_valid: np.ndarray,
                  backend: str | None = None) -> np.ndarray:
    """(B, K, 2) the total force on each pedestrian; 0 where ``social`` is False.

    Args:
        pos, vel: (B, A, 2) every agent's position [m] and velocity [m/s], the robot last.
        agent: (B, A) bool, the agent is there (active obstacles and the robot).
        social: (B, K) bool, a reactive pedestrian that is there.
        goal: (B, K, 2) its current goal [m]; desired_mps: (B, K) its desired speed [m/s].
        radius_m: (B, K) [m]; group: (B, K) int, -1 for none.
        walls, wall_valid: (B, S, 2, 2), (B, S) the wall segments.
        backend: ``"numpy"`` (the reference: every wall sample point materialised) or
            ``"numba"`` (the same forces compiled, wall segments out of reach skipped); None:
            automatic.
    """
    p = params
    k = social.shape[1]
    out = np.zeros(social.shape + (2,))
    rows, slots = np.nonzero(social)  # the N pedestrians
    if rows.size == 0:
        return out
    r_a, radius = pos[rows, slots], radius_m[rows, slots]  # (N, 2), (N,)
    if resolve_backend(backend) == "numba":
        from fuzzynav.sim import _numba_social

        out[rows, slots] = _numba_social.wall_force(p, walls, wall_valid, rows, r_a, radius)
        _numba_social.forces(p, pos, vel, agent, social, rows, slots, goal, desired_mps,
                             np.asarray(group, np.int64), out)
        return out
    v_a = vel[rows, slots]
    # Desired force (DesiredForce).
    e, dist = _normalize(goal[rows, slots] - r_a)
    v0 = desired_mps[rows, slots]
    desired = np.where((dist > p.goal_threshold_m)[:, None], e * v0[:, None] - v_a,
                       -v_a) / p.relaxation_time_s
    # Social force (SocialForce), from every other agent b of the same episode.
    d = r_a[:, None] - pos[rows]  # (N, A, 2) r_a - r_b
    d_dir, d_len = _normalize(d)
    t_vec = p.lambda_importance * (vel[rows] - v_a[:, None]) + d_dir
    t_dir, t_len = _normalize(t_vec)
    theta = np.arctan2(t_dir[..., 1], t_dir[..., 0]) - np.arctan2(d_dir[..., 1], d_dir[..., 0])
    b_len = p.gamma * t_len  # (N, A) [m]
    with np.errstate(divide="ignore", invalid="ignore"):
        decel = np.exp(-d_len / b_len - (p.n_prime * b_len * theta) ** 2)
        turn = -np.sign(theta) * np.exp(-d_len / b_len - (p.n * b_len * theta) ** 2)
    left = np.stack([-t_dir[..., 1], t_dir[..., 0]], axis=-1)
    pair = decel[..., None] * t_dir + turn[..., None] * left  # (N, A, 2)
    other = agent[rows] & (np.arange(pos.shape[1])[None, :] != slots[:, None])  # (N, A)
    social_f = p.social_factor * np.sum(np.where(other[..., None], pair, 0.0), axis=1)
    # Obstacle force (ObstacleForce), from the walls.
    obstacle_f = _wall_force(p, walls, wall_valid, rows, r_a, radius)
    # Group forces, among the pedestrians of the same episode and group id.
    member = social & (group >= 0)
    same = member[rows] & (group[rows] == group[rows, slots][:, None]) \
        & (group[rows, slots] >= 0)[:, None]  # (N, K), a included
    groups = _group_forces(p, r_a, e, dist, pos[rows, :k], same, slots)
    out[rows, slots] = desired + social_f + obstacle_f + groups
    return out


def _wall_force(p: SocialForceParams, walls: np.ndarray, wall_valid: np.ndarray,
                rows: np.ndarray, r_a: np.ndarray, radius: np.ndarray) -> np.ndarray:
    """(N, 2) ObstacleForce over every sample point of the pedestrians' episodes' walls."""
    points, valid = wall_points(walls, wall_valid, p.wall_resolution_per_m)
    w = r_a[:, None] - points[rows]  # (N, Q, 2)
    w_dir, w_len = _normalize(w)
    w_eff = w_len - radius[:, None]
    near = valid[rows] & (w_eff < p.obstacle_threshold_m + radius[:, None])
    push = np.where(near[..., None], w_dir * np.exp(-w_eff / p.obstacle_sigma_m)[..., None], 0.0)
    return p.obstacle_factor * np.sum(push, axis=1)


def _group_forces(p: SocialForceParams, r_a: np.ndarray, e: np.ndarray, dist: np.ndarray,
                  pos_k: np.ndarray, same: np.ndarray, slots: np.ndarray) -> np.ndarray:
    """GroupCoherenceForceAlt + GroupRepulsiveForce + GroupGazeForceAlt, (N, 2).

    ``pos_k`` (N, K, 2) the obstacles of each pedestrian's episode, ``same`` (N, K) its group's
    members (itself included; none for a pedestrian alone)."""
    k = same.shape[1]
    size = same.sum(axis=1)  # (N,)
    safe = np.maximum(size, 1)
    com = np.sum(np.where(same[..., None], pos_k, 0.0), axis=1) / safe[:, None]
    # Coherence: towards the group's centre, softened by (tanh(|c| - (size - 1) / 2) + 1) / 2
    # in the model; pysocialforce takes |c| with ``stateutils.speeds``, which reads columns 2:4
    # of its two-column argument, so |c| is 0 there, and here too.
    to_com = com - r_a
    soft = (np.tanh(0.0 - (size - 1) / 2) + 1) / 2
    coherence = to_com * soft[:, None]
    # Repulsion: r_a - r_b summed over members closer than the threshold.
    diff = r_a[:, None] - pos_k  # (N, K, 2)
    others = same & (np.arange(k)[None, :] != slots[:, None])
    close = others & (np.sqrt(np.sum(diff ** 2, -1)) <= p.group_repulsive_threshold_m)
    repulsion = np.sum(np.where(close[..., None], diff, 0.0), axis=1)
    # Gaze: along the walking direction, by how far ahead the others' centre lies.
    n_others = np.maximum(size - 1, 1)
    com_others = np.sum(np.where(others[..., None], pos_k, 0.0), axis=1) / n_others[:, None]
    c_dir, c_dist = _normalize(com_others - r_a)
    with np.errstate(divide="ignore", invalid="ignore"):
        gaze = (c_dist * np.sum(e * c_dir, -1) / dist)[:, None] * e
    gaze = np.where((size > 1)[:, None], gaze, 0.0)
    return np.where((size > 0)[:, None], coherence + repulsion + gaze, 0.0)


def social_step(params: SocialForceParams, pos: np.ndarray, vel: np.ndarray, force: np.ndarray,
                goal: np.ndarray, desired_mps: np.ndarray,
                dt_s: float) -> tuple[np.ndarray, np.ndarray]:
    """(position, velocity) (B, K, 2) after one step of width ``dt_s`` (PedState.step)."""
    v = vel + dt_s * force
    speed = np.sqrt(np.sum(v * v, -1))
    with np.errstate(divide="ignore", invalid="ignore"):
        factor = np.where(speed > 0, np.minimum(1.0, desired_mps / speed), 0.0)
    v = v * factor[..., None]
    arrived = np.sqrt(np.sum((goal - pos) ** 2, -1)) < params.arrive_m
    v = np.where(arrived[..., None], 0.0, v)
    return pos + v * dt_s, v
