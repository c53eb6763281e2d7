"""``fuzzynav tune-baseline dwa|mppi CONFIG``: tune a baseline's weights as the controller is
tuned.

The same config gives the same scenarios (train, validation), the same robot, lidar,
perception and noise, the same cost, the same sampler and the same budget
(``search.generations x search.population`` plus the warm start) as ``fuzzynav tune``; only the
parameter vector differs: the baseline's named weights in their unit box (its registered
codec, ``fuzzynav.baselines.DwaCodec`` or ``MppiCodec``). The loop is
:func:`tuning.study.run_search`; the study lives
in its own journal, ``<run dir>/<baseline>-journal.log``, so rerunning resumes it and the
controller's study is never touched. Selection follows ``tuning.export``: the best
``search.n_validate`` trials by training cost, the recombined means of ``search.mean_windows``
and the warm start are re-run on the validation split and the best there is written to
``<run dir>/<baseline>.json``;
``<run dir>/<baseline>-report.md`` puts its validation and test metrics beside the defaults'.

Each generation is one batched rollout of population x scenarios (:class:`BaselineEpisodes`), split
over ``n_jobs`` processes by :func:`tuning.parallel.run_batch`, exactly as the controller's.
"""

from __future__ import annotations

import argparse
import dataclasses
import sys
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from fuzzynav.baselines import BASELINES, Baseline, get_baseline
from fuzzynav.sim.noise import ScenarioNoise
from fuzzynav.sim.rollout import RolloutConfig, RolloutResult, rollout
from fuzzynav.sim.world import World, tile_world
from tuning.config import TuneConfig
from tuning.objective import BatchObjective, Evaluation
from tuning.simulation import rollout_config

__all__ = ["TUNABLE", "BaselineEpisodes", "benchmark_baseline", "build_baseline_objective",
           "tune_baseline"]

HELP = "Tune a baseline's weights like a controller."

TUNABLE = tuple(name for name, b in BASELINES.items() if b.tunable)  # ("dwa", "mppi")


def _tunable(name: str) -> Baseline:
    if name not in TUNABLE:
        raise ValueError(f"baseline {name!r} has no weights to tune; tunable: {list(TUNABLE)}")
    return get_baseline(name)


@dataclass(frozen=True)
class BaselineEpisodes:
    """Picklable ``(X (p, D), seeds (s,), kinds (s,)) -> {metric: (p, s)}`` for a baseline's
    weights (``name``, a registered tunable baseline).

    Like ``tuning.simulation.SimulationEpisodes``: every candidate drives every scenario in ONE
    rollout of ``p * s`` episodes, candidate index outer (``tile_world``), each candidate's
    weights repeated over its scenarios; scenario ``j``'s world and noise come from ``seeds[j]``
    alone (``ScenarioNoise``), so episode ``(i, j)`` depends only on ``X[i]``, ``seeds[j]`` and
    ``kinds[j]`` (the episode-function contract of ``tuning.parallel``).
    """

    name: str  # the registered baseline
    generators: tuple[tuple[str, Any], ...]  # (registered scenario name, its Params)
    rollout_config: RolloutConfig  # robot, lidar, perception, time limit, noise

    def run(self, X: np.ndarray, seeds: np.ndarray, kinds: np.ndarray | None = None,
            record: bool = False) -> tuple[World, RolloutResult]:
        """The rollout of every candidate on every scenario, candidate index outer."""
        from fuzzynav.sim.scenarios import scenario_batch

        X = np.atleast_2d(np.asarray(X, dtype=float))
        seeds = np.asarray(seeds, dtype=np.uint64)
        world = tile_world(scenario_batch(self.generators, seeds, kinds), len(X))
        baseline = _tunable(self.name)
        index = np.repeat(np.arange(len(X)), len(seeds))  # (P S,) candidate index outer
        weights = baseline.codec().decode(X).take(index)
        policy = baseline.policy(self.rollout_config.robot, dataclasses.asdict(weights))
        config = dataclasses.replace(self.rollout_config, record=record)
        return world, rollout(world, policy, config, ScenarioNoise(seeds, len(X)))

    def __call__(self, X: np.ndarray, seeds: np.ndarray,
                 kinds: np.ndarray | None = None) -> dict[str, np.ndarray]:
        from tuning.simulation import episode_metrics

        X = np.atleast_2d(np.asarray(X, dtype=float))
        metrics = episode_metrics(self.run(X, seeds, kinds)[1])
        return {k: v.reshape(len(X), len(seeds)) for k, v in metrics.items()}


def build_baseline_objective(config: TuneConfig, name: str = "dwa") -> BatchObjective:
    """The objective over a baseline's weights, on the config's scenarios and cost."""
    baseline = _tunable(name)
    codec = baseline.codec()
    episodes = BaselineEpisodes(
        name=name,
        generators=tuple((g.type, g.params) for g in config.scenarios.generators),
        rollout_config=rollout_config(config),
    )

    def export(x: np.ndarray, path: Path) -> None:
        baseline.save_weights(path, codec.decode(x), {"config": config.name})

    return BatchObjective(episodes=episodes, names=codec.names,
                          x0=codec.encode(codec.params_type()), config=config, exporter=export)


