"""Domain randomisation: each scenario drives a robot whose lidar and drive are drawn from ranges.

A controller tuned on the nominal robot meets another one on the floor: a noisier lidar mounted a
little askew, wheels that slip more, encoders that miscount, weaker motors, a slower computer.
:class:`RandomizeParams` gives a range ``[low, high]`` for each such quantity, and every scenario
draws one value of each, uniformly, from a generator seeded with the scenario's own seed (under
a spawn key of its own, so the draws leave the scenario's noise stream,
``fuzzynav.sim.noise.ScenarioNoise``, as it is). A scenario therefore meets the same robot
whichever candidate drives it and whichever process runs it. Each quantity draws its own
uniform in a fixed order whether its range is set or not, so setting one range never changes
another's draws. A range left ``None`` keeps the nominal value and the nominal code path: with
no range set the rollout is the one without randomisation, to the bit.

Shape letters: B episodes, S scenarios (``B = repeats * S``, the repeat index outer, as
``fuzzynav.sim.world.tile_world`` lays a batch out).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, fields
from typing import Any

import numpy as np

from fuzzynav.sim.noise import ScenarioNoise

__all__ = ["RANDOMIZE_SPAWN_KEY", "RandomizeParams", "Variation", "draw_variation"]

# The scenario seed's stream of these draws: SeedSequence(seed, spawn_key=(this,)), apart from
# the noise stream default_rng(seed) of ScenarioNoise.
RANDOMIZE_SPAWN_KEY = 0x52414E44


def _ranged(lowest: float, highest: float, highest_open: bool = False,
            integer: bool = False) -> Any:
    """A ``[low, high]`` field, None by default; ``lowest <= low <= high <= highest``
    (``< highest`` with ``highest_open``), whole numbers with ``integer``."""
    return field(default=None, metadata={"bounds": (lowest, highest, highest_open),
                                         "integer": integer})


@dataclass(frozen=True)
class RandomizeParams:
    """The range ``[low, high]`` each scenario draws a quantity from uniformly; None: nominal."""

    # lidar range noise, one standard deviation [m]; replaces lidar.range_noise_std_m
    range_noise_std_m: tuple[float, float] | None = _ranged(0.0, 1.0)
    # probability that a beam reports no return [-]; replaces lidar.dropout_prob
    dropout_prob: tuple[float, float] | None = _ranged(0.0, 1.0, highest_open=True)
    # yaw of the lidar on the robot [deg]: beams are cast at the nominal angle + this and
    # reported at the nominal angles (counter-clockwise positive)
    mount_offset_deg: tuple[float, float] | None = _ranged(-10.0, 10.0)
    # relative std of each wheel's ground travel against its rotation, per period [-];
    # replaces simulation.wheel_slip_std
    wheel_slip_std: tuple[float, float] | None = _ranged(0.0, 0.5)
    # std of each wheel's miscount per period [pulses], rounded to whole pulses: the count the
    # robot reads drifts from its wheel's rotation
    encoder_jitter_ticks: tuple[float, float] | None = _ranged(0.0, 100.0)
    # factor on robot.max_wheel_accel_mps2 [-]: weaker (< 1) or stronger (> 1) motors
    wheel_accel_factor: tuple[float, float] | None = _ranged(0.01, 10.0)
    # from the scan to its command acting [s]: in each control period the previous wheel
    # speeds hold for this long, then the new command's; at most the control period
    command_latency_s: tuple[float, float] | None = _ranged(0.0, 1.0)
    # beams per revolution, a whole number in [low, high] (each equally likely); replaces
    # lidar.n_beams. Scenarios of one beam count share their lidar and perception calls.
    n_beams: tuple[int, int] | None = _ranged(4, 20_000, integer=True)

    def __post_init__(self) -> None:
        for f in fields(self):
            value = getattr(self, f.name)
            if value is None:
                continue
            lowest, highest, open_ = f.metadata["bounds"]
            top = "<" if open_ else "<="
            whole = "of whole numbers " if f.metadata["integer"] else ""
            rule = (f"randomize.{f.name} must be [low, high] {whole}with {lowest:g} <= low "
                    f"<= high {top} {highest:g}")
            kinds = int if f.metadata["integer"] else int | float
            if not (isinstance(value, tuple | list) and len(value) == 2
                    and all(isinstance(v, kinds) and not isinstance(v, bool)
                            and math.isfinite(v) for v in value)):
                raise ValueError(f"{rule}, got {value!r}")
            low, high = value
            if not (lowest <= low <= high and (high < highest if open_ else high <= highest)):
                raise ValueError(f"{rule}, got [{low:g}, {high:g}]")

    @property
    def active(self) -> bool:
        """Some range is set."""
        return any(getattr(self, f.name) is not None for f in fields(self))


@dataclass(frozen=True)
class Variation:
    """The drawn robot of each noise row: (S,) arrays for a ScenarioNoise (episode ``b`` takes
    row ``b % S``), (B,) for a plain Generator; None where the range is not set."""

    range_noise_std_m: np.ndarray | None = None  # [m]
    dropout_prob: np.ndarray | None = None  # [-]
    mount_offset_rad: np.ndarray | None = None  # [rad]
    wheel_slip_std: np.ndarray | None = None  # [-]
    encoder_jitter_ticks: np.ndarray | None = None  # [pulses]
    wheel_accel_factor: np.ndarray | None = None  # [-]
    command_latency_s: np.ndarray | None = None  # [s]
    n_beams: np.ndarray | None = None  # int64 beams per revolution

    @property
    def rows(self) -> int:
        return next(len(v) for v in (getattr(self, f.name) for f in fields(self))
                    if v is not None)

    def per_episode(self, values: np.ndarray, batch: int) -> np.ndarray:
        """(B,) the row of each episode of a batch of ``batch``: ``values[b % rows]``."""
        return np.tile(values, batch // len(values))


def _scenario_uniforms(seed: int, count: int) -> np.ndarray:
    """(count,) uniforms in [0, 1) from scenario ``seed``'s randomisation stream."""
    sequence = np.random.SeedSequence(int(seed), spawn_key=(RANDOMIZE_SPAWN_KEY,))
    return np.random.default_rng(sequence).random(count)


def draw_variation(params: RandomizeParams, rng: np.random.Generator | ScenarioNoise,
                   batch: int) -> Variation:
    """Each row's draw: one per scenario of a ScenarioNoise (from the scenario's seed), one per
    episode of a batch of ``batch`` from a plain Generator (which it advances)."""
    names = [f.name for f in fields(RandomizeParams)]
    if isinstance(rng, ScenarioNoise):
        u = np.stack([_scenario_uniforms(s, len(names)) for s in rng.seeds])  # (S, F)
    else:
        u = rng.random((batch, len(names)))  # (B, F)
    drawn = {}
    for i, name in enumerate(names):
        span = getattr(params, name)
        if span is None:
            drawn[name] = None
        elif fields(RandomizeParams)[i].metadata["integer"]:  # each whole number alike
            whole = span[0] + np.floor(u[:, i] * (span[1] - span[0] + 1))
            drawn[name] = np.minimum(whole, span[1]).astype(np.int64)
        else:
            drawn[name] = span[0] + u[:, i] * (span[1] - span[0])
    offset = drawn.pop("mount_offset_deg")
    return Variation(**drawn, mount_offset_rad=None if offset is None else np.radians(offset))
