"""One generation's batch (P candidates x S scenarios) split over ``n_jobs`` processes.

The episode function's contract is what makes the split invisible: episode ``(i, j)`` depends
only on candidate ``X[i]``, scenario seed ``seeds[j]`` and generator index ``kinds[j]`` (its
scenario and its sensor noise are drawn from a generator seeded with ``seeds[j]``), never on
which other episodes share its batch.
Under that contract ``n_jobs`` 1 and 2 give identical metrics. The batch is cut along the
scenario axis when there are at least as many scenarios as chunks (each process then draws
only its own scenarios), else along the candidates.

Workers are joblib's reusable loky processes, so they start once per run, not per generation.
They ignore SIGINT: Ctrl-C reaches the main process, which finishes the generation and stops.
They exit after ``IDLE_WORKER_S`` without work (loky's default is 300 s), so that workers of a
main process killed with SIGKILL do not outlive it for minutes.
"""

from __future__ import annotations

import signal
import time
from collections.abc import Callable, Mapping, Sequence

import numpy as np

from fuzzynav.sim.scenarios import scenario_seeds  # re-exported: tuning's callers use it

__all__ = ["EpisodeFn", "benchmark_generation", "run_batch", "scenario_seeds", "split_grid"]

IDLE_WORKER_S = 10  # [s] a worker process with no batch this long exits (restarts cost ~1 s)

# (X: (p, D) in [0, 1], seeds: (s,) uint64, kinds: (s,) int) -> {metric: (p, s)}; kinds[j]
# indexes config.scenarios.generators. Must be picklable (it is sent to worker processes).
EpisodeFn = Callable[[np.ndarray, np.ndarray, np.ndarray], Mapping[str, np.ndarray]]


def split_grid(n_candidates: int, n_scenarios: int, n_chunks: int) -> list[tuple[slice, slice]]:
    """Cut the (P, S) grid into at most ``n_chunks`` near-equal blocks of (rows, columns)."""
    along_scenarios = n_scenarios >= n_chunks or n_scenarios >= n_candidates
    length = n_scenarios if along_scenarios else n_candidates
    edges = np.linspace(0, length, min(n_chunks, length) + 1).round().astype(int)
    blocks = [slice(int(a), int(b)) for a, b in zip(edges[:-1], edges[1:], strict=True)]
    everything = slice(None)
    if along_scenarios:
        return [(everything, cols) for cols in blocks]
    return [(rows, everything) for rows in blocks]


def run_batch(
    episodes: EpisodeFn,
    X: np.ndarray,
    seeds: np.ndarray,
    n_jobs: int = 1,
    kinds: np.ndarray | None = None,
) -> dict[str, np.ndarray]:
    """Run every (candidate, scenario) episode; returns per-episode metrics, each (P, S).

    ``kinds`` (S,) picks each scenario's generator; None: all from generator 0.
    """
    X = np.asarray(X, dtype=float)
    seeds = np.asarray(seeds, dtype=np.uint64)
    n_candidates, n_scenarios = X.shape[0], seeds.shape[0]
    kinds = np.zeros(n_scenarios, int) if kinds is None else np.asarray(kinds, dtype=int)
    if kinds.shape != seeds.shape:
        raise ValueError(f"kinds has shape {kinds.shape}, seeds {seeds.shape}")
    if n_jobs <= 1:
        return _as_arrays(episodes(X, seeds, kinds), n_candidates, n_scenarios)
    from joblib import Parallel, delayed, parallel_config

    chunks = split_grid(n_candidates, n_scenarios, n_jobs)
    with parallel_config(backend="loky", idle_worker_timeout=IDLE_WORKER_S):
        parts = Parallel(n_jobs=n_jobs)(
            delayed(_run_chunk)(episodes, X[rows], seeds[cols], kinds[cols])
            for rows, cols in chunks
        )
    out: dict[str, np.ndarray] = {}
    for (rows, cols), part in zip(chunks, parts, strict=True):
        for name, value in part.items():
            if name not in out:
                out[name] = np.empty((n_candidates, n_scenarios), dtype=value.dtype)
            out[name][rows, cols] = value
    return out


def benchmark_generation(
    episodes: EpisodeFn,
    X: np.ndarray,
    seeds: np.ndarray,
    n_jobs: Sequence[int] = (1, 2),
    repeats: int = 3,
    kinds: np.ndarray | None = None,
) -> dict[int, float]:
    """Wall time [s] of one generation's batch for each ``n_jobs`` (best of ``repeats``).

    A warm-up call per setting starts the worker processes first, so the times are those of a
    generation in the middle of a run. ``t[1] / t[2]`` is the speedup on two cores.
    """
    times: dict[int, float] = {}
    for jobs in n_jobs:
        run_batch(episodes, X, seeds, jobs, kinds)  # warm-up: start workers, import the sim
        best = np.inf
        for _ in range(repeats):
            start = time.perf_counter()
            run_batch(episodes, X, seeds, jobs, kinds)
            best = min(best, time.perf_counter() - start)
        times[jobs] = float(best)
    return times


def _run_chunk(
    episodes: EpisodeFn, X: np.ndarray, seeds: np.ndarray, kinds: np.ndarray
) -> dict[str, np.ndarray]:
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # runs in a worker process
    return _as_arrays(episodes(X, seeds, kinds), X.shape[0], seeds.shape[0])


def _as_arrays(
    metrics: Mapping[str, np.ndarray], n_candidates: int, n_scenarios: int
) -> dict[str, np.ndarray]:
    out = {}
    for name, value in metrics.items():
        value = np.asarray(value)
        if value.shape != (n_candidates, n_scenarios):
            raise ValueError(f"episode metric {name!r} has shape {value.shape}, "
                             f"expected (P, S) = {(n_candidates, n_scenarios)}")
        out[name] = value
    return out
