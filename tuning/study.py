"""The search loop: propose a whole population, evaluate it in one batch, tell every trial.

Order of events in :func:`run_search`:

1. open (or resume, or join) the study named ``config.study_name`` in ``storage``, with one
   minimised direction per objective;
2. finish the trials a dead process left RUNNING: those of a dead local process (or every one
   when this process is the journal's sole writer) are evaluated with their recorded generation
   seed and told; on a database with heartbeats, a worker whose heartbeat stopped (any host) has
   its trials failed and re-queued (``RetryFailedTrialCallback``), and any worker evaluates the
   re-queued copies;
3. a fresh study gets the warm start as its first trial, evaluated alone;
4. until the study holds ``search.budget`` trials: fill this worker's current generation (the
   slots a kill left unmade) or propose the next one, evaluate its candidates with one
   ``objective.evaluate(X, generation_seed)`` call, and tell each trial as soon as its batch
   returns, so that an interruption loses nothing already told.

A trial is a *slot*: user attrs ``chain`` (the seed of the worker that proposed it),
``generation``, ``index`` (its place in the generation) and ``generation_seed``, plus ``worker``
(``host:pid``) and ``metrics``; its params are the D named coordinates in [0, 1] (what
optuna-dashboard shows). A generation's seed is a function of the chain, the generation and the
population size, and all its candidates share it (common random numbers); a CMA-ES chain's
candidates are a function of its told generations (:mod:`tuning.cma`). So a run killed at any
moment and resumed with the same seed fills the same slots with the same candidates, evaluates
them on the same scenarios, and ends with the uninterrupted run's trials. Trials are created
whole (params and attrs in one storage write) so that a kill never leaves half a trial. With TPE
and NSGA-II the candidates come from Optuna's sampler and a resumed run continues from the
study, but not on the uninterrupted run's path. Several workers on one database each run their
own chain (CMA-ES: independent runs sharing the budget) and share every result.

NaN values become +inf. A stop request (the first Ctrl-C) ends the loop after the current
generation.
"""

from __future__ import annotations

import math
import os
import socket
import threading
import time
import warnings
from collections.abc import Callable, Iterator, Sequence
from contextlib import contextmanager
from dataclasses import dataclass

import numpy as np
import optuna
from optuna.distributions import FloatDistribution
from optuna.storages import BaseStorage
from optuna.trial import FrozenTrial, TrialState

from tuning.cma import CmaChain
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
    resumed: bool = False  # the study held trials when this call began (a resume or a join)


def worker_id() -> str:
    """``host:pid``: who owns a RUNNING trial, so that a later run can tell it was abandoned."""
    return f"{socket.gethostname()}:{os.getpid()}"


def generation_seed(config: TuneConfig, chain: int, generation: int) -> int:
    """The training-scenario seed shared by one generation's candidates.

    Derived from the train split's seed, the chain (the proposing worker's seed) and the
    generation, never from trial numbers (a kill can shift those), so generations and workers
    see different scenarios unless the train split is fixed (``scenarios.train.resample:
    false``), when every generation sees the same ones. The third word is the generation's
    first trial number in an uninterrupted single-worker run, ``1 + (g - 1) P`` (0 for the warm
    start), which keeps the scenarios of earlier releases.
    """
    train = config.scenarios.train
    if not train.resample:
        return train.seed
    first = 0 if generation == 0 else 1 + (generation - 1) * config.search.population
    words = [train.seed, chain, first]
    return int(np.random.SeedSequence(words).generate_state(1, dtype=np.uint32)[0])


def open_study(
    config: TuneConfig, objective: Objective, storage: BaseStorage | str | None, seed: int
) -> optuna.Study:
    """Create the study, or load it when one of that name exists (resume / join)."""
    if _uses_chain(config):
        sampler: optuna.samplers.BaseSampler = optuna.samplers.RandomSampler(seed)  # unused
    else:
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
    ``on_generation(study, n_complete)`` is called after each told generation (progress).
    """
    seed = config.search.seed if seed is None else seed
    stop = stop or StopFlag()
    study = open_study(config, objective, storage, seed)
    loop = _Loop(config, objective, study, seed)
    n_evaluated = _adopt_orphans(study, objective, loop.names, loop.me, sole_writer)
    resumed = bool(study.get_trials(deepcopy=False))
    budget = config.search.budget
    started = time.monotonic()
    while not stop.requested:
        _fail_stale(study)
        trials = study.get_trials(deepcopy=False)
        if any(t.state == TrialState.WAITING for t in trials):
            n_evaluated += loop.run_waiting()  # re-queued trials of a dead worker
        elif not trials:
            n_evaluated += loop.run_slots(0, [0], objective.x0[None, :], 1, warm_start=True)
        elif sum(t.state in _ACTIVE for t in trials) >= budget:
            if _heartbeat_interval(study) is None or not any(
                    t.state == TrialState.RUNNING for t in trials):
                break
            time.sleep(_POLL_S)  # others' last trials: they finish, or fail and come back
            continue
        elif not any(t.state == TrialState.COMPLETE for t in trials):
            if time.monotonic() - started >= _FIRST_RESULT_WAIT_S:
                raise RuntimeError("no trial of the study completed in "
                                   f"{_FIRST_RESULT_WAIT_S:.0f} s; is another worker stuck?")
            time.sleep(_POLL_S)  # another worker evaluates the warm start; wait for it
            continue
        else:
            evaluated = loop.step(trials, budget)
            if evaluated == 0:
                time.sleep(_POLL_S)
                continue
            n_evaluated += evaluated
        if on_generation is not None:
            on_generation(study, _count(study, TrialState.COMPLETE))
    return SearchOutcome(study=study, n_complete=_count(study, TrialState.COMPLETE),
                         n_evaluated=n_evaluated, interrupted=stop.requested, resumed=resumed)


def trial_vector(trial: FrozenTrial, names: Sequence[str]) -> np.ndarray:
    """(D,) the trial's coordinates in the order of ``names``."""
    return np.array([trial.params[name] for name in names], dtype=float)


