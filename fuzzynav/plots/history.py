"""Optimisation history: every trial's value and the best so far, against the trial number.

Kept apart from the tuner so that matplotlib loads only when a plot is drawn.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import numpy as np

__all__ = ["plot_history", "plot_pareto"]


def plot_history(
    numbers: Sequence[int],
    values: Sequence[float],
    path: str | Path,
    *,
    generations: Sequence[int] | None = None,
    label: str = "cost",
    title: str = "",
) -> None:
    """Scatter of ``values`` (one per COMPLETE trial) and the running minimum, saved as PNG.

    Non-finite values (failed rollouts scored +inf) are drawn at the top edge in red.
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    numbers_a = np.asarray(numbers, dtype=float)
    values_a = np.asarray(values, dtype=float)
    order = np.argsort(numbers_a)
    numbers_a, values_a = numbers_a[order], values_a[order]
    finite = np.isfinite(values_a)
    fig, ax = plt.subplots(figsize=(7, 4), dpi=100)
    colour = None
    if generations is not None:
        colour = np.asarray(generations, dtype=float)[order][finite]
    points = ax.scatter(numbers_a[finite], values_a[finite], s=10, c=colour, cmap="viridis",
                        alpha=0.7, label="trial")
    if colour is not None:
        fig.colorbar(points, ax=ax, label="generation")
    if finite.any():
        best = np.minimum.accumulate(np.where(finite, values_a, np.inf))
        shown = np.isfinite(best)
        ax.step(numbers_a[shown], best[shown], where="post", color="black", label="best so far")
        if (~finite).any():
            top = np.max(values_a[finite])
            ax.scatter(numbers_a[~finite], np.full((~finite).sum(), top), marker="x",
                       color="red", s=14, label="failed (+inf)")
    ax.set_xlabel("trial")
    ax.set_ylabel(label)
    ax.set_title(title or "optimisation history")
    ax.legend(loc="upper right")
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)


def plot_pareto(
    values: np.ndarray,
    pareto: np.ndarray,
    path: str | Path,
    *,
    labels: Sequence[str] = ("objective 0", "objective 1"),
) -> None:
    """The first two objectives of every trial, ``values`` (T, n_obj), with the Pareto set
    (``pareto``: (T,) bool) highlighted."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    values = np.asarray(values, dtype=float)
    pareto = np.asarray(pareto, dtype=bool)
    keep = np.all(np.isfinite(values[:, :2]), axis=1)
    fig, ax = plt.subplots(figsize=(5, 4), dpi=100)
    ax.scatter(values[keep & ~pareto, 0], values[keep & ~pareto, 1], s=8, alpha=0.4,
               label="trial")
    front = values[keep & pareto]
    front = front[np.argsort(front[:, 0])]
    ax.plot(front[:, 0], front[:, 1], "o-", color="black", ms=4, label="Pareto set")
    ax.set_xlabel(labels[0])
    ax.set_ylabel(labels[1])
    ax.legend()
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)
