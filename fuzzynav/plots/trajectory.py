"""A scenario like the paper's Fig. 7: the robot's path coloured by the active controller, the
obstacles' paths, and the safe and avoiding zones drawn where the controller switched.

Zones are the ones the navigator tested at the switch moment, computed by the navigator's own
``fuzzynav.controllers.zones.navigator_zones`` at the estimated pose and speed, for the perceived
obstacle the OAFLC avoided (or, when it hands back to the TFLC, the nearest one it perceived):
the hull of the disc (P, R1 = max(perceived radius, R_o) + R_p + gamma) and a disc at
X = V_p dt ahead of radius V_omax dt (safe) or V_o dt (avoiding), both grown by kappa R1.
"""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from matplotlib.animation import FuncAnimation, PillowWriter  # noqa: E402
from matplotlib.collections import LineCollection  # noqa: E402

from fuzzynav.controllers.navigator import (  # noqa: E402
    MODE_NAMES,
    MODE_OAFLC,
    MODE_TFLC,
    FuzzyNavigator,
)
from fuzzynav.controllers.zones import along_lateral, hull_contains_along, navigator_zones  # noqa: E402
from fuzzynav.plots.floor import draw_map  # noqa: E402
from fuzzynav.robot import RobotParams  # noqa: E402
from fuzzynav.sim.rollout import Trajectory  # noqa: E402
from fuzzynav.sim.world import World  # noqa: E402

__all__ = ["animate_episode", "plot_episode", "zone_outlines"]

_MODE_COLOURS = {0: "tab:blue", 1: "tab:red", 2: "tab:green", 3: "tab:gray", 4: "tab:orange"}
# the zones' colours are none of the modes' (ARRIVED is green, OAFLC red)
_SAFE_ZONE = {"color": "tab:cyan", "lw": 0.9, "alpha": 0.9}  # Eq. (12)
_AVOID_ZONE = {"color": "tab:brown", "lw": 0.9, "ls": "--", "alpha": 0.9}  # Eq. (14)


def _cross(a: np.ndarray, b: np.ndarray) -> float:
    """z of the cross product of two 2-D vectors."""
    return float(a[0] * b[1] - a[1] * b[0])


def _hull_outline(c1, heading, r1, x, r2, n=90) -> np.ndarray:
    """(M, 2) closed outline of the convex hull of two discs."""
    c1 = np.asarray(c1, float)
    c2 = c1 + x * np.array([np.cos(heading), np.sin(heading)])
    t = np.linspace(0, 2 * np.pi, n, endpoint=False)
    ring = np.stack([np.cos(t), np.sin(t)], 1)
    pts = np.vstack([c1 + r1 * ring, c2 + max(r2, 0.0) * ring])
    pts = pts[np.lexsort((pts[:, 1], pts[:, 0]))]

    def half(points):
        out: list[np.ndarray] = []
        for p in points:
            while len(out) >= 2 and _cross(out[-1] - out[-2], p - out[-2]) <= 0:
                out.pop()
            out.append(p)
        return out

    lower, upper = half(pts), half(pts[::-1])
    hull = np.array(lower[:-1] + upper[:-1])
    return np.vstack([hull, hull[:1]])


def plot_episode(world: World, trajectory: Trajectory, episode: int = 0,
                 path: str | Path | None = None, zones: FuzzyNavigator | None = None,
                 title: str | None = None, show_estimate: bool = True):
    """Draw one episode; save it as a PNG at ``path`` if given, and then close it. Returns the
    Figure (a saved one still holds its artists, for a look at them).

    ``zones``: the navigator that drove (one controller, or one per episode); its zones are
    drawn where the controller switched. None: no zones."""
    b = episode
    fig, ax = plt.subplots(figsize=(9, 6))
    if world.grid is not None:
        draw_map(ax, world.grid)
    for s in np.flatnonzero(world.wall_valid[b]):
        (x0, y0), (x1, y1) = world.walls[b, s]
        ax.plot([x0, x1], [y0, y1], color="k", lw=1.5)
    running = trajectory.running[b]
    last = int(np.flatnonzero(running)[-1]) + 1 if running.any() else 0
    last = min(last + 1, trajectory.pose.shape[1])
    pose = trajectory.pose[b, :last]
    modes = trajectory.mode[b, : max(last - 1, 0)]
    segs = np.stack([pose[:-1, :2], pose[1:, :2]], axis=1)
    colours = [_MODE_COLOURS.get(int(m), "k") for m in modes]
    ax.add_collection(LineCollection(segs, colors=colours, linewidths=2.5))
    for m in np.unique(modes):
        ax.plot([], [], color=_MODE_COLOURS.get(int(m), "k"), lw=2.5, label=MODE_NAMES[int(m)])
    if show_estimate:
        est = trajectory.est_pose[b, :last]
        ax.plot(est[:, 0], est[:, 1], ":", color="tab:purple", lw=1, label="dead-reckoning")
    o = world.obstacles
    for k in np.flatnonzero(o.valid[b]):
        active = trajectory.obstacle_active[b, :last, k]
        if not active.any():
            continue
        xy = trajectory.obstacle_xy[b, :last, k][active]
        ax.plot(xy[:, 0], xy[:, 1], "--", color="tab:orange", lw=1)
        first = np.argmax(active)
        ax.add_patch(plt.Circle(xy[-1], o.radius_m[b, k], color="tab:orange", alpha=0.5))
        ax.annotate(f"{trajectory.t_s[first]:.0f}s", xy[0], fontsize=7, color="tab:orange")
    if o.valid[b].any():
        ax.plot([], [], "--", color="tab:orange", lw=1, label="obstacle path, from t shown")
    if zones is not None and modes.size:
        switched = np.flatnonzero((modes[1:] != modes[:-1]) & np.isin(modes[1:], [MODE_TFLC,
                                                                                   MODE_OAFLC]))
        for i in switched + 1:
            _draw_zones(ax, trajectory, b, i, zones)
        if switched.size:
            ax.plot([], [], **_SAFE_ZONE, label="safe zone at a switch")
            ax.plot([], [], **_AVOID_ZONE, label="avoiding zone at a switch")
    wps = world.waypoints[b, : world.n_waypoints[b]]
    ax.plot(*world.start_pose[b, :2], "ks", label="start")
    ax.plot(wps[:-1, 0], wps[:-1, 1], "k^", label="intermediate target")
    ax.plot(*wps[-1], "k*", ms=12, label="goal")
    ax.set_aspect("equal")
    ax.autoscale_view()
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    # beside the map, never over it (a warehouse fills its whole box)
    ax.legend(loc="upper left", bbox_to_anchor=(1.02, 1.0), borderaxespad=0.0, fontsize=7)
    if title:
        ax.set_title(title)
    fig.tight_layout()
    if path is not None:
        fig.savefig(path, dpi=120, bbox_inches="tight")  # the legend outside the axes too
        plt.close(fig)  # saved: pyplot holds it no longer (a tuning run saves six)
    return fig


