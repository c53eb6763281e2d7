"""A fuzzy inference system with a complete rule table, evaluated over a batch.

The rule table is a dense grid: one rule for every combination of input labels, so coverage of
the antecedent space, completeness and consistency (exactly one consequent per combination)
hold by construction. Rule ``n`` is the C-order flat index of its label combination.

Two inference modes:

- ``weighted_average`` (the paper's): each rule's consequent is a crisp value (a singleton);
  the output is the firing-strength-weighted mean of the consequents.
- ``centroid`` (Mamdani): each rule's consequent is a label of the output variable; min
  implication, max aggregation, and the centroid of the aggregated set over a discretised output
  universe, refined with the points where each label crosses its activation level (the
  piecewise-linear centroid, as scikit-fuzzy computes it).

When no rule fires (total firing strength, or aggregated area, below ``eps``) the output is the
system's ``fallback`` value for that output, never NaN.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field, replace

import numpy as np

from fuzzynav.fis.membership import trapezoid_membership

__all__ = [
    "FuzzySystem",
    "OutputVariable",
    "Variable",
    "centroid",
    "evaluate",
    "firing_strengths",
    "take_rows",
]

AND_OPERATORS = ("product", "min")
DEFUZZIFIERS = ("weighted_average", "centroid")


@dataclass(frozen=True)
class Variable:
    """An input variable: a universe and its labels' membership functions."""

    name: str
    universe: tuple[float, float]  # (low, high); inputs are clipped into it (wrapped if circular)
    labels: tuple[str, ...]  # in linguistic order
    mfs: np.ndarray  # (M, 4) or (B, M, 4) trapezoid breakpoints, see membership.py
    circular: bool = False  # the universe wraps: high is the same point as low

    def __post_init__(self) -> None:
        _check_variable(self.name, self.universe, self.labels, self.mfs)
        mfs = np.asarray(self.mfs, dtype=float)
        if np.isnan(mfs).any():
            raise ValueError(f"{self.name}: membership breakpoints must not be NaN")
        with np.errstate(invalid="ignore"):  # inf - inf on shoulders is NaN, which is not < 0
            bad = np.diff(mfs, axis=-1) < 0  # (B?, M, 3)
        if bad.any():
            label = self.labels[int(np.argwhere(bad)[0][-2])]
            raise ValueError(f"{self.name}.{label}: breakpoints must be ordered a <= b <= c <= d")
        peaks = 0.5 * (np.clip(mfs[..., 1], -1e300, 1e300) + np.clip(mfs[..., 2], -1e300, 1e300))
        if not self.circular and (np.diff(peaks, axis=-1) < 0).any():
            raise ValueError(f"{self.name}: labels must be in linguistic order (peaks increasing)")

    @property
    def period(self) -> float | None:
        return self.universe[1] - self.universe[0] if self.circular else None

    def membership(self, x: np.ndarray) -> np.ndarray:
        """(B,) inputs -> (B, M) memberships, after clipping or wrapping into the universe."""
        low, high = self.universe
        if self.circular:
            x = low + np.mod(x - low, high - low)
        else:
            x = np.clip(x, low, high)
        return trapezoid_membership(x, self.mfs, self.period)


