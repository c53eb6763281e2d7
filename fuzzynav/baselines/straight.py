"""Straight to the goal: steer at the current waypoint, ignore every obstacle.

The floor for path length and the ceiling for collisions: any controller that avoids obstacles
drives farther than this one and should collide less.
"""

from __future__ import annotations

from fuzzynav.robot import RobotParams
from fuzzynav.sim.policies import go_to_target_policy
from fuzzynav.sim.rollout import Policy

__all__ = ["straight_policy"]

_SPEED_FRACTION = 0.8  # cruise at this share of the wheel-speed limit, leaving room to turn [-]
_GAIN_PER_RAD = 1.5  # angular speed per radian of bearing error [1/s]


def straight_policy(robot: RobotParams) -> Policy:
    """Go-to-target at 80 % of ``robot``'s wheel-speed limit, on the estimated pose."""
    return go_to_target_policy(speed_mps=_SPEED_FRACTION * robot.max_wheel_speed_mps,
                               gain_per_rad=_GAIN_PER_RAD, robot=robot)
