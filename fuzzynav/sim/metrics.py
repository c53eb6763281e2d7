"""Per-episode outcomes and metrics (issue 3, section 6), accumulated step by step.

The rollout feeds :func:`accumulate` once per control period with the true motion of each
episode still running, then :func:`finalize` turns the running sums into :class:`EpisodeMetrics`.
Derivatives are backward differences at the control period, from rest at t = 0.

Wiggle (a sawtooth path along a rack, steering toward the waypoint and away from the rack in
turn) is counted as turn reversals per metre: the changes of sign of the true turn rate,
ignoring rates below ``TURN_DEADBAND_RADPS`` (driving straight is neither sign), over the path
length. A smooth avoidance manoeuvre reverses the turn once or twice; a sawtooth many times
per metre. Jerk (``mean_abs_jerk_mps3``) measures the same roughness in the speed.
Shape letters: B episodes, S wall segments, K obstacles, W waypoints.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from fuzzynav.sim.backend import resolve_backend
from fuzzynav.sim.obstacles import ObstacleState
from fuzzynav.sim.world import World

__all__ = [
    "END_ARRIVED",
    "END_COLLISION",
    "END_RUNNING",
    "END_TIMEOUT",
    "TURN_DEADBAND_RADPS",
    "EpisodeMetrics",
    "MetricsState",
    "accumulate",
    "clearance",
    "finalize",
    "route_length",
]

END_RUNNING, END_ARRIVED, END_COLLISION, END_TIMEOUT = 0, 1, 2, 3
TURN_DEADBAND_RADPS = 0.05  # turn rates below this count as straight for the wiggle [rad/s]


def clearance(world: World, obstacles: ObstacleState, xy: np.ndarray,
              robot_radius_m: float, backend: str | None = None,
              live: np.ndarray | None = None) -> np.ndarray:
    """(B,) gap between the robot disc at ``xy`` (B, 2) and the nearest wall or active obstacle
    disc [m]; zero or negative is a collision, +inf when there is nothing at all.

    ``backend`` as for ``fuzzynav.sim.obstacles.obstacle_state``. ``live`` (B,) bool: the rows
    wanted (a rollout's driving episodes); the others read +inf, and the numba backend
    measures nothing for them. None: every row.
    """
    return CLEARANCE[resolve_backend(backend)](world, obstacles, xy, robot_radius_m, live)


def _clearance_numba(world: World, obstacles: ObstacleState, xy: np.ndarray,
                     robot_radius_m: float, live: np.ndarray | None = None) -> np.ndarray:
    from fuzzynav.sim import _numba

    return _numba.clearance(world.walls, world.wall_valid, obstacles.centre_xy,
                            obstacles.radius_m, obstacles.active, xy, robot_radius_m, live)


def _clearance_numpy(world: World, obstacles: ObstacleState, xy: np.ndarray,
                     robot_radius_m: float, live: np.ndarray | None = None) -> np.ndarray:
    a = world.walls[:, :, 0]  # (B, S, 2)
    e = world.walls[:, :, 1] - a
    rel = xy[:, None, :] - a
    ee = np.sum(e * e, axis=-1)
    u = np.clip(np.sum(rel * e, axis=-1) / np.where(ee > 0, ee, 1.0), 0.0, 1.0)  # (B, S)
    # Distances as sqrt(x^2 + y^2), not hypot (a fraction of libm's cost, the same in the numba
    # kernel); the walls' as one sqrt of the least square (sqrt is monotone: exactly the least).
    g = rel - u[..., None] * e  # (B, S, 2) from the nearest point of each segment [m]
    gap_w = np.sqrt(np.where(world.wall_valid, g[..., 0] ** 2 + g[..., 1] ** 2, np.inf).min(
        axis=1, initial=np.inf))
    d = xy[:, None, :] - obstacles.centre_xy
    gap_o = np.sqrt(d[..., 0] ** 2 + d[..., 1] ** 2) - obstacles.radius_m
    gap_o = np.where(obstacles.active, gap_o, np.inf).min(axis=1, initial=np.inf)
    gap = np.minimum(gap_w, gap_o) - robot_radius_m
    return gap if live is None else np.where(live, gap, np.inf)


# backend -> :func:`clearance` of that backend (``fuzzynav.sim.kernels``)
CLEARANCE = {"numpy": _clearance_numpy, "numba": _clearance_numba}


def route_length(world: World) -> np.ndarray:
    """(B,) length of the straight segments start -> waypoint 0 -> ... -> goal [m]."""
    pts = np.concatenate([world.start_pose[:, None, :2], world.waypoints], axis=1)  # (B, W+1, 2)
    seg = np.hypot(*np.moveaxis(np.diff(pts, axis=1), -1, 0))  # (B, W)
    in_route = np.arange(world.waypoints.shape[1])[None, :] < world.n_waypoints[:, None]
    return np.sum(np.where(in_route, seg, 0.0), axis=1)


@dataclass(frozen=True)
class MetricsState:
    """Running sums per episode."""

    path_length_m: np.ndarray  # (B,) [m]
    min_clearance_m: np.ndarray  # (B,) [m]
    n_collisions: np.ndarray  # (B,) int, onsets of contact
    first_collision_s: np.ndarray  # (B,) [s], nan if none
    in_contact: np.ndarray  # (B,) bool, touching at the last check
    speed_mps: np.ndarray  # (B,) forward speed at the last step [m/s]
    accel_mps2: np.ndarray  # (B,) forward acceleration at the last step [m/s^2]
    omega_radps: np.ndarray  # (B,) angular speed at the last step [rad/s]
    abs_jerk_sum: np.ndarray  # (B,) sum of |jerk| [m/s^3]
    abs_alpha_sum: np.ndarray  # (B,) sum of |angular acceleration| [rad/s^2]
    n_steps: np.ndarray  # (B,) int, control periods driven
    n_oaflc: np.ndarray  # (B,) int, periods with the avoiding controller active
    n_switches: np.ndarray  # (B,) int, changes of the controller mode
    last_mode: np.ndarray  # (B,) int8, -1 before the first step
    turn_sign: np.ndarray  # (B,) int8, sign of the last turn beyond the deadband, 0 before any
    n_turn_reversals: np.ndarray  # (B,) int, changes of that sign

    @staticmethod
    def start(gap_m: np.ndarray) -> MetricsState:
        """Sums before the first step, with the clearance ``gap_m`` (B,) at the start pose."""
        b = gap_m.shape[0]
        z = np.zeros(b)
        contact = gap_m <= 0
        return MetricsState(
            path_length_m=z, min_clearance_m=gap_m.astype(float),
            n_collisions=contact.astype(np.int64),
            first_collision_s=np.where(contact, 0.0, np.nan), in_contact=contact,
            speed_mps=z, accel_mps2=z, omega_radps=z, abs_jerk_sum=z, abs_alpha_sum=z,
            n_steps=np.zeros(b, np.int64), n_oaflc=np.zeros(b, np.int64),
            n_switches=np.zeros(b, np.int64), last_mode=np.full(b, -1, np.int8),
            turn_sign=np.zeros(b, np.int8), n_turn_reversals=np.zeros(b, np.int64),
        )


def accumulate(m: MetricsState, running: np.ndarray, step_m: np.ndarray, speed_mps: np.ndarray,
               omega_radps: np.ndarray, gap_m: np.ndarray, mode: np.ndarray, t_s: float,
               dt_s: float, oaflc_mode: int = 1) -> MetricsState:
    """Add one control period of the episodes ``running`` (B,) bool.

    Args:
        step_m: (B,) distance the true robot moved [m]; speed_mps, omega_radps: (B,) its true
            forward and angular speed over the period; gap_m: (B,) clearance at the period's end
            (time ``t_s``); mode: (B,) the controller mode that drove the period.
    """
    r = running
    accel = (speed_mps - m.speed_mps) / dt_s  # [m/s^2]
    jerk = (accel - m.accel_mps2) / dt_s  # [m/s^3]
    alpha = (omega_radps - m.omega_radps) / dt_s  # [rad/s^2]
    contact = gap_m <= 0
    onset = r & contact & ~m.in_contact
    switched = r & (m.last_mode >= 0) & (mode != m.last_mode)
    sign = np.where(np.abs(omega_radps) > TURN_DEADBAND_RADPS, np.sign(omega_radps), 0)
    turning = r & (sign != 0)
    reversed_turn = turning & (m.turn_sign != 0) & (sign != m.turn_sign)

    def upd(new, old):
        return np.where(r, new, old)

    return MetricsState(
        path_length_m=m.path_length_m + np.where(r, step_m, 0.0),
        min_clearance_m=upd(np.minimum(m.min_clearance_m, gap_m), m.min_clearance_m),
        n_collisions=m.n_collisions + onset,
        first_collision_s=np.where(onset & np.isnan(m.first_collision_s), t_s,
                                   m.first_collision_s),
        in_contact=upd(contact, m.in_contact),
        speed_mps=upd(speed_mps, m.speed_mps),
        accel_mps2=upd(accel, m.accel_mps2),
        omega_radps=upd(omega_radps, m.omega_radps),
        abs_jerk_sum=m.abs_jerk_sum + np.where(r, np.abs(jerk), 0.0),
        abs_alpha_sum=m.abs_alpha_sum + np.where(r, np.abs(alpha), 0.0),
        n_steps=m.n_steps + r,
        n_oaflc=m.n_oaflc + (r & (mode == oaflc_mode)),
        n_switches=m.n_switches + switched,
        last_mode=upd(mode, m.last_mode).astype(np.int8),
        turn_sign=np.where(turning, sign, m.turn_sign).astype(np.int8),
        n_turn_reversals=m.n_turn_reversals + reversed_turn,
    )


@dataclass(frozen=True)
class EpisodeMetrics:
    """Outcome of each episode; every field is (B,)."""

    arrived: np.ndarray  # bool: estimated position reached the goal after every waypoint
    collided: np.ndarray  # bool: the robot disc touched a wall or an obstacle
    timeout: np.ndarray  # bool: neither arrived nor ended by collision within the time limit
    n_collisions: np.ndarray  # int: onsets of contact
    first_collision_s: np.ndarray  # time of the first contact [s], nan if none
    time_to_goal_s: np.ndarray  # arrival time [s], nan if not arrived
    end_time_s: np.ndarray  # when the episode ended (or the rollout stopped) [s]
    goal_error_m: np.ndarray  # true distance from the goal at the end [m]
    path_length_m: np.ndarray  # true distance driven [m]
    path_ratio: np.ndarray  # path length / straight route through the waypoints [-]
    min_clearance_m: np.ndarray  # smallest gap between the robot disc and anything [m]
    mean_abs_jerk_mps3: np.ndarray  # mean |d^2 v / dt^2| [m/s^3]
    mean_abs_angular_accel_radps2: np.ndarray  # mean |d omega / dt| [rad/s^2]
    turn_reversals_per_m: np.ndarray  # wiggle: turn-rate sign changes per metre (of >= 1 m) [1/m]
    oaflc_fraction: np.ndarray  # share of periods driven by the avoiding controller [-]
    n_mode_switches: np.ndarray  # int: controller changes
    waypoints_passed: np.ndarray  # int: intermediate waypoints passed


def finalize(m: MetricsState, end_reason: np.ndarray, end_time_s: np.ndarray,
             goal_error_m: np.ndarray, route_m: np.ndarray,
             waypoints_passed: np.ndarray) -> EpisodeMetrics:
    """The metrics of finished (or stopped) episodes; ``end_reason`` holds END_*."""
    steps = np.maximum(m.n_steps, 1)
    arrived = end_reason == END_ARRIVED
    return EpisodeMetrics(
        arrived=arrived,
        collided=m.n_collisions > 0,
        timeout=end_reason == END_TIMEOUT,
        n_collisions=m.n_collisions.copy(),
        first_collision_s=m.first_collision_s.copy(),
        time_to_goal_s=np.where(arrived, end_time_s, np.nan),
        end_time_s=np.asarray(end_time_s, dtype=float).copy(),
        goal_error_m=np.asarray(goal_error_m, dtype=float).copy(),
        path_length_m=m.path_length_m.copy(),
        path_ratio=m.path_length_m / np.where(route_m > 0, route_m, np.nan),
        min_clearance_m=m.min_clearance_m.copy(),
        mean_abs_jerk_mps3=m.abs_jerk_sum / steps,
        mean_abs_angular_accel_radps2=m.abs_alpha_sum / steps,
        turn_reversals_per_m=m.n_turn_reversals / np.maximum(m.path_length_m, 1.0),
        oaflc_fraction=m.n_oaflc / steps,
        n_mode_switches=m.n_switches.copy(),
        waypoints_passed=np.asarray(waypoints_passed).copy(),
    )
