"""The Tracking Fuzzy Logic Controller (Section IV.A): error angle and distance to the target in,
left and right wheel speeds out, 7 x 7 rules, weighted-average defuzzification.

The rule table is built so that, for every parameter vector:

- it is mirror symmetric: ``TFLC(-e, d)`` is ``TFLC(e, d)`` with the wheels swapped;
- it turns toward the target: with the target on the left (``e > 0``) the left wheel is the
  inner one, ``LV = ratio * RV`` with ``ratio < 1`` off the Z angle label. A ratio below 0
  turns the inner wheel backwards, and -1 turns the robot on the spot (``limits.min_turn_ratio``):
  with forward wheels only the tightest turn has a radius of half the track width, so a robot
  that comes near its goal at a large heading error circles it instead of reaching it;
- it stops at zero distance (the Z distance column is 0) and is never slower farther away:
  the outer wheel's speeds do not decrease along the distance labels, and the partition is
  strong, so the forward speed ``(LV + RV) / 2 = (1 + ratio) / 2 * outer`` does not decrease
  with the distance (nor does either wheel while the ratios are >= 0).
"""

from __future__ import annotations

import numpy as np

from fuzzynav.controllers.partitions import linear_partition, mirror_points
from fuzzynav.fis import FuzzySystem, OutputVariable, Variable
from fuzzynav.params import (
    ANGLE_LABELS,
    DISTANCE_LABELS,
    SPEED_LABELS,
    ControllerLimits,
    ControllerParams,
)

__all__ = ["build_tflc", "tflc_inputs", "tflc_rule_table"]


def tflc_rule_table(params: ControllerParams) -> np.ndarray:
    """(P?, 2, 7, 7) wheel speeds (LV, RV) x angle label x distance label [m/s]."""
    outer = np.asarray(params.tflc_outer_speed)  # (P?, 4, 6): angle Z, NPZ, SP, P x NZ..VF
    ratio = np.asarray(params.tflc_turn_ratio)  # (P?, 3): NPZ, SP, P
    lead = outer.shape[:-2]
    ratio4 = np.concatenate([np.ones((*lead, 1)), ratio], axis=-1)[..., None]  # Z turns not
    inner = ratio4 * outer
    table = np.zeros((*lead, 2, 7, 7))
    table[..., 0, 3:, 1:] = inner  # target on the left (e > 0): left wheel is the inner one
    table[..., 1, 3:, 1:] = outer
    table[..., 0, :3, 1:] = outer[..., :0:-1, :]  # mirror: angle N, SN, NNZ <- P, SP, NPZ
    table[..., 1, :3, 1:] = inner[..., :0:-1, :]
    return table


def build_tflc(params: ControllerParams, limits: ControllerLimits) -> FuzzySystem:
    """The TFLC of a controller, or of a batch of controllers (P axis on every array)."""
    angle = linear_partition(mirror_points(np.asarray(params.tflc_angle_pts)))
    distance = linear_partition(np.asarray(params.tflc_distance_pts))
    v = limits.max_wheel_speed_mps
    low = min(limits.min_turn_ratio, 0.0) * v  # an inner wheel may turn backwards
    outputs = tuple(OutputVariable(n, (low, v), SPEED_LABELS) for n in ("LV", "RV"))
    return FuzzySystem(
        name="tflc",
        inputs=(
            Variable("error_angle", (-np.pi, np.pi), ANGLE_LABELS, angle),
            Variable("distance", (0.0, limits.distance_max_m), DISTANCE_LABELS, distance),
        ),
        outputs=outputs,
        consequents=tflc_rule_table(params),
        fallback=(0.0, 0.0),
    )


def tflc_inputs(pose: np.ndarray, target_xy: np.ndarray) -> np.ndarray:
    """(B, 3) pose and (B, 2) target -> (B, 2) error angle in [-pi, pi) [rad] and distance [m].

    The error angle is the target's bearing counter-clockwise from the heading.
    """
    dx, dy = (target_xy - pose[:, :2]).T
    error = np.mod(np.arctan2(dy, dx) - pose[:, 2] + np.pi, 2 * np.pi) - np.pi
    return np.stack([error, np.sqrt(dx * dx + dy * dy)], axis=1)
