"""Per-scenario noise for a batch of candidates x scenarios.

A batch that draws from one ``numpy.random.Generator`` gives episode ``b`` noise that depends on
how many episodes share the batch. Tuning needs better: a scenario must see the same sensor noise
and wheel slip whichever candidate drives it and whichever process runs it (common random
numbers, and the same result with one or two processes). :class:`ScenarioNoise` keeps one
generator per scenario and lays its draws out over the batch ``B = repeats * S`` with the
repeat (candidate) index outer, the layout of ``fuzzynav.sim.world.tile_world``.

It offers the two methods the simulator draws with (``standard_normal`` and ``random``), so
it stands wherever a Generator does, and :meth:`ScenarioNoise.per_scenario`, which returns the
(S, ...) draws untiled so that a consumer can broadcast them over the repeats instead of copying.

:func:`range_perturbation` is the lidar's error model: Gaussian range noise plus independent
dropouts. The noise is numpy's float32 ziggurat (:func:`gaussian_f32`): integer arithmetic and
table look-ups, with a scalar ``expf``/``log1pf`` for the rare wedge and tail draws, so its bits
are the same on every x86-64 CPU. (A float32 Box-Muller transform, 10 % faster, went through
numpy's SIMD ``log``, ``sin`` and ``cos``, whose AVX2 and SSE versions disagree in the last bit
on 14-22 % of values: the same seed gave other scans, and so another tuned controller, on
another CPU.) Dropouts are drawn as the geometric gaps between successive dropped
beams, which is exactly a Bernoulli trial per beam at about ``p`` draws per beam instead of one.
Both backends of the simulator draw the noise here, so they see the same noise.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence

import numpy as np

__all__ = ["ScenarioNoise", "bernoulli_positions", "gaussian_f32", "range_perturbation"]


def bernoulli_positions(rng: np.random.Generator, n: int, p: float) -> np.ndarray:
    """Sorted indices in [0, n) of the successes of n independent Bernoulli(p) trials.

    The gaps between successive successes (and from -1 to the first) are i.i.d. geometric(p),
    so the draws are the gaps up to index n, about ``n p`` of them.
    """
    if n <= 0 or p <= 0.0:
        return np.zeros(0, np.int64)
    if p >= 1.0:
        return np.arange(n)
    chunks, last = [], -1
    while last < n:  # almost always one pass: the expected count plus 4 sigma and a margin
        left = n - last
        gaps = rng.geometric(p, int(left * p + 4.0 * math.sqrt(left * p) + 16))
        pos = last + np.cumsum(gaps)
        chunks.append(pos)
        last = int(pos[-1])
    pos = np.concatenate(chunks) if len(chunks) > 1 else chunks[0]
    return pos[pos < n]


def gaussian_f32(rng: np.random.Generator, n: int, std: float) -> np.ndarray:
    """(n,) float32 normal draws of mean 0 and std ``std``: numpy's float32 ziggurat, scaled.

    Bitwise the same across CPUs and numpy's SIMD dispatch: the ziggurat is scalar code
    (no SIMD transcendental), and the scaling is one correctly rounded float32 product.
    """
    out = rng.standard_normal(n, dtype=np.float32)
    out *= np.float32(std)
    return out


def range_perturbation(rng: np.random.Generator, shape: tuple[int, ...], std_m: float,
                       dropout_prob: float) -> np.ndarray:
    """What the lidar adds to the exact ranges: (shape) float32 Gaussian noise of std ``std_m``
    [m], and ``+inf`` (no return) at each element independently with probability
    ``dropout_prob``.

    Draws :func:`gaussian_f32` of the element count (none if ``std_m`` is 0), then the dropout
    gaps. float32 is ample for a centimetre of noise (a relative 6e-8 of it); added to float64
    ranges it gives float64.
    """
    size = math.prod(shape)
    out = gaussian_f32(rng, size, std_m) if std_m > 0 else np.zeros(size, np.float32)
    out[bernoulli_positions(rng, size, dropout_prob)] = np.inf
    return out.reshape(shape)


class ScenarioNoise:
    """Noise for ``repeats`` copies of ``len(seeds)`` scenarios; copy ``i``, scenario ``j`` is
    episode ``i * S + j`` and draws what scenario ``j``'s own generator draws."""

    def __init__(self, seeds: Sequence[int] | np.ndarray, repeats: int) -> None:
        if repeats < 1:
            raise ValueError("repeats must be >= 1")
        self.seeds = tuple(int(s) for s in np.asarray(seeds).ravel())  # (S,) one per scenario
        self._rngs = [np.random.default_rng(s) for s in self.seeds]
        self.repeats = repeats

    @property
    def batch(self) -> int:
        return self.repeats * len(self._rngs)

    @property
    def n_scenarios(self) -> int:
        return len(self._rngs)

    def per_scenario(self, draw: Callable[[np.random.Generator, tuple[int, ...]], np.ndarray],
                     shape: tuple[int, ...]) -> np.ndarray:
        """(S, ...) rows ``draw(generator_j, shape[1:])`` for a (B, ...) batch ``shape``;
        episode ``i * S + j`` takes row ``j``, so the rows broadcast over a (repeats, S, ...)
        view of the batch."""
        shape = tuple(shape)
        if not shape or shape[0] != self.batch:
            raise ValueError(f"ScenarioNoise draws for a batch of {self.batch}, asked for {shape}")
        return np.stack([draw(r, shape[1:]) for r in self._rngs])

    def per_scenario_rows(self, draw: Callable[..., np.ndarray], shape: tuple[int, ...],
                          *columns: np.ndarray) -> np.ndarray:
        """As :meth:`per_scenario`, with row ``j`` drawn as ``draw(generator_j, shape[1:],
        columns[0][j], columns[1][j], ...)``: a draw whose levels differ by scenario."""
        shape = tuple(shape)
        if not shape or shape[0] != self.batch:
            raise ValueError(f"ScenarioNoise draws for a batch of {self.batch}, asked for {shape}")
        return np.stack([draw(r, shape[1:], *(c[j] for c in columns))
                         for j, r in enumerate(self._rngs)])

    def subset(self, scenarios: np.ndarray) -> ScenarioNoise:
        """The noise of scenarios ``scenarios`` (indices) alone, for the same repeats: it draws
        from their generators themselves, so their streams go on as if this one had drawn."""
        part = ScenarioNoise([], self.repeats)
        part.seeds = tuple(self.seeds[int(j)] for j in scenarios)
        part._rngs = [self._rngs[int(j)] for j in scenarios]
        return part

    def _draw(self, method: str, shape: tuple[int, ...]) -> np.ndarray:
        rows = self.per_scenario(lambda r, s: getattr(r, method)(s), shape)  # (S, ...)
        return np.tile(rows, (self.repeats,) + (1,) * (len(shape) - 1))

    def standard_normal(self, shape: tuple[int, ...]) -> np.ndarray:
        """(B, ...) standard normal draws."""
        return self._draw("standard_normal", tuple(shape))

    def random(self, shape: tuple[int, ...]) -> np.ndarray:
        """(B, ...) uniform draws in [0, 1)."""
        return self._draw("random", tuple(shape))
