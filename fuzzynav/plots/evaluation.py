"""The evaluation report: success against difficulty for every controller, and a grid of
trajectories (one row per controller, one column per scenario, the same scenarios in each row);
and a grid of one controller's failures (:func:`plot_failures`).
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from fuzzynav.plots.floor import draw_map
from fuzzynav.sim.rollout import Trajectory  # noqa: E402
from fuzzynav.sim.world import World  # noqa: E402

__all__ = ["plot_evaluation", "plot_failures"]


def _success_panel(ax, table: list[dict[str, Any]], axis: str, xlabel: str) -> None:
    groups = [g["group"] for g in table[0]["by_difficulty"][axis]]
    x = np.arange(len(groups))
    width = 0.8 / max(len(table), 1)
    for i, row in enumerate(table):
        entries = row["by_difficulty"][axis]
        rate = np.array([e["success_rate"] for e in entries])
        lo = np.array([e["success_ci95"][0] for e in entries])
        hi = np.array([e["success_ci95"][1] for e in entries])
        offset = (i - (len(table) - 1) / 2) * width
        yerr = [np.maximum(rate - lo, 0.0), np.maximum(hi - rate, 0.0)]
        ax.errorbar(x + offset, rate, yerr=yerr, fmt="o-", capsize=3, label=row["name"])
    ax.set_xticks(x, groups, fontsize=8)
    ax.set_ylim(-0.02, 1.02)
    ax.set_xlabel(xlabel)
    ax.set_ylabel("success rate (95% Wilson)")
    ax.grid(alpha=0.3)


def _draw_episode(ax, world: World, trajectory: Trajectory, b: int) -> None:
    if world.grid is not None:
        draw_map(ax, world.grid)
    for s in np.flatnonzero(world.wall_valid[b]):
        (x0, y0), (x1, y1) = world.walls[b, s]
        ax.plot([x0, x1], [y0, y1], color="k", lw=0.8)
    running = trajectory.running[b]
    last = min(int(np.flatnonzero(running)[-1]) + 2 if running.any() else 1,
               trajectory.pose.shape[1])
    pose = trajectory.pose[b, :last]
    ax.plot(pose[:, 0], pose[:, 1], color="tab:blue", lw=1.5)
    o = world.obstacles
    for k in np.flatnonzero(o.valid[b]):
        active = trajectory.obstacle_active[b, :last, k]
        if active.any():
            xy = trajectory.obstacle_xy[b, :last, k][active]
            ax.plot(xy[:, 0], xy[:, 1], "--", color="tab:orange", lw=0.8)
            ax.add_patch(plt.Circle(xy[-1], o.radius_m[b, k], color="tab:orange", alpha=0.5))
    ax.add_patch(plt.Circle(pose[-1, :2], 0.2, fill=False, color="tab:blue"))
    ax.plot(*world.start_pose[b, :2], "ks", ms=4)
    ax.plot(*world.goal_xy[b], "k*", ms=8)
    ax.set_aspect("equal")
    ax.set_xticks([])
    ax.set_yticks([])


def plot_evaluation(table: list[dict[str, Any]], shown: dict[str, tuple[World, Trajectory]],
                    outcomes: dict[str, dict[str, np.ndarray]], path: str | Path | None = None):
    """The report figure; saved as a PNG at ``path`` if given. Returns the Figure.

    Args:
        table: the rows of ``fuzzynav.evaluation.rows`` (with ``by_difficulty``).
        shown: controller -> (world, recorded trajectory) of the first few scenarios.
        outcomes: controller -> per-episode ``arrived``/``collided`` (E,), for the panel titles.
    """
    names = [r["name"] for r in table]
    n_cols = max((shown[n][0].batch for n in names if n in shown), default=0)
    n_rows = 1 + (len(names) if n_cols else 0)
    fig = plt.figure(figsize=(4.0 * max(n_cols, 2), 3.6 * n_rows))
    grid = fig.add_gridspec(n_rows, max(n_cols, 2))
    half = max(n_cols, 2) // 2
    ax_count = fig.add_subplot(grid[0, :half])
    ax_speed = fig.add_subplot(grid[0, half:])
    _success_panel(ax_count, table, "obstacle_count", "obstacles in the scenario")
    _success_panel(ax_speed, table, "obstacle_speed", "mean speed of the moving obstacles")
    ax_count.legend(fontsize=8)
    for i, name in enumerate(names):
        if name not in shown:
            continue
        world, trajectory = shown[name]
        for b in range(world.batch):
            ax = fig.add_subplot(grid[1 + i, b])
            _draw_episode(ax, world, trajectory, b)
            o = outcomes[name]
            result = ("arrived" if o["arrived"][b] else "collision" if o["collided"][b]
                      else "timeout")
            ax.set_title(f"{name}: scenario {b}, {result}", fontsize=9)
    fig.tight_layout()
    if path is not None:
        fig.savefig(path, dpi=100)
    return fig


def plot_failures(name: str, index: np.ndarray, families: list[str], world: World,
                  trajectory: Trajectory, outcomes: dict[str, np.ndarray],
                  path: str | Path | None = None, n_cols: int = 3):
    """A grid of episodes ``name`` did not arrive in, each titled with its family, its
    scenario's index in the evaluation and how and when it ended; saved as a PNG at ``path``
    if given, and then closed. Returns the Figure.

    Args:
        index: (F,) the episodes' indices in the evaluation.
        families: (F,) each episode's family (generator) name.
        world, trajectory: the F scenarios driven again, recorded.
        outcomes: that drive's per-episode metrics (``arrived``, ``collided``), each (F,).
    """
    n = world.batch
    cols = max(min(n_cols, n), 1)
    rows_ = max(-(-n // cols), 1)
    fig, axes = plt.subplots(rows_, cols, figsize=(4.0 * cols, 3.8 * rows_), squeeze=False)
    for b, ax in enumerate(axes.flat):
        if b >= n:
            ax.axis("off")
            continue
        _draw_episode(ax, world, trajectory, b)
        running = np.flatnonzero(trajectory.running[b])
        end_s = float(trajectory.t_s[running[-1]]) if len(running) else 0.0
        how = ("collision" if outcomes["collided"][b] else
               "arrived" if outcomes["arrived"][b] else "timeout")
        ax.set_title(f"{families[b]}, scenario {int(index[b])}: {how} at {end_s:.1f} s",
                     fontsize=9)
    fig.suptitle(f"{name}: episodes that did not arrive", fontsize=11)
    fig.tight_layout()
    if path is not None:
        fig.savefig(path, dpi=100)
        plt.close(fig)
    return fig