@dataclass(frozen=True)
class OutputVariable:
    """An output variable; its labels' membership functions are used in centroid mode."""

    name: str
    universe: tuple[float, float]
    labels: tuple[str, ...]
    mfs: np.ndarray | None = None  # (L, 4), centroid mode only
    resolution: int = 1001  # points of the discretised universe in centroid mode

    def __post_init__(self) -> None:
        _check_variable(self.name, self.universe, self.labels, self.mfs)
        if self.resolution < 2:
            raise ValueError(f"{self.name}.resolution must be >= 2, got {self.resolution}")

    def grid(self) -> np.ndarray:
        return np.linspace(self.universe[0], self.universe[1], self.resolution)

    def nearest_label(self, value: np.ndarray) -> np.ndarray:
        """The label whose evenly spaced singleton is nearest each value, for reading
        continuous consequents. The labels span ``[max(low, 0), high]``: on a universe that
        reaches below 0 (a wheel that may turn backwards) a negative value reads as its
        magnitude's label with a minus sign, ``-S`` for a slow reverse."""
        low, high = self.universe
        signed = low < 0
        base = max(low, 0.0)
        value = np.asarray(value, dtype=float)
        magnitude = np.abs(value) if signed else value
        k = np.rint((magnitude - base) / (high - base) * (len(self.labels) - 1))
        k = np.clip(k, 0, len(self.labels) - 1).astype(int)
        forward = np.asarray(self.labels)
        backward = np.asarray(["-" + label for label in self.labels])
        return np.where(signed & (value < 0) & (k > 0), backward[k], forward[k])


@dataclass(frozen=True)
class FuzzySystem:
    """Inputs, outputs and a complete rule table.

    ``consequents`` is (O, M_1, ..., M_n), or (B, O, M_1, ..., M_n) with a batch axis:
    crisp values in weighted-average mode, output label indices in centroid mode.
    """

    name: str
    inputs: tuple[Variable, ...]
    outputs: tuple[OutputVariable, ...]
    consequents: np.ndarray
    and_operator: str = "product"
    defuzzifier: str = "weighted_average"
    fallback: tuple[float, ...] = field(default=())  # per output; default 0.0 each
    eps: float = 1e-12

    def __post_init__(self) -> None:
        if self.and_operator not in AND_OPERATORS:
            raise ValueError(
                f"{self.name}.and_operator must be one of {AND_OPERATORS}, "
                f"got {self.and_operator!r}"
            )
        if self.defuzzifier not in DEFUZZIFIERS:
            raise ValueError(
                f"{self.name}.defuzzifier must be one of {DEFUZZIFIERS}, got {self.defuzzifier!r}"
            )
        grid = (len(self.outputs), *(len(v.labels) for v in self.inputs))
        shape = tuple(np.shape(self.consequents))
        if shape[-len(grid) :] != grid or len(shape) not in (len(grid), len(grid) + 1):
            raise ValueError(
                f"{self.name}.consequents must have shape (B?, {', '.join(map(str, grid))})"
                f" (outputs x labels of each input), got {shape}"
            )
        for v in self.inputs:
            if np.shape(v.mfs)[-2:] != (len(v.labels), 4):
                raise ValueError(
                    f"{self.name}.{v.name}.mfs must have shape (B?, {len(v.labels)}, 4), "
                    f"got {np.shape(v.mfs)}"
                )
        if self.defuzzifier == "centroid":
            for o in self.outputs:
                if o.mfs is None or np.shape(o.mfs) != (len(o.labels), 4):
                    raise ValueError(
                        f"{self.name}.{o.name}.mfs must have shape ({len(o.labels)}, 4)"
                        " in centroid mode"
                    )
        self._check_consequents(grid)
        if self.fallback and len(self.fallback) != len(self.outputs):
            raise ValueError(f"{self.name}.fallback needs one value per output")

    def _check_consequents(self, grid: tuple[int, ...]) -> None:
        """Finite crisp consequents, or (centroid mode) integer indices of the output's labels."""
        table = np.asarray(self.consequents, dtype=float)
        if self.defuzzifier == "centroid":
            n_labels = np.array([len(o.labels) for o in self.outputs], dtype=float)
            n_labels = n_labels.reshape(-1, *(1,) * (len(grid) - 1))  # (O, 1, ..., 1)
            with np.errstate(invalid="ignore"):
                bad = ~((table == np.round(table)) & (table >= 0) & (table < n_labels))
            what = "must be the index of one of its output's labels"
        else:
            bad = ~np.isfinite(table)
            what = "must be finite"
        if bad.any():
            index = tuple(int(i) for i in np.argwhere(bad)[0])
            raise ValueError(
                f"{self.name}: the consequent of rule {self._rule_name(index)} {what}, "
                f"got {table[index]}"
            )

    def _rule_name(self, index: tuple[int, ...]) -> str:
        """``LV: error_angle=N & distance=Z`` for a consequent index (B?, O, M_1, ..., M_n)."""
        index = index[len(index) - len(self.inputs) - 1 :]
        words = [f"{v.name}={v.labels[i]}" for v, i in zip(self.inputs, index[1:], strict=True)]
        return f"{self.outputs[index[0]].name}: " + " & ".join(words)

    @property
    def n_rules(self) -> int:
        return int(np.prod([len(v.labels) for v in self.inputs]))

    def fallback_values(self) -> np.ndarray:
        return np.asarray(self.fallback or (0.0,) * len(self.outputs), dtype=float)


