"""What a run leaves in ``results/<name>/`` once its search stops (finished or interrupted).

Selection follows the splits' roles: the best trials by training cost (plus the warm start)
are re-evaluated together on the validation scenarios, the best there is exported, and that
controller and the warm start are evaluated on the test scenarios, which the search never saw.

Files: ``controller.json`` (the selected controller), ``metrics.json`` (per-split metrics of
the selected controller beside the warm start), ``report.md`` (the same as a table),
``history.png``, ``pareto.json`` and ``pareto.png`` (several objectives), ``run.json`` (seeds,
storage, package versions). ``config.yaml``, the resolved config, is written when the run starts.
"""

from __future__ import annotations

import json
import math
import platform
import sys
from dataclasses import dataclass
from datetime import UTC, datetime
from importlib import metadata
from pathlib import Path
from typing import Any

import numpy as np
import optuna
from optuna.trial import FrozenTrial, TrialState

from tuning.config import TuneConfig
from tuning.cost import scalar_cost
from tuning.objective import Evaluation, Objective, Split
from tuning.storage import redact_url
from tuning.study import trial_vector

__all__ = ["PACKAGES", "Selection", "export_results", "package_versions", "write_json"]

PACKAGES = ("fuzzynav", "numpy", "scipy", "optuna", "cmaes", "joblib", "cvxpy", "pyyaml",
            "matplotlib", "tqdm", "psycopg2-binary", "sqlalchemy")


@dataclass(frozen=True)
class Selection:
    """The exported controller and where it came from."""

    trial: int  # the study's trial number
    x: np.ndarray  # (D,) its vector
    metrics: dict[str, Any]  # split -> {"tuned": {...}, "baseline": {...}}


def package_versions(names: tuple[str, ...] = PACKAGES) -> dict[str, str | None]:
    """Installed versions of the packages a result depends on (None when absent)."""
    out: dict[str, str | None] = {"python": platform.python_version()}
    for name in names:
        try:
            out[name] = metadata.version(name)
        except metadata.PackageNotFoundError:
            out[name] = None
    return out


def write_json(path: str | Path, doc: Any) -> None:
    """JSON with non-finite floats written as null (strict JSON)."""
    Path(path).write_text(json.dumps(_finite(doc), indent=2) + "\n", encoding="utf-8")


def export_results(
    config: TuneConfig,
    objective: Objective,
    study: optuna.Study,
    run_dir: Path,
    *,
    interrupted: bool = False,
    seed: int | None = None,
) -> Selection | None:
    """Select, evaluate and write everything; None when the study has no COMPLETE trial."""
    run_dir.mkdir(parents=True, exist_ok=True)
    names = tuple(objective.names)
    complete = [t for t in study.get_trials(deepcopy=False, states=(TrialState.COMPLETE,))
                if set(t.params) == set(names)]
    _write_run_record(config, study, run_dir, complete, seed, interrupted)
    if not complete:
        return None
    many = len(study.directions) > 1
    pareto = _pareto_trials(study, complete) if many else []
    if many:
        _write_pareto(objective, study, pareto, complete, names, run_dir)
    candidates = _candidates(config, complete, pareto)
    X = np.stack([trial_vector(t, names) for t in candidates])
    baseline = np.asarray(objective.x0, dtype=float)[None, :]
    validation = objective.evaluate(np.vstack([X, baseline]), _split_seed(config, "validation"),
                                    "validation")
    cost = _scalar(config, validation)
    best = int(np.argmin(cost[:-1]))
    chosen = candidates[best]
    test = objective.evaluate(np.vstack([X[best:best + 1], baseline]),
                              _split_seed(config, "test"), "test")
    train_row = {"cost": chosen.values[0] if not many else None,
                 "values": list(chosen.values), **chosen.user_attrs.get("metrics", {})}
    metrics = {
        "study": study.study_name,
        "selected_trial": chosen.number,
        "n_complete": len(complete),
        "interrupted": interrupted,
        "objectives": list(objective.objective_names),
        "train": {"tuned": train_row},
        "validation": {"tuned": _row(config, validation, best),
                       "baseline": _row(config, validation, -1),
                       "candidates": [t.number for t in candidates]},
        "test": {"tuned": _row(config, test, 0), "baseline": _row(config, test, 1)},
    }
    write_json(run_dir / "metrics.json", metrics)
    (run_dir / "report.md").write_text(_report(config, metrics), encoding="utf-8")
    objective.export(X[best], run_dir / "controller.json")
    _plot(study, complete, run_dir, objective)
    draw = getattr(objective, "draw", None)
    if draw is not None:
        draw(X[best], run_dir, _split_seed(config, "test"))
    return Selection(trial=chosen.number, x=X[best], metrics=metrics)


