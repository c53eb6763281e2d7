"""The evaluation's rows (one JSON object per controller), the bar against DWA, and the table."""

from __future__ import annotations

import hashlib
import math
from collections.abc import Sequence
from typing import Any

import numpy as np

from fuzzynav.evaluation.run import Contender, EvaluationRun
from fuzzynav.evaluation.stats import (
    difficulty_groups,
    family_groups,
    group_labels,
    summarise_episodes,
)

__all__ = ["PATH_RATIO_SLACK", "format_table", "rows", "versus"]

PATH_RATIO_SLACK = 1.1  # a controller's path ratio may be at most this times DWA's [-]


def _digest(seeds: np.ndarray) -> str:
    return hashlib.sha256(np.asarray(seeds, dtype=np.uint64).tobytes()).hexdigest()[:16]


def rows(run: EvaluationRun, contenders: list[Contender], split: str | None,
         root_seed: int, families: tuple[str, ...] | None = None,
         held_out: tuple[str, ...] = ()) -> list[dict[str, Any]]:
    """One object per contender: rates with 95 % Wilson intervals, means, difficulty groups,
    and the same rates per family (``families`` names each generator index of ``run.kinds``;
    those in ``held_out``, families the tuning never saw, are marked so).

    ``split`` names the config's split the scenarios come from, None for another root seed;
    ``root_seed`` is the seed they were drawn from either way.

    ``compute_ms_per_step`` is the wall time inside the controller per robot-step, the batch's
    calls shared out over the episodes that drove in them [ms]; ``single_ms_per_step`` the same
    for the first scenario driven alone, a batch of one, as on one robot [ms].
    """
    count_labels = group_labels(run.difficulty["n_obstacles"])
    speed_labels = group_labels(run.difficulty["mean_speed_mps"], " m/s")
    mover_labels = group_labels(run.difficulty["n_moving"])
    width_labels = group_labels(run.difficulty["least_free_width_m"], " m")
    if families is None:
        families = tuple(f"generator {i}" for i in range(int(np.max(run.kinds, initial=0)) + 1))
    digest = _digest(run.seeds)
    out = []
    for c in contenders:
        m = run.metrics[c.name]
        row: dict[str, Any] = {"name": c.name, "kind": c.kind, "source": c.note, "split": split,
                               "root_seed": root_seed,
                               **summarise_episodes(m)}
        steps = max(run.robot_steps[c.name], 1)
        row["compute_ms_per_step"] = 1e3 * run.compute_s[c.name] / steps
        row["single_ms_per_step"] = (1e3 * run.single_s[c.name]
                                     / max(run.single_steps[c.name], 1))
        row["scenario_digest"] = digest
        row["by_difficulty"] = {
            "obstacle_count": difficulty_groups(m["arrived"], count_labels),
            "obstacle_speed": difficulty_groups(m["arrived"], speed_labels),
            "movers": difficulty_groups(m["arrived"], mover_labels),
            "free_width": difficulty_groups(m["arrived"], width_labels),
        }
        row["by_family"] = family_groups(m, run.kinds, families)
        for name, entry in row["by_family"].items():
            entry["held_out"] = name.split("#")[0] in held_out
        out.append(row)
    reference = next((r for r in out if r["name"] == "dwa"), None)
    if reference is not None:
        for row in out:
            if row["kind"] == "controller":
                row["vs_dwa"] = versus(row, reference)
    return out


def versus(row: dict[str, Any], dwa: dict[str, Any]) -> dict[str, Any]:
    """The bar: success rate >= DWA's, collision rate <= DWA's, path ratio <= 1.1 x DWA's."""
    path_ok = None
    if row["path_ratio"] is not None and dwa["path_ratio"] is not None:
        path_ok = bool(row["path_ratio"] <= PATH_RATIO_SLACK * dwa["path_ratio"])
    checks = {
        "success_at_least_dwa": bool(row["success_rate"] >= dwa["success_rate"]),
        "collision_at_most_dwa": bool(row["collision_rate"] <= dwa["collision_rate"]),
        "path_ratio_within_1.1x_dwa": path_ok,
    }
    checks["clears_bar"] = all(v is True for v in checks.values())
    return checks


