"""The peer simulator: a controller file driven by ``fuzzynav.runtime`` in ir-sim (PyPI
``ir-sim``, the optional ``irsim`` extra), in worlds converted from the project's generators.

ir-sim is an independent 2-D robot simulator (shapely geometry, its own lidar, kinematics and
obstacle behaviours), so a result there is a result outside the simulator the controller was
tuned in. Conversion of one episode of a :class:`~fuzzynav.sim.world.World`
(:func:`world_document`):

- walls: each run of four segments that closes a convex quad (a rack, a box, a pillar: how
  ``rectangles_to_segments`` lays rectangles out) is a static polygon, unless the robot starts
  inside it (the room's boundary); any other segment is a static linestring;
- static discs are static circles; non-yielding movers (constant velocity, patrols) are omni
  circles with ir-sim's ``dash`` behaviour (straight to each goal at their speed; a patrol
  loops over its points); reactive pedestrians (``KIND_SOCIAL``) take ir-sim's ``rvo``
  behaviour over their points, so they give way by reciprocal velocity obstacles where the
  project's simulator uses social forces;
- the robot is a differential drive of the robot's radius, velocity box and acceleration, with
  a full-circle ``lidar2d`` of the file's range limits and range noise.

Departures, all in ir-sim's model and not worked around: obstacles that appear late are there
from the start (ir-sim has no appearance time); stop-and-go walkers walk on; dropouts are drawn
here (ir-sim has none). ir-sim spreads a full-circle scan of ``number`` beams with both end
beams included (``linspace(-pi, pi, number)``: the first and last beam coincide), so the
conversion asks for R + 1 beams and drops the last one, which leaves R beams ``2 pi / R``
apart as the project's lidar has.

Per control period the runtime gets the scan and the true pose (ir-sim has no wheel encoders:
an outside localiser, ``Controller.step(pose=...)``), and its wheel speeds go to ir-sim as
(v, omega). An episode ends when the runtime reports the goal reached, on the first contact
(ir-sim's collision flag) or at the time limit; the metrics are those of the batch simulator
(``fuzzynav.sim.metrics``) and summarised with the same Wilson intervals.
"""

from __future__ import annotations

import math
import tempfile
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from fuzzynav.evaluation.report import metric_lines
from fuzzynav.robot import LidarParams, RobotParams
from fuzzynav.sim.metrics import (
    END_ARRIVED,
    END_COLLISION,
    END_RUNNING,
    END_TIMEOUT,
    EpisodeMetrics,
    MetricsState,
    accumulate,
    finalize,
    route_length,
)
from fuzzynav.sim.world import (
    KIND_CONSTANT_VELOCITY,
    KIND_PATROL,
    KIND_SOCIAL,
    KIND_STATIC,
    World,
    take_episodes,
)

__all__ = ["IrsimEpisode", "evaluate_irsim", "format_irsim_table", "irsim_available",
           "make_env", "run_episode", "scan_from_irsim", "world_document"]

MODE_OAFLC_NAME = "OAFLC"


def irsim_available() -> bool:
    """ir-sim is installed (without importing it)."""
    import importlib.util

    return importlib.util.find_spec("irsim") is not None


def _quads(walls: np.ndarray, valid: np.ndarray) -> tuple[list[np.ndarray], list[np.ndarray]]:
    """(polygons, loose segments): runs of four valid segments, each ending where the next
    starts and the fourth where the first starts, turning the same way at every corner, are
    polygons (4, 2); every other valid segment is loose (2, 2)."""
    polygons, loose = [], []
    s, n = 0, len(walls)
    while s < n:
        if s + 4 <= n and valid[s:s + 4].all():
            quad = walls[s:s + 4]
            closed = all(np.array_equal(quad[f, 1], quad[(f + 1) % 4, 0]) for f in range(4))
            edges = quad[:, 1] - quad[:, 0]
            cross = edges[:, 0] * np.roll(edges, -1, axis=0)[:, 1] - (
                edges[:, 1] * np.roll(edges, -1, axis=0)[:, 0])
            if closed and (np.all(cross > 0) or np.all(cross < 0)):
                polygons.append(quad[:, 0].copy())
                s += 4
                continue
        if valid[s]:
            loose.append(walls[s].copy())
        s += 1
    return polygons, loose


def _inside(xy: np.ndarray, quad: np.ndarray) -> bool:
    """The point lies inside the convex quad (4, 2)."""
    edges = np.roll(quad, -1, axis=0) - quad
    rel = xy - quad
    cross = edges[:, 0] * rel[:, 1] - edges[:, 1] * rel[:, 0]
    return bool(np.all(cross > 0) or np.all(cross < 0))


