"""The Dynamic Window Approach (Fox, Burgard and Thrun 1997), vectorised over the batch.

Each control period, for every episode:

1. the dynamic window: each wheel can reach ``current +- a_max T_s`` within the speed limit, so
   the window is a box in wheel-speed space; it is sampled on an ``n x n`` grid (left outer,
   right inner), N = n^2 candidate commands, each a (v, omega) pair;
2. each candidate is followed as a circular arc for ``horizon_s`` (T points, exact arcs) and the
   perceived obstacles move on with their estimated velocities;
3. admissible velocities (Fox et al., Sec. 4.2): the robot can brake to rest before the first
   contact along its arc, ``|v| <= sqrt(2 a_max d_hit)``, with ``d_hit`` the travel to the last
   arc point before contact less two periods of reaction (the speed estimate is one period
   old, the command acts over the next one), so a candidate whose first point touches must
   be a standstill;
   contact counts at the robot radius plus ``safety_margin_m``, or, for a slot the robot is
   already that close to, at any point closer to it than the robot is now (so that the robot
   can move away instead of freezing inside the margin);
4. the objective (Fox et al., Eq. 13, without the smoothing of each term across the window)
   ``G = heading_weight * heading + clearance_weight * clearance + velocity_weight * velocity
   + progress_weight * progress`` over the admissible candidates, where ``heading`` is
   1 - |bearing error to the waypoint at the arc's end| / pi, ``clearance`` is Fox et al.'s
   dist(v, omega), the travel along the arc before the first contact (``clearance_cap_m`` when
   there is none), capped at ``clearance_cap_m`` and divided by it, ``velocity`` is v / v_max and
   ``progress`` is the distance gained toward the waypoint divided by ``v_max horizon_s``;
5. the best candidate's wheel speeds are the command; with no admissible candidate the command
   is a stop (the wheel limits then brake as hard as allowed).

The progress term is ours: with only the heading term the robot circles a goal it must reach
within a few centimetres. Its actions report ``MODE_TFLC`` (one controller, no switch), or
``MODE_ARRIVED`` at the goal. DWA sees what the fuzzy controller sees: the estimated pose and wheel
speeds, the current waypoint, and the perceived obstacles (walls as chains of circles).
Each weight is one number for the whole batch or an array (B,) with one value per episode, so one
rollout evaluates a population of weight sets times scenarios (``tuning.baseline_tuning``).
Shape letters: B episodes, P weight sets, N candidate commands, T arc points, K obstacle slots.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any, ClassVar

import numpy as np

from fuzzynav.baselines._weights import BoxCodec, Weight, WeightSet, load_weights, save_weights
from fuzzynav.controllers.navigator import MODE_ARRIVED, MODE_TFLC
from fuzzynav.robot import RobotParams
from fuzzynav.sim.rollout import Action, Observation, Policy

__all__ = ["DWA_BOUNDS", "DWA_FORMAT", "DwaCodec", "DwaParams", "arc_points", "dwa_policy",
           "load_dwa_weights", "save_dwa_weights"]

DWA_FORMAT = "fuzzynav-dwa/1"

# name -> (low, high): the box the tuner searches; every point in it is a valid DWA.
DWA_BOUNDS: dict[str, tuple[float, float]] = {
    "heading_weight": (0.0, 5.0),  # [-]
    "clearance_weight": (0.0, 5.0),  # [-]
    "velocity_weight": (0.0, 5.0),  # [-]
    "progress_weight": (0.0, 5.0),  # [-]
    "horizon_s": (0.5, 4.0),  # [s]
    "clearance_cap_m": (0.1, 2.0),  # [m]
    "safety_margin_m": (0.0, 0.3),  # [m]
}


@dataclass(frozen=True, eq=False)
class DwaParams(WeightSet):
    """DWA's weights; the defaults are hand-set, the tuner searches :data:`DWA_BOUNDS`.

    Every field is a number, or an array (B,) of per-episode values (all fields then share B;
    a number stands for every episode).
    """

    PREFIX: ClassVar[str] = "dwa"
    BOUNDS: ClassVar[dict[str, tuple[float, float]]] = DWA_BOUNDS

    heading_weight: Weight = 0.3  # alpha, alignment with the waypoint at the arc's end [-]
    clearance_weight: Weight = 2.0  # beta, distance to the nearest obstacle on the arc [-]
    velocity_weight: Weight = 1.0  # gamma, forward speed [-]
    progress_weight: Weight = 0.5  # distance gained toward the waypoint [-]
    horizon_s: Weight = 2.0  # how far ahead each arc is followed [s]
    clearance_cap_m: Weight = 1.5  # free travel along an arc beyond this scores as this [m]
    safety_margin_m: Weight = 0.05  # added to the robot radius for contact [m]


class DwaCodec(BoxCodec, params=DwaParams):
    """The flat unit-box vector of :class:`DwaParams`: names, bounds, encode/decode (linear)."""


def arc_points(pose: np.ndarray, v_mps: np.ndarray, omega_radps: np.ndarray,
               t_s: np.ndarray) -> np.ndarray:
    """Poses (B, N, T, 3) after following (v, omega) (B, N) from ``pose`` (B, 3) for times
    ``t_s`` (T,), or per episode (B, T): the exact arc, written with the chord so that
    omega -> 0 is a straight line."""
    return np.stack(_arc(pose, v_mps, omega_radps, t_s), axis=-1)


def _arc(pose: np.ndarray, v_mps: np.ndarray, omega_radps: np.ndarray,
         t_s: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """:func:`arc_points` as x [m], y [m], theta [rad], each (B, N, T) and contiguous."""
    t_s = np.asarray(t_s)
    t_s = t_s[:, None, :] if t_s.ndim == 2 else t_s  # (B, 1, T) or (T,) [s]
    phi = omega_radps[..., None] * t_s  # (B, N, T) [rad]
    chord = v_mps[..., None] * t_s * np.sinc(phi / (2.0 * np.pi))  # 2 v sin(phi/2) / omega [m]
    mid = pose[:, None, None, 2] + 0.5 * phi  # heading of the chord [rad]
    x = pose[:, None, None, 0] + chord * np.cos(mid)
    y = pose[:, None, None, 1] + chord * np.sin(mid)
    return x, y, pose[:, None, None, 2] + phi


def dwa_policy(robot: RobotParams, params: DwaParams | None = None,
               samples_per_wheel: int = 7, n_points: int = 8) -> Policy:
    """The DWA policy for ``robot``'s wheel limits (module docstring, steps 1-5).

    Per-episode weights (``params.batch`` B) must match the batch of every observation.

    Args:
        samples_per_wheel: n, grid points per wheel over its window (N = n^2 candidates).
        n_points: T, points along each arc, evenly over ``(0, horizon_s]``.
    """
    p = params or DwaParams()
    if samples_per_wheel < 2 or n_points < 1:
        raise ValueError("dwa: samples_per_wheel must be >= 2 and n_points >= 1")
    vmax = robot.max_wheel_speed_mps  # [m/s]
    amax = robot.max_wheel_accel_mps2  # [m/s^2]
    dv = amax * robot.control_period_s  # reachable change of a wheel in one period [m/s]
    track = robot.track_width_m  # [m]
    u = np.linspace(0.0, 1.0, samples_per_wheel)
    u_left, u_right = (a.ravel() for a in np.meshgrid(u, u, indexing="ij"))  # (N,) left outer
    # Each weight as (B, 1) or (1, 1), to broadcast over the (B, N) candidates.
    w = {n: np.asarray(getattr(p, n), dtype=float).reshape(-1, 1) for n in DWA_BOUNDS}
    t = w["horizon_s"] * np.arange(1, n_points + 1) / n_points  # (B, T) or (1, T) [s]
    t_before = np.concatenate([np.zeros_like(t[:, :1]), t[:, :-1]], axis=1)  # the point
    # before each one, (B, T) or (1, T) [s]
    contact_m = robot.radius_m + w["safety_margin_m"]  # (B, 1) or (1, 1) [m]
    # Braking starts late by two periods: the speed estimate is one period old and the
    # command acts over the next one [s].
    reaction_s = 2.0 * robot.control_period_s

    def policy(obs: Observation) -> Action:
        wheels = obs.est_wheel_speeds_mps  # (B, 2) [m/s]
        if p.batch is not None and p.batch != wheels.shape[0]:
            raise ValueError(f"dwa: weights for {p.batch} episodes, a batch of {wheels.shape[0]}")
        lo = np.maximum(wheels - dv, -vmax)
        hi = np.minimum(wheels + dv, vmax)
        left = lo[:, :1] + (hi[:, :1] - lo[:, :1]) * u_left  # (B, N) [m/s]
        right = lo[:, 1:] + (hi[:, 1:] - lo[:, 1:]) * u_right  # (B, N) [m/s]
        v = 0.5 * (left + right)  # (B, N) [m/s]
        omega = (right - left) / track  # (B, N) [rad/s]
        ax, ay, a_theta = _arc(obs.est_pose, v, omega, t)  # arc points, each (B, N, T)

        o = obs.obstacles
        # Contact with slot k: the distance from the arc point to the slot's predicted centre
        # (moved on with its estimated velocity) within its radius plus the contact radius,
        # compared squared (no square root); an empty slot never touches. One (B, N, T) pass
        # per slot costs less than a (B, N, T, K) grid reduced over its short last axis.
        reach = o.radius_m + contact_m  # (B, K) [m]
        # Already within the contact radius of a slot (the margin, or a perceived size that
        # grew), only getting closer to it counts as contact: else every candidate touches at
        # its first point and the robot stands there for good.
        now_sq = np.sum((o.centre_xy - obs.est_pose[:, None, :2]) ** 2, axis=-1)  # (B, K)
        reach_sq = np.where(o.valid, np.minimum(reach * reach, now_sq), -1.0)  # (B, K) [m^2]
        hit = np.zeros(ax.shape, dtype=bool)  # (B, N, T)
        dx, dy = np.empty(ax.shape), np.empty(ax.shape)  # [m], then [m^2]
        for k in np.flatnonzero(o.valid.any(axis=0)):
            cx = (o.centre_xy[:, k, 0:1] + o.velocity_xy[:, k, 0:1] * t)[:, None]  # (B, 1, T)
            cy = (o.centre_xy[:, k, 1:2] + o.velocity_xy[:, k, 1:2] * t)[:, None]  # [m]
            np.subtract(ax, cx, out=dx)
            np.subtract(ay, cy, out=dy)
            dx *= dx
            dy *= dy
            dx += dy
            hit |= dx <= reach_sq[:, k, None, None]
        first = np.argmax(hit, axis=-1)  # (B, N) index of the first contact point
        # dist(v, omega): travel along the arc up to the last point before contact [m].
        t_free = np.take_along_axis(t_before, first, axis=1)  # (B, N) [s]
        free = np.where(hit.any(axis=-1), np.abs(v) * t_free, np.inf)  # (B, N) [m]
        brake = np.maximum(free - np.abs(v) * reaction_s, 0.0)  # [m]
        admissible = np.abs(v) <= np.sqrt(2.0 * amax * brake)  # Fox et al., Eq. (12)

        target = obs.target_xy[:, None, :]  # (B, 1, 2)
        end = np.stack([ax[..., -1], ay[..., -1]], axis=-1)  # (B, N, 2) the arc's end [m]
        to_target = target - end
        bearing = np.arctan2(to_target[..., 1], to_target[..., 0]) - a_theta[..., -1]
        bearing = (bearing + np.pi) % (2.0 * np.pi) - np.pi  # (B, N) [rad]
        heading = 1.0 - np.abs(bearing) / np.pi
        cap = w["clearance_cap_m"]  # (B|1, 1) [m]
        clearance = np.minimum(free, cap) / cap
        velocity = v / vmax
        d_now = np.hypot(*(obs.target_xy - obs.est_pose[:, :2]).T)[:, None]  # (B, 1) [m]
        progress = ((d_now - np.hypot(to_target[..., 0], to_target[..., 1]))
                    / (vmax * w["horizon_s"]))
        score = (w["heading_weight"] * heading + w["clearance_weight"] * clearance
                 + w["velocity_weight"] * velocity + w["progress_weight"] * progress)  # (B, N)
        score = np.where(admissible, score, -np.inf)  # (B, N)

        best = np.argmax(score, axis=1)  # (B,)
        rows = np.arange(best.shape[0])
        command = np.stack([left[rows, best], right[rows, best]], axis=1)  # (B, 2) [m/s]
        command = np.where(admissible.any(axis=1)[:, None], command, 0.0)
        command = np.where(obs.arrived[:, None], 0.0, command)
        mode = np.where(obs.arrived, MODE_ARRIVED, MODE_TFLC).astype(np.int8)
        return Action(wheel_speeds_mps=command, mode=mode)

    return policy


def save_dwa_weights(path: str | Path, params: DwaParams,
                     provenance: Mapping[str, Any] | None = None) -> None:
    """Write ``params`` (one weight set) as a small JSON file (format ``fuzzynav-dwa/1``)."""
    save_weights(path, params, DWA_FORMAT, provenance)


def load_dwa_weights(path: str | Path) -> DwaParams:
    """Read and validate a DWA weights file; every weight must be present and in bounds."""
    return load_weights(path, DwaParams, DWA_FORMAT)