def benchmark_baseline(config: TuneConfig, name: str = "dwa", n_jobs: int | None = None,
                       repeats: int = 1) -> dict[str, float]:
    """Wall time [s] of one training generation (population x train scenarios, around each
    warm start) for the baseline and for the fuzzy controller, measured one after the other
    in this run with ``n_jobs`` processes (default: the config's); best of ``repeats`` after a
    warm-up (``BatchObjective.benchmark``)."""
    from tuning.objective import build_objective

    jobs = config.n_jobs if n_jobs is None else n_jobs
    times = {}
    for label, objective in ((name, build_baseline_objective(config, name)),
                             ("controller", build_objective(config))):
        times[label] = objective.benchmark((jobs,), repeats=repeats)[jobs]
    return times


def _baseline_config(config: TuneConfig, name: str) -> TuneConfig:
    """The config with the baseline's own journal and study name (the controller's untouched)."""
    url = config.storage.url
    if url is None:
        url = str(config.run_dir / f"{name}-journal.log")
    storage = dataclasses.replace(config.storage, url=url, study=f"{config.study_name}-{name}")
    return dataclasses.replace(config, storage=storage)


def tune_baseline(config: TuneConfig, name: str = "dwa", progress: bool | None = None,
                  objective: BatchObjective | None = None) -> Path:
    """Run (or resume) the baseline's search, select on validation, write ``<name>.json``."""
    import optuna
    from optuna.trial import TrialState

    from fuzzynav.progress import Progress, phase
    from tuning.export import validation_candidates
    from tuning.storage import claim_journal, open_storage
    from tuning.study import run_search

    objective = objective or build_baseline_objective(config, name)
    tuned = _baseline_config(config, name)
    run_dir = config.run_dir
    run_dir.mkdir(parents=True, exist_ok=True)
    optuna.logging.set_verbosity(optuna.logging.WARNING)
    storage = open_storage(tuned.storage.url, run_dir)
    claim = claim_journal(tuned.storage.url, run_dir)
    bar = Progress(config.search.budget, f"{config.name} {name}", "trials", enabled=progress)

    def update(study: optuna.Study, n_complete: int) -> None:
        values = [t.values[0] for t in study.get_trials(deepcopy=False,
                                                         states=(TrialState.COMPLETE,))]
        bar.update(n_complete, best=min(values) if values else None)

    try:
        outcome = run_search(tuned, objective, storage, sole_writer=claim is not None,
                             on_generation=update)
    finally:
        bar.close()
        if claim is not None:
            claim.close()
    trials = [t for t in outcome.study.get_trials(deepcopy=False, states=(TrialState.COMPLETE,))]
    if not trials:
        raise RuntimeError("no trial completed")
    candidates = validation_candidates(config.search, trials, tuple(objective.names))
    X = np.vstack([*(c.x for c in candidates), objective.x0])
    with phase(f"{name} validation: {len(X)} weight sets x {config.scenarios.validation.count} "
               "scenarios", enabled=progress is not False):
        validation = objective.evaluate(X, config.scenarios.validation.seed, "validation")
    values = np.asarray(validation.values, dtype=float).reshape(len(X), -1)[:, 0]
    values = np.where(np.isnan(values), np.inf, values)
    best = int(np.argmin(values))
    trial = candidates[best].trial if best < len(candidates) else None
    summary = {k: _finite(v[best]) for k, v in validation.summary().items()}
    provenance = {
        "config": config.name,
        "baseline": name,
        "study": tuned.storage.study,
        "complete_trials": outcome.n_complete,
        "budget": config.search.budget,
        "selected": candidates[best].label if best < len(candidates) else "defaults",
        "trial": trial.number if trial is not None else None,
        "train_cost": float(trial.values[0]) if trial is not None else None,
        "validation_cost": float(values[best]),
        "validation_cost_of_defaults": float(values[-1]),
        "validation_metrics": summary,
        "unit_vector": X[best].tolist(),
    }
    path = run_dir / f"{name}.json"
    get_baseline(name).save_weights(path, get_baseline(name).codec().decode(X[best]), provenance)
    pair = np.vstack([X[best], objective.x0])  # (2, D): tuned, defaults
    with phase(f"{name} test: 2 weight sets x {config.scenarios.test.count} scenarios",
               enabled=progress is not False):
        test = objective.evaluate(pair, config.scenarios.test.seed, "test")
    rows = {"validation": _split_rows(validation, [best, len(X) - 1]),
            "test": _split_rows(test, [0, 1])}
    _write_report(run_dir / f"{name}-report.md", config, name, provenance, rows)
    return path