_ACTIVE = (TrialState.COMPLETE, TrialState.RUNNING, TrialState.WAITING)


class _Loop:
    """This worker's chain of generations in one study (the module docstring)."""

    def __init__(self, config: TuneConfig, objective: Objective, study: optuna.Study,
                 seed: int) -> None:
        self.config, self.objective, self.study, self.chain = config, objective, study, seed
        self.names = tuple(objective.names)
        self.distributions = {name: FloatDistribution(0.0, 1.0) for name in self.names}
        self.me = worker_id()
        self.cma = _new_chain(config, objective, seed) if _uses_chain(config) else None

    def step(self, trials: list[FrozenTrial], budget: int) -> int:
        """Fill or start one generation of this chain; returns the trials evaluated (0: this
        chain waits for trials that another live process is evaluating)."""
        mine = _generations(trials, self.chain)
        if mine:
            generation = max(mine)
            slots = mine[generation]
            size = int(next(iter(slots.values())).user_attrs.get("generation_size", len(slots)))
            missing = [k for k in range(size) if k not in slots]
            if missing:  # a kill while the generation was being made
                X = self._propose(mine, generation, size)[missing]
                return self.run_slots(generation, missing, X, size)
            if any(t.state != TrialState.COMPLETE for t in slots.values()):
                return 0
        active = sum(t.state in _ACTIVE for t in trials)
        generation = 1 + max(mine, default=0)
        size = min(self.config.search.population, budget - active)
        return self.run_slots(generation, list(range(size)),
                              self._propose(mine, generation, size), size)

    def run_slots(self, generation: int, indices: list[int], X: np.ndarray | None, size: int,
                  warm_start: bool = False) -> int:
        """Create the slots ``indices`` of ``generation`` (X (n, D), or None: from the study's
        sampler), evaluate them as one batch and tell them."""
        gen_seed = generation_seed(self.config, self.chain, generation)
        attrs = {"worker": self.me, "chain": self.chain, "generation": generation,
                 "generation_seed": gen_seed, "generation_size": size}
        if warm_start:
            attrs["warm_start"] = True
        if X is None:  # Optuna's sampler proposes; its trials are made param by param
            made = []
            for k in indices:
                trial = self.study.ask(self.distributions)
                for key, value in {**attrs, "index": k}.items():
                    trial.set_user_attr(key, value)
                made.append(trial)
            X = np.array([[t.params[name] for name in self.names] for t in made])
            _evaluate_and_tell(self.study, self.objective, made, X, gen_seed)
            return len(made)
        for k, x in zip(indices, X, strict=True):
            self.study.add_trial(optuna.trial.create_trial(
                state=TrialState.RUNNING, params=dict(zip(self.names, map(float, x), strict=True)),
                distributions=self.distributions, user_attrs={**attrs, "index": k}))
        made = [t for t in self.study.get_trials(deepcopy=False, states=(TrialState.RUNNING,))
                if t.user_attrs.get("worker") == self.me and t.user_attrs.get("chain") == self.chain
                and t.user_attrs.get("generation") == generation
                and t.user_attrs.get("index") in indices]
        made.sort(key=lambda t: t.user_attrs["index"])
        _evaluate_and_tell(self.study, self.objective, made,
                           np.stack([trial_vector(t, self.names) for t in made]), gen_seed)
        return len(made)

    def run_waiting(self) -> int:
        """Take every WAITING trial (re-queued after its worker died), evaluate, tell."""
        taken = []
        while any(t.state == TrialState.WAITING for t in self.study.get_trials(deepcopy=False)):
            trial = self.study.ask(self.distributions)  # pops a WAITING trial, params fixed
            for name in self.names:
                trial.suggest_float(name, 0.0, 1.0)
            trial.set_user_attr("worker", self.me)
            taken.append(trial)
        groups: dict[int, list[optuna.Trial]] = {}
        for trial in taken:
            groups.setdefault(int(trial.user_attrs.get("generation_seed", 0)), []).append(trial)
        for gen_seed, group in groups.items():
            X = np.array([[t.params[name] for name in self.names] for t in group])
            _evaluate_and_tell(self.study, self.objective, group, X, gen_seed)
        return len(taken)

    def _propose(self, mine: dict[int, dict[int, FrozenTrial]], generation: int,
                 size: int) -> np.ndarray | None:
        """(size, D) candidates of ``generation`` of this chain; None: the sampler's asks."""
        if self.cma is None:
            return None
        population = self.config.search.population
        while self.cma.told < generation - 1:  # the chain's told generations, in order
            slots = mine.get(self.cma.told + 1, {})
            ranked = [slots.get(k) for k in range(population)]
            if any(t is None or t.state != TrialState.COMPLETE for t in ranked):
                raise RuntimeError(f"generation {self.cma.told + 1} of chain {self.chain} is "
                                   "incomplete; cannot propose the next one")
            self.cma.tell(np.stack([trial_vector(t, self.names) for t in ranked]),
                          np.array([t.values[0] for t in ranked]))
        return self.cma.propose(generation, size)