def _check_variable(
    name: str, universe: tuple[float, float], labels: tuple[str, ...], mfs: np.ndarray | None
) -> None:
    low, high = (float(v) for v in universe)
    if not (np.isfinite(low) and np.isfinite(high) and low < high):
        raise ValueError(
            f"{name}.universe must be finite (low, high) with low < high, got {universe}"
        )
    if len(labels) == 0 or len(set(labels)) != len(labels):
        raise ValueError(f"{name}.labels must be non-empty and distinct, got {labels}")
    if mfs is not None and np.shape(mfs)[-2:] != (len(labels), 4):
        raise ValueError(
            f"{name}: {len(labels)} labels need membership functions of shape "
            f"(B?, {len(labels)}, 4), got {np.shape(mfs)}"
        )


def firing_strengths(memberships: Sequence[np.ndarray], and_operator: str) -> np.ndarray:
    """Rule firing strengths from each input's memberships.

    Args:
        memberships: one (B, M_k) array per input.
        and_operator: "product" or "min".

    Returns:
        (B, N) with N = prod(M_k), rules in C order of their label combination.
    """
    combine = np.multiply if and_operator == "product" else np.minimum
    w = memberships[0]
    for mu in memberships[1:]:
        w = combine(w[:, :, None], mu[:, None, :]).reshape(w.shape[0], -1)  # (B, N_so_far)
    return w


def take_rows(system: FuzzySystem, rows: np.ndarray) -> FuzzySystem:
    """The system for a batch of inputs drawn from ``rows`` of its batch; a system shared by
    the batch (no batch axis) is returned as it is."""
    if np.ndim(system.consequents) == len(system.inputs) + 1:
        return system
    return replace(
        system,
        inputs=tuple(
            replace(v, mfs=v.mfs[rows]) if np.ndim(v.mfs) == 3 else v for v in system.inputs
        ),
        consequents=np.asarray(system.consequents)[rows],
    )


def evaluate(system: FuzzySystem, x: np.ndarray) -> np.ndarray:
    """Crisp outputs of the system for a batch of inputs.

    Args:
        system: the fuzzy system; its membership functions and consequents may carry a batch
            axis matching ``x``.
        x: (B, n_inputs) crisp inputs, finite.

    Returns:
        (B, n_outputs).

    Raises:
        ValueError: an input is NaN or infinite, or the input shape is wrong.
    """
    x = np.asarray(x, dtype=float)
    if x.ndim != 2 or x.shape[1] != len(system.inputs):
        raise ValueError(
            f"{system.name}: inputs must have shape (B, {len(system.inputs)}), got {x.shape}"
        )
    bad = ~np.isfinite(x)
    if bad.any():
        col = int(np.argwhere(bad)[0, 1])
        raise ValueError(
            f"{system.name}: input {system.inputs[col].name!r} is not finite "
            f"({x[bad.any(axis=1)][0, col]})"
        )
    memberships = [v.membership(x[:, k]) for k, v in enumerate(system.inputs)]
    if system.defuzzifier == "weighted_average" and system.and_operator == "product":
        return _weighted_average_product(system, memberships)
    w = firing_strengths(memberships, system.and_operator)  # (B, N)
    if system.defuzzifier == "weighted_average":
        return _weighted_average(system, w)
    return _centroid_outputs(system, w)