def _pt(p: np.ndarray) -> list[float]:
    return [float(p[0]), float(p[1])]


def world_document(world: World, episode: int, robot: RobotParams, lidar: LidarParams,
                   max_time_s: float, margin_m: float = 2.0) -> dict[str, Any]:
    """The ir-sim world (the YAML document, as a dict) of one episode of ``world``."""
    w = take_episodes(world, [episode])
    walls, valid = w.walls[0], w.wall_valid[0]
    obs = w.obstacles
    pts = [walls[valid].reshape(-1, 2), w.start_pose[:, :2], w.waypoints[0]]
    ob = obs.valid[0]
    pts.append(obs.start_xy[0][ob])
    pts.append(obs.patrol_xy[0][ob].reshape(-1, 2))
    lo = np.min(np.concatenate(pts), axis=0) - margin_m
    hi = np.max(np.concatenate(pts), axis=0) + margin_m
    dt = robot.control_period_s
    omega_max = 2.0 * robot.max_wheel_speed_mps / robot.track_width_m  # [rad/s]
    alpha_max = 2.0 * robot.max_wheel_accel_mps2 / robot.track_width_m  # [rad/s^2]
    doc: dict[str, Any] = {
        "world": {"height": float(hi[1] - lo[1]), "width": float(hi[0] - lo[0]),
                  "step_time": dt, "sample_time": dt, "offset": _pt(lo),
                  "collision_mode": "unobstructed"},
        "robot": [{
            "kinematics": {"name": "diff"},
            "shape": {"name": "circle", "radius": robot.radius_m},
            "state": [float(v) for v in w.start_pose[0]],
            "goal": [*_pt(w.goal_xy[0]), 0.0],
            # The runtime's wheel speeds are inside these already; the margins keep ir-sim
            # from clipping them by rounding.
            "vel_max": [robot.max_wheel_speed_mps * 1.001, omega_max * 1.001],
            "vel_min": [-robot.max_wheel_speed_mps * 1.001, -omega_max * 1.001],
            "acce": [robot.max_wheel_accel_mps2 * 1.01, alpha_max * 1.01],
            "sensors": [{
                "name": "lidar2d", "range_min": lidar.range_min_m, "range_max": lidar.range_max_m,
                "angle_range": 2.0 * math.pi, "number": lidar.n_beams + 1,
                "noise": lidar.range_noise_std_m > 0, "std": lidar.range_noise_std_m,
            }],
        }],
        "obstacle": [],
    }
    out = doc["obstacle"]
    polygons, loose = _quads(walls, valid)
    for quad in polygons:
        if _inside(w.start_pose[0, :2], quad):  # the room the robot is in: its four walls
            loose.extend(np.stack([quad, np.roll(quad, -1, axis=0)], axis=1))
            continue
        out.append({"shape": {"name": "polygon", "vertices": [_pt(p) for p in quad]},
                    "state": [0.0, 0.0, 0.0], "static": True})
    for seg in loose:
        out.append({"shape": {"name": "linestring", "vertices": [_pt(seg[0]), _pt(seg[1])]},
                    "state": [0.0, 0.0, 0.0], "static": True})
    for k in np.flatnonzero(ob):
        out.append(_mover(obs, k, max_time_s))
    return doc


def _mover(obs, k: int, max_time_s: float) -> dict[str, Any]:
    kind = int(obs.kind[0, k])
    circle = {"name": "circle", "radius": float(obs.radius_m[0, k])}
    start = obs.start_xy[0, k]
    if kind == KIND_CONSTANT_VELOCITY and np.any(obs.velocity_xy[0, k] != 0):
        v = obs.velocity_xy[0, k]
        speed = float(np.hypot(*v))
        goal = start + v * (max_time_s + 10.0)  # never reached in the episode
        return {"kinematics": {"name": "omni"}, "shape": circle, "state": [*_pt(start), 0.0],
                "goal": [*_pt(goal), 0.0], "vel_max": [speed, speed],
                "vel_min": [-speed, -speed], "behavior": {"name": "dash"}}
    if kind in (KIND_PATROL, KIND_SOCIAL):
        n = int(obs.n_patrol[0, k])
        route = obs.patrol_xy[0, k, :n]
        speed = float(obs.speed_mps[0, k])
        goals = [[*_pt(p), 0.0] for p in np.concatenate([route[1:], route[:1]])]
        mover = {"kinematics": {"name": "omni"}, "shape": circle,
                 "state": [*_pt(route[0]), 0.0], "goal": goals, "loop": True,
                 "vel_max": [speed, speed], "vel_min": [-speed, -speed],
                 "goal_threshold": 0.1}
        if kind == KIND_SOCIAL:
            mover["behavior"] = {"name": "rvo", "vxmax": speed, "vymax": speed,
                                 "neighbor_threshold": 3.0}
        else:
            mover["behavior"] = {"name": "dash"}
        return mover
    if kind not in (KIND_STATIC, KIND_CONSTANT_VELOCITY):
        raise ValueError(f"ir-sim conversion: obstacle kind {kind} is not known")
    return {"shape": circle, "state": [*_pt(start), 0.0], "static": True}


