"""The switch between TFLC and OAFLC (Section IV, Fig. 2), as one batched step.

TFLC drives, unless an obstacle is inside the safe zone and also inside the avoiding zone; then
OAFLC drives, fed with the nearest such obstacle. Its bearing P_o is read ``pass_bias_rad`` to
the left: a mirror-symmetric rule table has no way to choose a side for an obstacle exactly
ahead (both sides fire alike and the robot drives straight at it), so the navigator breaks the
tie by the keep-right convention; the fuzzy systems themselves stay symmetric. When no obstacle
is in both zones any longer, TFLC drives again. At the goal the wheels stop.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from fuzzynav.controllers.oaflc import build_oaflc, oaflc_inputs
from fuzzynav.controllers.obstacles import ObstacleEstimates
from fuzzynav.controllers.tflc import build_tflc, tflc_inputs
from fuzzynav.controllers.zones import hull_contains, zone_radii
from fuzzynav.fis import FuzzySystem, evaluate
from fuzzynav.params import ControllerLimits, ControllerParams

__all__ = [
    "MODE_ARRIVED",
    "MODE_NAMES",
    "MODE_OAFLC",
    "MODE_STOP",
    "MODE_TFLC",
    "FuzzyNavigator",
    "NavigatorInputs",
    "NavigatorOutput",
]

MODE_TFLC, MODE_OAFLC, MODE_ARRIVED, MODE_STOP = 0, 1, 2, 3
MODE_NAMES = ("TFLC", "OAFLC", "ARRIVED", "STOP")


@dataclass(frozen=True)
class NavigatorOutput:
    wheel_speeds_mps: np.ndarray  # (B, 2) left, right [m/s]
    mode: np.ndarray  # (B,) int8, MODE_*
    obstacle: np.ndarray  # (B,) int, the slot OAFLC avoided, -1 under TFLC
    in_safe_zone: np.ndarray  # (B, K) bool
    in_avoiding_zone: np.ndarray  # (B, K) bool


@dataclass(frozen=True)
class NavigatorInputs:
    """What the zones decided and what each controller is fed, before any inference."""

    tflc: np.ndarray  # (B, 2) error angle [rad], distance to the waypoint [m]
    oaflc: np.ndarray | None  # (B, 3) V_o [m/s], P_o (bias applied), theta_o [rad]; None if idle
    engaged: np.ndarray  # (B,) bool, OAFLC drives
    obstacle: np.ndarray  # (B,) int, the slot OAFLC is fed, -1 under TFLC
    in_safe_zone: np.ndarray  # (B, K) bool
    in_avoiding_zone: np.ndarray  # (B, K) bool


@dataclass(frozen=True)
class FuzzyNavigator:
    """TFLC + OAFLC + zones for a batch of B controllers (one per episode, or one shared).

    The fuzzy systems and zone parameters may carry a leading B axis (one candidate controller
    per episode) or none (one controller for the whole batch).
    """

    tflc: FuzzySystem
    oaflc: FuzzySystem
    gamma_m: np.ndarray  # (B?,) safety factor, Eq. (10) [m]
    horizon_s: np.ndarray  # (B?,) collision prediction time dt, Eqs. (11)-(14) [s]
    pass_bias_rad: (
        np.ndarray
    )  # (B?,) P_o is read this far to the left: dead ahead, keep right [rad]
    obstacle_speed_max_mps: float = 0.3  # V_omax, Eq. (12) [m/s]
    robot_radius_m: float = 0.2  # R_p [m]
    obstacle_radius_m: np.ndarray = 0.8  # (B?,) R_o, Eq. (10): zones assume at least this [m]
    swept_fraction: np.ndarray = 0.0  # (B?,) kappa: the second disc is R2 + kappa R1 [-]

    @staticmethod
    def from_params(
        params: ControllerParams,
        limits: ControllerLimits,
        robot_radius_m: float = 0.2,
    ) -> FuzzyNavigator:
        """The navigator of decoded parameters (a batch of them if they carry a P axis)."""
        return FuzzyNavigator(
            tflc=build_tflc(params, limits),
            oaflc=build_oaflc(params, limits),
            gamma_m=np.asarray(params.gamma_m, dtype=float),
            horizon_s=np.asarray(params.horizon_s, dtype=float),
            pass_bias_rad=np.asarray(params.pass_bias_rad, dtype=float),
            obstacle_speed_max_mps=limits.obstacle_speed_max_mps,
            robot_radius_m=robot_radius_m,
            obstacle_radius_m=np.asarray(params.obstacle_radius_m, dtype=float),
            swept_fraction=np.asarray(params.swept_fraction, dtype=float),
        )

    def inputs(
        self,
        pose: np.ndarray,
        speed_mps: np.ndarray,
        target_xy: np.ndarray,
        obstacles: ObstacleEstimates,
    ) -> NavigatorInputs:
        """The zone tests and what each controller would be fed (see :meth:`step`)."""
        gamma = np.asarray(self.gamma_m, dtype=float)
        horizon = np.asarray(self.horizon_s, dtype=float)
        if gamma.ndim:
            gamma, horizon = gamma[:, None], horizon[:, None]  # (B, 1)
        r_o = np.asarray(self.obstacle_radius_m, dtype=float)
        radius = np.maximum(obstacles.radius_m, r_o[:, None] if r_o.ndim else r_o)  # (B, K)
        obstacle_speed = np.hypot(obstacles.velocity_xy[..., 0], obstacles.velocity_xy[..., 1])
        v_omax = self.obstacle_speed_max_mps
        heading = pose[:, None, 2]  # (B, 1)
        robot_speed = np.maximum(speed_mps, 0.0)[:, None]
        r1, x, r2 = zone_radii(radius, self.robot_radius_m, gamma, robot_speed, horizon, v_omax)
        kappa = np.asarray(self.swept_fraction, dtype=float)
        grow = (kappa[:, None] if kappa.ndim else kappa) * r1  # (B, K) carried-forward disc
        r2 = r2 + grow
        safe = obstacles.valid & hull_contains(
            obstacles.centre_xy, pose[:, None, :2], heading, r1, x, r2
        )  # Eqs. (10)-(12)
        r2_avoid = np.minimum(obstacle_speed, v_omax) * horizon + grow  # Eq. (14)
        avoid = safe & hull_contains(
            obstacles.centre_xy, pose[:, None, :2], heading, r1, x, r2_avoid
        )
        engaged = avoid.any(axis=1)  # (B,)

        clearance = np.hypot(*(obstacles.centre_xy - pose[:, None, :2]).transpose(2, 0, 1)) - radius
        nearest = np.argmin(np.where(avoid, clearance, np.inf), axis=1)  # (B,)
        o_in = None
        if engaged.any():
            rows = np.arange(pose.shape[0])
            o_in = oaflc_inputs(
                pose, obstacles.centre_xy[rows, nearest], obstacles.velocity_xy[rows, nearest]
            )
            o_in[:, 1] += self.pass_bias_rad  # keep right of what is dead ahead
        return NavigatorInputs(
            tflc_inputs(pose, target_xy), o_in, engaged, np.where(engaged, nearest, -1), safe, avoid
        )

    def step(
        self,
        pose: np.ndarray,
        speed_mps: np.ndarray,
        target_xy: np.ndarray,
        arrived: np.ndarray,
        obstacles: ObstacleEstimates,
    ) -> NavigatorOutput:
        """Wheel speeds for one control step.

        Args:
            pose: (B, 3) estimated pose x, y [m], theta [rad].
            speed_mps: (B,) estimated forward speed V_p [m/s].
            target_xy: (B, 2) the current waypoint [m].
            arrived: (B,) bool, the goal is reached.
            obstacles: K perceived obstacle slots.
        """
        fed = self.inputs(pose, speed_mps, target_xy, obstacles)
        engaged = fed.engaged
        wheels = evaluate(self.tflc, fed.tflc)
        if fed.oaflc is not None:
            wheels = np.where(engaged[:, None], evaluate(self.oaflc, fed.oaflc), wheels)
        wheels = np.where(arrived[:, None], 0.0, wheels)
        mode = np.where(arrived, MODE_ARRIVED, np.where(engaged, MODE_OAFLC, MODE_TFLC))
        return NavigatorOutput(
            wheels, mode.astype(np.int8), fed.obstacle, fed.in_safe_zone, fed.in_avoiding_zone
        )