def _candidates(config: TuneConfig, complete: list[FrozenTrial],
                pareto: list[FrozenTrial]) -> list[FrozenTrial]:
    """The trials re-run on validation: the Pareto set, or the best by training value; plus
    the warm start, so that the export is never worse on validation than where it began."""
    if pareto:
        chosen = list(pareto)
    else:
        ranked = sorted(complete, key=lambda t: (not math.isfinite(t.values[0]), t.values[0]))
        chosen = ranked[: config.search.n_validate]
    warm = [t for t in complete if t.user_attrs.get("warm_start")]
    for t in warm[:1]:
        if t.number not in {c.number for c in chosen}:
            chosen.append(t)
    return chosen


def _pareto_trials(study: optuna.Study, complete: list[FrozenTrial]) -> list[FrozenTrial]:
    best = {t.number for t in study.best_trials}
    return [t for t in complete if t.number in best]


def _write_pareto(objective: Objective, study: optuna.Study, pareto: list[FrozenTrial],
                  complete: list[FrozenTrial], names: tuple[str, ...], run_dir: Path) -> None:
    doc = {
        "objectives": list(objective.objective_names),
        "trials": [{"number": t.number, "values": list(t.values),
                    "metrics": t.user_attrs.get("metrics", {}),
                    "coordinates": {n: t.params[n] for n in names}} for t in pareto],
    }
    write_json(run_dir / "pareto.json", doc)
    from fuzzynav.plots.history import plot_pareto

    values = np.array([t.values for t in complete], dtype=float)
    front = {t.number for t in pareto}
    plot_pareto(values, np.array([t.number in front for t in complete]), run_dir / "pareto.png",
                labels=list(objective.objective_names)[:2])


def _scalar(config: TuneConfig, evaluation: Evaluation) -> np.ndarray:
    if evaluation.metrics:
        return scalar_cost(evaluation.metrics, config.cost)
    values = np.asarray(evaluation.values, dtype=float)
    return values if values.ndim == 1 else values[:, 0]


def _row(config: TuneConfig, evaluation: Evaluation, i: int) -> dict[str, Any]:
    summary = evaluation.summary()
    row: dict[str, Any] = {"cost": float(_scalar(config, evaluation)[i])}
    row.update({name: float(value[i]) for name, value in summary.items()})
    row["n_scenarios"] = int(evaluation.seeds.shape[0])
    return row


def _split_seed(config: TuneConfig, split: Split) -> int:
    return getattr(config.scenarios, split).seed


def _report(config: TuneConfig, metrics: dict[str, Any]) -> str:
    columns = ["cost", "success", "collision", "timeout", "path_ratio"]
    lines = [f"# {config.name}: tuned controller against the warm start", "",
             f"Selected trial {metrics['selected_trial']} of {metrics['n_complete']} complete "
             f"trials (study `{metrics['study']}`), chosen on the validation split.", "",
             "| split | controller | scenarios | " + " | ".join(columns) + " |",
             "|---|---|---|" + "---|" * len(columns)]
    for split in ("validation", "test"):
        for who in ("tuned", "baseline"):
            row = metrics[split][who]
            cells = [_cell(row.get(c)) for c in columns]
            lines.append(f"| {split} | {who} | {row['n_scenarios']} | " + " | ".join(cells) + " |")
    lines += ["", f"Baseline: `{config.controller.start}`. Regenerate with "
              f"`fuzzynav tune <config>`; the resolved config is `config.yaml`.", ""]
    return "\n".join(lines)


def _cell(value: Any) -> str:
    return "-" if value is None else f"{value:.4g}"


def _plot(study: optuna.Study, complete: list[FrozenTrial], run_dir: Path,
          objective: Objective) -> None:
    from fuzzynav.plots.history import plot_history

    plot_history([t.number for t in complete], [t.values[0] for t in complete],
                 run_dir / "history.png",
                 generations=[t.user_attrs.get("generation", 0) for t in complete],
                 label=objective.objective_names[0], title=study.study_name)


def _write_run_record(config: TuneConfig, study: optuna.Study, run_dir: Path,
                      complete: list[FrozenTrial], seed: int | None, interrupted: bool) -> None:
    generation_seeds = sorted({int(t.user_attrs["generation_seed"]) for t in complete
                               if "generation_seed" in t.user_attrs})
    doc = {
        "written": datetime.now(UTC).isoformat(timespec="seconds"),
        "study": study.study_name,
        "storage": redact_url(config.storage.url) or str(run_dir / "journal.log"),
        "interrupted": interrupted,
        "n_jobs": config.n_jobs,
        "seeds": {
            "worker": config.search.seed if seed is None else seed,
            "train": config.scenarios.train.seed,
            "train_resample": config.scenarios.train.resample,
            "validation": config.scenarios.validation.seed,
            "test": config.scenarios.test.seed,
            "generations": generation_seeds,
        },
        "command": sys.argv,
        "versions": package_versions(),
    }
    write_json(run_dir / "run.json", doc)


def _finite(obj: Any) -> Any:
    if isinstance(obj, float):
        return obj if math.isfinite(obj) else None
    if isinstance(obj, np.floating | np.integer):
        return _finite(obj.item())
    if isinstance(obj, dict):
        return {str(k): _finite(v) for k, v in obj.items()}
    if isinstance(obj, list | tuple):
        return [_finite(v) for v in obj]
    return obj
