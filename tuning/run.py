"""One tuning run end to end: resolved config, storage, search with progress, exports.

This is what ``fuzzynav tune`` calls once it has a config and an objective; tests call it with
a cheap objective. Running it again with the same config resumes the study it left.
"""

from __future__ import annotations

import signal
import sys
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path

import optuna
from optuna.storages import BaseStorage
from optuna.trial import TrialState

from tuning.config import TuneConfig, dump_config
from tuning.export import Selection, export_results
from tuning.objective import Objective
from tuning.storage import claim_journal, open_storage
from tuning.study import SearchOutcome, StopFlag, run_search

__all__ = ["RunResult", "run_tuning"]


@dataclass(frozen=True)
class RunResult:
    """What a run produced."""

    outcome: SearchOutcome  # the study and how the search ended
    selection: Selection | None  # the exported controller (None: nothing completed)
    run_dir: Path  # where the outputs are


def run_tuning(
    config: TuneConfig,
    objective: Objective,
    *,
    seed: int | None = None,
    progress: bool | None = None,
    handle_sigint: bool = False,
) -> RunResult:
    """Search until the budget is met (or a stop request), then export the best so far.

    ``progress``: a tqdm bar on stderr (None: only on a terminal). ``handle_sigint``: the first
    Ctrl-C asks the search to stop after the current generation; a second one aborts at once.
    """
    run_dir = config.run_dir
    run_dir.mkdir(parents=True, exist_ok=True)
    optuna.logging.set_verbosity(optuna.logging.WARNING)
    storage = open_storage(config.storage.url, run_dir, config.storage.heartbeat_s,
                           config.storage.grace_s)
    dump_config(config, run_dir / "config.yaml")  # once the storage is known to open
    claim = claim_journal(config.storage.url, run_dir)
    stop = StopFlag()
    try:
        done = _n_complete(storage, config.study_name)
        with _progress(config, progress, done) as update, _sigint(stop, handle_sigint):
            outcome = run_search(config, objective, storage, seed=seed,
                                 sole_writer=claim is not None, stop=stop,
                                 on_generation=update)
        selection = export_results(config, objective, outcome.study, run_dir,
                                   interrupted=outcome.interrupted, seed=seed,
                                   resumed=outcome.resumed)
    finally:
        if claim is not None:
            claim.close()
    return RunResult(outcome=outcome, selection=selection, run_dir=run_dir)


@contextmanager
def _progress(config: TuneConfig, enabled: bool | None, done: int) -> Iterator:
    """A bar of COMPLETE trials out of the budget; trials done before this run (a resume) are
    its starting point, so that the rate and the ETA are this run's."""
    from tqdm import tqdm

    bar = tqdm(total=config.search.budget, initial=done, desc=config.name, unit="trial",
               disable=None if enabled is None else not enabled, dynamic_ncols=True)

    def update(study: optuna.Study, n_complete: int) -> None:
        best = _best(study)
        if best is not None:
            bar.set_postfix(best=f"{best:.4g}", refresh=False)
        bar.update(n_complete - bar.n)

    try:
        yield update
    finally:
        bar.close()


def _n_complete(storage: BaseStorage, study_name: str) -> int:
    try:
        study_id = storage.get_study_id_from_name(study_name)
    except KeyError:
        return 0
    return len(storage.get_all_trials(study_id, deepcopy=False, states=(TrialState.COMPLETE,)))


def _best(study: optuna.Study) -> float | None:
    values = [t.values[0] for t in study.get_trials(deepcopy=False, states=(TrialState.COMPLETE,))]
    return min(values) if values else None


@contextmanager
def _sigint(stop: StopFlag, enabled: bool) -> Iterator[None]:
    if not enabled:
        yield
        return

    def handler(signum: int, frame: object) -> None:
        if stop.requested:
            raise KeyboardInterrupt
        stop.set()
        print("\nstopping after this generation (Ctrl-C again to abort)", file=sys.stderr)

    previous = signal.signal(signal.SIGINT, handler)
    try:
        yield
    finally:
        signal.signal(signal.SIGINT, previous)
