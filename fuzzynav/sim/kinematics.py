"""Differential-drive motion, wheel encoders and dead-reckoning (paper Section II-III).

The true robot moves along the exact arc of a differential drive whose wheel speeds are constant
over the period (:func:`arc_step`). This departs from the paper, which steps the robot itself with
the Euler update of Eqs. (4)-(6): the Euler step moves along the chord's start heading instead of
the arc, an error of about ``d dtheta / 2`` per period (2-5 cm per 10 m of a turning path at
T_s = 0.1 s), which would make the simulated robot drift from its own odometry by less than a
real one does. The encoders turn each wheel's rotation into integer pulse counts; dead-reckoning
integrates those counts with the paper's Euler update, Eqs. (7)-(9), as the robot's own software
does. Shape letters: B episodes; wheel pairs are ordered (left, right).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from fuzzynav.robot import RobotParams
from fuzzynav.sim._trig import cos_sin

__all__ = [
    "EncoderState",
    "arc_step",
    "dead_reckon",
    "encoder_step",
    "euler_step",
    "limit_wheel_speeds",
    "wrap_angle",
]


def wrap_angle(theta_rad: np.ndarray) -> np.ndarray:
    """Angles mapped into [-pi, pi)."""
    return (np.asarray(theta_rad) + np.pi) % (2.0 * np.pi) - np.pi


def limit_wheel_speeds(params: RobotParams, command_mps: np.ndarray,
                       current_mps: np.ndarray, accel_factor: np.ndarray | None = None
                       ) -> np.ndarray:
    """The wheel speeds (B, 2) reached in one control period from ``current_mps`` toward
    ``command_mps`` under the speed limit and the acceleration limit of ``params``, times
    ``accel_factor`` (B,) for each episode where given.

    A non-finite command (a controller bug) is treated as a stop request.
    """
    command = np.where(np.isfinite(command_mps), command_mps, 0.0)
    vmax = params.max_wheel_speed_mps
    command = np.clip(command, -vmax, vmax)  # [m/s]
    dv_max = params.max_wheel_accel_mps2 * params.control_period_s  # [m/s] per period
    if accel_factor is not None:
        dv_max = dv_max * np.asarray(accel_factor)[:, None]  # (B, 1)
    return current_mps + np.clip(command - current_mps, -dv_max, dv_max)


def euler_step(pose: np.ndarray, wheel_travel_m: np.ndarray, track_width_m: float) -> np.ndarray:
    """Eqs. (4)-(6): the pose (B, 3) after the wheels travel ``wheel_travel_m`` (B, 2) [m].

    With ``v = (v_L + v_R) / 2`` and ``omega = (v_R - v_L) / dst`` the update
    ``x + v T_s cos(theta_k)``, ``theta + omega T_s`` only needs each wheel's travel ``v T_s``.
    """
    left, right = wheel_travel_m[:, 0], wheel_travel_m[:, 1]
    d = 0.5 * (left + right)  # (B,) centre travel [m]
    dtheta = (right - left) / track_width_m  # (B,) [rad]
    x, y, theta = pose[:, 0], pose[:, 1], pose[:, 2]
    cos, sin = cos_sin(theta)  # the same bits on every CPU (fuzzynav.sim._trig)
    return np.stack([x + d * cos,  # Eq. (4)
                     y + d * sin,  # Eq. (5)
                     wrap_angle(theta + dtheta)], axis=1)  # Eq. (6)


def arc_step(pose: np.ndarray, wheel_travel_m: np.ndarray, track_width_m: float) -> np.ndarray:
    """The exact pose (B, 3) after the wheels travel ``wheel_travel_m`` (B, 2) [m] at constant
    speeds: the centre moves along a circular arc (a straight line when both wheels travel alike).

    With centre travel ``d`` and turn ``dtheta``, the chord of the arc has length
    ``d sinc(dtheta / 2)`` and points along the mid-heading ``theta + dtheta / 2``; written this
    way (``sin(u) / u``, 1 at ``u = 0``) it is exact and smooth through ``dtheta = 0``, where it
    is the Euler step: for a turn below 1e-8 rad ``sin(u)`` is ``u`` to the last bit.
    """
    left, right = wheel_travel_m[:, 0], wheel_travel_m[:, 1]
    d = 0.5 * (left + right)  # (B,) centre travel along the arc [m]
    dtheta = (right - left) / track_width_m  # (B,) [rad]
    x, y, theta = pose[:, 0], pose[:, 1], pose[:, 2]
    half = 0.5 * dtheta  # (B,) [rad]
    sin_half = cos_sin(half)[1]  # the same bits on every CPU (fuzzynav.sim._trig)
    turning = half != 0.0
    chord = d * np.where(turning, sin_half / np.where(turning, half, 1.0), 1.0)  # d sinc [m]
    cos, sin = cos_sin(theta + half)  # (B,) along the chord's heading
    return np.stack([x + chord * cos, y + chord * sin, wrap_angle(theta + dtheta)], axis=1)


@dataclass(frozen=True)
class EncoderState:
    """Cumulative pulse counts and the fraction of a pulse each wheel has turned past them."""

    ticks: np.ndarray  # (B, 2) int64 pulses counted since the start
    remainder: np.ndarray  # (B, 2) float in [0, 1): rotation past the last pulse [pulses]

    @staticmethod
    def zeros(batch: int) -> EncoderState:
        return EncoderState(ticks=np.zeros((batch, 2), dtype=np.int64),
                            remainder=np.zeros((batch, 2)))


def encoder_step(params: RobotParams, state: EncoderState,
                 wheel_rotation_m: np.ndarray) -> tuple[EncoderState, np.ndarray]:
    """Count the pulses of one period in which each wheel's rim turned ``wheel_rotation_m`` [m].

    The sub-pulse remainder is carried over, so the cumulative count is always the floor of the
    cumulative rotation: quantisation never accumulates.

    Returns:
        (new_state, dticks): dticks is (B, 2) int64, the pulses of this period.
    """
    total = state.remainder + wheel_rotation_m / params.metres_per_tick  # (B, 2) [pulses]
    dticks = np.floor(total)
    return (EncoderState(ticks=state.ticks + dticks.astype(np.int64), remainder=total - dticks),
            dticks.astype(np.int64))


def dead_reckon(params: RobotParams, est_pose: np.ndarray, dticks: np.ndarray) -> np.ndarray:
    """Eqs. (7)-(9): the estimated pose (B, 3) after the encoder pulses ``dticks`` (B, 2).

    Read with the paper's typo corrected: the pulses per revolution are T_w (the paper's
    equations write r_w). Each wheel then travels ``pi * D * dticks / T_w``, the centre travels
    their mean (Eqs. 7-8) and the heading turns by ``(d_R - d_L) / dst`` (Eq. 9).
    """
    travel = dticks * params.metres_per_tick  # (B, 2) [m] per wheel
    return euler_step(est_pose, travel, params.track_width_m)
