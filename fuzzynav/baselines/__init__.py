"""Controllers to compare the tuned fuzzy navigator against, registered by name.

A baseline is a factory ``build(robot, weights) -> Policy``: it receives the robot's limits (the
same ones the simulator applies) and, for a tunable baseline, its named weights (None: its
defaults). Every baseline drives on what the fuzzy controller sees, the rollout's
:class:`~fuzzynav.sim.rollout.Observation` (estimated pose and wheel speeds, the current
waypoint, the perceived obstacles), so that a comparison on the same seeds is fair.

Registered: ``paper`` (the hand-designed fuzzy controller), ``straight`` (straight to the
waypoint, no avoidance), ``dwa`` (the Dynamic Window Approach) and ``mppi`` (Model Predictive
Path Integral control with nav2's critics), the last two with tunable weights: a
:class:`~fuzzynav.baselines._weights.WeightSet` whose bounds give the tuner's unit box
(:class:`~fuzzynav.baselines._weights.BoxCodec`) and a JSON weights file. Adding a baseline is
one :func:`register_baseline` call.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass
from pathlib import Path

from fuzzynav.baselines._weights import BoxCodec, WeightSet, load_weights, save_weights
from fuzzynav.baselines.dwa import (
    DWA_BOUNDS,
    DWA_FORMAT,
    DwaCodec,
    DwaParams,
    dwa_policy,
    load_dwa_weights,
    save_dwa_weights,
)
from fuzzynav.baselines.mppi import (
    MPPI_BOUNDS,
    MPPI_FORMAT,
    MppiCodec,
    MppiParams,
    load_mppi_weights,
    mppi_policy,
    save_mppi_weights,
)
from fuzzynav.baselines.paper import paper_policy
from fuzzynav.baselines.straight import straight_policy
from fuzzynav.robot import RobotParams
from fuzzynav.sim.rollout import Policy

__all__ = [
    "BASELINES",
    "DWA_BOUNDS",
    "MPPI_BOUNDS",
    "Baseline",
    "BoxCodec",
    "DwaCodec",
    "DwaParams",
    "MppiCodec",
    "MppiParams",
    "WeightSet",
    "dwa_policy",
    "get_baseline",
    "load_dwa_weights",
    "load_mppi_weights",
    "mppi_policy",
    "paper_policy",
    "register_baseline",
    "save_dwa_weights",
    "save_mppi_weights",
    "straight_policy",
]

BuildFn = Callable[[RobotParams, Mapping[str, float] | None], Policy]


@dataclass(frozen=True)
class Baseline:
    """A registered baseline: its name, one line of description and its policy factory."""

    name: str
    description: str
    build: BuildFn  # (robot limits, named weights or None) -> Policy
    codec_type: type[BoxCodec] | None = None  # the codec of its named weights, None: none
    file_format: str | None = None  # the ``format`` of its weights file

    @property
    def tunable(self) -> bool:
        """It has named weights that ``fuzzynav tune-baseline`` can tune."""
        return self.codec_type is not None

    @property
    def weights(self) -> type[WeightSet] | None:
        """The type of its named weights (their defaults: ``weights()``)."""
        return None if self.codec_type is None else self.codec_type.params_type

    def codec(self) -> BoxCodec:
        """The unit-box codec of its weights."""
        if self.codec_type is None:
            raise ValueError(f"baseline {self.name!r} takes no weights")
        return self.codec_type()

    def save_weights(self, path: Path | str, params: WeightSet,
                     provenance: Mapping[str, object] | None = None) -> None:
        """Write one weight set as its JSON weights file."""
        if self.weights is None or self.file_format is None:
            raise ValueError(f"baseline {self.name!r} takes no weights")
        save_weights(path, params, self.file_format, provenance)

    def load_weights(self, path: Path | str) -> WeightSet:
        """Read and validate its weights file."""
        if self.weights is None or self.file_format is None:
            raise ValueError(f"baseline {self.name!r} takes no weights")
        return load_weights(path, self.weights, self.file_format)

    def policy(self, robot: RobotParams | None = None,
               weights: Mapping[str, float] | None = None) -> Policy:
        """The policy for ``robot`` (default ``RobotParams()``) with ``weights``."""
        if weights is not None and not self.tunable:
            raise ValueError(f"baseline {self.name!r} takes no weights")
        return self.build(robot or RobotParams(), weights)


BASELINES: dict[str, Baseline] = {}


def register_baseline(name: str, build: BuildFn, description: str,
                      codec: type[BoxCodec] | None = None,
                      file_format: str | None = None) -> Baseline:
    """Add a baseline under ``name``; names are unique. A tunable one gives the codec of its
    weights and the format of its weights file."""
    if name in BASELINES:
        raise ValueError(f"baseline {name!r} is already registered")
    if (codec is None) != (file_format is None):
        raise ValueError(f"baseline {name!r}: codec and file_format go together")
    BASELINES[name] = Baseline(name, description, build, codec, file_format)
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
                  "Dynamic Window Approach (Fox, Burgard and Thrun 1997)", DwaCodec, DWA_FORMAT)
register_baseline("mppi", lambda robot, w: mppi_policy(robot, MppiParams.from_mapping(w)),
                  "Model Predictive Path Integral control with nav2's critics "
                  "(Williams et al. 2017)", MppiCodec, MPPI_FORMAT)
