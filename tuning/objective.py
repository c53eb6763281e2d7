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
from typing import Literal, Protocol

import numpy as np

from tuning.config import ScenariosConfig, TuneConfig
from tuning.cost import objective_values, summarise
from tuning.parallel import EpisodeFn, benchmark_generation, run_batch, scenario_seeds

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
        kinds = np.arange(count) % len(self.config.scenarios.generators)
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
        kinds = np.arange(count) % len(self.config.scenarios.generators)
        return benchmark_generation(self.episodes, X, seeds, n_jobs, repeats, kinds)

    def export(self, x: np.ndarray, path: Path) -> None:
        if self.exporter is not None:
            self.exporter(np.asarray(x, dtype=float), path)
        else:
            write_vector_json(x, self.names, path)


def write_vector_json(x: np.ndarray, names: Sequence[str], path: Path) -> None:
    """The fallback export: the named unit-box coordinates of a vector."""
    doc = {"format": "fuzzynav-vector/1", "coordinates": dict(zip(names, map(float, x),
                                                                   strict=True))}
    Path(path).write_text(json.dumps(doc, indent=2) + "\n", encoding="utf-8")


def build_objective(config: TuneConfig) -> BatchObjective:
    """The real objective for ``config``: the batched simulator behind the parameter codec.

    To wire (the only place that needs to know the simulator, codec and baselines):

    - ``episodes``: a picklable callable ``(X (p, D), seeds (s,) uint64, kinds (s,) int) ->
      {metric: (p, s)}`` that decodes each row with the codec, builds scenario ``j`` with
      generator ``config.scenarios.generators[kinds[j]]`` (``.type`` its registered name,
      ``.params`` its Params) from ``numpy.random.default_rng(seeds[j])`` (its noise too),
      rolls the p x s episodes out with ``config.robot`` and ``config.lidar``, and returns the
      metrics listed in :mod:`tuning.cost`;
    - ``names``: the codec's D coordinate names;
    - ``x0``: the codec's encoding of ``config.controller.start`` (the paper baseline or the
      controller JSON at that path);
    - ``exporter``: vector -> deployable controller JSON.
    """
    raise NotImplementedError(
        "the simulator objective is not wired yet: fill in tuning.objective.build_objective"
    )


def _split_count(scenarios: ScenariosConfig, split: Split) -> int:
    if split == "train":
        return scenarios.train.count
    if split == "validation":
        return scenarios.validation.count
    if split == "test":
        return scenarios.test.count
    raise ValueError(f"unknown split {split!r}")
