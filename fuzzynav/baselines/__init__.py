"""Controllers to compare the tuned fuzzy navigator against, registered by name.

A baseline is a factory ``build(robot, weights) -> Policy``: it receives the robot's limits (the
same ones the simulator applies) and, for a tunable baseline, its named weights (None: its
defaults). Every baseline drives on what the fuzzy controller sees, the rollout's
:class:`~fuzzynav.sim.rollout.Observation` (estimated pose and wheel speeds, the current
waypoint, the perceived obstacles), so that a comparison on the same seeds is fair.

Registered: ``paper`` (the hand-designed fuzzy controller), ``straight`` (straight to the
waypoint, no avoidance), ``dwa`` (the Dynamic Window Approach, weights tunable). Adding a
baseline is one :func:`register_baseline` call.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass

from fuzzynav.baselines.dwa import (
    DWA_BOUNDS,
    DwaCodec,
    DwaParams,
    dwa_policy,
    load_dwa_weights,
    save_dwa_weights,
)
from fuzzynav.baselines.paper import paper_policy
from fuzzynav.baselines.straight import straight_policy
from fuzzynav.robot import RobotParams
from fuzzynav.sim.rollout import Policy

__all__ = [
    "BASELINES",
    "DWA_BOUNDS",
    "Baseline",
    "DwaCodec",
    "DwaParams",
    "dwa_policy",
    "get_baseline",
    "load_dwa_weights",
    "paper_policy",
    "register_baseline",
    "save_dwa_weights",
    "straight_policy",
]

BuildFn = Callable[[RobotParams, Mapping[str, float] | None], Policy]


@dataclass(frozen=True)
class Baseline:
    """A registered baseline: its name, one line of description and its policy factory."""

    name: str
    description: str
    build: BuildFn  # (robot limits, named weights or None) -> Policy
    tunable: bool = False  # has named weights that ``fuzzynav tune-baseline`` can tune

    def policy(self, robot: RobotParams | None = None,
               weights: Mapping[str, float] | None = None) -> Policy:
        """The policy for ``robot`` (default ``RobotParams()``) with ``weights``."""
        if weights is not None and not self.tunable:
            raise ValueError(f"baseline {self.name!r} takes no weights")
        return self.build(robot or RobotParams(), weights)


BASELINES: dict[str, Baseline] = {}


def register_baseline(name: str, build: BuildFn, description: str,
                      tunable: bool = False) -> Baseline:
    """Add a baseline under ``name``; names are unique."""
    if name in BASELINES:
        raise ValueError(f"baseline {name!r} is already registered")
    BASELINES[name] = Baseline(name, description, build, tunable)
    return BASELINES[name]


def get_baseline(name: str) -> Baseline:
    try:
        return BASELINES[name]
    except KeyError:
        raise KeyError(f"unknown baseline {name!r}; known: {sorted(BASELINES)}") from None


register_baseline("paper", lambda robot, _w: paper_policy(robot),
                  "the paper's hand-designed TFLC + OAFLC, untuned")
register_baseline("straight", lambda robot, _w: straight_policy(robot),
                  "straight to the current waypoint, no obstacle avoidance")
register_baseline("dwa", lambda robot, w: dwa_policy(robot, DwaParams.from_mapping(w)),
                  "Dynamic Window Approach (Fox, Burgard and Thrun 1997)", tunable=True)
