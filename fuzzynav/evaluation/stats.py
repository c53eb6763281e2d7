"""Summaries of paired episodes: rates with Wilson intervals, means, and difficulty groups.

Every function takes per-episode arrays (E,) of one controller; E episodes, the same scenarios
for every controller. Nothing here runs the simulator.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Any

import numpy as np

from fuzzynav.sim.world import KIND_CONSTANT_VELOCITY, KIND_PATROL, KIND_SOCIAL, World

__all__ = ["Z_95", "difficulty", "difficulty_groups", "family_groups", "group_labels",
           "summarise_episodes", "wilson_interval"]

Z_95 = 1.959963984540054  # two-sided 95 % quantile of the standard normal [-]


def wilson_interval(successes: int, n: int, z: float = Z_95) -> tuple[float, float]:
    """The Wilson score interval of a binomial proportion (Wilson 1927); (nan, nan) for n = 0.

    ``(p + z^2/2n +- z sqrt(p (1 - p)/n + z^2/4n^2)) / (1 + z^2/n)`` with ``p = successes/n``.
    """
    if n <= 0:
        return (math.nan, math.nan)
    p = successes / n
    denom = 1.0 + z * z / n
    centre = (p + z * z / (2 * n)) / denom
    half = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / denom
    return (max(0.0, centre - half), min(1.0, centre + half))


def difficulty(world: World) -> dict[str, np.ndarray]:
    """(B,) per episode: obstacle count, moving-obstacle count, the mean and top speed of its
    moving obstacles [m/s] (0 when every obstacle is static), from the world's obstacles, and
    the least free width along the route [m]: twice the least distance from a point of the
    route (start to goal, every 0.25 m) to a wall (the width of an aisle for a route down its
    middle)."""
    o = world.obstacles
    speed = np.where(o.kind == KIND_CONSTANT_VELOCITY,
                     np.hypot(o.velocity_xy[..., 0], o.velocity_xy[..., 1]),
                     np.where((o.kind == KIND_PATROL) | (o.kind == KIND_SOCIAL), o.speed_mps,
                              0.0))  # (B, K) [m/s]
    speed = np.where(o.valid, speed, 0.0)
    moving = o.valid & (speed > 0)
    n_moving = moving.sum(axis=1)
    mean = np.where(n_moving > 0, speed.sum(axis=1) / np.maximum(n_moving, 1), 0.0)
    return {"n_obstacles": o.valid.sum(axis=1), "n_moving": n_moving,
            "mean_speed_mps": mean, "max_speed_mps": speed.max(axis=1, initial=0.0),
            "least_free_width_m": _least_free_width(world)}


def _least_free_width(world: World, step_m: float = 0.25) -> np.ndarray:
    out = np.full(world.batch, np.inf)
    for b in range(world.batch):
        pts = np.vstack([world.start_pose[b, :2], world.waypoints[b, :world.n_waypoints[b]]])
        samples = [p + (q - p) * t[:, None] for p, q in zip(pts[:-1], pts[1:], strict=True)
                   for t in [np.linspace(0.0, 1.0, max(int(np.hypot(*(q - p)) / step_m), 1) + 1)]]
        xy = np.concatenate(samples) if samples else pts
        walls = world.walls[b][world.wall_valid[b]]
        if walls.size == 0:
            continue
        a, e = walls[None, :, 0], walls[None, :, 1] - walls[None, :, 0]
        rel = xy[:, None] - a
        u = np.clip(np.sum(rel * e, -1) / np.maximum(np.sum(e * e, -1), 1e-12), 0.0, 1.0)
        gap = np.sqrt(np.min(np.sum((rel - u[..., None] * e) ** 2, -1), axis=1))
        out[b] = 2.0 * gap.min()
    return out


def group_labels(values: np.ndarray, unit: str = "", max_groups: int = 3) -> np.ndarray:
    """(E,) str: each distinct value its own group when there are at most ``max_groups``,
    else ``max_groups`` quantile bins labelled by their range."""
    values = np.asarray(values, dtype=float)
    distinct = np.unique(values)
    if distinct.size <= max_groups:
        return np.array([f"{v:g}{unit}" for v in values])
    edges = np.unique(np.quantile(values, np.linspace(0, 1, max_groups + 1)))
    index = np.clip(np.searchsorted(edges, values, side="right") - 1, 0, len(edges) - 2)
    names = [f"{edges[i]:.2f}-{edges[i + 1]:.2f}{unit}" for i in range(len(edges) - 1)]
    return np.array([names[i] for i in index])


def _rate(flags: np.ndarray) -> tuple[float, list[float]]:
    n = int(flags.size)
    k = int(np.count_nonzero(flags))
    lo, hi = wilson_interval(k, n)
    return (k / n if n else math.nan), [lo, hi]


def _mean(values: np.ndarray) -> float | None:
    values = np.asarray(values, dtype=float)
    values = values[np.isfinite(values)]
    return float(values.mean()) if values.size else None


def summarise_episodes(m: Mapping[str, np.ndarray]) -> dict[str, Any]:
    """The table row of one controller from its per-episode metrics.

    ``m`` holds (E,) ``arrived``, ``collided``, ``timeout``, ``path_ratio`` (raw, driven over
    route), ``time_to_goal_s``, ``min_clearance_m``, ``mean_abs_jerk_mps3`` and, when present,
    ``turn_reversals_per_m`` (the wiggle). Path ratio and time to goal are means over the
    episodes that arrived; clearance, jerk and wiggle over all.
    """
    arrived = np.asarray(m["arrived"], bool)
    out: dict[str, Any] = {"episodes": int(arrived.size)}
    for key, flags in (("success", arrived), ("collision", m["collided"]),
                       ("timeout", m["timeout"])):
        rate, ci = _rate(np.asarray(flags, bool))
        out[f"{key}_rate"], out[f"{key}_ci95"] = rate, ci
    out["path_ratio"] = _mean(np.where(arrived, m["path_ratio"], np.nan))
    out["time_to_goal_s"] = _mean(np.where(arrived, m["time_to_goal_s"], np.nan))
    out["min_clearance_m"] = _mean(m["min_clearance_m"])
    out["mean_abs_jerk_mps3"] = _mean(m["mean_abs_jerk_mps3"])
    if "turn_reversals_per_m" in m:
        out["turn_reversals_per_m"] = _mean(m["turn_reversals_per_m"])
    return out


def difficulty_groups(arrived: np.ndarray, labels: np.ndarray) -> list[dict[str, Any]]:
    """Success rate with its Wilson interval in each group of ``labels`` (E,)."""
    rows = []
    for label in sorted(set(labels.tolist()), key=_sort_key):
        sel = labels == label
        rate, ci = _rate(np.asarray(arrived, bool)[sel])
        rows.append({"group": label, "episodes": int(sel.sum()), "success_rate": rate,
                     "success_ci95": ci})
    return rows


def _sort_key(label: str) -> tuple[float, str]:
    head = label.split("-")[0].rstrip("m/s ")
    try:
        return (float(head), label)
    except ValueError:
        return (math.inf, label)


def family_groups(m: Mapping[str, np.ndarray], kinds: np.ndarray,
                  families: tuple[str, ...]) -> dict[str, dict[str, Any]]:
    """:func:`summarise_episodes` of each family's episodes (``kinds`` (E,) indexes
    ``families``); families without an episode are left out."""
    out = {}
    for f, name in enumerate(families):
        sel = np.asarray(kinds) == f
        if sel.any():
            out[name] = summarise_episodes({k: np.asarray(v)[sel] for k, v in m.items()})
    return out
