"""The objective: a population of candidate vectors times a split's scenarios, in one batch.

The study sees only :class:`Objective`: coordinate names, a warm-start vector, and
``evaluate(X, seed, split) -> Evaluation``. :class:`BatchObjective` implements it for any
*episode function* (see :mod:`tuning.parallel` for its contract), adding the scenario seeds of
each split, the split over processes and the cost. :func:`build_objective` is the one place
where the simulator, the parameter codec and the baseline controller are wired in.
"""

from __future__ import annotations

import json
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Literal, Protocol

import numpy as np

from fuzzynav import __version__
from fuzzynav.controller_file import (
    ControllerFile,
    load_controller,
    save_controller,
)
from fuzzynav.controllers.baseline import paper_baseline
from fuzzynav.controllers.navigator import FuzzyNavigator
from fuzzynav.params import ControllerLimits, ParamCodec
from fuzzynav.sim.scenarios import scenario_seeds
from tuning.config import ScenariosConfig, TuneConfig, config_record
from tuning.cost import objective_values, summarise
from tuning.parallel import EpisodeFn, benchmark_generation, run_batch
from tuning.simulation import rollout_config

__all__ = [
    "BatchObjective",
    "Evaluation",
    "Objective",
    "Split",
    "build_objective",
    "write_vector_json",
]

Split = Literal["train", "validation", "test"]


@dataclass(frozen=True)
class Evaluation:
    """What one batched evaluation returns."""

    values: np.ndarray  # (P,) cost, or (P, n_obj) objectives; minimised; NaN already -> +inf
    metrics: dict[str, np.ndarray] = field(default_factory=dict)  # per episode, each (P, S)
    seeds: np.ndarray = field(default_factory=lambda: np.zeros(0, np.uint64))  # (S,) scenarios
    kinds: np.ndarray = field(default_factory=lambda: np.zeros(0, int))  # (S,) generator index

    def summary(self) -> dict[str, np.ndarray]:
        """Scenario means of every metric, name -> (P,)."""
        return summarise(self.metrics) if self.metrics else {}


class Objective(Protocol):
    """What the study needs from the problem it tunes.

    ``evaluate`` is called once per generation with the whole population; every candidate of
    that call sees the same scenarios (common random numbers), drawn from ``seed``.
    """

    names: tuple[str, ...]  # D coordinate names, one per entry of a vector
    x0: np.ndarray  # (D,) in [0, 1]: the warm start (the starting controller, encoded)
    objective_names: tuple[str, ...]  # what ``values`` columns mean

    def evaluate(self, X: np.ndarray, seed: int, split: Split = "train") -> Evaluation:
        """X: (P, D) in [0, 1]. For ``train``, ``seed`` is the generation's seed."""
        ...

    def export(self, x: np.ndarray, path: Path) -> None:
        """Write the controller that vector ``x`` (D,) encodes to ``path`` (JSON)."""
        ...


@dataclass
class BatchObjective:
    """An :class:`Objective` over any episode function, split over ``n_jobs`` processes."""

    episodes: EpisodeFn  # (X (p, D), seeds (s,), kinds (s,)) -> metrics (p, s); picklable
    names: tuple[str, ...]  # D coordinate names
    x0: np.ndarray  # (D,) warm start in [0, 1]
    config: TuneConfig  # cost weights, objectives, split sizes and seeds, n_jobs
    exporter: Callable[[np.ndarray, Path], None] | None = None  # vector -> controller JSON
    # (x, x0, run_dir, test seed) -> PNGs of the chosen controller beside the warm start
    pictures: Callable[[np.ndarray, np.ndarray, Path, int], list[Path]] | None = None

    def __post_init__(self) -> None:
        self.x0 = np.asarray(self.x0, dtype=float)
        if self.x0.shape != (len(self.names),):
            raise ValueError(f"x0 has shape {self.x0.shape}, expected ({len(self.names)},)")
        if np.any((self.x0 < 0) | (self.x0 > 1)):
            raise ValueError("x0 must lie in the unit box [0, 1]^D")

    @property
    def objective_names(self) -> tuple[str, ...]:
        return self.config.search.objectives

    def evaluate(self, X: np.ndarray, seed: int, split: Split = "train") -> Evaluation:
        X = np.atleast_2d(np.asarray(X, dtype=float))
        count = _split_count(self.config.scenarios, split)
        seeds = scenario_seeds(seed, count)
        kinds = self.config.scenarios.kinds(split, count)
        metrics = run_batch(self.episodes, X, seeds, self.config.n_jobs, kinds)
        values = objective_values(metrics, self.config.cost, self.objective_names)
        return Evaluation(values=values, metrics=metrics, seeds=seeds, kinds=kinds)

    def benchmark(self, n_jobs: Sequence[int] = (1, 2), repeats: int = 3) -> dict[int, float]:
        """Wall time [s] of one training generation (P candidates around the warm start x
        train scenarios) per ``n_jobs``; see :func:`tuning.parallel.benchmark_generation`."""
        rng = np.random.default_rng(self.config.search.seed)
        P, D = self.config.search.population, len(self.names)
        X = np.clip(self.x0 + 0.1 * rng.standard_normal((P, D)), 0.0, 1.0)
        count = self.config.scenarios.train.count
        seeds = scenario_seeds(self.config.scenarios.train.seed, count)
        kinds = self.config.scenarios.kinds("train", count)
        return benchmark_generation(self.episodes, X, seeds, n_jobs, repeats, kinds)

    def draw(self, x: np.ndarray, run_dir: Path, test_seed: int) -> list[Path]:
        """Pictures of controller ``x`` beside the warm start (none without ``pictures``)."""
        if self.pictures is None:
            return []
        return self.pictures(np.asarray(x, dtype=float), self.x0, run_dir, test_seed)

    def export(self, x: np.ndarray, path: Path) -> None:
        if self.exporter is not None:
            self.exporter(np.asarray(x, dtype=float), path)
        else:
            write_vector_json(x, self.names, path)


