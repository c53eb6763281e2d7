"""A cheap deterministic stand-in for the simulator: shifted spheres with per-scenario noise.

Episode (i, j) depends only on candidate ``X[i]`` and scenario seed ``seeds[j]``, as the real
episode function must, so splitting a batch over processes cannot change any result.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np

from tuning.config import TuneConfig
from tuning.objective import BatchObjective

CENTRE = np.array([0.3, 0.7, 0.45, 0.2, 0.6, 0.55])  # optimum of path_ratio
AWAY = np.array([0.8, 0.2, 0.5, 0.7, 0.3, 0.4])  # optimum of clearance


@dataclass(frozen=True)
class SphereEpisodes:
    """Metrics per (candidate, scenario); ``nan_above`` turns far candidates' costs into NaN."""

    dim: int = 4
    delay_s: float = 0.0  # sleep per call, so that a test can interrupt an evaluation
    nan_above: float | None = None

    def __call__(self, X: np.ndarray, seeds: np.ndarray) -> dict[str, np.ndarray]:
        if self.delay_s:
            time.sleep(self.delay_s)
        P, S = X.shape[0], seeds.shape[0]
        out = {k: np.zeros((P, S)) for k in ("path_ratio", "clearance_m", "smoothness")}
        out["collision"] = np.zeros((P, S), bool)
        out["timeout"] = np.zeros((P, S), bool)
        for j, seed in enumerate(seeds):
            rng = np.random.default_rng(int(seed))
            shift = rng.normal(0.0, 0.02, self.dim)  # the scenario
            threshold = rng.uniform(0.2, 0.4)
            d2 = np.sum((X - CENTRE[: self.dim] - shift) ** 2, axis=1)
            out["path_ratio"][:, j] = 1.0 + d2
            out["clearance_m"][:, j] = 1.0 - np.sum((X - AWAY[: self.dim]) ** 2, axis=1)
            out["smoothness"][:, j] = np.abs(X - 0.5).sum(axis=1)
            out["collision"][:, j] = d2 > threshold
            out["timeout"][:, j] = d2 > 2 * threshold
            if self.nan_above is not None:
                out["path_ratio"][d2 > self.nan_above, j] = np.nan
        return out


def sphere_objective(config: TuneConfig, dim: int = 4, **kwargs: object) -> BatchObjective:
    names = tuple(f"c{i}" for i in range(dim))
    return BatchObjective(episodes=SphereEpisodes(dim=dim, **kwargs), names=names,
                          x0=np.full(dim, 0.5), config=config)