def make_env(doc: dict[str, Any], directory: str | Path | None = None):
    """An ir-sim environment (headless) of a world document; the YAML is written to
    ``directory`` (a temporary one by default) because ir-sim reads worlds from files."""
    import yaml

    irsim = _import_irsim()

    with tempfile.TemporaryDirectory(dir=directory) as tmp:
        path = Path(tmp) / "world.yaml"
        path.write_text(yaml.safe_dump(doc), encoding="utf-8")
        return irsim.make(str(path), display=False, disable_all_plot=True, log_level="ERROR")


def _import_irsim():
    """ir-sim, imported with its backend probing kept off stdout: on a machine without a display
    it prints a line per matplotlib backend that fails, which would corrupt ``--json``."""
    import contextlib
    import io

    with contextlib.redirect_stdout(io.StringIO()):
        import irsim
    return irsim


def scan_from_irsim(scan: dict[str, Any], n_beams: int) -> tuple[np.ndarray, np.ndarray]:
    """(ranges (R,), angles (R,)) of an ir-sim full-circle scan of R + 1 beams: the last beam,
    the first one again, is dropped; no return (ir-sim's ``valid`` False, a range clipped to
    ``range_max`` or ``range_min``) is +inf."""
    ranges = np.asarray(scan["ranges"], dtype=float)
    valid = np.asarray(scan["valid"], dtype=bool)
    if ranges.shape != (n_beams + 1,):
        raise ValueError(f"ir-sim scan of {ranges.shape} beams, expected {n_beams + 1}")
    step = float(scan["angle_increment"])
    if not math.isclose(step * n_beams, 2.0 * math.pi, rel_tol=1e-9):
        raise ValueError("ir-sim scan is not a full circle of R + 1 beams")
    angles = float(scan["angle_min"]) + step * np.arange(n_beams)
    return np.where(valid, ranges, np.inf)[:n_beams], angles


@dataclass(frozen=True)
class IrsimEpisode:
    """One episode in ir-sim: the metrics (a batch of one) and how long it took."""

    metrics: EpisodeMetrics
    world_steps: int  # ir-sim steps taken
    irsim_s: float  # wall time inside ir-sim's step and scan [s]
    controller_s: float  # wall time inside the runtime [s]


def run_episode(controller, world: World, episode: int, max_time_s: float,
                rng: np.random.Generator | None = None,
                make: Callable[[dict[str, Any]], Any] = make_env) -> IrsimEpisode:
    """Drive ``controller`` (a ``fuzzynav.runtime.Controller``) through one episode of ``world``
    converted to ir-sim, to the goal, the first contact or ``max_time_s``."""
    robot, lidar = controller.robot, controller.lidar
    w = take_episodes(world, [episode])
    env = make(world_document(world, episode, robot, lidar, max_time_s))
    try:
        return _drive(controller, env, w, robot, lidar, max_time_s, rng)
    finally:
        env.end(0) if hasattr(env, "end") else None


