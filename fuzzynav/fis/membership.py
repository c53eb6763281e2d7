"""Membership functions, all as trapezoids, evaluated over a batch.

Every membership function is a trapezoid ``(a, b, c, d)``: 0 left of ``a``, rising linearly to 1
at ``b``, 1 up to ``c``, falling to 0 at ``d``. A triangle has ``b == c``; a left shoulder has
``a == b == -inf`` (1 everywhere left of ``c``); a right shoulder has ``c == d == +inf``. A
vertical edge (``a == b`` finite) is a step whose top includes the edge point, so two labels
that meet at a step both cover it.

On a circular universe (an angle that wraps at ``period``) a label may extend past the upper end
of the universe; its membership at ``x`` is the largest over ``x``, ``x - period`` and
``x + period``.
"""

from __future__ import annotations

import numpy as np

__all__ = ["KINDS", "mf_kind", "trapezoid_membership", "trapezoid_slopes"]

KINDS = ("triangle", "trapezoid", "left_shoulder", "right_shoulder")

_TINY = 1e-300  # a width below this is a vertical edge


def mf_kind(abcd: np.ndarray) -> str:
    """The name of the shape ``(a, b, c, d)`` has: one of :data:`KINDS`."""
    a, b, c, d = (float(v) for v in abcd)
    if a == -np.inf:
        return "left_shoulder"
    if d == np.inf:
        return "right_shoulder"
    return "triangle" if b == c else "trapezoid"


def trapezoid_slopes(a: np.ndarray, b: np.ndarray, c: np.ndarray,
                     d: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """1 / rise width, 1 / fall width, and the rise and fall steps (1.0 at a vertical edge, else
    0.0) of trapezoids ``(a, b, c, d)``: membership = clip(min((x - a) / rise + step_rise,
    (d - x) / fall + step_fall), 0, 1)."""
    with np.errstate(invalid="ignore"):
        # fmax ignores the NaN of (-inf) - (-inf) and (+inf) - (+inf) on shoulders.
        inv_rise = 1.0 / np.fmax(b - a, _TINY)
        inv_fall = 1.0 / np.fmax(d - c, _TINY)
        step_rise = (b - a <= _TINY).astype(float)  # vertical edge: 1 from the edge point on
        step_fall = (d - c <= _TINY).astype(float)
    return inv_rise, inv_fall, step_rise, step_fall


def trapezoid_membership(
    x: np.ndarray, abcd: np.ndarray, period: float | None = None
) -> np.ndarray:
    """Degrees of membership of every input in every label.

    Args:
        x: (B,) inputs.
        abcd: (M, 4) or (B, M, 4) breakpoints; a leading batch axis gives each input its own
            membership functions (one candidate controller per input).
        period: the wrap-around length of a circular universe, or None for a linear one.

    Returns:
        (B, M) memberships in [0, 1].
    """
    # Label-major internally, (M, B): the broadcasts then run along the long batch axis.
    x = np.asarray(x, dtype=float)[None, :]  # (1, B)
    a, b, c, d = np.asarray(abcd, dtype=float).T  # each (M,) or (M, B)
    if a.ndim == 1:
        a, b, c, d = a[:, None], b[:, None], c[:, None], d[:, None]  # (M, 1)
    inv_rise, inv_fall, step_rise, step_fall = trapezoid_slopes(a, b, c, d)
    # Adding a zero step changes nothing; skip it when no label has a vertical edge.
    has_rise, has_fall = bool(step_rise.any()), bool(step_fall.any())

    def one(xs: np.ndarray) -> np.ndarray:
        # In place: these are the hot path's (M, B) temporaries.
        rise = np.subtract(xs, a)
        rise *= inv_rise
        if has_rise:
            rise += step_rise
        fall = np.subtract(d, xs)
        fall *= inv_fall
        if has_fall:
            fall += step_fall
        np.minimum(rise, fall, out=rise)
        return np.clip(rise, 0.0, 1.0, out=rise)

    if period is None:
        return one(x).T  # (B, M), a view
    return np.maximum(np.maximum(one(x), one(x - period)), one(x + period)).T