# (metric key, label) of the report's table; rates and means over a split's scenarios.
_REPORT_METRICS = (
    ("cost", "cost (the tuner's)"),
    ("success", "success rate"),
    ("collision", "collision rate"),
    ("timeout", "timeout rate"),
    ("path_ratio", "path-length ratio"),
    ("time_to_goal_s", "time to goal, arrivals [s]"),
    ("clearance_m", "minimum clearance [m]"),
    ("smoothness", "mean abs jerk [m/s^3]"),
)


def _split_rows(evaluation: Evaluation, index: list[int]) -> list[dict[str, float | None]]:
    """The report's metrics of candidates ``index`` (tuned, defaults) of one evaluation."""
    cost = np.asarray(evaluation.values, dtype=float)
    cost = cost if cost.ndim == 1 else cost[:, 0]
    summary = evaluation.summary()
    arrivals = np.asarray(evaluation.metrics["time_to_goal_s"], dtype=float)
    out = []
    for i in index:
        row = {key: _finite(summary[key][i]) for key, _ in _REPORT_METRICS
               if key in summary and key != "time_to_goal_s"}
        row["cost"] = _finite(cost[i])
        finite = arrivals[i][np.isfinite(arrivals[i])]
        row["time_to_goal_s"] = float(finite.mean()) if finite.size else None
        row["episodes"] = float(len(evaluation.seeds))
        out.append(row)
    return out


def _write_report(path: Path, config: TuneConfig, name: str, provenance: dict[str, Any],
                  rows: dict[str, list[dict[str, float | None]]]) -> None:
    """A short Markdown page: the tuned weights' metrics beside the defaults', per split."""
    def cell(value: float | None) -> str:
        return "n/a" if value is None else f"{value:.3f}"

    codec = get_baseline(name).codec()
    tuned, default = codec.decode(np.asarray(provenance["unit_vector"])), codec.params_type()
    lines = [
        f"# {name}: tuned weights beside the defaults ({config.name})",
        "",
        f"Study `{provenance['study']}`: {provenance['complete_trials']} complete trials "
        f"(budget {provenance['budget']}); selected "
        + ("the default weights" if provenance["selected"] == "defaults"
           else provenance["selected"])
        + f" on the validation split. Weights: `{name}.json`.",
        "",
    ]
    for split, (mine, defaults) in rows.items():
        lines += [f"## {split} ({int(mine['episodes'] or 0)} scenarios)", "",
                  f"| metric | tuned {name} | default {name} |", "|---|---|---|"]
        lines += [f"| {label} | {cell(mine.get(key))} | {cell(defaults.get(key))} |"
                  for key, label in _REPORT_METRICS]
        lines.append("")
    lines += ["## weights", "", "| weight | tuned | default |", "|---|---|---|"]
    lines += [f"| {n} | {getattr(tuned, n):.4g} | {getattr(default, n):.4g} |"
              for n in codec.names]
    path.write_text("\n".join(lines) + "\n", encoding="utf-8")


def _finite(value: float) -> float | None:
    value = float(value)
    return value if np.isfinite(value) else None  # JSON has no NaN


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("baseline", choices=TUNABLE, help="the baseline whose weights to tune")
    parser.add_argument("config", help="YAML config, e.g. configs/warehouse.yaml")
    parser.add_argument("--out", metavar="DIR",
                        help="run directory (default: runs/<name>); writes <baseline>.json")
    parser.add_argument("--n-jobs", type=int, metavar="N",
                        help="processes per generation (default: the config's n_jobs)")
    parser.add_argument("--generations", type=int, metavar="N",
                        help="override search.generations (the comparison is then no longer "
                             "at the controller's budget)")
    parser.add_argument("--population", type=int, metavar="N", help="override search.population")
    parser.add_argument("--no-progress", action="store_true", help="no progress bar")
    parser.add_argument("--benchmark", action="store_true",
                        help="only time one generation of the baseline beside one of the fuzzy "
                             "controller (same population, scenarios and processes), then exit")


def run(args: argparse.Namespace) -> int:
    from tuning.config import ConfigError, load_config

    overrides: dict[str, object] = {}
    if args.n_jobs is not None:
        overrides["n_jobs"] = args.n_jobs
    if args.generations is not None:
        overrides["search.generations"] = args.generations
    if args.population is not None:
        overrides["search.population"] = args.population
    try:
        if args.out is not None:
            overrides.update(load_config(args.config).out_overrides(args.out))
        config = load_config(args.config, overrides)
    except (ConfigError, OSError) as err:
        print(f"fuzzynav tune-baseline: {err}", file=sys.stderr)
        return 2
    if args.benchmark:
        times = benchmark_baseline(config, args.baseline)
        ratio = times[args.baseline] / times["controller"]
        size = f"{config.search.population} candidates x {config.scenarios.train.count} scenarios"
        print(f"one generation ({size}, {config.n_jobs} process(es)): "
              f"{args.baseline} {times[args.baseline]:.2f} s, fuzzy controller "
              f"{times['controller']:.2f} s; ratio {ratio:.2f}x")
        return 0
    path = tune_baseline(config, args.baseline,
                         progress=False if args.no_progress else None)
    print(f"{args.baseline} weights: {path}", file=sys.stderr)
    return 0
