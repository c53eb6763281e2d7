"""The controller on the robot: a loaded ``controller.json`` turns scans and encoder ticks into
wheel speeds, one scan at a time.

Imports numpy alone (no optuna, cvxpy, scipy, scikit-fuzzy or matplotlib), so it runs on the
robot's computer. It calls exactly the functions the batch simulator calls (perception,
dead-reckoning, route following, the navigator, the wheel limits) with a batch of one, so a
controller behaves on the robot as it did in tuning.

    from fuzzynav.runtime import Controller
    ctrl = Controller.load("results/warehouse/controller.json")
    ctrl.reset(pose=(x, y, theta), waypoints=[(x1, y1), ..., (goal_x, goal_y)])
    cmd = ctrl.step(ranges, t, angle_min=-pi, angle_increment=2 * pi / 400, ticks=(left, right))
    cmd.v_left, cmd.v_right   # wheel speeds [m/s]
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, fields, replace
from pathlib import Path

import numpy as np

from fuzzynav.controller_file import ControllerFile, ControllerFileError, load_controller
from fuzzynav.controllers.navigator import MODE_NAMES, FuzzyNavigator
from fuzzynav.controllers.waypoints import advance_waypoints
from fuzzynav.sim.kinematics import dead_reckon, limit_wheel_speeds
from fuzzynav.sim.perception import PerceptionParams, TrackState, perceive

__all__ = ["Command", "Controller", "perception_params"]


@dataclass(frozen=True)
class Command:
    """One step's output."""

    v_left: float  # left wheel speed [m/s]
    v_right: float  # right wheel speed [m/s]
    v: float  # forward speed of the body [m/s]
    omega: float  # turn rate, counter-clockwise [rad/s]
    mode: str  # "TFLC", "OAFLC", "ARRIVED" or "STOP"
    arrived: bool  # the goal is reached
    pose: tuple[float, float, float]  # the pose the step used, x [m], y [m], theta [rad]
    target_index: int  # the waypoint being steered to

    @staticmethod
    def stop(pose: tuple[float, float, float] = (0.0, 0.0, 0.0), target_index: int = 0) -> Command:
        """Both wheels stopped: what a fault turns into."""
        return Command(0.0, 0.0, 0.0, 0.0, "STOP", False, pose, target_index)


def perception_params(ctrl: ControllerFile) -> PerceptionParams:
    """The perception settings of a file, its lidar's range limits included."""
    known = {f.name for f in fields(PerceptionParams)}
    unknown = sorted(set(ctrl.perception) - known)
    if unknown:
        raise ControllerFileError(
            f"perception.{unknown[0]}: unknown key (allowed: {', '.join(sorted(known))})"
        )
    values = {
        "range_min_m": ctrl.lidar.range_min_m,
        "range_max_m": ctrl.lidar.range_max_m,
        **ctrl.perception,
    }
    try:
        return PerceptionParams(**values)
    except (TypeError, ValueError) as exc:
        raise ControllerFileError(f"perception: {exc}") from exc


