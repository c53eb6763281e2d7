"""Per-episode metrics -> one cost (or several objectives) per candidate.

The metrics contract shared with the simulator: a dict of arrays shaped ``(P, S)`` (candidate
outer, scenario inner), one entry per episode:

- ``path_ratio``: path length driven / straight-line start-to-goal distance [-], finite;
- ``collision``: bool, the episode ended in contact;
- ``timeout``: bool, the episode ran out of time without arriving;
- ``smoothness`` (optional): mean absolute wheel acceleration [m/s^2];
- ``wiggle`` (optional): turn-rate sign changes per metre of path [1/m];
- ``clearance_m`` (optional): smallest distance to any obstacle during the episode [m].

Any further entries are averaged into the per-candidate summaries and otherwise ignored.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence

import numpy as np

from tuning.config import CostConfig

__all__ = ["REQUIRED_METRICS", "near_miss", "objective_values", "scalar_cost", "summarise"]

REQUIRED_METRICS = ("path_ratio", "collision", "timeout")


def summarise(metrics: Mapping[str, np.ndarray]) -> dict[str, np.ndarray]:
    """Mean of every per-episode metric over the scenarios: name -> (P,); adds ``success``."""
    out = {name: np.mean(np.asarray(value, dtype=float), axis=1) for name, value in metrics.items()}
    if "collision" in metrics and "timeout" in metrics:
        failed = np.asarray(metrics["collision"], bool) | np.asarray(metrics["timeout"], bool)
        out["success"] = np.mean(~failed, axis=1)
    return out


def near_miss(clearance_m: np.ndarray, margin_m: float) -> np.ndarray:
    """How far each episode's smallest clearance fell short of ``margin_m``, as a fraction:
    0 at or beyond the margin, 1 at contact (and below). Collisions are rare events that a
    generation of a few dozen scenarios mostly misses; near misses are many, and they say which
    candidates drive close to things, so this term gives the search a signal between them."""
    c = np.asarray(clearance_m, dtype=float)
    return np.clip((margin_m - c) / margin_m, 0.0, 1.0)


def scalar_cost(metrics: Mapping[str, np.ndarray], weights: CostConfig) -> np.ndarray:
    """The search's cost per candidate, (P,): a weighted sum of scenario means.

    NaN (a metric that could not be computed) becomes +inf, so the candidate ranks last.
    """
    missing = [m for m in REQUIRED_METRICS if m not in metrics]
    if missing:
        raise KeyError(f"episode metrics lack {missing}; see tuning.cost for the contract")
    mean = summarise(metrics)
    cost = (weights.path_ratio * mean["path_ratio"]
            + weights.collision * mean["collision"]
            + weights.timeout * mean["timeout"])
    if weights.near_miss > 0:
        if "clearance_m" not in metrics:
            raise KeyError("cost.near_miss > 0 but the episode metrics lack 'clearance_m'")
        cost = cost + weights.near_miss * np.mean(near_miss(metrics["clearance_m"],
                                                            weights.near_miss_m), axis=1)
    if weights.smoothness > 0:
        if "smoothness" not in mean:
            raise KeyError("cost.smoothness > 0 but the episode metrics lack 'smoothness'")
        cost = cost + weights.smoothness * mean["smoothness"]
    if weights.wiggle > 0:
        if "wiggle" not in mean:
            raise KeyError("cost.wiggle > 0 but the episode metrics lack 'wiggle'")
        cost = cost + weights.wiggle * mean["wiggle"]
    return np.where(np.isnan(cost), np.inf, cost)


def objective_values(
    metrics: Mapping[str, np.ndarray], weights: CostConfig, objectives: Sequence[str]
) -> np.ndarray:
    """Minimised values per candidate: (P,) for one objective, (P, n_obj) for several.

    ``clearance`` is the negated mean clearance, so that minimising it keeps the robot away
    from obstacles; the other names are scenario means (rates for the booleans).
    """
    mean = summarise(metrics)
    columns = []
    for name in objectives:
        if name == "cost":
            columns.append(scalar_cost(metrics, weights))
        elif name == "clearance":
            columns.append(-mean["clearance_m"])
        else:
            columns.append(mean[name])
    values = np.stack(columns, axis=1)
    values = np.where(np.isnan(values), np.inf, values)
    return values[:, 0] if len(objectives) == 1 else values
