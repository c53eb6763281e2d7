"""The Obstacle-Avoidance Fuzzy Logic Controller (Section IV.B).

Inputs: the obstacle's speed V_o (S, M), its relative position P_o (L, B, R) and the deflection
theta_o between its velocity and the robot's (45, ..., 360 degrees); outputs LV and RV;
2 x 3 x 8 = 48 rules; weighted-average defuzzification.

P_o is the obstacle's bearing in the body frame, counter-clockwise from the heading, on a circle:
L peaks at +90 degrees, B (behind) at 180, R at -90; straight ahead is the transition between R
and L. theta_o is the direction of the obstacle's velocity counter-clockwise from the robot's
heading, on a circle, so the 360 label covers an obstacle moving the robot's way and 180 one
coming head-on. A static obstacle (speed below ``STATIC_SPEED_MPS``) has no direction; it reads
as theta_o = 180 degrees, the way it approaches in the robot's frame. The paper leaves this
case undefined.

Mirror symmetry (swapping left and right maps P_o to -P_o and theta_o to -theta_o, and swaps the
wheels) is built in: the L rules are stored and the R rules are their mirror; of the B rules,
theta_o 45..135 are stored, 225..315 are their mirror, 180 and 360 drive both wheels alike.
"""

from __future__ import annotations

import numpy as np

from fuzzynav.controllers.partitions import circular_partition, linear_partition, mirror_points
from fuzzynav.fis import FuzzySystem, OutputVariable, Variable
from fuzzynav.params import (
    DEFLECTION_LABELS,
    OBSTACLE_SPEED_LABELS,
    POSITION_LABELS,
    SPEED_LABELS,
    ControllerLimits,
    ControllerParams,
)

__all__ = ["STATIC_SPEED_MPS", "build_oaflc", "oaflc_inputs", "oaflc_rule_table"]

STATIC_SPEED_MPS = 0.02  # below this an obstacle's velocity has no direction [m/s]

_MIRROR_DEFLECTION = (6 - np.arange(8)) % 8  # 45 <-> 315, 90 <-> 270, 135 <-> 225, 180, 360


def oaflc_rule_table(params: ControllerParams) -> np.ndarray:
    """(P?, 2, 2, 3, 8) wheel speeds (LV, RV) x V_o x P_o x theta_o [m/s]."""
    side = np.asarray(params.oaflc_side_speed)  # (P?, 2, 8, 2): V_o x theta_o x (LV, RV), P_o = L
    behind = np.asarray(params.oaflc_behind_speed)  # (P?, 2, 3, 2): theta_o 45, 90, 135
    axis = np.asarray(params.oaflc_behind_axis_speed)  # (P?, 2, 2): theta_o 180, 360
    lead = side.shape[:-3]
    table = np.zeros((*lead, 2, 2, 3, 8))
    wheels_first = np.moveaxis(side, -1, -3)  # (P?, 2 wheels, 2 V_o, 8 theta_o)
    table[..., 0, :] = wheels_first
    # R: the mirror of L, wheels swapped.
    table[..., 2, :] = wheels_first[..., ::-1, :, :][..., _MIRROR_DEFLECTION]
    b = np.moveaxis(behind, -1, -3)  # (P?, 2 wheels, 2 V_o, 3)
    table[..., 1, 0:3] = b
    table[..., 1, 4:7] = b[..., ::-1, :, ::-1]  # 225, 270, 315 mirror 135, 90, 45
    table[..., 1, 3] = axis[..., None, :, 0]  # 180: both wheels alike
    table[..., 1, 7] = axis[..., None, :, 1]  # 360
    return table


def build_oaflc(params: ControllerParams, limits: ControllerLimits) -> FuzzySystem:
    """The OAFLC of a controller, or of a batch of controllers (P axis on every array)."""
    speed = linear_partition(np.asarray(params.oaflc_speed_pts))
    # The label rising in the first transition: R for P_o (B -> R), 225 for theta_o (180 -> 225).
    position = circular_partition(
        mirror_points(np.asarray(params.oaflc_position_pts)), 2, 2 * np.pi
    )
    deflection = circular_partition(
        mirror_points(np.asarray(params.oaflc_deflection_pts)), 4, 2 * np.pi
    )
    v = limits.max_wheel_speed_mps
    return FuzzySystem(
        name="oaflc",
        inputs=(
            Variable(
                "obstacle_speed", (0.0, limits.obstacle_speed_max_mps), OBSTACLE_SPEED_LABELS, speed
            ),
            Variable(
                "relative_position", (-np.pi, np.pi), POSITION_LABELS, position, circular=True
            ),
            Variable("deflection", (-np.pi, np.pi), DEFLECTION_LABELS, deflection, circular=True),
        ),
        outputs=tuple(OutputVariable(n, (0.0, v), SPEED_LABELS) for n in ("LV", "RV")),
        consequents=oaflc_rule_table(params),
        fallback=(0.0, 0.0),
    )


def oaflc_inputs(
    pose: np.ndarray, obstacle_xy: np.ndarray, obstacle_velocity: np.ndarray
) -> np.ndarray:
    """(B, 3) pose, (B, 2) obstacle centre and velocity -> (B, 3) V_o [m/s], P_o, theta_o [rad]."""
    heading = pose[:, 2]
    dx, dy = (obstacle_xy - pose[:, :2]).T
    bearing = _wrap(np.arctan2(dy, dx) - heading)
    vx, vy = obstacle_velocity.T
    speed = np.sqrt(vx * vx + vy * vy)
    direction = np.arctan2(vy, vx)
    deflection = np.where(speed >= STATIC_SPEED_MPS, _wrap(direction - heading), -np.pi)
    return np.stack([speed, bearing, deflection], axis=1)


def _wrap(angle: np.ndarray) -> np.ndarray:
    """Angle into [-pi, pi)."""
    return np.mod(angle + np.pi, 2 * np.pi) - np.pi