def _generations(trials: list[FrozenTrial], chain: int) -> dict[int, dict[int, FrozenTrial]]:
    """generation -> index -> the slot's live trial (not FAILed), for this chain's
    generations >= 1 (a slot retried after a failure: the retry)."""
    out: dict[int, dict[int, FrozenTrial]] = {}
    for t in trials:
        attrs = t.user_attrs
        if (t.state in _ACTIVE and attrs.get("chain") == chain
                and attrs.get("generation", 0) >= 1 and "index" in attrs):
            out.setdefault(int(attrs["generation"]), {})[int(attrs["index"])] = t
    return out


def _uses_chain(config: TuneConfig) -> bool:
    from tuning.config import CmaesSampler

    return isinstance(config.search.sampler, CmaesSampler) and len(config.search.objectives) == 1


def _new_chain(config: TuneConfig, objective: Objective, seed: int) -> CmaChain:
    settings = config.search.sampler
    separable = settings.separable
    if separable is None:
        separable = len(objective.names) > settings.separable_above_dim
    return CmaChain(objective.names, objective.x0, settings.sigma0, config.search.population,
                    seed, bool(separable))


def _fail_stale(study: optuna.Study) -> None:
    """On a storage with heartbeats, fail the RUNNING trials of workers whose heartbeat stopped
    (their failure callback re-queues them)."""
    if _heartbeat_interval(study) is not None:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", optuna.exceptions.ExperimentalWarning)
            optuna.storages.fail_stale_trials(study)


def _heartbeat_interval(study: optuna.Study) -> int | None:
    """The storage's heartbeat interval [s]; None when it keeps no heartbeats (a journal)."""
    get = getattr(study._storage, "get_heartbeat_interval", None)  # noqa: SLF001
    return None if get is None else get()


def _trial_id(trial: optuna.Trial | FrozenTrial) -> int:
    """The storage's id of a trial. Optuna keeps it private; storages take it, not the number."""
    return trial._trial_id  # noqa: SLF001


@contextmanager
def _heartbeats(study: optuna.Study, trials: Sequence[optuna.Trial | FrozenTrial]
                ) -> Iterator[None]:
    """Record the trials' heartbeats while they are evaluated (storages with heartbeats)."""
    interval = _heartbeat_interval(study)
    if interval is None:
        yield
        return
    storage = study._storage  # noqa: SLF001
    ids = [_trial_id(t) for t in trials]
    done = threading.Event()

    def beat() -> None:
        while True:
            for trial_id in ids:
                storage.record_heartbeat(trial_id)
            if done.wait(interval):
                return

    thread = threading.Thread(target=beat, daemon=True, name="fuzzynav-heartbeat")
    thread.start()
    try:
        yield
    finally:
        done.set()
        thread.join()


def _evaluate_and_tell(
    study: optuna.Study,
    objective: Objective,
    trials: Sequence[optuna.Trial | FrozenTrial],
    X: np.ndarray,
    seed: int,
) -> None:
    numbers = [t.number for t in trials]
    try:
        with _heartbeats(study, trials):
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
    crash (made by a sampler's asks) are failed instead; their slots are made again.
    """
    host = me.split(":", 1)[0]
    groups: dict[int, list[FrozenTrial]] = {}
    for trial in study.get_trials(deepcopy=False, states=(TrialState.RUNNING,)):
        owner = trial.user_attrs.get("worker")
        if not sole_writer and (owner is None or not _is_dead_local(owner, host)):
            continue
        if (set(trial.params) != set(names) or "generation_seed" not in trial.user_attrs
                or "index" not in trial.user_attrs):
            study.tell(trial.number, state=TrialState.FAIL, skip_if_finished=True)
            continue
        groups.setdefault(int(trial.user_attrs["generation_seed"]), []).append(trial)
    n = 0
    for gen_seed, trials in groups.items():
        trials.sort(key=lambda t: t.number)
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
