"""What a run leaves in its folder (``runs/<name>/``) once its search stops (done or stopped).

Selection follows the splits' roles: the candidates (below, plus the warm start) are
re-evaluated together on the validation scenarios, the best there is exported, and that
controller and the warm start are evaluated on the test scenarios, which the search never saw.

The candidates are the ``search.n_validate`` best trials by training cost (the Pareto set with
several objectives) and, for each N in ``search.mean_windows``, the *recombined mean* of the
last N generations: each generation's better half by training cost, weighted as CMA-ES weights
its mean update (log-rank weights, so the one-generation mean is the mean CMA-ES moves to),
averaged over the N generations. A trial's training cost is one draw of a noisy estimate (a few
contacts in P x S episodes decide its rank), so the best trials by training cost are the lucky
ones, and the best of them on validation is luckier again; the mean averages that noise out,
which is why noisy evolution strategies recommend it rather than the best sample.

Files: ``controller.json`` (the selected controller), ``metrics.json`` (per-split metrics of
the selected controller beside the warm start), ``report.md`` (the same as a table),
``history.png``, ``pareto.json`` and ``pareto.png`` (several objectives), ``run.json`` (seeds,
storage, package versions). ``config.yaml``, the resolved config, is written when the run starts.

The set is written whole or not at all, file by file: everything goes to a staging folder
first and is then renamed into place, ``run.json`` last. ``run.json`` and ``metrics.json``
carry one ``run_id``, and ``run.json`` the SHA-256 of every other file of the set, so a reader
(and the next run, :func:`outputs_are_current`) can tell a consistent set from a mix.
"""

from __future__ import annotations

import hashlib
import json
import math
import os
import platform
import shutil
import sys
import uuid
from dataclasses import dataclass
from datetime import UTC, datetime
from importlib import metadata
from pathlib import Path
from typing import Any

import numpy as np
import optuna
from optuna.trial import FrozenTrial, TrialState

from fuzzynav.progress import phase
from fuzzynav.provenance import provenance
from tuning.config import SearchConfig, TuneConfig
from tuning.cost import scalar_cost
from tuning.objective import Evaluation, Objective, Split
from tuning.redact import redact_argv, redact_url
from tuning.study import trial_vector

__all__ = ["PACKAGES", "Candidate", "Selection", "export_results", "outputs_are_current",
           "package_versions", "recombined_mean", "replace_atomically", "validation_candidates",
           "write_json"]

PACKAGES = ("fuzzynav", "numpy", "scipy", "optuna", "cmaes", "joblib", "cvxpy", "pyyaml",
            "matplotlib", "tqdm", "psycopg", "psycopg-binary", "sqlalchemy")


@dataclass(frozen=True)
class Selection:
    """The exported controller and where it came from."""

    trial: int | None  # the study's trial number; None for a recombined mean
    x: np.ndarray  # (D,) its vector
    metrics: dict[str, Any]  # split -> {"tuned": {...}, "baseline": {...}}
    label: str = ""  # "trial 12", or "mean of generations 60-74"


@dataclass(frozen=True)
class Candidate:
    """A vector re-run on validation, and where it came from."""

    label: str  # "trial 12", or "mean of generations 60-74"
    x: np.ndarray  # (D,)
    trial: FrozenTrial | None  # None: a recombined mean

    @staticmethod
    def of(trial: FrozenTrial, names: tuple[str, ...]) -> Candidate:
        return Candidate(f"trial {trial.number}", trial_vector(trial, names), trial)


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
    """JSON with non-finite floats written as null (strict JSON), replaced atomically."""
    replace_atomically(path, json.dumps(_finite(doc), indent=2) + "\n")


def replace_atomically(path: str | Path, text: str) -> None:
    """Write ``text`` to ``path`` through a temporary file and a rename: a kill leaves the old
    file or the new one, never half of one."""
    path = Path(path)
    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    with open(tmp, "w", encoding="utf-8") as f:
        f.write(text)
        f.flush()
        os.fsync(f.fileno())
    os.replace(tmp, path)


