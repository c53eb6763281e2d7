"""The search loop: ask a whole population, evaluate it in one batch, tell every trial.

Order of events in :func:`run_search`:

1. open (or resume) the study named ``config.study_name`` in ``storage``, with one minimised
   direction per objective and the sampler of ``search.sampler``;
2. finish the trials that a dead process left RUNNING (evaluate them with their recorded
   generation seed and tell them; those whose params were not all written are failed);
3. a fresh study gets the warm start as its first trial, evaluated alone;
4. until the study holds ``search.budget`` trials: ask one population, evaluate it with one
   ``objective.evaluate(X, generation_seed)`` call, and tell each trial as soon as its batch
   returns, so that an interruption loses nothing already told.

Every trial carries the D named coordinates as float params in [0, 1] (what optuna-dashboard
shows), and user attrs ``generation``, ``generation_seed``, ``worker`` and ``metrics``. All
candidates of a generation share its seed (common random numbers). NaN values become +inf.
A stop request (the first Ctrl-C) ends the loop after the current generation.
"""

from __future__ import annotations

import math
import os
import socket
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np
import optuna
from optuna.distributions import FloatDistribution
from optuna.storages import BaseStorage
from optuna.trial import FrozenTrial, TrialState

from tuning.config import TuneConfig
from tuning.objective import Evaluation, Objective
from tuning.samplers import build_sampler

__all__ = [
    "SearchOutcome",
    "StopFlag",
    "generation_seed",
    "open_study",
    "run_search",
    "trial_vector",
    "worker_id",
]

_POLL_S = 0.5  # [s]
# How long to wait for another worker's first result before sampling without one [s].
_FIRST_RESULT_WAIT_S = 300.0


class StopFlag:
    """Set from a signal handler to ask the loop to stop after the current generation."""

    def __init__(self) -> None:
        self.requested = False

    def set(self) -> None:
        self.requested = True


@dataclass(frozen=True)
class SearchOutcome:
    """How a call to :func:`run_search` ended."""

    study: optuna.Study
    n_complete: int  # COMPLETE trials in the study (every worker's)
    n_evaluated: int  # trials this call evaluated, adopted orphans included
    interrupted: bool  # stopped early by a stop request


def worker_id() -> str:
    """``host:pid``: who owns a RUNNING trial, so that a later run can tell it was abandoned."""
    return f"{socket.gethostname()}:{os.getpid()}"


def generation_seed(config: TuneConfig, worker_seed: int, first_trial_number: int) -> int:
    """The training-scenario seed shared by one generation's candidates.

    Derived from the train split's seed, the worker's seed and the generation's first trial
    number, so generations (and workers) see different scenarios unless the train split is
    fixed (``scenarios.train.resample: false``), when every generation sees the same ones.
    """
    train = config.scenarios.train
    if not train.resample:
        return train.seed
    words = [train.seed, worker_seed, first_trial_number]
    return int(np.random.SeedSequence(words).generate_state(1, dtype=np.uint32)[0])


def open_study(
    config: TuneConfig, objective: Objective, storage: BaseStorage | str | None, seed: int
) -> optuna.Study:
    """Create the study, or load it when one of that name exists (resume / join)."""
    sampler = build_sampler(_sampler_name(config), config.search, objective.names,
                            objective.x0, seed)
    study = optuna.create_study(
        storage=storage,
        sampler=sampler,
        study_name=config.study_name,
        directions=["minimize"] * len(objective.objective_names),
        load_if_exists=True,
    )
    known = study.user_attrs.get("coordinates")
    if known is None:
        study.set_user_attr("coordinates", list(objective.names))
        study.set_user_attr("objectives", list(objective.objective_names))
    elif list(known) != list(objective.names):
        raise ValueError(f"study {config.study_name!r} holds a different parameter vector "
                         f"({len(known)} coordinates, this config has {len(objective.names)}); "
                         "use another --study name or --out directory")
    return study


def run_search(
    config: TuneConfig,
    objective: Objective,
    storage: BaseStorage | str | None,
    *,
    seed: int | None = None,
    sole_writer: bool = False,
    stop: StopFlag | None = None,
    on_generation: Callable[[optuna.Study, int], None] | None = None,
) -> SearchOutcome:
    """Run (or resume, or join) the study until it holds ``config.search.budget`` trials.

    ``sole_writer`` says that no other live process uses this storage (see
    :func:`tuning.storage.claim_journal`), so every RUNNING trial found was abandoned.
    ``on_generation(study, n_complete)`` is called after each told generation (progress bar).
    """
    seed = config.search.seed if seed is None else seed
    stop = stop or StopFlag()
    study = open_study(config, objective, storage, seed)
    names = tuple(objective.names)
    distributions = {name: FloatDistribution(0.0, 1.0) for name in names}
    me = worker_id()
    n_evaluated = _adopt_orphans(study, objective, names, me, sole_writer)
    if not study.get_trials(deepcopy=False):
        study.enqueue_trial(dict(zip(names, map(float, objective.x0), strict=True)),
                            user_attrs={"warm_start": True}, skip_if_exists=True)
    budget = config.search.budget
    started = time.monotonic()
    while not stop.requested:
        trials = study.get_trials(deepcopy=False)
        waiting = sum(t.state == TrialState.WAITING for t in trials)
        active = sum(t.state in (TrialState.COMPLETE, TrialState.RUNNING, TrialState.WAITING)
                     for t in trials)
        if active >= budget:
            break
        if waiting:
            size = waiting  # the warm start, evaluated alone so CMA-ES can centre on it
        else:
            if not any(t.state == TrialState.COMPLETE for t in trials) and (
                    time.monotonic() - started < _FIRST_RESULT_WAIT_S):
                # Another worker is evaluating the warm start; samplers need one result first.
                time.sleep(_POLL_S)
                continue
            size = min(config.search.population, budget - active)
        generation = 1 + max((t.user_attrs.get("generation", -1) for t in trials), default=-1)
        asked = []
        for _ in range(size):
            asked.append(study.ask(distributions))
            asked[-1].set_user_attr("worker", me)  # at once: the trial now has an owner
        gen_seed = generation_seed(config, seed, asked[0].number)
        for trial in asked:
            trial.set_user_attr("generation", generation)
            trial.set_user_attr("generation_seed", gen_seed)
        X = np.array([[trial.params[name] for name in names] for trial in asked])
        _evaluate_and_tell(study, objective, asked, X, gen_seed)
        n_evaluated += size
        if on_generation is not None:
            on_generation(study, _count(study, TrialState.COMPLETE))
    return SearchOutcome(study=study, n_complete=_count(study, TrialState.COMPLETE),
                         n_evaluated=n_evaluated, interrupted=stop.requested)


