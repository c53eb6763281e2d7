from __future__ import annotations

import numpy as np
import pytest

from tuning.config import CostConfig
from tuning.cost import near_miss, objective_values, scalar_cost, summarise


def _metrics() -> dict[str, np.ndarray]:
    return {
        "path_ratio": np.array([[1.0, 1.2], [1.5, np.nan]]),
        "collision": np.array([[False, True], [False, False]]),
        "timeout": np.array([[False, False], [True, True]]),
        "clearance_m": np.array([[0.5, 0.3], [0.2, 0.2]]),
    }


def test_scalar_cost_is_the_weighted_sum_of_means_and_nan_is_inf() -> None:
    cost = scalar_cost(_metrics(), CostConfig(path_ratio=1.0, collision=10.0, timeout=5.0))
    assert cost[0] == pytest.approx(1.1 + 10.0 * 0.5)
    assert cost[1] == np.inf


def test_summary_adds_success_rate() -> None:
    summary = summarise(_metrics())
    np.testing.assert_allclose(summary["success"], [0.5, 0.0])
    np.testing.assert_allclose(summary["collision"], [0.5, 0.0])


def test_several_objectives_are_columns_and_clearance_is_negated() -> None:
    values = objective_values(_metrics(), CostConfig(), ("collision", "clearance"))
    np.testing.assert_allclose(values, [[0.5, -0.4], [0.0, -0.2]])


def test_missing_metric_names_the_contract() -> None:
    with pytest.raises(KeyError, match="timeout"):
        scalar_cost({"path_ratio": np.ones((1, 1)), "collision": np.zeros((1, 1))}, CostConfig())
    with pytest.raises(KeyError, match="smoothness"):
        scalar_cost(_metrics(), CostConfig(smoothness=1.0))
    with pytest.raises(KeyError, match="wiggle"):
        scalar_cost(_metrics(), CostConfig(wiggle=1.0))


def test_wiggle_adds_its_weighted_mean() -> None:
    m = _metrics()
    m["path_ratio"] = np.array([[1.0, 1.2], [1.5, 1.5]])
    m["wiggle"] = np.array([[0.5, 1.5], [0.0, 2.0]])  # turn reversals per metre
    extra = scalar_cost(m, CostConfig(wiggle=0.5)) - scalar_cost(m, CostConfig())
    np.testing.assert_allclose(extra, [0.5, 0.5])


def test_near_miss_adds_the_mean_shortfall_below_the_margin() -> None:
    """Clearances 0.5 and 0.3 against a 0.4 m margin: shortfalls 0 and 0.25; 0.2 twice: 0.5;
    contact (0 or below) counts 1."""
    m = _metrics()
    m["path_ratio"] = np.array([[1.0, 1.2], [1.5, 1.5]])
    base = scalar_cost(m, CostConfig())
    cost = scalar_cost(m, CostConfig(near_miss=2.0, near_miss_m=0.4))
    np.testing.assert_allclose(cost - base, [2.0 * 0.125, 2.0 * 0.5])
    np.testing.assert_allclose(near_miss(np.array([-0.1, 0.0, 0.1, 0.4, 1.0]), 0.4),
                               [1.0, 1.0, 0.75, 0.0, 0.0])
    del m["clearance_m"]
    with pytest.raises(KeyError, match="clearance_m"):
        scalar_cost(m, CostConfig(near_miss=1.0))
