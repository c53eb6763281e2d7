"""Where a study lives: an Optuna journal file (the default) or a database URL.

The journal is an append-only log under ``runs/<name>/``: every finished trial is one
fsync'ed line, so a crash or ``kill -9`` loses at most the trials still running, and opening
the same file again resumes the study. A ``postgresql://`` URL puts the study in a database
that any number of workers, on any number of machines, can join by study name.
"""

from __future__ import annotations

import fcntl
import os
import time
import warnings
from pathlib import Path
from typing import IO

import optuna
from optuna.storages import BaseStorage, JournalStorage, RDBStorage
from optuna.storages.journal import JournalFileBackend, JournalFileSymlinkLock

from tuning.redact import redact_text, redact_url

__all__ = ["JOURNAL_FILE", "StorageError", "claim_journal", "is_database_url", "journal_path",
           "open_storage", "redact_url", "tidy_journal"]

JOURNAL_FILE = "journal.log"
_MAX_RETRY = 3  # a trial whose workers died this many times is left FAILed
# A lock left behind by a killed writer is broken after this long; writes take milliseconds.
_LOCK_GRACE_S = 10


class StorageError(RuntimeError):
    """The storage cannot be opened; the message names it without its password."""


def is_database_url(url: str | None) -> bool:
    """True for ``postgresql://...`` and other SQLAlchemy URLs, False for journal paths."""
    return url is not None and "://" in url


def open_storage(url: str | None, run_dir: Path, heartbeat_s: int = 30,
                 grace_s: int | None = None) -> BaseStorage:
    """The storage behind ``storage.url``: None -> ``run_dir/journal.log``; a path -> that
    journal file; a database URL -> an RDB storage (tables created on first use) whose workers
    record heartbeats every ``heartbeat_s``; a trial silent for ``grace_s`` (default 4 x) is
    failed and queued again (``RetryFailedTrialCallback``), so that a worker that died on any
    host does not hold its trials RUNNING for ever."""
    if not is_database_url(url):
        path = Path(url) if url is not None else Path(run_dir) / JOURNAL_FILE
        path.parent.mkdir(parents=True, exist_ok=True)
        lock = JournalFileSymlinkLock(str(path), grace_period=_LOCK_GRACE_S)
        return JournalStorage(JournalFileBackend(str(path), lock_obj=lock))
    assert url is not None
    return _rdb_storage(url, heartbeat_s, 4 * heartbeat_s if grace_s is None else grace_s)


def journal_path(url: str | None, run_dir: Path) -> Path | None:
    """The journal file behind ``storage.url`` (None for a database)."""
    if is_database_url(url):
        return None
    return Path(url) if url is not None else Path(run_dir) / JOURNAL_FILE


def tidy_journal(path: Path | None) -> list[str]:
    """Repair what a kill can leave in a journal; call only as its sole writer
    (:func:`claim_journal`). Returns one note per repair, for the user.

    - A last line cut mid-write (a kill or a full disk while appending): every complete entry
      ends with a newline, so a file that does not is cut back to its last newline, after a copy
      of the whole file is kept beside it (``journal.log.torn-<time>``). The cut entry was never
      acknowledged, so nothing finished is lost; without the repair the next entry is appended
      to the fragment and the journal no longer opens.
    - Lock files a killed writer left (``journal.log.lock`` and ``journal.log.lock<uuid>.rename``,
      Optuna's symlink lock) are removed.
    """
    if path is None or not path.is_file():
        return []
    notes = []
    for leftover in path.parent.glob(f"{path.name}.lock*"):
        if leftover.is_symlink() or leftover.name.endswith(".rename"):
            leftover.unlink(missing_ok=True)
    size = path.stat().st_size
    if size:
        with open(path, "rb") as f:
            f.seek(size - 1)
            torn = f.read(1) != b"\n"
        if torn:
            data = path.read_bytes()
            keep = data.rfind(b"\n") + 1
            backup = path.with_name(f"{path.name}.torn-{time.strftime('%Y%m%dT%H%M%S')}")
            backup.write_bytes(data)
            with open(path, "r+b") as f:
                f.truncate(keep)
                f.flush()
                os.fsync(f.fileno())
            notes.append(f"{path}: the last line was cut ({len(data) - keep} bytes, a write "
                         f"interrupted by a kill); removed it and kept the file as it was in "
                         f"{backup.name}")
    return notes


def claim_journal(url: str | None, run_dir: Path) -> IO[str] | None:
    """Become the sole writer of a journal: an exclusive ``flock`` held until the handle closes.

    Returns None when another live process holds it (several local workers may share one
    journal) or when ``url`` is a database. The kernel drops the lock when its holder dies,
    however it dies, so a RUNNING trial found by the holder was abandoned by a dead process.
    """
    if is_database_url(url):
        return None
    path = Path(url) if url is not None else Path(run_dir) / JOURNAL_FILE
    path.parent.mkdir(parents=True, exist_ok=True)
    handle = open(path.with_name(path.name + ".owner"), "a", encoding="utf-8")  # noqa: SIM115
    try:
        fcntl.flock(handle, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except BlockingIOError:
        handle.close()
        return None
    return handle


def _rdb_storage(url: str, heartbeat_s: int, grace_s: int, attempts: int = 5) -> RDBStorage:
    # Workers that start together may race to create the schema; the loser retries.
    import sqlalchemy.exc

    # Optuna 4.9 renamed the retry callback and its argument; take whichever this one has.
    new_names = hasattr(optuna.storages, "RetryHeartbeatStaleTrialCallback")
    with warnings.catch_warnings():  # the heartbeat and the retry are "experimental" in Optuna
        warnings.simplefilter("ignore", optuna.exceptions.ExperimentalWarning)
        if new_names:
            retry = {"heartbeat_stale_trial_callback":
                     optuna.storages.RetryHeartbeatStaleTrialCallback(max_retry=_MAX_RETRY)}
        else:
            retry = {"failed_trial_callback":
                     optuna.storages.RetryFailedTrialCallback(max_retry=_MAX_RETRY)}
    for attempt in range(attempts):
        try:
            with warnings.catch_warnings():
                warnings.simplefilter("ignore", optuna.exceptions.ExperimentalWarning)
                return RDBStorage(url, engine_kwargs={"pool_pre_ping": True},
                                  heartbeat_interval=heartbeat_s, grace_period=grace_s,
                                  **retry)
        except (sqlalchemy.exc.IntegrityError, sqlalchemy.exc.ProgrammingError):
            if attempt == attempts - 1:
                raise
            time.sleep(0.2 * (attempt + 1))
        except (ImportError, sqlalchemy.exc.NoSuchModuleError, sqlalchemy.exc.ArgumentError,
                sqlalchemy.exc.OperationalError) as err:
            raise StorageError(_storage_message(url, err)) from None
    raise AssertionError("unreachable")


def _storage_message(url: str, err: BaseException) -> str:
    """One line naming the storage (no password) and why it could not be opened."""
    reason = str(err).strip().splitlines()[0] if str(err).strip() else type(err).__name__
    if isinstance(err, ImportError) or "DB access module" in reason:
        scheme = url.split("://", 1)[0]
        reason = (f"the database driver of {scheme}:// is not installed ({reason}); "
                  "postgresql:// uses psycopg 3, which fuzzynav installs")
    return redact_text(f"cannot open storage {redact_url(url)}: {reason}", url)
