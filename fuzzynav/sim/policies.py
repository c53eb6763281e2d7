"""Policies for the closed loop: a plain go-to-target stand-in, and the fuzzy navigator.

The stand-in has no obstacle avoidance; it exists for tests and benchmarks that must not depend
on the fuzzy controllers. :func:`navigator_policy` adapts ``fuzzynav.controllers.FuzzyNavigator``
(one controller per episode, or one shared) to the rollout's Observation/Action contract.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from fuzzynav.controllers.navigator import MODE_ARRIVED, MODE_TFLC, FuzzyNavigator
from fuzzynav.robot import RobotParams
from fuzzynav.sim.backend import resolve_backend
from fuzzynav.sim.rollout import Action, Observation

__all__ = ["go_to_target_policy", "navigator_policy"]


def go_to_target_policy(speed_mps: float = 0.5, gain_per_rad: float = 1.5,
                        robot: RobotParams | None = None) -> Callable[[Observation], Action]:
    """Drive at ``speed_mps`` toward the current waypoint, turning in proportion to the bearing
    error and slowing down as the error grows; stop on arrival. ``robot`` gives the track
    width (default: ``RobotParams()``)."""
    track_width_m = (robot or RobotParams()).track_width_m  # [m]

    def policy(obs: Observation) -> Action:
        d = obs.target_xy - obs.est_pose[:, :2]  # (B, 2) [m]
        err = np.arctan2(d[:, 1], d[:, 0]) - obs.est_pose[:, 2]
        err = (err + np.pi) % (2 * np.pi) - np.pi  # (B,) [rad]
        v = speed_mps * np.clip(np.cos(err), 0.0, 1.0)  # [m/s]
        omega = gain_per_rad * err  # [rad/s]
        half = 0.5 * omega * track_width_m
        wheels = np.stack([v - half, v + half], axis=1)  # (B, 2) [m/s]
        wheels = np.where(obs.arrived[:, None], 0.0, wheels)
        mode = np.where(obs.arrived, MODE_ARRIVED, MODE_TFLC).astype(np.int8)
        return Action(wheel_speeds_mps=wheels, mode=mode)

    return policy


def navigator_policy(navigator: FuzzyNavigator,
                     backend: str | None = None) -> Callable[[Observation], Action]:
    """The TFLC/OAFLC switch driving on what the robot perceives.

    ``backend``: ``"numpy"`` (``FuzzyNavigator.step``, the reference), ``"numba"`` (the same
    step compiled, ``fuzzynav.sim._numba_navigator``) or None for automatic
    (``fuzzynav.sim.backend``).
    """
    if resolve_backend(backend) == "numba":
        from fuzzynav.sim import _numba_navigator

        packed = _numba_navigator.pack(navigator)

        def compiled(obs: Observation) -> Action:
            speed = obs.est_wheel_speeds_mps.mean(axis=1)  # V_p [m/s]
            wheels, mode = _numba_navigator.step(packed, obs.est_pose, speed, obs.target_xy,
                                                 obs.arrived, obs.obstacles, obs.prev_mode,
                                                 obs.recovering)
            return Action(wheel_speeds_mps=wheels, mode=mode)

        return compiled

    def policy(obs: Observation) -> Action:
        speed = obs.est_wheel_speeds_mps.mean(axis=1)  # V_p [m/s]
        out = navigator.step(obs.est_pose, speed, obs.target_xy, obs.arrived, obs.obstacles,
                             obs.prev_mode, obs.recovering)
        return Action(wheel_speeds_mps=out.wheel_speeds_mps, mode=out.mode)

    return policy