def _f(value: float | None, spec: str) -> str:
    return "-" if value is None or (isinstance(value, float) and math.isnan(value)) \
        else format(value, spec)


def _rate(row: dict[str, Any], key: str) -> str:
    lo, hi = row[f"{key}_ci95"]
    return f"{row[f'{key}_rate']:.2f} [{lo:.2f},{hi:.2f}]"


def metric_lines(table: Sequence[dict[str, Any]],
                 timings: tuple[tuple[str, str, str], ...]) -> list[str]:
    """The header, its rule and one line per row of the metrics every evaluation reports, then
    the ``timings`` columns: (label, row key, format spec) each."""
    head = (f"{'controller':<22} {'n':>4} {'success [95% CI]':>18} {'collision [95% CI]':>18} "
            f"{'timeout [95% CI]':>18} {'path':>6} {'t_goal':>7} {'clear':>6} {'|jerk|':>7} "
            f"{'wiggle':>6}" + "".join(f" {label:>8}" for label, _, _ in timings))
    lines = [head, "-" * len(head)]
    for r in table:
        lines.append(
            f"{r['name'][:22]:<22} {r['episodes']:>4} {_rate(r, 'success'):>18} "
            f"{_rate(r, 'collision'):>18} {_rate(r, 'timeout'):>18} "
            f"{_f(r['path_ratio'], '.3f'):>6} {_f(r['time_to_goal_s'], '.1f'):>7} "
            f"{_f(r['min_clearance_m'], '.2f'):>6} {_f(r['mean_abs_jerk_mps3'], '.2f'):>7} "
            f"{_f(r.get('turn_reversals_per_m'), '.2f'):>6}"
            + "".join(f" {r[key]:>8{spec}}" for _, key, spec in timings))
    return lines


def format_table(table: list[dict[str, Any]]) -> str:
    """A plain-text table of :func:`rows`, then success by difficulty and the bar."""
    lines = metric_lines(table, (("ms/step", "compute_ms_per_step", ".3f"),
                                 ("1 robot", "single_ms_per_step", ".3f")))
    lines.append("path: path-length ratio of arrived episodes; t_goal [s]; clear: mean minimum "
                 "clearance [m]; |jerk| [m/s^3]; wiggle: turn reversals per metre [1/m]; "
                 "ms/step: controller time per robot-step in the batch; 1 robot: the same for "
                 "one scenario driven alone")
    families = list(table[0].get("by_family", {}))
    if len(families) > 1:
        lines.append("")
        lines.append("by family: success / collision / timeout [95% CI], episodes")
        for r in table:
            for name in families:
                f = r["by_family"][name]
                lines.append(f"  {r['name'][:22]:<22} {name:<14} {_rate(f, 'success'):>18} "
                             f"{_rate(f, 'collision'):>18} {_rate(f, 'timeout'):>18} "
                             f"n={f['episodes']}" + (" (held out of tuning)"
                                                     if f.get("held_out") else ""))
    for axis, title in (("obstacle_count", "obstacles"), ("movers", "moving obstacles"),
                        ("obstacle_speed", "obstacle speed"),
                        ("free_width", "least free width along the route")):
        groups = [g["group"] for g in table[0]["by_difficulty"][axis]]
        lines.append("")
        lines.append(f"success by {title}: " + ", ".join(
            f"{g} (n={e['episodes']})" for g, e in zip(groups, table[0]["by_difficulty"][axis],
                                                      strict=True)))
        for r in table:
            cells = " ".join(f"{e['success_rate']:.2f} [{e['success_ci95'][0]:.2f},"
                             f"{e['success_ci95'][1]:.2f}]" for e in r["by_difficulty"][axis])
            lines.append(f"  {r['name'][:22]:<22} {cells}")
    for r in table:
        if "vs_dwa" in r:
            v = r["vs_dwa"]
            verdict = "clears the bar" if v["clears_bar"] else "does NOT clear the bar"
            failed = [k for k, ok in v.items() if k != "clears_bar" and ok is not True]
            lines.append("")
            lines.append(f"{r['name']} vs dwa: {verdict}"
                         + (f" (fails: {', '.join(failed)})" if failed else ""))
    return "\n".join(lines)
