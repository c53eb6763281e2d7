"""A warm start fitted to a demonstration: the start controller's rule consequents, fitted by
constrained least squares (``tuning.warmstart.fit_consequents``) to the wheel speeds a registered
baseline commands while it drives training-like scenarios.

Each step of the demonstration is read through the start controller's own zones: where they
would hand the robot to the OAFLC, the step teaches the OAFLC (with its inputs V_o, P_o,
theta_o), elsewhere the TFLC (error angle, distance). The membership functions stay as they are.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from fuzzynav.controllers.navigator import FuzzyNavigator
from fuzzynav.params import ControllerLimits, ControllerParams
from fuzzynav.sim.noise import ScenarioNoise
from fuzzynav.sim.rollout import Action, Observation, rollout
from fuzzynav.sim.scenarios import scenario_batch, scenario_seeds
from tuning.config import ConfigError, TuneConfig
from tuning.warmstart import fit_consequents

__all__ = ["demonstration", "imitation_start"]

_DEMO_SEED_OFFSET = 3_000_000  # demonstration scenarios: a split of their own


def demonstration(
    config: TuneConfig, start: ControllerParams, limits: ControllerLimits
) -> dict[str, np.ndarray]:
    """Drive ``config.controller.imitate`` through ``config.controller.imitate_scenarios``
    scenarios and return the TFLC and OAFLC inputs with the wheel speeds it commanded."""
    from fuzzynav.baselines import get_baseline
    from tuning.simulation import rollout_config

    name = config.controller.imitate
    try:
        baseline = get_baseline(name)
    except KeyError as exc:
        raise ConfigError(f"controller.imitate: {exc.args[0]}") from None
    weights = None
    if baseline.tunable and (config.run_dir / f"{name}.json").is_file():
        weights = dataclasses.asdict(baseline.load_weights(config.run_dir / f"{name}.json"))
    teacher = baseline.policy(config.robot, weights)
    reader = FuzzyNavigator.from_params(start, limits, config.robot)
    seen: dict[str, list[np.ndarray]] = {k: [] for k in ("tflc", "tflc_w", "oaflc", "oaflc_w")}

    def policy(obs: Observation) -> Action:
        action = teacher(obs)
        speed = obs.est_wheel_speeds_mps.mean(axis=1)
        fed = reader.inputs(obs.est_pose, speed, obs.target_xy, obs.obstacles)
        live = obs.running & ~obs.arrived & ~obs.recovering  # a detour is neither's to learn
        tflc, oaflc = live & ~fed.engaged, live & fed.engaged
        seen["tflc"].append(fed.tflc[tflc])
        seen["tflc_w"].append(action.wheel_speeds_mps[tflc])
        if fed.oaflc is not None:
            seen["oaflc"].append(fed.oaflc[oaflc])
            seen["oaflc_w"].append(action.wheel_speeds_mps[oaflc])
        return action

    count = config.controller.imitate_scenarios
    seeds = scenario_seeds(config.scenarios.train.seed + _DEMO_SEED_OFFSET, count)
    kinds = config.scenarios.kinds("train", count)
    generators = tuple((g.type, g.params) for g in config.scenarios.generators)
    world = scenario_batch(generators, seeds, kinds)
    rollout(world, policy, rollout_config(config), ScenarioNoise(seeds, 1))
    out = {
        k: np.concatenate(v) if v else np.zeros((0, 3 if k == "oaflc" else 2))
        for k, v in seen.items()
    }
    return out


def imitation_start(
    config: TuneConfig, start: ControllerParams, limits: ControllerLimits
) -> ControllerParams:
    """``start`` with its consequents fitted to the demonstration of ``controller.imitate``."""
    demo = demonstration(config, start, limits)
    return fit_consequents(
        start,
        limits,
        tflc_inputs=demo["tflc"],
        tflc_wheels=demo["tflc_w"],
        oaflc_inputs=demo["oaflc"] if len(demo["oaflc"]) else None,
        oaflc_wheels=demo["oaflc_w"] if len(demo["oaflc"]) else None,
    )