def _weighted_average_product(system: FuzzySystem, memberships: list[np.ndarray]) -> np.ndarray:
    """Weighted average under the product AND without the (B, N) firing tensor.

    The numerator ``sum_n w_n c_n`` with ``w_n = mu_1[i_1] ... mu_n[i_n]`` factorises into one
    contraction per input, ``((mu_1 @ C) * mu_2).sum(...)...``, and so does the total strength.
    """
    c = np.asarray(system.consequents, dtype=float)
    n_out, b = len(system.outputs), memberships[0].shape[0]
    mu0 = memberships[0]  # (B, M_1)
    m0 = mu0.shape[1]
    if c.ndim == len(system.inputs) + 1:  # shared by the batch: one matrix product
        rest = c.reshape(n_out, m0, -1)  # (O, M_1, R)
        num = mu0 @ rest.transpose(1, 0, 2).reshape(m0, -1)  # (B, O * R)
    else:  # one rule table per batch element
        rest = c.reshape(b, n_out, m0, -1)  # (B, O, M_1, R)
        num = np.einsum("bi,boir->bor", mu0, rest)
    num = num.reshape(b, n_out, -1)  # (B, O, M_2 ... M_n)
    for mu in memberships[1:]:
        m = mu.shape[1]
        num = np.einsum("boir,bi->bor", num.reshape(b, n_out, m, -1), mu)  # (B, O, R / M_k)
    num = num.reshape(b, n_out)
    # The product's total strength factorises over the inputs (a matrix-vector product sums a
    # short axis faster than .sum(axis=1)).
    total = memberships[0] @ np.ones(m0)  # (B,)
    for mu in memberships[1:]:
        total *= mu @ np.ones(mu.shape[1])
    return _normalise(system, num, total)


def _weighted_average(system: FuzzySystem, w: np.ndarray) -> np.ndarray:
    n_out = len(system.outputs)
    c = np.asarray(system.consequents, dtype=float)
    if c.ndim == len(system.inputs) + 1:  # shared by the batch: one matrix product
        num = w @ c.reshape(n_out, -1).T  # (B, O)
    else:  # one rule table per batch element
        num = np.einsum("bn,bon->bo", w, c.reshape(c.shape[0], n_out, -1))
    return _normalise(system, num, w.sum(axis=1))


def _normalise(system: FuzzySystem, num: np.ndarray, total: np.ndarray) -> np.ndarray:
    """(B, O) numerators over (B,) total strengths; the fallback where nothing fired.

    A weighted average lies within its consequents' range; rounding can put it an ulp outside
    (0.6 + 2e-16 when every consequent is 0.6), so it is clipped back to that range.
    """
    fired = total > system.eps
    out = num / np.where(fired, total, 1.0)[:, None]
    c = np.asarray(system.consequents, dtype=float)
    c = (
        c.reshape(len(system.outputs), -1)
        if c.ndim == len(system.inputs) + 1
        else c.reshape(c.shape[0], len(system.outputs), -1)
    )  # (O, N) or (B, O, N)
    np.clip(out, c.min(axis=-1), c.max(axis=-1), out=out)
    return np.where(fired[:, None], out, system.fallback_values())


