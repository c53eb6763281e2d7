"""The paper baseline: a hand-designed TFLC + OAFLC that a reader can check.

The paper names the labels but prints no breakpoints or rule tables; these are ours, chosen
group by group for the reasons given inline. The baseline is the tuner's starting point and the
controller every result is compared against. Angles below are in degrees for reading.
"""

from __future__ import annotations

import numpy as np

from fuzzynav.params import NAVIGATOR_PARAMS, ControllerParams

__all__ = ["paper_baseline"]


def paper_baseline() -> ControllerParams:
    """The hand-designed controller, for wheel speeds up to 0.6 m/s."""
    deg = np.radians
    # S, M of V_o x theta_o 45, 90, 135, 180, 225, 270, 315, 360 x (LV, RV) for an obstacle on
    # the left. A static obstacle on the left: veer right firmly, still moving on.
    static_left = [(0.35, 0.05)] * 8
    moving_left = [
        (0.40, 0.30),  # 45: moving away to the left, off our path: keep going, edge right
        (0.40, 0.30),  # 90: crossing away to the left: keep going, edge right
        (0.45, 0.05),  # 135: coming toward us and away left: turn right hard
        (0.45, 0.00),  # 180: head-on on our left: turn right on the right wheel
        (0.45, 0.10),  # 225: coming toward us and across our path: turn right hard
        (0.40, 0.30),  # 270: crossing our line from the left: get ahead out of its way
        (0.35, 0.25),  # 315: moving ahead and across: carry on, edging right
        (0.35, 0.30),  # 360: moving our way on our left: keep pace, edge right
    ]
    return ControllerParams(
        # Error angle: Z within 3 deg; NPZ ~15 deg, SP ~45 deg, P beyond 90 deg (upper half;
        # the negative labels mirror these).
        tflc_angle_pts=deg([3.0, 10.0, 20.0, 35.0, 60.0, 90.0]),
        # Distance [m]: Z below 5 cm ... VF beyond 4 m.
        tflc_distance_pts=np.array([0.05, 0.2, 0.3, 0.5, 0.7, 1.0, 1.3, 1.7, 2.0, 2.5, 3.0, 4.0]),
        # Outer-wheel speed [m/s] for angle Z, NPZ, SP, P over distance NZ..VF: aligned and far
        # is fast, a large error or a near target is slow; never slower farther away.
        tflc_outer_speed=np.array(
            [
                [0.15, 0.25, 0.35, 0.45, 0.50, 0.55],  # Z
                [0.12, 0.20, 0.30, 0.38, 0.42, 0.45],  # NPZ
                [0.10, 0.15, 0.20, 0.25, 0.28, 0.30],  # SP
                [0.08, 0.10, 0.12, 0.15, 0.15, 0.15],  # P
            ]
        ),
        # Inner/outer wheel ratio for NPZ, SP, P: gentle, firm, pivot on the inner wheel.
        tflc_turn_ratio=np.array([0.7, 0.35, 0.0]),
        # V_o: static below 6 cm/s, moving above 14 cm/s (perceived speeds of static things
        # jitter by a few cm/s).
        oaflc_speed_pts=np.array([0.06, 0.14]),
        # P_o: ahead is +-10 deg between R and L; L gives way to B between 120 and 150 deg.
        oaflc_position_pts=deg([10.0, 120.0, 150.0]),
        # theta_o: labels centred on their names, transitions 15 deg either side of the midpoints.
        oaflc_deflection_pts=deg([15.0, 30.0, 60.0, 75.0, 105.0, 120.0, 150.0, 165.0]),
        oaflc_side_speed=np.array([static_left, moving_left]),
        # Behind, theta_o 45, 90, 135 (moving away left behind us): carry on straight.
        oaflc_behind_speed=np.full((2, 3, 2), 0.40),
        # Behind, theta_o 180 (moving away) and 360 (catching up): straight, faster if caught up.
        oaflc_behind_axis_speed=np.array([[0.40, 0.45], [0.40, 0.50]]),
        # The zones' and the brake's scalars take their declared paper values
        # (fuzzynav.params.NavigatorScalars): the paper's gamma 0.2 m, dt 2 s and R_o 0.8 m,
        # its zones (R2 = V dt alone) and no speed cap near obstacles. The passing side: an
        # obstacle that would pass within 5 cm of dead centre is passed keeping right, and one
        # ahead is fed at least 20 deg to its side, past the +-10 deg transition of P_o (a
        # mirror-symmetric rule table alone would drive straight at it).
        **{p.name: np.array(p.paper) for p in NAVIGATOR_PARAMS},
    )
