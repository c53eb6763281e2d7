"""Strong fuzzy partitions built from sorted breakpoints.

A partition of M labels is given by its transitions: in transition ``j`` label ``j`` falls from 1
to 0 while the next label rises from 0 to 1, linearly between two breakpoints. Memberships then
sum to 1 everywhere in the universe, so every input fires some label with degree >= 1/2 and the
labels keep their linguistic order. Mirror-symmetric variables are given by their upper half.
"""

from __future__ import annotations

import numpy as np

__all__ = ["circular_partition", "linear_partition", "mirror_points"]


def mirror_points(upper: np.ndarray) -> np.ndarray:
    """(..., K) sorted points in (0, h) -> (..., 2K) sorted points symmetric about 0."""
    return np.concatenate([-upper[..., ::-1], upper], axis=-1)


def linear_partition(points: np.ndarray) -> np.ndarray:
    """(..., 2(M-1)) sorted points -> (..., M, 4) trapezoids with shoulders at both ends."""
    points = np.asarray(points, dtype=float)
    m = points.shape[-1] // 2 + 1
    lead = points.shape[:-1]
    inf = np.full((*lead, 2), np.inf)
    padded = np.concatenate([-inf, points, inf], axis=-1)  # (..., 2M + 2)
    idx = 2 * np.arange(m)[:, None] + np.arange(4)[None, :]  # (M, 4): label i uses 2i .. 2i+3
    return padded[..., idx]


def circular_partition(points: np.ndarray, first_label: int, period: float) -> np.ndarray:
    """(..., 2M) sorted points on one period -> (..., M, 4) trapezoids on a circle.

    Transition ``j`` is ``(points[2j], points[2j+1])``; the label that rises in transition ``j``
    is label ``(first_label + j) % M`` in linguistic order. The label rising in the last
    transition falls in the first one, one period later.
    """
    points = np.asarray(points, dtype=float)
    m = points.shape[-1] // 2
    padded = np.concatenate([points, points[..., :2] + period], axis=-1)  # (..., 2M + 2)
    idx = 2 * np.arange(m)[:, None] + np.arange(4)[None, :]  # generated label j: 2j .. 2j+3
    generated = padded[..., idx]  # (..., M, 4)
    order = np.argsort((first_label + np.arange(m)) % m)  # linguistic label -> generated index
    return generated[..., order, :]
