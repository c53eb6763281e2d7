"""The episode function of the tuner: candidate vectors x scenario seeds -> per-episode metrics.

Episode ``(i, j)`` decodes ``X[i]`` with the parameter codec and drives scenario ``j``, which the
registered generator draws from ``seeds[j]``; its sensor noise and wheel slip come from a
generator seeded with ``seeds[j]`` too (``fuzzynav.sim.noise.ScenarioNoise``), so every
candidate meets the same scenario with the same noise (common random numbers), and an episode
does not depend on which other episodes share its batch or its process.
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from fuzzynav.controllers.navigator import FuzzyNavigator
from fuzzynav.params import ControllerLimits, ParamCodec
from fuzzynav.sim.noise import ScenarioNoise
from fuzzynav.sim.policies import navigator_policy
from fuzzynav.sim.rollout import RolloutConfig, RolloutResult, rollout
from fuzzynav.sim.scenarios import get_scenario, scenario_batch
from fuzzynav.sim.world import World, tile_world
from tuning.config import load_config

if TYPE_CHECKING:
    from tuning.config import TuneConfig

__all__ = ["SimulationEpisodes", "episode_metrics", "rollout_config", "scenario_batch",
           "simulate_settings"]


def rollout_config(config: TuneConfig) -> RolloutConfig:
    """The simulator settings of a config; perception takes the lidar's range limits."""
    sim = config.simulation
    perception = replace(
        sim.perception, range_min_m=config.lidar.range_min_m, range_max_m=config.lidar.range_max_m
    )
    return RolloutConfig(
        robot=config.robot,
        lidar=config.lidar,
        perception=perception,
        max_time_s=sim.max_time_s,
        reach_m=sim.reach_m,
        goal_tolerance_m=sim.goal_tolerance_m,
        recovery=sim.recovery,
        sensor_noise=sim.sensor_noise,
        wheel_slip_std=sim.wheel_slip_std,
        randomize=sim.randomize,
        social=sim.social,
    )


def simulate_settings(path: str | Path) -> tuple[Any, Any, RolloutConfig]:
    """What ``fuzzynav simulate CONFIG`` drives: the config's first scenario generator, its
    params, and the config's simulator settings (time limit, noise, randomisation, people's
    model, detours), as ``fuzzynav evaluate`` runs them. The library's command finds this
    through the entry point group ``fuzzynav.configs`` (``pyproject.toml``)."""
    config = load_config(path)
    first = config.scenarios.generators[0]
    return get_scenario(first.type), first.params, rollout_config(config)


def episode_metrics(result: RolloutResult) -> dict[str, np.ndarray]:
    """The rollout's metrics in the tuner's contract (``tuning.cost``), each (B,).

    ``path_ratio`` charges an episode that does not arrive with the straight distance it had
    left to the goal: (driven + remaining) / route, so stopping short never looks cheap.
    """
    m = result.metrics
    route = np.where(
        m.path_ratio > 0, m.path_length_m / np.where(m.path_ratio > 0, m.path_ratio, 1.0), np.nan
    )
    driven = m.path_length_m + np.where(m.arrived, 0.0, m.goal_error_m)
    adjusted = np.where(np.isfinite(route) & (route > 0), driven / route, m.path_ratio)
    return {
        "path_ratio": np.where(m.arrived, m.path_ratio, adjusted),
        "collision": m.collided.astype(bool),
        "timeout": m.timeout.astype(bool),
        "arrived": m.arrived.astype(bool),
        "smoothness": m.mean_abs_jerk_mps3,
        "wiggle": m.turn_reversals_per_m,
        "angular_accel_radps2": m.mean_abs_angular_accel_radps2,
        "clearance_m": m.min_clearance_m,
        "time_to_goal_s": m.time_to_goal_s,
        "oaflc_fraction": m.oaflc_fraction,
    }


@dataclass(frozen=True)
class SimulationEpisodes:
    """Picklable ``(X (p, D), seeds (s,), kinds (s,)) -> {metric: (p, s)}`` over the simulator."""

    generators: tuple[tuple[str, Any], ...]  # (registered scenario name, its Params)
    rollout_config: RolloutConfig  # robot, lidar, perception, time limit, noise
    limits: ControllerLimits  # the codec's feasible set

    def navigator(self, X: np.ndarray, repeats: int) -> FuzzyNavigator:
        """Candidates ``X`` (p, D), each repeated for ``repeats`` consecutive episodes."""
        params = ParamCodec(self.limits).decode(np.atleast_2d(X))
        rows = np.repeat(np.arange(params.batch_shape[0]), repeats)
        return FuzzyNavigator.from_params(
            params.take(rows), self.limits, self.rollout_config.robot
        )

    def run(
        self,
        X: np.ndarray,
        seeds: np.ndarray,
        kinds: np.ndarray | None = None,
        record: bool = False,
    ) -> tuple[World, RolloutResult]:
        """The rollout of every candidate on every scenario, candidate index outer."""
        X = np.atleast_2d(np.asarray(X, dtype=float))
        seeds = np.asarray(seeds, dtype=np.uint64)
        scenarios = scenario_batch(self.generators, seeds, kinds)
        world = tile_world(scenarios, len(X))
        policy = navigator_policy(self.navigator(X, len(seeds)), self.rollout_config.backend)
        config = replace(self.rollout_config, record=record)
        return world, rollout(world, policy, config, ScenarioNoise(seeds, len(X)))

    def __call__(
        self, X: np.ndarray, seeds: np.ndarray, kinds: np.ndarray | None = None
    ) -> dict[str, np.ndarray]:
        X = np.atleast_2d(np.asarray(X, dtype=float))
        metrics = episode_metrics(self.run(X, seeds, kinds)[1])
        return {k: v.reshape(len(X), len(seeds)) for k, v in metrics.items()}
