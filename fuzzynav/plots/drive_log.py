"""``fuzzynav plot-log``: draw a drive log, the path by mode next to speeds, ranges and modes.

The log is the JSON-lines file of ``fuzzynav drive --log`` (:mod:`fuzzynav.hardware.drive`).
Where a step has no pose (a controller that does not expose one), the path is dead-reckoned
from the logged ticks with the robot of the log's start record (Eqs. 7-9).
"""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Any

import numpy as np

from fuzzynav.hardware.drive import read_drive_log

__all__ = ["HELP", "add_arguments", "plot_drive_log", "run"]

HELP = "Draw a drive log (fuzzynav drive --log) as a PNG."

_MODE_COLOURS = {"TFLC": "tab:blue", "OAFLC": "tab:orange", "ARRIVED": "tab:green",
                 "STOP": "tab:red"}


def _path(records: list[dict[str, Any]]) -> np.ndarray:
    """(T, 3) pose per step: the logged one, or dead-reckoned from the ticks."""
    start, steps = records[0], [r for r in records if r.get("event") == "step"]
    if steps and all(s.get("pose") is not None for s in steps):
        return np.array([s["pose"] for s in steps], dtype=float)
    from fuzzynav.robot import RobotParams
    from fuzzynav.sim.kinematics import dead_reckon

    robot = RobotParams(**start["robot"]) if "robot" in start else RobotParams()
    pose = np.array([start.get("start_pose", [0.0, 0.0, 0.0])], dtype=float)  # (1, 3)
    last = np.zeros((1, 2))
    out = []
    for s in steps:
        ticks = np.array([s["ticks"]], dtype=float)  # (1, 2)
        pose = dead_reckon(robot, pose, ticks - last)
        last = ticks
        out.append(pose[0])
    return np.array(out).reshape(-1, 3)


def plot_drive_log(log_path: str | Path, out_path: str | Path) -> Path:
    """Draw ``log_path`` into the PNG ``out_path``; returns the path written."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    records = read_drive_log(log_path)
    start = records[0]
    steps = [r for r in records if r.get("event") == "step"]
    stop = next((r for r in reversed(records) if r.get("event") == "stop"), None)
    path = _path(records)
    t = np.array([s["t"] for s in steps], dtype=float)
    t = t - t[0] if t.size else t
    modes = [s["mode"] for s in steps]

    fig = plt.figure(figsize=(12, 6.5), layout="constrained")
    grid = fig.add_gridspec(3, 2, width_ratios=[1.2, 1])
    ax_path = fig.add_subplot(grid[:, 0])
    ax_speed = fig.add_subplot(grid[0, 1])
    ax_range = fig.add_subplot(grid[1, 1], sharex=ax_speed)
    ax_mode = fig.add_subplot(grid[2, 1], sharex=ax_speed)

    sx, sy = start.get("start_pose", [0.0, 0.0, 0.0])[:2]
    ax_path.plot([sx], [sy], "ks", label="start")
    route = np.array(start.get("waypoints", []), dtype=float).reshape(-1, 2)
    if len(route) > 1:
        ax_path.plot(route[:-1, 0], route[:-1, 1], "k^", mfc="none", label="waypoints")
    if len(route):
        ax_path.plot(route[-1, 0], route[-1, 1], "k*", ms=14, label="goal")
    if len(path):
        ax_path.plot(path[:, 0], path[:, 1], "-", color="0.7", lw=1)
        for mode, colour in _MODE_COLOURS.items():
            sel = np.array([m == mode for m in modes])
            if sel.any():
                ax_path.plot(path[sel, 0], path[sel, 1], ".", color=colour, ms=4, label=mode)
    reason = stop["reason"] if stop else "no stop record"
    ax_path.set_title(f"{Path(log_path).name}: {len(steps)} steps, {reason}")
    ax_path.set_xlabel("x [m]")
    ax_path.set_ylabel("y [m]")
    ax_path.set_aspect("equal", adjustable="datalim")
    ax_path.legend(loc="best", fontsize=8)
    ax_path.grid(True, alpha=0.3)

    if steps:
        ax_speed.plot(t, [s["v_left"] for s in steps], label="v_left")
        ax_speed.plot(t, [s["v_right"] for s in steps], label="v_right")
        ax_speed.legend(fontsize=8)
        nearest = [np.nan if s["scan"]["min_range_m"] is None else s["scan"]["min_range_m"]
                   for s in steps]
        front = [np.nan if s["scan"]["front_min_m"] is None else s["scan"]["front_min_m"]
                 for s in steps]
        ax_range.plot(t, nearest, label="nearest return")
        ax_range.plot(t, front, label="nearest ahead (+-30 deg)")
        ax_range.legend(fontsize=8)
        names = list(_MODE_COLOURS)
        ax_mode.scatter(t, [names.index(m) if m in names else -1 for m in modes],
                        c=[_MODE_COLOURS.get(m, "k") for m in modes], s=6)
        ax_mode.set_yticks(range(len(names)), names)
    ax_speed.set_ylabel("wheel speed [m/s]")
    ax_range.set_ylabel("range [m]")
    ax_mode.set_ylabel("mode")
    ax_mode.set_xlabel("t [s]")
    for ax in (ax_speed, ax_range, ax_mode):
        ax.grid(True, alpha=0.3)

    out = Path(out_path)
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out, dpi=110)
    plt.close(fig)
    return out


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("log", help="JSON-lines log written by 'fuzzynav drive --log'")
    parser.add_argument("--out", required=True, metavar="PNG", help="image to write")


def run(args: argparse.Namespace) -> int:
    out = plot_drive_log(args.log, args.out)
    print(f"wrote {out}")
    return 0