def _centroid_outputs(system: FuzzySystem, w: np.ndarray) -> np.ndarray:
    labels = np.asarray(system.consequents)
    if labels.ndim != len(system.inputs) + 1:
        raise ValueError(f"{system.name}: centroid mode takes one rule table for the whole batch")
    labels = labels.reshape(len(system.outputs), -1)  # (O, N)
    out = np.empty((w.shape[0], len(system.outputs)))
    for o, var in enumerate(system.outputs):
        y = var.grid()  # (Y,)
        mu_y = trapezoid_membership(y, var.mfs).T  # (L, Y)
        # Activation of each output label: max over the rules that conclude it.
        alpha = np.zeros((w.shape[0], len(var.labels)))  # (B, L)
        for label in range(len(var.labels)):  # a loop over output labels, not rules
            rules = labels[o] == label
            if rules.any():
                alpha[:, label] = w[:, rules].max(axis=1)
        points = _with_cut_points(y, mu_y, alpha)  # (B, Y + 2L)
        aggregated = np.zeros(points.shape)  # (B, Y + 2L), max over the clipped labels
        for k in range(len(var.labels)):
            np.maximum(
                aggregated,
                np.minimum(alpha[:, k, None], np.interp(points, y, mu_y[k])),
                out=aggregated,
            )
        out[:, o] = centroid(points, aggregated, system.fallback_values()[o], system.eps)
    return out


def _with_cut_points(y: np.ndarray, mu_y: np.ndarray, alpha: np.ndarray) -> np.ndarray:
    """The grid plus, for every label, the points where its membership crosses its activation.

    Min implication clips label ``k`` at ``alpha[:, k]``; the clipped set has a corner where the
    membership crosses that level, usually between grid points. Adding those points (as
    scikit-fuzzy does) makes the piecewise-linear centroid follow the clipped sets. A trapezoid
    crosses a level at most twice; a missing crossing repeats ``y[0]``, a zero-width segment.

    Args:
        y: (Y,) grid; mu_y: (L, Y) label memberships on it; alpha: (B, L) activations.

    Returns:
        (B, Y + 2L) sorted points.
    """
    b, n_labels = alpha.shape
    cuts = np.full((b, 2 * n_labels), y[0])
    rows = np.arange(b)
    for k in range(n_labels):
        level = alpha[:, k, None]  # (B, 1)
        # scikit-fuzzy's test: mu >= level, or mu > 0 for a zero level.
        above = np.where(level == 0.0, mu_y[k] > 0.0, mu_y[k] >= level)  # (B, Y)
        change = above[:, 1:] != above[:, :-1]  # (B, Y-1)
        has = change.any(axis=1)
        first = np.argmax(change, axis=1)
        last = change.shape[1] - 1 - np.argmax(change[:, ::-1], axis=1)
        for j, i in enumerate((first, last)):
            m0, m1 = mu_y[k, i], mu_y[k, i + 1]
            with np.errstate(divide="ignore", invalid="ignore"):
                x = y[i] + (alpha[:, k] - m0) * (y[i + 1] - y[i]) / (m1 - m0)
            cuts[rows, 2 * k + j] = np.where(has & np.isfinite(x), x, y[0])
    return np.sort(np.concatenate([np.broadcast_to(y, (b, y.size)), cuts], axis=1), axis=1)


def centroid(
    y: np.ndarray, mu: np.ndarray, fallback: float = 0.0, eps: float = 1e-12
) -> np.ndarray:
    """Centroid of the piecewise-linear sets through ``(y, mu[b])``.

    Args:
        y: (Y,) increasing grid of the output universe, or (B, Y), one grid per set.
        mu: (B, Y) membership of each grid point.

    Returns:
        (B,) centroids; ``fallback`` where the area is below ``eps``.
    """
    dy = np.diff(y, axis=-1)  # (B?, Y-1)
    y1, m1, m2 = y[..., :-1], mu[:, :-1], mu[:, 1:]
    area = 0.5 * dy * (m1 + m2)  # (B, Y-1) trapezoid of each segment
    moment = area * y1 + dy * dy * (m1 + 2.0 * m2) / 6.0  # first moment of each segment
    total = area.sum(axis=1)
    ok = total > eps
    return np.where(ok, moment.sum(axis=1) / np.where(ok, total, 1.0), fallback)
