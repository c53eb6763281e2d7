from __future__ import annotations

from collections import Counter

import numpy as np
import optuna
import pytest
from optuna.trial import TrialState
from sphere import CENTRE, sphere_objective

from tuning.storage import open_storage
from tuning.study import StopFlag, _new_chain, run_search


def _complete(study: optuna.Study) -> list[optuna.trial.FrozenTrial]:
    return study.get_trials(states=(TrialState.COMPLETE,))


def test_cmaes_improves_on_the_warm_start_and_fills_the_budget(make_config) -> None:
    config = make_config(search={"generations": 6})
    objective = sphere_objective(config)
    outcome = run_search(config, objective, None)
    trials = outcome.study.trials
    assert len(trials) == config.search.budget == outcome.n_complete
    assert trials[0].user_attrs["warm_start"] is True
    assert trials[0].params == {f"c{i}": 0.5 for i in range(4)}
    best = min(t.value for t in trials)
    assert best < trials[0].value - 0.05
    # every later generation is one population, its slots numbered in order
    generations = Counter(t.user_attrs["generation"] for t in trials)
    assert generations[0] == 1 and all(generations[g] == 6 for g in range(1, 7))
    assert [t.user_attrs["index"] for t in trials[1:]] == list(range(6)) * 6
    x_best = min(trials, key=lambda t: t.value).params
    assert abs(x_best["c0"] - CENTRE[0]) < abs(0.5 - CENTRE[0])


def test_trials_carry_named_coordinates_seed_and_metrics(make_config) -> None:
    config = make_config(search={"generations": 2})
    outcome = run_search(config, sphere_objective(config), None)
    trials = outcome.study.trials
    for t in trials:
        assert set(t.params) == {"c0", "c1", "c2", "c3"}
        assert all(d.low == 0.0 and d.high == 1.0 for d in t.distributions.values())
        assert set(t.user_attrs["metrics"]) >= {"path_ratio", "collision", "success"}
    # common random numbers: one seed per generation, different between generations
    seeds: dict[int, set[int]] = {}
    for t in trials:
        seeds.setdefault(t.user_attrs["generation"], set()).add(t.user_attrs["generation_seed"])
    assert all(len(s) == 1 for s in seeds.values())
    assert len({next(iter(s)) for s in seeds.values()}) == len(seeds)


def test_fixed_training_split_gives_every_generation_the_same_seed(make_config) -> None:
    config = make_config(scenarios={"generators": [{"type": "dummy"}],
                                    "train": {"count": 3, "seed": 9, "resample": False}},
                         search={"generations": 2})
    outcome = run_search(config, sphere_objective(config), None)
    assert {t.user_attrs["generation_seed"] for t in outcome.study.trials} == {9}


def test_nan_costs_become_inf_and_the_search_goes_on(make_config) -> None:
    config = make_config(search={"generations": 3, "sampler": {"type": "cmaes", "sigma0": 0.5}})
    objective = sphere_objective(config, nan_above=0.15)
    outcome = run_search(config, objective, None)
    values = [t.value for t in _complete(outcome.study)]
    assert len(values) == config.search.budget
    assert any(v == np.inf for v in values)
    assert any(np.isfinite(v) for v in values)


def test_failing_objective_fails_its_trials_and_raises(make_config) -> None:
    config = make_config(search={"generations": 2})
    objective = sphere_objective(config)

    def broken(X, seed, split="train"):
        raise RuntimeError("simulator exploded")

    objective.evaluate = broken  # type: ignore[method-assign]
    storage = optuna.storages.InMemoryStorage()
    with pytest.raises(RuntimeError, match="exploded"):
        run_search(config, objective, storage)
    study = optuna.load_study(study_name="sphere", storage=storage)
    assert [t.state for t in study.trials] == [TrialState.FAIL]


def test_same_seed_same_study_with_one_and_two_processes(make_config) -> None:
    results = []
    for n_jobs in (1, 2):
        config = make_config(n_jobs=n_jobs, search={"generations": 2})
        outcome = run_search(config, sphere_objective(config), None)
        results.append([(t.params, t.value) for t in outcome.study.trials])
    assert results[0] == results[1]


def test_separable_cma_when_the_dimension_is_large(make_config) -> None:
    config = make_config(search={"generations": 1, "population": 4,
                                 "sampler": {"type": "cmaes", "separable_above_dim": 3}})
    assert _new_chain(config, sphere_objective(config, dim=4), 0).separable
    assert not _new_chain(config, sphere_objective(config, dim=3), 0).separable
    config = make_config(search={"generations": 1, "population": 4, "sampler": "sep-cmaes"})
    assert _new_chain(config, sphere_objective(config, dim=3), 0).separable
    outcome = run_search(config, sphere_objective(config, dim=4), None)
    assert outcome.n_complete == config.search.budget


def test_tpe_runs_batches(make_config) -> None:
    config = make_config(search={"generations": 3, "sampler": {"type": "tpe",
                                                               "n_startup_trials": 6}})
    outcome = run_search(config, sphere_objective(config), None)
    assert outcome.n_complete == config.search.budget
    assert min(t.value for t in outcome.study.trials) <= outcome.study.trials[0].value


def test_nsga2_has_two_objectives_and_a_pareto_set(make_config) -> None:
    config = make_config(search={"generations": 3, "sampler": "nsga2",
                                 "objectives": ["path_ratio", "clearance"]})
    outcome = run_search(config, sphere_objective(config), None)
    study = outcome.study
    assert len(study.directions) == 2
    assert all(len(t.values) == 2 for t in _complete(study))
    front = study.best_trials
    assert 2 <= len(front) < len(study.trials)


def test_stop_request_ends_after_the_current_generation(make_config) -> None:
    config = make_config(search={"generations": 5})
    stop = StopFlag()
    seen = []

    def on_generation(study: optuna.Study, n_complete: int) -> None:
        seen.append(n_complete)
        if n_complete > 1:
            stop.set()

    outcome = run_search(config, sphere_objective(config), None, stop=stop,
                         on_generation=on_generation)
    assert outcome.interrupted
    assert seen == [1, 7]
    assert outcome.n_complete == 7
    assert all(t.state == TrialState.COMPLETE for t in outcome.study.trials)


def test_resume_continues_the_cma_generations(make_config, tmp_path) -> None:
    config = make_config(search={"generations": 4})
    objective = sphere_objective(config)
    stop = StopFlag()

    def halt(study: optuna.Study, n_complete: int) -> None:
        if n_complete >= 13:
            stop.set()

    first = run_search(config, objective, open_storage(None, config.run_dir), stop=stop,
                       on_generation=halt)
    assert first.n_complete == 13
    before = {t.number: t.value for t in first.study.trials}
    second = run_search(config, objective, open_storage(None, config.run_dir))
    assert not second.interrupted and second.n_evaluated == 12
    trials = second.study.trials
    assert len(trials) == config.search.budget
    assert {t.number: t.value for t in trials if t.number in before} == before
    # generation numbers continue where the first run stopped
    assert [t.user_attrs["generation"] for t in trials[13:]] == [3] * 6 + [4] * 6
    assert second.resumed and not first.resumed
    third = run_search(config, objective, open_storage(None, config.run_dir))
    assert third.n_evaluated == 0 and len(third.study.trials) == config.search.budget


def test_a_different_vector_refuses_to_join_the_study(make_config) -> None:
    config = make_config(search={"generations": 1})
    storage = open_storage(None, config.run_dir)
    run_search(config, sphere_objective(config, dim=4), storage)
    with pytest.raises(ValueError, match="different parameter vector"):
        run_search(config, sphere_objective(config, dim=3), storage)
