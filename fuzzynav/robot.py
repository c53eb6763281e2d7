"""The robot and its lidar as constants: geometry, limits and sensor specification.

These frozen dataclasses are shared by the simulator, the controller file and the runtime, so
they import numpy alone. Defaults are the paper's where it gives a value (R_p, T_w) and an
RPLIDAR A2's data sheet for the lidar; the rest describe a small warehouse robot.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

__all__ = ["LidarParams", "RobotParams"]


@dataclass(frozen=True)
class RobotParams:
    """A differential-drive robot (paper Section II, Eqs. 1-3)."""

    radius_m: float = 0.2  # R_p, the robot's bounding circle [m] (paper: 0.2 m)
    wheel_diameter_m: float = 0.15  # D [m]
    track_width_m: float = 0.36  # dst, distance between the driving wheels [m]
    ticks_per_rev: int = 1600  # T_w, encoder pulses per wheel revolution (paper: 1600)
    max_wheel_speed_mps: float = 0.6  # |v_left|, |v_right| limit [m/s]
    max_wheel_accel_mps2: float = 1.0  # |dv/dt| limit of each wheel [m/s^2]
    control_period_s: float = 0.1  # T_s, one control step per lidar scan [s]
    encoder_bits: int = 32  # width of the encoder counters, which wrap (int32, uint16: 16) [bit]

    def __post_init__(self) -> None:
        _check_positive(self, "radius_m", "wheel_diameter_m", "track_width_m",
                        "max_wheel_speed_mps", "max_wheel_accel_mps2", "control_period_s")
        if int(self.ticks_per_rev) != self.ticks_per_rev or self.ticks_per_rev < 1:
            raise ValueError(
                f"robot.ticks_per_rev must be a positive integer, got {self.ticks_per_rev}"
            )
        if not (isinstance(self.encoder_bits, int) and 8 <= self.encoder_bits <= 64):
            raise ValueError(
                f"robot.encoder_bits must be an integer in [8, 64], got {self.encoder_bits!r}"
            )

    @property
    def metres_per_tick(self) -> float:
        """Distance one wheel travels per encoder pulse: pi * D / T_w [m]."""
        return math.pi * self.wheel_diameter_m / self.ticks_per_rev


@dataclass(frozen=True)
class LidarParams:
    """A 2-D scanning lidar; defaults are an RPLIDAR A2's."""

    n_beams: int = 400  # beams per revolution
    range_min_m: float = 0.15  # returns below this are invalid [m]
    range_max_m: float = 12.0  # returns at or beyond this are "no return" (+inf) [m]
    scan_rate_hz: float = 10.0  # revolutions per second [Hz]
    range_noise_std_m: float = 0.01  # Gaussian range noise, one standard deviation [m]
    dropout_prob: float = 0.01  # probability that a beam reports no return
    # A scan with fewer valid beams than this fraction is a fault: the runtime commands STOP.
    # Valid: a return in [range_min, range_max) or +inf / at or beyond range_max (nothing
    # within range, REP 117); invalid: NaN, -inf, below range_min, an angle that is not finite.
    min_valid_fraction: float = 0.5  # [-]

    def __post_init__(self) -> None:
        _check_positive(self, "range_min_m", "range_max_m", "scan_rate_hz")
        if int(self.n_beams) != self.n_beams or self.n_beams < 4:
            raise ValueError(f"lidar.n_beams must be an integer >= 4, got {self.n_beams}")
        if self.range_max_m <= self.range_min_m:
            raise ValueError("lidar.range_max_m must be greater than lidar.range_min_m")
        if self.range_noise_std_m < 0:
            raise ValueError("lidar.range_noise_std_m must be >= 0")
        if not 0.0 <= self.dropout_prob < 1.0:
            raise ValueError("lidar.dropout_prob must be in [0, 1)")
        if not (isinstance(self.min_valid_fraction, int | float)
                and 0.0 < self.min_valid_fraction <= 1.0):
            raise ValueError(f"lidar.min_valid_fraction must be in (0, 1], got "
                             f"{self.min_valid_fraction!r}")


def _check_positive(obj: object, *names: str) -> None:
    prefix = "robot" if isinstance(obj, RobotParams) else "lidar"
    for name in names:
        value = getattr(obj, name)
        if not (isinstance(value, int | float) and math.isfinite(value) and value > 0):
            raise ValueError(f"{prefix}.{name} must be a finite number > 0, got {value!r}")