def _drive(controller, env, w: World, robot: RobotParams, lidar: LidarParams,
           max_time_s: float, rng: np.random.Generator | None) -> IrsimEpisode:
    bot = env.robot
    dt = robot.control_period_s
    controller.reset(tuple(float(v) for v in w.start_pose[0]),
                     [tuple(p) for p in w.waypoints[0, :int(w.n_waypoints[0])]])
    n_steps = int(math.ceil(max_time_s / dt - 1e-9))
    m = MetricsState.start(np.array([_clearance(env, bot)]))
    end, end_time = END_RUNNING, math.nan
    irsim_s = controller_s = 0.0
    steps = 0
    pose = np.asarray(bot.state, dtype=float).ravel()[:3]
    for k in range(n_steps):
        t = k * dt
        t0 = time.perf_counter()
        ranges, angles = scan_from_irsim(bot.get_lidar_scan(), lidar.n_beams)
        t1 = time.perf_counter()
        if rng is not None and lidar.dropout_prob > 0:
            ranges = np.where(rng.random(ranges.shape) < lidar.dropout_prob, np.inf, ranges)
        cmd = controller.step(ranges, t, angles=angles, pose=tuple(pose))
        t2 = time.perf_counter()
        if cmd.arrived:
            end, end_time = END_ARRIVED, t
            irsim_s += t1 - t0
            controller_s += t2 - t1
            break
        env.step(action=np.array([[cmd.v], [cmd.omega]]))
        steps += 1
        irsim_s += time.perf_counter() - t2 + (t1 - t0)
        controller_s += t2 - t1
        new = np.asarray(bot.state, dtype=float).ravel()[:3]
        moved = float(np.hypot(*(new[:2] - pose[:2])))
        v = np.asarray(bot.velocity, dtype=float).ravel()
        gap = _clearance(env, bot)
        hit = bool(bot.collision) or gap <= 0
        mode = np.array([1 if cmd.mode == MODE_OAFLC_NAME else 0], np.int8)
        m = accumulate(m, np.array([True]), np.array([moved]), np.array([float(v[0])]),
                       np.array([float(v[1])]), np.array([min(gap, 0.0) if hit else gap]),
                       mode, (k + 1) * dt, dt)
        pose = new
        if hit:
            end, end_time = END_COLLISION, (k + 1) * dt
            break
    if end == END_RUNNING:
        end, end_time = END_TIMEOUT, n_steps * dt
    goal_error = float(np.hypot(*(pose[:2] - w.goal_xy[0])))
    metrics = finalize(m, np.array([end]), np.array([end_time]), np.array([goal_error]),
                       route_length(w), np.array([0]))
    return IrsimEpisode(metrics, steps, irsim_s, controller_s)


def _clearance(env, bot) -> float:
    """Gap between the robot's shape and the nearest other object in ir-sim [m]."""
    gaps = [bot.geometry.distance(o.geometry) for o in env.objects
            if o is not bot and getattr(o, "_geometry_valid", True)]
    return float(min(gaps)) if gaps else math.inf


def summarise(episodes: Sequence[IrsimEpisode]) -> dict[str, np.ndarray]:
    """The per-episode metrics of ``fuzzynav.evaluation.stats.summarise_episodes``, (E,)."""
    ms = [e.metrics for e in episodes]
    names = ("arrived", "collided", "timeout", "path_ratio", "time_to_goal_s",
             "min_clearance_m", "mean_abs_jerk_mps3", "turn_reversals_per_m")
    return {n: np.concatenate([getattr(m, n) for m in ms]) for n in names}


def evaluate_irsim(controller_path: str | Path, world: World, max_time_s: float,
                   seed: int = 0, progress: Callable[[int, int], None] | None = None
                   ) -> dict[str, Any]:
    """The controller file on every episode of ``world`` in ir-sim: the table row of
    ``fuzzynav.evaluation.stats.summarise_episodes`` plus the time per step of the runtime and
    of ir-sim [ms]. ``seed`` draws the dropouts; ``progress(done, total)`` after each episode."""
    from fuzzynav.evaluation.stats import summarise_episodes
    from fuzzynav.runtime import Controller

    controller = Controller.load(controller_path)
    rng = np.random.default_rng(seed)
    episodes = []
    for e in range(world.batch):
        episodes.append(run_episode(controller, world, e, max_time_s, rng))
        if progress is not None:
            progress(e + 1, world.batch)
    row = summarise_episodes(summarise(episodes))
    steps = max(sum(e.world_steps for e in episodes), 1)
    row["name"] = Path(controller_path).stem
    row["simulator"] = "irsim"
    row["controller_ms_per_step"] = 1e3 * sum(e.controller_s for e in episodes) / steps
    row["irsim_ms_per_step"] = 1e3 * sum(e.irsim_s for e in episodes) / steps
    return row


def format_irsim_table(table: Sequence[dict[str, Any]]) -> str:
    """A plain-text table of :func:`evaluate_irsim` rows."""
    lines = metric_lines(table, (("ms/step", "controller_ms_per_step", ".3f"),
                                 ("ir-sim", "irsim_ms_per_step", ".2f")))
    lines.append("in ir-sim; path: path-length ratio of arrived episodes; t_goal [s]; clear: mean "
                 "minimum clearance [m]; |jerk| [m/s^3]; wiggle: turn reversals per metre [1/m]; "
                 "ms/step: the runtime's time per step; ir-sim: ir-sim's (scan and step)")
    return "\n".join(lines)
