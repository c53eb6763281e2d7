"""Choosing what is exported: the recombined mean of the last generations (tuning.export)."""

from __future__ import annotations

import math

import numpy as np
import optuna
import pytest
from optuna.distributions import FloatDistribution

from tuning.export import recombined_mean

NAMES = ("a", "b")


def _trial(number: int, generation: int | None, value: float, x: tuple[float, float],
           warm: bool = False, seed: int = 0) -> optuna.trial.FrozenTrial:
    attrs = {} if generation is None else {"generation": generation,
                                           "generation_seed": 1000 * generation + seed}
    if warm:
        attrs["warm_start"] = True
    trial = optuna.trial.create_trial(
        params=dict(zip(NAMES, x, strict=True)),
        distributions={n: FloatDistribution(0.0, 1.0) for n in NAMES},
        value=value, user_attrs=attrs)
    return optuna.trial.FrozenTrial(
        number=number, state=trial.state, value=trial.value, values=None,
        datetime_start=trial.datetime_start, datetime_complete=trial.datetime_complete,
        params=trial.params, distributions=trial.distributions, user_attrs=trial.user_attrs,
        system_attrs={}, intermediate_values={}, trial_id=number)


def test_one_generation_is_the_cma_es_weighted_better_half():
    """P = 5: mu = 2, weights ln 2.5 - ln 1 and ln 2.5 - ln 2 on the two cheapest."""
    values = [3.0, 1.0, 2.0, 5.0, 4.0]
    xs = [(0.3, 0.0), (0.1, 1.0), (0.2, 0.5), (0.5, 0.0), (0.4, 0.0)]
    trials = [_trial(i, 0, v, x) for i, (v, x) in enumerate(zip(values, xs, strict=True))]
    label, mean = recombined_mean(trials, NAMES, 1)
    w1, w2 = math.log(2.5), math.log(2.5) - math.log(2.0)
    expected = (w1 * np.array([0.1, 1.0]) + w2 * np.array([0.2, 0.5])) / (w1 + w2)
    assert label == "mean of generation 0"
    np.testing.assert_allclose(mean, expected, rtol=0, atol=1e-15)


def test_a_window_averages_the_last_generations_means():
    gens = {g: [_trial(10 * g + i, g, float(i), (0.1 * g, 0.1 * i)) for i in range(4)]
            for g in range(5)}
    trials = [t for ts in gens.values() for t in ts]
    singles = [recombined_mean(gens[g], NAMES, 1)[1] for g in (2, 3, 4)]
    label, mean = recombined_mean(trials, NAMES, 3)
    assert label == "mean of generations 2-4"
    np.testing.assert_allclose(mean, np.mean(singles, axis=0), rtol=0, atol=1e-15)
    assert recombined_mean(trials, NAMES, 50)[0] == "mean of generations 0-4"  # what there is


def test_the_warm_start_non_finite_and_lone_trials_do_not_count():
    trials = [_trial(0, 0, 0.0, (0.9, 0.9), warm=True),  # the warm start, generation 0
              _trial(1, 1, 1.0, (0.2, 0.2)), _trial(2, 1, math.inf, (0.0, 0.0)),
              _trial(3, 1, 2.0, (0.6, 0.6)),
              _trial(4, 2, 1.0, (0.5, 0.5))]  # a generation of one (interrupted)
    label, mean = recombined_mean(trials, NAMES, 5)
    assert label == "mean of generation 1"
    np.testing.assert_allclose(mean, [0.2, 0.2])  # mu = 1 of the two finite trials
    assert recombined_mean(trials[:1] + trials[4:], NAMES, 5) is None
    assert recombined_mean([_trial(0, None, 1.0, (0.1, 0.1))], NAMES, 1) is None


def test_two_workers_batches_of_one_generation_number_are_ranked_apart():
    """Worker A's batch and worker B's, both numbered 3, each on its own scenarios: each
    batch's cheap half is recombined within the batch, then the two means averaged."""
    a = [_trial(i, 3, v, (x, 0.0), seed=1) for i, (v, x) in enumerate([(1.0, 0.1), (2.0, 0.9)])]
    b = [_trial(10 + i, 3, v, (x, 1.0), seed=2)
         for i, (v, x) in enumerate([(5.0, 0.3), (9.0, 0.7)])]  # dearer scenarios
    label, mean = recombined_mean(a + b, NAMES, 2)
    assert label == "mean of generation 3"
    np.testing.assert_allclose(mean, [0.5 * (0.1 + 0.3), 0.5], rtol=0, atol=1e-15)
    # a window of one: the later batch alone
    assert recombined_mean(a + b, NAMES, 1)[1].tolist() == [0.3, 1.0]


@pytest.mark.parametrize("search, message", [
    ({"mean_windows": [0]}, "search.mean_windows: 0 must lie in"),
    ({"mean_windows": [5]}, "search.mean_windows: 5 must lie in"),
    ({"n_validate": 0}, "search.n_validate must be >= 1 when search.mean_windows is empty"),
    ({"n_validate": -1}, "search.n_validate"),
])
def test_config_refuses_windows_and_counts_out_of_range(make_config, search, message):
    with pytest.raises(ValueError, match=message):
        make_config(search={"generations": 4, **search})
