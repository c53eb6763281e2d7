"""The paper baseline as a policy: the hand-designed TFLC + OAFLC, untuned."""

from __future__ import annotations

from fuzzynav.controllers.baseline import paper_baseline
from fuzzynav.controllers.navigator import FuzzyNavigator
from fuzzynav.params import ControllerLimits
from fuzzynav.robot import RobotParams
from fuzzynav.sim.policies import navigator_policy
from fuzzynav.sim.rollout import Policy

__all__ = ["paper_policy"]


def paper_policy(robot: RobotParams) -> Policy:
    """The navigator of :func:`fuzzynav.controllers.paper_baseline` for ``robot``'s limits."""
    limits = ControllerLimits(max_wheel_speed_mps=robot.max_wheel_speed_mps)
    navigator = FuzzyNavigator.from_params(paper_baseline(), limits, robot)
    return navigator_policy(navigator)
