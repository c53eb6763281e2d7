from __future__ import annotations

import numpy as np
import pytest
from sphere import SphereEpisodes

from tuning.parallel import benchmark_generation, run_batch, scenario_seeds, split_grid


@pytest.mark.parametrize(("P", "S", "chunks"), [(6, 4, 2), (6, 1, 2), (3, 7, 3), (1, 1, 4)])
def test_split_grid_covers_every_episode_once(P: int, S: int, chunks: int) -> None:
    count = np.zeros((P, S), int)
    blocks = split_grid(P, S, chunks)
    for rows, cols in blocks:
        count[rows, cols] += 1
    assert np.all(count == 1)
    assert len(blocks) <= chunks


def test_scenario_seeds_are_reproducible_and_distinct() -> None:
    a, b = scenario_seeds(5, 10), scenario_seeds(5, 10)
    np.testing.assert_array_equal(a, b)
    assert len(set(a.tolist())) == 10
    assert not np.array_equal(a, scenario_seeds(6, 10))


def test_one_and_two_processes_give_identical_metrics() -> None:
    X = np.random.default_rng(0).random((5, 4))
    seeds = scenario_seeds(3, 6)
    episodes = SphereEpisodes(dim=4)
    kinds = np.arange(6) % 2
    serial = run_batch(episodes, X, seeds, n_jobs=1, kinds=kinds)
    parallel = run_batch(episodes, X, seeds, n_jobs=2, kinds=kinds)
    assert serial.keys() == parallel.keys()
    for name in serial:
        np.testing.assert_array_equal(serial[name], parallel[name])
        assert serial[name].shape == (5, 6)


def test_wrong_metric_shape_is_refused() -> None:
    def bad(X: np.ndarray, seeds: np.ndarray, kinds: np.ndarray) -> dict[str, np.ndarray]:
        return {"path_ratio": np.ones(X.shape[0])}

    with pytest.raises(ValueError, match=r"expected \(P, S\)"):
        run_batch(bad, np.zeros((2, 3)), scenario_seeds(0, 4))


def test_benchmark_reports_a_time_per_setting() -> None:
    X = np.random.default_rng(1).random((4, 4))
    times = benchmark_generation(SphereEpisodes(dim=4), X, scenario_seeds(0, 4), (1, 2), 1)
    assert set(times) == {1, 2}
    assert all(0 < t < 30 for t in times.values())
