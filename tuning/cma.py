"""CMA-ES generations as a function of the study, so that a resumed run draws what an
uninterrupted one draws.

Optuna's ``CmaEsSampler`` draws each candidate with a seed from a random stream that lives in
the process and adds the trial's number: after a kill and a resume the stream starts again and
the numbers have moved, so the resumed run leaves the uninterrupted run's path. Here the
candidates of one worker's chain are a pure function of the chain's told generations:

- the CMA-ES state before generation g is a fresh ``cmaes.CMA`` (or ``SepCMA``) told
  generations 1 .. g-1 in order, each with its candidates and values as the study holds them
  (floats round-trip exactly through the journal and PostgreSQL), so the state is restored from
  the study, not from a process;
- candidate k of generation g is drawn from that state with the seed Optuna's sampler would give
  it in an uninterrupted run (the sampler's seed stream replayed up to that candidate, plus the
  candidate's trial number in such a run, ``1 + (g - 1) P + k``).

So an uninterrupted run draws bitwise the candidates ``CmaEsSampler(x0, sigma0, popsize=P,
n_startup_trials=1, seed)`` draws (``tests/tuning/test_cma.py``), and a resumed run the same ones
again. Coordinates are handed to CMA-ES in sorted name order and mapped back, as Optuna does.
"""

from __future__ import annotations

import pickle
from collections.abc import Sequence

import cmaes
import numpy as np

__all__ = ["CmaChain"]

_SEED_HIGH = 2**16  # Optuna's per-candidate seed range
_INIT_SEED_HIGH = 2**31 - 2  # Optuna's seed range of a new CMA object


class CmaChain:
    """One worker's CMA-ES over the unit box [0, 1]^D, told generation by generation."""

    def __init__(self, names: Sequence[str], x0: np.ndarray, sigma0: float, population: int,
                 seed: int, separable: bool) -> None:
        self.names = tuple(names)
        self.population = population
        self.seed = seed
        self._order = np.argsort(np.array(self.names, dtype=object))  # CMA axis -> codec index
        dim = len(self.names)
        self.separable = separable and dim > 1  # diagonal covariance (SepCMA)
        kind = cmaes.SepCMA if self.separable else cmaes.CMA
        fresh = kind(mean=np.asarray(x0, float)[self._order], sigma=max(sigma0, 1e-10),
                     bounds=np.tile([0.0, 1.0], (dim, 1)), seed=1, n_max_resampling=10 * dim,
                     population_size=population)
        # Optuna keeps the state pickled (which stores one triangle of the covariance) and, to
        # draw a candidate of generation g, unpickles the state after generation g - 2 and tells
        # it generation g - 1. The same here: the pickled state and the last told generation.
        self._pickled = pickle.dumps(fresh)
        self._last: list[tuple[np.ndarray, float]] | None = None
        self.told = 0  # generations told so far

    def tell(self, X: np.ndarray, values: np.ndarray) -> None:
        """Tell generation ``told + 1``: X (P, D) in codec order, values (P,) in slot order."""
        X = np.asarray(X, dtype=float)
        if X.shape != (self.population, len(self.names)):
            raise ValueError(f"a generation holds {self.population} candidates, got {X.shape}")
        values = np.where(np.isnan(values), np.inf, np.asarray(values, dtype=float))
        if self._last is not None:
            self._pickled = pickle.dumps(self._state())
        self._last = [(x[self._order], float(v)) for x, v in zip(X, values, strict=True)]
        self.told += 1

    def propose(self, generation: int, n: int) -> np.ndarray:
        """(n, D) candidates 0 .. n-1 of ``generation`` (= ``told + 1``), in codec order."""
        if generation != self.told + 1:
            raise ValueError(f"generation {generation} follows {self.told} told generations")
        seeds = _ask_seeds(self.seed, self.population, generation)[:n]
        cma = self._state()
        out = np.empty((n, len(self.names)))
        for k, seed in enumerate(seeds):
            cma.reseed_rng(seed)
            out[k, self._order] = np.minimum(cma.ask(), np.nextafter(1.0, 0.0))  # x < high
        return out

    def _state(self) -> cmaes.CMA | cmaes.SepCMA:
        """The state after every told generation (a new object: asks do not change the chain)."""
        cma = pickle.loads(self._pickled)
        if self._last is not None:
            cma.tell(list(self._last))  # tell sorts its argument
        return cma


def _ask_seeds(seed: int, population: int, generation: int) -> list[int]:
    """The seeds Optuna's ``CmaEsSampler(seed=seed, n_startup_trials=1)`` gives the candidates
    of ``generation`` in an uninterrupted run with the warm start as trial 0.

    Its stream draws, per candidate, a new CMA object's seed while no told state is stored on a
    COMPLETE trial (generations 1 and 2), then the candidate's seed, to which it adds the trial
    number.
    """
    rng = np.random.RandomState(seed)
    out: list[int] = []
    for g in range(1, generation + 1):
        out = []
        for k in range(population):
            if g <= 2:
                rng.randint(1, _INIT_SEED_HIGH)
            out.append(int(rng.randint(1, _SEED_HIGH)) + 1 + (g - 1) * population + k)
    return out