def zone_outlines(navigator: FuzzyNavigator, trajectory: Trajectory, b: int, i: int
                  ) -> tuple[np.ndarray, np.ndarray | None]:
    """(M, 2) closed outlines of the safe and the avoiding zone [m] that ``navigator`` tested in
    period ``i`` of episode ``b``: for the perceived obstacle in both zones nearest to the
    robot, else the nearest perceived one (no avoiding zone when it perceived nothing)."""

    def row(value) -> np.ndarray:
        value = np.asarray(value, dtype=float)
        return value[b] if value.ndim else value

    pose = trajectory.est_pose[b, i]
    speed = max(float(trajectory.est_speed_mps[b, i]), 0.0)  # V_p [m/s]
    seen = trajectory.perceived[i]
    valid = seen.valid[b]
    velocity = seen.velocity_xy[b]
    radius, r1, x, r2_safe, r2_avoid = navigator_zones(  # (K,) each
        np.where(valid, seen.radius_m[b], 0.0), np.hypot(velocity[:, 0], velocity[:, 1]), speed,
        navigator.robot_radius_m, row(navigator.gamma_m), row(navigator.horizon_s),
        row(navigator.obstacle_radius_m), row(navigator.swept_fraction),
        navigator.obstacle_speed_max_mps)
    if not valid.any():
        return _hull_outline(pose[:2], pose[2], float(r1[0]), float(x), float(r2_safe[0])), None
    along, lateral = along_lateral(seen.centre_xy[b], pose[:2], pose[2])
    avoid = valid & hull_contains_along(along, lateral, r1, x, r2_safe) & hull_contains_along(
        along, lateral, r1, x, r2_avoid)
    clear = np.where(avoid if avoid.any() else valid, np.hypot(along, lateral) - radius, np.inf)
    k = int(np.argmin(clear))
    return (_hull_outline(pose[:2], pose[2], float(r1[k]), float(x), float(r2_safe[k])),
            _hull_outline(pose[:2], pose[2], float(r1[k]), float(x), float(r2_avoid[k])))


def _draw_zones(ax, trajectory: Trajectory, b: int, i: int, navigator: FuzzyNavigator) -> None:
    safe, avoid = zone_outlines(navigator, trajectory, b, i)
    ax.plot(safe[:, 0], safe[:, 1], **_SAFE_ZONE, gid="safe-zone")
    if avoid is not None:
        ax.plot(avoid[:, 0], avoid[:, 1], **_AVOID_ZONE, gid="avoiding-zone")


def animate_episode(world: World, trajectory: Trajectory, path: str | Path, episode: int = 0,
                    stride: int = 2, fps: int = 10,
                    robot_radius_m: float = RobotParams.radius_m,
                    progress: Callable[[int, int], None] | None = None) -> None:
    """An animated GIF of one episode (every ``stride``-th control period); the robot is a
    disc of ``robot_radius_m`` [m]; ``progress(i, n)`` is called as frame i of n is written."""
    b = episode
    fig = plot_episode(world, trajectory, b, None, zones=None, show_estimate=False)
    ax = fig.axes[0]
    robot = plt.Circle(trajectory.pose[b, 0, :2], robot_radius_m, color="tab:blue", alpha=0.6)
    ax.add_patch(robot)
    k_valid = np.flatnonzero(world.obstacles.valid[b])
    discs = [plt.Circle((0, 0), world.obstacles.radius_m[b, k], color="tab:orange", alpha=0.6)
             for k in k_valid]
    for disc in discs:
        ax.add_patch(disc)
    stamp = ax.text(0.02, 0.97, "", transform=ax.transAxes, va="top")
    frames = range(0, trajectory.pose.shape[1], stride)

    def draw(i):
        robot.center = tuple(trajectory.pose[b, i, :2])
        for disc, k in zip(discs, k_valid, strict=True):
            disc.center = tuple(trajectory.obstacle_xy[b, i, k])
            disc.set_visible(bool(trajectory.obstacle_active[b, i, k]))
        stamp.set_text(f"t = {trajectory.t_s[i]:.1f} s")
        return [robot, stamp, *discs]

    FuncAnimation(fig, draw, frames=frames, blit=False).save(
        str(path), writer=PillowWriter(fps=fps), progress_callback=progress)
    plt.close(fig)