def trial_vector(trial: FrozenTrial, names: Sequence[str]) -> np.ndarray:
    """(D,) the trial's coordinates in the order of ``names``."""
    return np.array([trial.params[name] for name in names], dtype=float)


def _evaluate_and_tell(
    study: optuna.Study,
    objective: Objective,
    trials: Sequence[optuna.Trial | FrozenTrial],
    X: np.ndarray,
    seed: int,
) -> None:
    numbers = [t.number for t in trials]
    try:
        result = objective.evaluate(X, seed, "train")
    except BaseException:
        for number in numbers:  # an evaluation that raised (or a second Ctrl-C): fail, re-raise
            study.tell(number, state=TrialState.FAIL, skip_if_finished=True)
        raise
    evaluation = result if isinstance(result, Evaluation) else Evaluation(np.asarray(result))
    values = np.asarray(evaluation.values, dtype=float)
    values = np.where(np.isnan(values), np.inf, values)  # NaN cost ranks last, never crashes
    summary = evaluation.summary()
    for i, trial in enumerate(trials):
        if summary:
            _set_user_attr(study, trial, "metrics",
                           {k: _json_float(v[i]) for k, v in summary.items()})
        study.tell(trial.number, [float(v) for v in np.atleast_1d(values[i])])


def _adopt_orphans(
    study: optuna.Study, objective: Objective, names: Sequence[str], me: str, sole_writer: bool
) -> int:
    """Finish the RUNNING trials left by a dead process; returns how many were evaluated.

    A trial is abandoned when this process is the storage's sole writer, or when its recorded
    worker ran on this host and is gone. Trials whose params were not all written before the
    crash are failed instead of evaluated.
    """
    host = me.split(":", 1)[0]
    groups: dict[int, list[FrozenTrial]] = {}
    for trial in study.get_trials(deepcopy=False, states=(TrialState.RUNNING,)):
        owner = trial.user_attrs.get("worker")
        if not sole_writer and (owner is None or not _is_dead_local(owner, host)):
            continue
        if set(trial.params) != set(names) or "generation_seed" not in trial.user_attrs:
            study.tell(trial.number, state=TrialState.FAIL, skip_if_finished=True)
            continue
        groups.setdefault(int(trial.user_attrs["generation_seed"]), []).append(trial)
    n = 0
    for gen_seed, trials in groups.items():
        X = np.stack([trial_vector(t, names) for t in trials])
        _evaluate_and_tell(study, objective, trials, X, gen_seed)
        n += len(trials)
    return n


def _is_dead_local(owner: str, host: str) -> bool:
    owner_host, _, pid = owner.rpartition(":")
    if owner_host != host or not pid.isdigit():
        return False
    if int(pid) == os.getpid():
        return False  # ours: still running in this process
    try:
        os.kill(int(pid), 0)
    except ProcessLookupError:
        return True
    except PermissionError:
        return False
    return False


def _count(study: optuna.Study, state: TrialState) -> int:
    return len(study.get_trials(deepcopy=False, states=(state,)))


def _sampler_name(config: TuneConfig) -> str:
    from tuning.config import _SAMPLERS

    return _SAMPLERS.name_of(config.search.sampler)


def _set_user_attr(study: optuna.Study, trial: optuna.Trial | FrozenTrial, key: str,
                   value: object) -> None:
    """``trial.set_user_attr``, for a trial this process asked or one read back from storage.

    The one place that uses Optuna's private API: a FrozenTrial (an orphan adopted after a
    crash) has no public setter, so its attribute is written through the study's storage by
    the trial's id (``study._storage``, ``FrozenTrial._trial_id``), which is what
    ``Trial.set_user_attr`` itself does for a live trial.
    """
    if isinstance(trial, optuna.Trial):
        trial.set_user_attr(key, value)
    else:
        study._storage.set_trial_user_attr(trial._trial_id, key, value)


def _json_float(value: float) -> float | None:
    value = float(value)
    return value if math.isfinite(value) else None