class Controller:
    """A tuned TFLC + OAFLC controller for one robot."""

    def __init__(self, file: ControllerFile) -> None:
        self.file = file
        self.robot = file.robot
        self.lidar = file.lidar
        self.perception = perception_params(file)
        self.navigator: FuzzyNavigator = file.navigator()
        self._pose: np.ndarray | None = None
        self._waypoints = np.zeros((1, 1, 2))

    @staticmethod
    def load(path: str | Path) -> Controller:
        """Read, validate and prepare a controller file."""
        return Controller(load_controller(path))

    def reset(self, pose: Sequence[float], waypoints: Sequence[Sequence[float]]) -> None:
        """Start a route from ``pose`` (x, y, theta) through ``waypoints``; the last is the goal."""
        p = np.asarray(pose, dtype=float)
        w = np.asarray(waypoints, dtype=float)
        if p.shape != (3,) or not np.all(np.isfinite(p)):
            raise ValueError(f"pose must be three finite numbers (x, y, theta), got {pose!r}")
        if w.ndim != 2 or w.shape[1] != 2 or len(w) == 0 or not np.all(np.isfinite(w)):
            raise ValueError("waypoints must be a non-empty list of finite (x, y) pairs")
        self._pose = p[None].copy()
        self._waypoints = w[None]
        self._index = np.zeros(1, dtype=np.int64)
        self._tracks = TrackState.empty(1, self.perception.n_slots)
        self._ticks: np.ndarray | None = None
        self._t: float | None = None
        self._wheels = np.zeros((1, 2))
        self._speed = np.zeros(1)

    def beam_angles(
        self,
        n: int,
        angles: Sequence[float] | None = None,
        angle_min: float | None = None,
        angle_increment: float | None = None,
    ) -> np.ndarray:
        """Beam angles [rad] of an n-beam scan: given, from a start and increment, or the file's
        lidar layout (n beams evenly over a turn starting straight ahead, as the simulator casts
        them)."""
        if angles is not None:
            a = np.asarray(angles, dtype=float)
            if a.shape != (n,):
                raise ValueError(f"angles must have one entry per range ({n}), got {a.shape}")
            return a
        if angle_min is not None or angle_increment is not None:
            if angle_min is None or angle_increment is None:
                raise ValueError("angle_min and angle_increment go together")
            return angle_min + angle_increment * np.arange(n)
        return np.arange(n) * (2.0 * np.pi / n)

    def step(
        self,
        ranges: Sequence[float],
        t: float,
        angles: Sequence[float] | None = None,
        angle_min: float | None = None,
        angle_increment: float | None = None,
        range_max: float | None = None,
        pose: Sequence[float] | None = None,
        ticks: Sequence[int] | None = None,
    ) -> Command:
        """Wheel speeds for one scan taken at time ``t`` [s].

        Pose comes either from an outside localiser (``pose``) or from cumulative encoder
        counts (``ticks``, left and right), which are dead-reckoned (Eqs. 7-9). Ranges that are
        inf, NaN, below the lidar's minimum or at/above ``range_max`` count as no return.
        """
        if self._pose is None:
            raise RuntimeError("call reset(pose, waypoints) before step()")
        t = float(t)
        if not math.isfinite(t) or (self._t is not None and t <= self._t):
            raise ValueError(f"t must be finite and increase from step to step, got {t}")
        dt = None if self._t is None else t - self._t
        r = np.asarray(ranges, dtype=float).ravel()
        beam = self.beam_angles(r.size, angles, angle_min, angle_increment)
        r_max = self.lidar.range_max_m if range_max is None else float(range_max)
        with np.errstate(invalid="ignore"):
            usable = np.isfinite(r) & (r >= self.lidar.range_min_m) & (r < r_max)
        r = np.where(usable, r, np.inf)[None]  # (1, R)

        self._update_pose(pose, ticks, dt)
        self._tracks, obstacles = perceive(self.perception, self._tracks, r, beam, self._pose, t)
        nav = self.file.navigation
        n_way = np.array([self._waypoints.shape[1]])
        self._index, arrived = advance_waypoints(
            self._index,
            self._pose[:, :2],
            self._waypoints,
            n_way,
            nav.waypoint_reach_m,
            nav.goal_tolerance_m,
        )
        target = self._waypoints[0, self._index]
        out = self.navigator.step(self._pose, self._speed, target, arrived, obstacles)
        robot = self.robot if dt is None else replace(self.robot, control_period_s=dt)
        self._wheels = limit_wheel_speeds(robot, out.wheel_speeds_mps, self._wheels)
        self._t = t
        left, right = (float(v) for v in self._wheels[0])
        return Command(
            v_left=left,
            v_right=right,
            v=0.5 * (left + right),
            omega=(right - left) / self.robot.track_width_m,
            mode=MODE_NAMES[int(out.mode[0])],
            arrived=bool(arrived[0]),
            pose=tuple(float(v) for v in self._pose[0]),
            target_index=int(self._index[0]),
        )

    def _update_pose(
        self, pose: Sequence[float] | None, ticks: Sequence[int] | None, dt: float | None
    ) -> None:
        """Take the outside pose, or dead-reckon the ticks; estimate the forward speed V_p."""
        if pose is not None and ticks is not None:
            raise ValueError("give either pose or ticks, not both")
        previous = self._pose
        if pose is not None:
            p = np.asarray(pose, dtype=float)
            if p.shape != (3,) or not np.all(np.isfinite(p)):
                raise ValueError(f"pose must be three finite numbers, got {pose!r}")
            self._pose = p[None].copy()
            if dt is not None:
                d = self._pose[0, :2] - previous[0, :2]
                heading = previous[0, 2]
                self._speed = np.array([(d[0] * math.cos(heading) + d[1] * math.sin(heading)) / dt])
            return
        if ticks is None:
            raise ValueError("step() needs the pose or the encoder ticks")
        k = np.asarray(ticks)
        if k.shape != (2,) or not np.all(np.isfinite(k)):
            raise ValueError(f"ticks must be two finite counts (left, right), got {ticks!r}")
        k = k.astype(np.int64)[None]
        if self._ticks is not None:
            dticks = k - self._ticks
            self._pose = dead_reckon(self.robot, self._pose, dticks)
            if dt is not None:
                self._speed = dticks.mean(axis=1) * self.robot.metres_per_tick / dt
        self._ticks = k
