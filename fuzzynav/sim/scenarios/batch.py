"""Scenario seeds and batches: a split's root seed -> one seed per scenario -> one World.

Scenario ``j`` of a set is drawn by generator ``kinds[j]`` from ``seeds[j]`` alone, so an
episode does not depend on which other episodes share its batch or its process; tuning,
evaluation and the benchmarks all draw their scenarios here.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np

import fuzzynav.sim.scenarios as registry  # the package: this module is imported by it
from fuzzynav.sim.world import World, stack_worlds

__all__ = ["scenario_batch", "scenario_seeds"]


def scenario_seeds(seed: int, count: int) -> np.ndarray:
    """(S,) uint64: one independent seed per scenario, derived from a split's root seed."""
    return np.random.SeedSequence(seed).generate_state(count, dtype=np.uint64)


def scenario_batch(
    generators: Sequence[tuple[str, Any]], seeds: np.ndarray, kinds: np.ndarray | None = None
) -> World:
    """(S,) seeds -> a World of S episodes; episode ``j`` is drawn by generator ``kinds[j]``
    (a registered name and its Params) from ``seeds[j]`` alone."""
    kinds = np.zeros(len(seeds), int) if kinds is None else np.asarray(kinds, dtype=int)
    worlds = []
    for seed, kind in zip(seeds, kinds, strict=True):
        name, params = generators[int(kind)]
        rng = np.random.default_rng(int(seed))
        worlds.append(registry.get_scenario(name).generate(params, 1, rng))
    return stack_worlds(worlds)