def write_vector_json(x: np.ndarray, names: Sequence[str], path: Path) -> None:
    """The fallback export: the named unit-box coordinates of a vector."""
    doc = {
        "format": "fuzzynav-vector/1",
        "coordinates": dict(zip(names, map(float, x), strict=True)),
    }
    Path(path).write_text(json.dumps(doc, indent=2) + "\n", encoding="utf-8")


def build_objective(config: TuneConfig) -> BatchObjective:
    """The real objective for ``config``: the batched simulator behind the parameter codec.

    Episode ``(i, j)`` decodes ``X[i]``, draws scenario ``j`` with generator
    ``config.scenarios.generators[kinds[j]]`` from ``seeds[j]`` (its noise too) and drives it
    with ``config.robot``, ``config.lidar`` and ``config.simulation``; the warm start is the
    encoding of ``config.controller.start``; the exporter writes the deployable controller.
    """
    from tuning.simulation import SimulationEpisodes

    limits = controller_limits(config)
    episodes = SimulationEpisodes(
        generators=tuple((g.type, g.params) for g in config.scenarios.generators),
        rollout_config=rollout_config(config),
        limits=limits,
    )
    codec = ParamCodec(limits)
    return BatchObjective(
        episodes=episodes,
        names=codec.names,
        x0=start_vector(config),
        config=config,
        exporter=ControllerExporter(config),
        pictures=RunPictures(episodes),
    )


def controller_limits(config: TuneConfig) -> ControllerLimits:
    """The feasible set of controllers for the config's robot and search ranges."""
    return ControllerLimits(max_wheel_speed_mps=config.robot.max_wheel_speed_mps,
                            ranges=config.controller.ranges)


def start_vector(config: TuneConfig) -> np.ndarray:
    """(D,) the encoded start controller: the paper baseline, or a controller file projected
    onto the feasible set (``tuning.warmstart``); with ``controller.imitate`` its consequents
    are then fitted to that baseline's driving (``tuning.imitation``)."""
    limits = controller_limits(config)
    codec = ParamCodec(limits)
    if config.controller.start == "paper":
        from tuning.warmstart import project_params

        start = project_params(paper_baseline(), limits)
    else:
        from tuning.warmstart import params_from_controller_file

        start = params_from_controller_file(load_controller(config.controller.start), limits)
    if config.controller.imitate is not None:
        from tuning.imitation import imitation_start

        start = imitation_start(config, start, limits)
    return codec.encode(start)


@dataclass(frozen=True)
class RunPictures:
    """Membership functions before and after, the tuned rule tables, and test trajectories."""

    episodes: Any  # tuning.simulation.SimulationEpisodes
    n_trajectories: int = 3  # test scenarios drawn, each with both controllers

    def __call__(self, x: np.ndarray, x0: np.ndarray, run_dir: Path, test_seed: int) -> list[Path]:
        from fuzzynav.plots.membership import plot_membership_functions, plot_rule_tables
        from fuzzynav.plots.trajectory import plot_episode

        codec = ParamCodec(self.episodes.limits)
        tuned, start = codec.decode(x), codec.decode(x0)
        paths = [
            plot_membership_functions(
                [start, tuned],
                run_dir / "membership.png",
                names=["start (paper baseline)", "tuned"],
                limits=codec.limits,
                title="membership functions before and after",
            ),
            plot_rule_tables(
                tuned, run_dir / "rules.png", limits=codec.limits, title="tuned rule tables"
            ),
        ]
        seeds = scenario_seeds(test_seed, self.n_trajectories)
        kinds = np.arange(len(seeds)) % len(self.episodes.generators)
        world, result = self.episodes.run(np.vstack([x, x0]), seeds, kinds, record=True)
        m = result.metrics
        for i, (label, params) in enumerate((("tuned", tuned), ("start", start))):
            zones = FuzzyNavigator.from_params(params, codec.limits,
                                               self.episodes.rollout_config.robot)
            for j in range(len(seeds)):
                b = i * len(seeds) + j
                outcome = (
                    "arrived" if m.arrived[b] else "collided" if m.collided[b] else "timed out"
                )
                path = run_dir / f"test_{j}_{label}.png"
                plot_episode(
                    world,
                    result.trajectory,
                    b,
                    path,
                    zones=zones,
                    title=f"test scenario {j}, {label}: {outcome}",
                )
                paths.append(path)
        return paths


@dataclass(frozen=True)
class ControllerExporter:
    """(x, path) -> the deployable controller JSON of vector ``x``, with its provenance."""

    config: TuneConfig

    def __call__(self, x: np.ndarray, path: Path, provenance: dict | None = None) -> None:
        limits = controller_limits(self.config)
        params = ParamCodec(limits).decode(np.asarray(x, dtype=float))
        prov = {
            "config": config_record(self.config),
            "fuzzynav_version": __version__,
            **(provenance or {}),
        }
        ctrl = ControllerFile.from_params(
            params,
            limits,
            **ControllerFile.settings_of(rollout_config(self.config)),
            provenance=prov,
        )
        save_controller(path, ctrl)


def _split_count(scenarios: ScenariosConfig, split: Split) -> int:
    if split == "train":
        return scenarios.train.count
    if split == "validation":
        return scenarios.validation.count
    if split == "test":
        return scenarios.test.count
    raise ValueError(f"unknown split {split!r}")
