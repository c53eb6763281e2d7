"""Per-scenario noise for a batch of candidates x scenarios.

A batch that draws from one ``numpy.random.Generator`` gives episode ``b`` noise that depends on
how many episodes share the batch. Tuning needs better: a scenario must see the same sensor noise
and wheel slip whichever candidate drives it and whichever process runs it (common random
numbers, and the same result with one or two processes). :class:`ScenarioNoise` keeps one
generator per scenario and lays its draws out over the batch ``B = repeats * S`` with the
repeat (candidate) index outer, the layout of ``fuzzynav.sim.world.tile_world``.

It offers the two methods the simulator draws with (``standard_normal`` and ``random``), so
it stands wherever a Generator does.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

__all__ = ["ScenarioNoise"]


class ScenarioNoise:
    """Noise for ``repeats`` copies of ``len(seeds)`` scenarios; copy ``i``, scenario ``j`` is
    episode ``i * S + j`` and draws what scenario ``j``'s own generator draws."""

    def __init__(self, seeds: Sequence[int] | np.ndarray, repeats: int) -> None:
        if repeats < 1:
            raise ValueError("repeats must be >= 1")
        self._rngs = [np.random.default_rng(int(s)) for s in np.asarray(seeds).ravel()]
        self.repeats = repeats

    @property
    def batch(self) -> int:
        return self.repeats * len(self._rngs)

    def _draw(self, method: str, shape: tuple[int, ...]) -> np.ndarray:
        if not shape or shape[0] != self.batch:
            raise ValueError(f"ScenarioNoise draws for a batch of {self.batch}, asked for {shape}")
        per_scenario = np.stack([getattr(r, method)(shape[1:]) for r in self._rngs])  # (S, ...)
        return np.tile(per_scenario, (self.repeats,) + (1,) * (len(shape) - 1))

    def standard_normal(self, shape: tuple[int, ...]) -> np.ndarray:
        """(B, ...) standard normal draws."""
        return self._draw("standard_normal", tuple(shape))

    def random(self, shape: tuple[int, ...]) -> np.ndarray:
        """(B, ...) uniform draws in [0, 1)."""
        return self._draw("random", tuple(shape))