def outputs_are_current(study: optuna.Study, run_dir: Path) -> bool:
    """True when ``run_dir`` holds a complete, consistent export of the study as it is now
    (its COMPLETE trials, not interrupted), so that exporting again would change nothing."""
    try:
        run = json.loads((Path(run_dir) / "run.json").read_text(encoding="utf-8"))
        metrics = json.loads((Path(run_dir) / "metrics.json").read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return False
    n_complete = len(study.get_trials(deepcopy=False, states=(TrialState.COMPLETE,)))
    hashes = run.get("outputs") or {}
    return (not run.get("interrupted", True) and metrics.get("run_id") == run.get("run_id")
            and metrics.get("n_complete") == n_complete and bool(hashes)
            and all(_sha256(Path(run_dir) / name) == digest for name, digest in hashes.items()))


def export_results(
    config: TuneConfig,
    objective: Objective,
    study: optuna.Study,
    run_dir: Path,
    *,
    interrupted: bool = False,
    seed: int | None = None,
    resumed: bool = False,
    progress: bool = False,
) -> Selection | None:
    """Select, evaluate and write everything; None when the study has no COMPLETE trial.

    ``progress``: a line when each phase (validation, test, pictures) starts and ends."""
    run_dir.mkdir(parents=True, exist_ok=True)
    run_id = uuid.uuid4().hex
    staging = run_dir / f".export-{run_id}"
    staging.mkdir()
    try:
        selection = _export(config, objective, study, staging, run_id, interrupted, seed,
                            resumed, progress)
        outputs = sorted(p.name for p in staging.iterdir() if p.name != "run.json")
        for name in outputs:
            os.replace(staging / name, run_dir / name)
        os.replace(staging / "run.json", run_dir / "run.json")  # last: it vouches for the rest
    finally:
        shutil.rmtree(staging, ignore_errors=True)
    for stale in run_dir.glob(".export-*"):  # left by a run killed while exporting
        shutil.rmtree(stale, ignore_errors=True)
    return selection


def _export(config: TuneConfig, objective: Objective, study: optuna.Study, run_dir: Path,
            run_id: str, interrupted: bool, seed: int | None, resumed: bool,
            progress: bool) -> Selection | None:
    names = tuple(objective.names)
    complete = [t for t in study.get_trials(deepcopy=False, states=(TrialState.COMPLETE,))
                if set(t.params) == set(names)]
    record = _run_record(config, study, run_dir, complete, seed, interrupted, resumed, run_id)
    if not complete:
        write_json(run_dir / "run.json", record)
        return None
    many = len(study.directions) > 1
    pareto = _pareto_trials(study, complete) if many else []
    if many:
        _write_pareto(objective, study, pareto, complete, names, run_dir)
    candidates = _candidates(config, complete, pareto, names)
    X = np.stack([c.x for c in candidates])
    baseline = np.asarray(objective.x0, dtype=float)[None, :]
    n_val = config.scenarios.validation.count
    with phase(f"validation: {len(X) + 1} controllers x {n_val} scenarios", enabled=progress):
        validation = objective.evaluate(np.vstack([X, baseline]),
                                        _split_seed(config, "validation"), "validation")
    cost = _scalar(config, validation)
    best = int(np.argmin(cost[:-1]))
    chosen = candidates[best]
    with phase(f"test: 2 controllers x {config.scenarios.test.count} scenarios",
               enabled=progress):
        test = objective.evaluate(np.vstack([X[best:best + 1], baseline]),
                                  _split_seed(config, "test"), "test")
    trial = chosen.trial
    train_row = ({} if trial is None else
                 {"cost": trial.values[0] if not many else None, "values": list(trial.values),
                  **trial.user_attrs.get("metrics", {})})
    metrics = {
        "run_id": run_id,
        "study": study.study_name,
        "selected_trial": None if trial is None else trial.number,
        "selected": chosen.label,
        "n_complete": len(complete),
        "interrupted": interrupted,
        "objectives": list(objective.objective_names),
        "train": {"tuned": train_row},
        "validation": {"tuned": _row(config, validation, best),
                       "baseline": _row(config, validation, -1),
                       "candidates": [c.label for c in candidates],
                       "candidate_costs": [float(v) for v in cost[:-1]]},
        "test": {"tuned": _row(config, test, 0), "baseline": _row(config, test, 1),
                 "by_family": _by_family(config, test)},
    }
    write_json(run_dir / "metrics.json", metrics)
    replace_atomically(run_dir / "report.md", _report(config, metrics))
    objective.export(X[best], run_dir / "controller.json")
    with phase("pictures", enabled=progress):
        _plot(study, complete, run_dir, objective)
        draw = getattr(objective, "draw", None)
        if draw is not None:
            draw(X[best], run_dir, _split_seed(config, "test"))
    record["outputs"] = {p.name: _sha256(p) for p in sorted(run_dir.iterdir())
                         if p.name != "run.json"}
    write_json(run_dir / "run.json", record)
    return Selection(trial=None if trial is None else trial.number, x=X[best], metrics=metrics,
                     label=chosen.label)


def _candidates(config: TuneConfig, complete: list[FrozenTrial], pareto: list[FrozenTrial],
                names: tuple[str, ...]) -> list[Candidate]:
    """What is re-run on validation (module docstring): the Pareto set, or
    :func:`validation_candidates`; plus the warm start, so that the export is never worse on
    validation than where it began."""
    if pareto:
        out = [Candidate.of(t, names) for t in pareto]
    else:
        out = validation_candidates(config.search, complete, names)
    taken = {c.trial.number for c in out if c.trial is not None}
    for t in [t for t in complete if t.user_attrs.get("warm_start")][:1]:
        if t.number not in taken:
            out.append(Candidate.of(t, names))
    return out


def validation_candidates(search: SearchConfig, complete: list[FrozenTrial],
                          names: tuple[str, ...]) -> list[Candidate]:
    """The ``search.n_validate`` best trials by training value (non-finite last), then the
    recombined mean of each of ``search.mean_windows`` (single objective; the module
    docstring). The controller's and the baselines' tuning both validate these."""
    ranked = sorted(complete, key=lambda t: (not math.isfinite(t.values[0]), t.values[0]))
    out = [Candidate.of(t, names) for t in ranked[: search.n_validate]]
    for window in search.mean_windows:
        mean = recombined_mean(complete, names, window)
        if mean is not None:
            out.append(Candidate(mean[0], mean[1], None))
    return out


def recombined_mean(trials: list[FrozenTrial], names: tuple[str, ...],
                    window: int) -> tuple[str, np.ndarray] | None:
    """The label and (D,) vector of the recombined mean of the last ``window`` generations
    (module docstring), or None if no generation has two finite trials.

    A generation here is a batch evaluated on common scenarios (one ``generation_seed``), so
    the batches of several workers are each ranked on their own.

    Generation g's mean is ``sum_i w_i x_(i)`` over its better half ``mu = P // 2`` ranked by
    the first objective, with ``w_i`` proportional to ``ln(mu + 1/2) - ln(i)`` (CMA-ES's
    default recombination weights).
    """
    # A generation is one batch on common scenarios: its generation seed (two workers of one
    # study may number their batches alike, but never seed them alike).
    batches: dict[tuple[int, int], list[FrozenTrial]] = {}
    for t in trials:
        g = t.user_attrs.get("generation")
        if g is not None and not t.user_attrs.get("warm_start") and math.isfinite(t.values[0]):
            key = (int(g), int(t.user_attrs.get("generation_seed", -1)))
            batches.setdefault(key, []).append(t)
    keys = sorted((k for k, ts in batches.items() if len(ts) >= 2),
                  key=lambda k: (k[0], min(t.number for t in batches[k])))[-window:]
    if not keys:
        return None
    means = []
    for key in keys:
        ranked = sorted(batches[key], key=lambda t: t.values[0])
        mu = len(ranked) // 2
        w = np.log(mu + 0.5) - np.log(np.arange(1, mu + 1))
        x = np.stack([trial_vector(t, names) for t in ranked[:mu]])  # (mu, D)
        means.append(w @ x / w.sum())
    first, last = keys[0][0], keys[-1][0]
    span = f"generation {last}" if first == last else f"generations {first}-{last}"
    return f"mean of {span}", np.mean(means, axis=0)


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


def _by_family(config: TuneConfig, evaluation: Evaluation) -> dict[str, Any]:
    """Success, collision and timeout rates of the tuned controller (row 0) and the warm start
    (row 1) on each family's scenarios of the split; the held-out families marked."""
    m = evaluation.metrics
    if not m or not all(k in m for k in ("arrived", "collision", "timeout")):
        return {}
    kinds = np.asarray(evaluation.kinds)
    out: dict[str, Any] = {}
    for f, name in enumerate(config.scenarios.families):
        sel = kinds == f
        if not sel.any():
            continue
        out[name] = {"n_scenarios": int(sel.sum()),
                     "held_out": config.scenarios.generators[f].type in config.scenarios.held_out}
        for who, i in (("tuned", 0), ("baseline", 1)):
            out[name][who] = {key: float(np.mean(np.asarray(m[metric])[i, sel]))
                              for key, metric in (("success", "arrived"),
                                                  ("collision", "collision"),
                                                  ("timeout", "timeout"))}
    return out


def _split_seed(config: TuneConfig, split: Split) -> int:
    return getattr(config.scenarios, split).seed


def _report(config: TuneConfig, metrics: dict[str, Any]) -> str:
    columns = ["cost", "success", "collision", "timeout", "path_ratio"]
    lines = [f"# {config.name}: tuned controller against the warm start", "",
             f"Selected {metrics['selected']} of {metrics['n_complete']} complete trials "
             f"(study `{metrics['study']}`), chosen on the validation split among "
             f"{', '.join(metrics['validation']['candidates'])}. Run `{metrics['run_id']}`.",
             "",
             "| split | controller | scenarios | " + " | ".join(columns) + " |",
             "|---|---|---|" + "---|" * len(columns)]
    for split in ("validation", "test"):
        for who in ("tuned", "baseline"):
            row = metrics[split][who]
            cells = [_cell(row.get(c)) for c in columns]
            lines.append(f"| {split} | {who} | {row['n_scenarios']} | " + " | ".join(cells) + " |")
    families = metrics["test"].get("by_family", {})
    if len(families) > 1:
        lines += ["", "Test split by family:", "",
                  "| family | controller | scenarios | success | collision | timeout |",
                  "|---|---|---|---|---|---|"]
        for name, entry in families.items():
            label = f"{name} (held out of tuning)" if entry["held_out"] else name
            for who in ("tuned", "baseline"):
                row = entry[who]
                lines.append(f"| {label} | {who} | {entry['n_scenarios']} | "
                             + " | ".join(_cell(row[c]) for c in ("success", "collision",
                                                                  "timeout")) + " |")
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


def _run_record(config: TuneConfig, study: optuna.Study, run_dir: Path,
                complete: list[FrozenTrial], seed: int | None, interrupted: bool,
                resumed: bool, run_id: str) -> dict[str, Any]:
    generation_seeds = sorted({int(t.user_attrs["generation_seed"]) for t in complete
                               if "generation_seed" in t.user_attrs})
    doc = {
        "run_id": run_id,  # also in metrics.json; "outputs" hashes the rest of the set
        "written": datetime.now(UTC).isoformat(timespec="seconds"),
        "study": study.study_name,
        "storage": redact_url(config.storage.url) or str(config.run_dir / "journal.log"),
        "interrupted": interrupted,
        "resumed": resumed,  # the study held trials when this run began (a resume or a join)
        "n_jobs": config.n_jobs,
        "seeds": {
            "worker": config.search.seed if seed is None else seed,
            "train": config.scenarios.train.seed,
            "train_resample": config.scenarios.train.resample,
            "validation": config.scenarios.validation.seed,
            "test": config.scenarios.test.seed,
            "generations": generation_seeds,
        },
        "command": redact_argv(sys.argv),
        "versions": package_versions(),
        "provenance": provenance(),  # the machine and the numerical code paths
    }
    return doc


def _sha256(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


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
