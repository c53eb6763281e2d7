"""The CMA-ES chain draws bitwise what Optuna's CmaEsSampler draws in an uninterrupted run."""

from __future__ import annotations

import warnings

import numpy as np
import optuna
import pytest
from sphere import CENTRE

from tuning.cma import CmaChain


def _optuna_run(names, x0, sigma0, P, G, seed, separable):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        sampler = optuna.samplers.CmaEsSampler(
            x0=dict(zip(names, x0, strict=True)), sigma0=sigma0, popsize=P, n_startup_trials=1,
            use_separable_cma=separable, seed=seed, warn_independent_sampling=False)
    optuna.logging.set_verbosity(optuna.logging.WARNING)
    study = optuna.create_study(sampler=sampler)
    dist = {n: optuna.distributions.FloatDistribution(0.0, 1.0) for n in names}
    study.enqueue_trial(dict(zip(names, x0, strict=True)))
    f = lambda x: float(np.sum((x - CENTRE[: len(names)]) ** 2))  # noqa: E731
    t = study.ask(dist)
    study.tell(t, f(np.array([t.params[n] for n in names])))
    generations = []
    for _ in range(G):
        asked = [study.ask(dist) for _ in range(P)]  # a whole population before any tell
        X = np.array([[t.params[n] for n in names] for t in asked])
        values = np.array([f(x) for x in X])
        for t, v in zip(asked, values, strict=True):
            study.tell(t, v)
        generations.append((X, values))
    return generations


@pytest.mark.parametrize("separable", [False, True])
def test_the_chain_draws_optunas_candidates_bitwise(separable: bool) -> None:
    names = ("z_last", "a_first", "m_mid", "b_second")  # not sorted: the axis order matters
    x0 = np.array([0.5, 0.4, 0.6, 0.55])
    P, G, seed = 5, 6, 11
    reference = _optuna_run(names, x0, 0.2, P, G, seed, separable)
    chain = CmaChain(names, x0, 0.2, P, seed, separable)
    for g, (X, values) in enumerate(reference, start=1):
        np.testing.assert_array_equal(chain.propose(g, P), X)
        chain.tell(X, values)


def test_a_chain_rebuilt_from_the_told_generations_proposes_the_same() -> None:
    names = ("a", "b", "c")
    chain = CmaChain(names, np.full(3, 0.5), 0.3, 4, 3, False)
    told = []
    for g in (1, 2, 3):
        X = chain.propose(g, 4)
        values = X.sum(axis=1)
        chain.tell(X, values)
        told.append((X, values))
    again = CmaChain(names, np.full(3, 0.5), 0.3, 4, 3, False)
    for X, values in told:
        again.tell(X, values)
    np.testing.assert_array_equal(again.propose(4, 3), chain.propose(4, 4)[:3])
    with pytest.raises(ValueError, match="follows 3 told"):
        chain.propose(6, 4)
