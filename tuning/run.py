"""One tuning run end to end: resolved config, storage, search with progress, exports.

This is what ``fuzzynav tune`` calls once it has a config and an objective; tests call it with
a cheap objective. Running it again with the same config resumes the study it left.

The run folder is locked while a run uses it (``.lock``, an ``flock`` the kernel drops however
the process ends): a second run on the same folder stops with :class:`FolderInUse` instead of
racing the first to the exports. Extra workers get their own folder and the same storage.
"""

from __future__ import annotations

import fcntl
import os
import signal
import sys
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path
from typing import IO

import numpy as np
import optuna
from optuna.trial import TrialState

from fuzzynav.progress import Progress
from tuning.config import TuneConfig, dump_config
from tuning.export import Selection, export_results, outputs_are_current
from tuning.objective import Objective
from tuning.storage import claim_journal, journal_path, open_storage, tidy_journal
from tuning.study import SearchOutcome, StopFlag, run_search

__all__ = ["FolderInUse", "RunResult", "run_tuning"]

LOCK_FILE = ".lock"


class FolderInUse(RuntimeError):
    """Another live run holds the run folder."""


@dataclass(frozen=True)
class RunResult:
    """What a run produced."""

    outcome: SearchOutcome  # the study and how the search ended
    selection: Selection | None  # the exported controller (None: nothing completed)
    run_dir: Path  # where the outputs are
    exported: bool = True  # False: the outputs were already those of the finished study


def run_tuning(
    config: TuneConfig,
    objective: Objective,
    *,
    seed: int | None = None,
    progress: bool | None = None,
    handle_sigint: bool = False,
    log: Callable[[str], None] | None = None,
) -> RunResult:
    """Search until the budget is met (or a stop request), then export the best so far.

    ``progress``: a bar on a terminal, plain lines off it (None), or nothing (False).
    ``handle_sigint``: the first Ctrl-C asks the search to stop after the current generation; a
    second one aborts at once. ``log`` receives one-line notes (a repaired journal); default
    stderr. A finished study whose outputs are in place is not exported again.
    """
    say = log or (lambda message: print(message, file=sys.stderr, flush=True))
    run_dir = config.run_dir
    run_dir.mkdir(parents=True, exist_ok=True)
    optuna.logging.set_verbosity(optuna.logging.WARNING)
    with _folder_lock(run_dir):
        claim = claim_journal(config.storage.url, run_dir)
        try:
            if claim is not None:  # no other process writes this journal now
                for note in tidy_journal(journal_path(config.storage.url, run_dir)):
                    say(note)
            storage = open_storage(config.storage.url, run_dir, config.storage.heartbeat_s,
                                   config.storage.grace_s)
            dump_config(config, run_dir / "config.yaml")  # once the storage is known to open
            stop = StopFlag()
            done = _n_complete(storage, config.study_name)
            with _progress(config, progress, done) as update, _sigint(stop, handle_sigint):
                outcome = run_search(config, objective, storage, seed=seed,
                                     sole_writer=claim is not None, stop=stop,
                                     on_generation=update)
            if outcome.n_evaluated == 0 and outputs_are_current(outcome.study, run_dir):
                return RunResult(outcome=outcome, selection=None, run_dir=run_dir,
                                 exported=False)
            selection = export_results(config, objective, outcome.study, run_dir,
                                       interrupted=outcome.interrupted, seed=seed,
                                       resumed=outcome.resumed,
                                       progress=progress is not False)
        finally:
            if claim is not None:
                claim.close()
    return RunResult(outcome=outcome, selection=selection, run_dir=run_dir)


@contextmanager
def _folder_lock(run_dir: Path) -> Iterator[IO[str]]:
    handle = open(run_dir / LOCK_FILE, "a+", encoding="utf-8")  # noqa: SIM115
    try:
        fcntl.flock(handle, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except BlockingIOError:
        handle.seek(0)
        holder = handle.read().strip() or "another process"
        handle.close()
        raise FolderInUse(
            f"{run_dir} is in use by another fuzzynav tune ({holder}); wait for it, or start "
            "another worker of the same study with its own --out and the same --storage and "
            "--study") from None
    handle.seek(0)
    handle.truncate()
    handle.write(f"pid {os.getpid()}\n")
    handle.flush()
    try:
        yield handle
    finally:
        handle.close()


@contextmanager
def _progress(config: TuneConfig, enabled: bool | None, done: int) -> Iterator:
    """COMPLETE trials out of the budget, with the generation, the best cost so far and the
    mean of the last generation; trials done before this run (a resume) are its starting point,
    so that the rate and the ETA are this run's."""
    bar = Progress(config.search.budget, config.name, "trials", initial=done, enabled=enabled)

    def update(study: optuna.Study, n_complete: int) -> None:
        complete = study.get_trials(deepcopy=False, states=(TrialState.COMPLETE,))
        values = [t.values[0] for t in complete]
        last = max((t.user_attrs.get("generation", 0) for t in complete), default=0)
        latest = [t.values[0] for t in complete if t.user_attrs.get("generation", 0) == last]
        finite = [v for v in latest if np.isfinite(v)]
        bar.update(n_complete, generation=last,
                   best=min(values) if values else None,
                   mean=float(np.mean(finite)) if finite else None)

    try:
        yield update
    finally:
        bar.close()


def _n_complete(storage: optuna.storages.BaseStorage, study_name: str) -> int:
    try:
        study_id = storage.get_study_id_from_name(study_name)
    except KeyError:
        return 0
    return len(storage.get_all_trials(study_id, deepcopy=False, states=(TrialState.COMPLETE,)))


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
