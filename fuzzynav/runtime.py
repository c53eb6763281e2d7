"""The controller on the robot: a loaded ``controller.json`` turns scans and encoder ticks into
wheel speeds, one scan at a time.

Imports numpy alone (no optuna, cvxpy, scipy, scikit-fuzzy or matplotlib), so it runs on the
robot's computer. It calls exactly the functions the batch simulator calls (perception,
dead-reckoning, route following and its detours, the navigator, the wheel limits) with a batch
of one, so a controller behaves on the robot as it did in tuning.

    from fuzzynav.runtime import Controller
    ctrl = Controller.load("results/warehouse/controller.json")
    ctrl.reset(pose=(x, y, theta), waypoints=[(x1, y1), ..., (goal_x, goal_y)])
    cmd = ctrl.step(ranges, t, angle_min=-pi, angle_increment=2 * pi / 400, ticks=(left, right))
    cmd.v_left, cmd.v_right   # wheel speeds [m/s]
    cmd.fault                 # why the command is STOP, if it is a fault

Faults (the command is STOP, both wheels 0, and ``Command.fault`` says why):

- a scan with fewer valid beams than ``lidar.min_valid_fraction`` (REP 117: ``+inf`` is "no
  return within range", free; NaN, ``-inf`` and ranges below ``range_min`` are invalid, as is
  a beam whose angle is not finite). The next scan with enough valid beams drives again.
- an encoder count that jumps farther than the wheels can turn in the time since the last
  step (``_ENCODER_SLACK`` times ``robot.max_wheel_speed_mps``, over at least
  ``_ENCODER_WINDOW_S``): the pose is lost, and every later step is STOP until
  :meth:`Controller.reset`.

Invalid arguments (not a fault of the robot's sensors but of the caller) raise ``ValueError``
with one line naming the argument: non-finite or huge numbers, strings, an empty scan, beam
angles that are not counter-clockwise within a turn, a ``range_max`` or ``angle_increment``
that is not finite and positive (a negative increment, a clockwise scan, is reversed), ticks
outside the declared counter width (``robot.encoder_bits``). ``step`` before ``reset`` raises
``RuntimeError``. Nothing else escapes ``step``.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np

from fuzzynav.controller_file import ControllerFile, bounded_repr, load_controller
from fuzzynav.controller_file import perception_params as _perception_params
from fuzzynav.controllers.navigator import MODE_NAMES, MODE_STOP, MODE_TFLC, FuzzyNavigator
from fuzzynav.controllers.recovery import RecoveryState, recover
from fuzzynav.controllers.waypoints import advance_waypoints
from fuzzynav.sim.kinematics import dead_reckon, limit_wheel_speeds
from fuzzynav.sim.perception import PerceptionParams, TrackState, beam_step, perceive

__all__ = ["Command", "Controller", "perception_params"]

# A wheel may be pushed or slip past its commanded limit; a count that moves a wheel faster than
# this many times robot.max_wheel_speed_mps is a wrong count, not motion.
_ENCODER_SLACK = 2.0  # [-]
_ENCODER_MARGIN_TICKS = 4  # ... plus this many ticks of counter jitter [tick]
# ... over at least this long: a drive loop reads the counts when it takes a scan, which under
# load can be well after the scan's time t, so counts may span more time than the scans' dt
# (a loaded emulated run read 259 ticks between two scans 0.016 s apart).
_ENCODER_WINDOW_S = 1.0  # [s]
_MAX_POSITION_M = 1e6  # positions (pose, waypoints) farther from the origin are refused [m]


@dataclass(frozen=True)
class Command:
    """One step's output."""

    v_left: float  # left wheel speed [m/s]
    v_right: float  # right wheel speed [m/s]
    v: float  # forward speed of the body [m/s]
    omega: float  # turn rate, counter-clockwise [rad/s]
    mode: str  # "TFLC", "OAFLC", "EVADE", "RECOVER", "ARRIVED" or "STOP"
    arrived: bool  # the goal is reached
    pose: tuple[float, float, float]  # the pose the step used, x [m], y [m], theta [rad]
    target_index: int  # the waypoint being steered to
    fault: str | None = None  # why the command is STOP, if a fault stopped the robot

    @staticmethod
    def stop(pose: tuple[float, float, float] = (0.0, 0.0, 0.0), target_index: int = 0,
             fault: str | None = None) -> Command:
        """Both wheels stopped: what a fault turns into."""
        return Command(0.0, 0.0, 0.0, 0.0, "STOP", False, pose, target_index, fault)


def perception_params(ctrl: ControllerFile) -> PerceptionParams:
    """The perception settings of a file, its lidar's range limits included."""
    return _perception_params(ctrl.lidar, ctrl.perception)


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
        """Start a route from ``pose`` (x, y, theta) through ``waypoints``; the last is the goal.

        Clears the tracks, the encoder baseline and a latched encoder fault."""
        p = _position(_floats(pose, "pose"), "pose")
        w = _position(_floats(waypoints, "waypoints"), "waypoints")
        if p.shape != (3,):
            raise ValueError(
                f"pose must be three finite numbers (x, y, theta), got {bounded_repr(pose)}")
        if w.ndim != 2 or w.shape[1] != 2 or len(w) == 0:
            raise ValueError("waypoints must be a non-empty list of finite (x, y) pairs")
        self._pose = p[None].copy()
        self._waypoints = w[None]
        self._index = np.zeros(1, dtype=np.int64)
        self._tracks = TrackState.empty(1, self.perception.n_slots)
        self._ticks: tuple[int, int] | None = None  # the last raw counts
        self._t: float | None = None
        self._wheels = np.zeros((1, 2))
        self._speed = np.zeros(1)
        self._mode = np.array([MODE_TFLC])  # the navigator's last mode: evasion goes on from it
        self._recovery = RecoveryState.start(1)  # progress to the waypoint, the detour
        self._lost: str | None = None  # a latched encoder fault

    def beam_angles(
        self,
        n: int,
        angles: Sequence[float] | None = None,
        angle_min: float | None = None,
        angle_increment: float | None = None,
    ) -> np.ndarray:
        """Beam angles [rad] of an n-beam scan: given, from a start and increment, or the file's
        lidar layout (n beams evenly over a turn starting straight ahead, as the simulator casts
        them). Given angles may hold non-finite entries (those beams are invalid)."""
        if angles is not None:
            a = _floats(angles, "angles", finite=False)
            if a.shape != (n,):
                raise ValueError(f"angles must have one entry per range ({n}), got {a.shape}")
            return a
        if angle_min is not None or angle_increment is not None:
            if angle_min is None or angle_increment is None:
                raise ValueError("angle_min and angle_increment go together")
            start = _scalar(angle_min, "angle_min")
            inc = _scalar(angle_increment, "angle_increment")
            if inc == 0.0 or abs(inc) * max(n - 1, 0) >= 2.0 * math.pi:
                raise ValueError(f"angle_increment must be non-zero and the scan within one turn, "
                                 f"got {inc} for {n} beams")
            return start + inc * np.arange(n)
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
        counts (``ticks``, left and right, as the board's ``robot.encoder_bits``-wide counters
        report them: wrapping is undone), which are dead-reckoned (Eqs. 7-9). ``+inf`` and
        ranges at or above ``range_max`` are no return (free); NaN, ``-inf`` and ranges below
        the lidar's minimum are invalid, and a scan with too few valid beams is a fault (STOP,
        see the module docstring).
        """
        if self._pose is None:
            raise RuntimeError("call reset(pose, waypoints) before step()")
        t = _scalar(t, "t")
        if self._t is not None and t <= self._t:
            raise ValueError(f"t must be finite and increase from step to step, got {t}")
        dt = None if self._t is None else t - self._t
        r = _floats(ranges, "ranges", finite=False).ravel()
        if r.size == 0:
            raise ValueError("ranges: empty scan (no beams)")
        beam = self.beam_angles(r.size, angles, angle_min, angle_increment)
        if beam.size > 1 and beam[-1] < beam[0] and angles is None:  # a clockwise scan
            r, beam = r[::-1], beam[::-1]
        r_max = self.lidar.range_max_m if range_max is None else _scalar(range_max, "range_max")
        if not r_max > self.lidar.range_min_m:
            raise ValueError(f"range_max must be above lidar.range_min_m = "
                             f"{self.lidar.range_min_m}, got {r_max}")
        aimed = np.isfinite(beam)  # (R,)
        with np.errstate(invalid="ignore"):
            hit = np.isfinite(r) & (r >= self.lidar.range_min_m) & (r < r_max)
            free = (r == np.inf) | (np.isfinite(r) & (r >= r_max))  # REP 117: nothing in range
        valid = aimed & (hit | free)
        if aimed.any():
            beam_step(beam[aimed])  # refuses angles that do not go counter-clockwise in a turn
        faults = []
        n_valid = int(valid.sum())
        if n_valid < self.lidar.min_valid_fraction * r.size:
            faults.append(f"scan: {n_valid} of {r.size} beams valid, below lidar."
                          f"min_valid_fraction = {self.lidar.min_valid_fraction} (NaN, -inf, "
                          f"below range_min {self.lidar.range_min_m} m or no angle)")

        lost = self._update_pose(pose, ticks, dt)
        self._t = t
        if lost is not None:
            faults.insert(0, lost)
        if self._lost is not None:
            faults.insert(0, self._lost)
        if faults:
            self._wheels = np.zeros((1, 2))
            self._mode = np.array([MODE_STOP])
            return Command.stop(tuple(float(v) for v in self._pose[0]), int(self._index[0]),
                                "; ".join(faults))

        seen = np.where(hit & aimed, r, np.inf)[aimed][None]  # (1, R') only beams with angles
        self._tracks, obstacles = perceive(self.perception, self._tracks, seen, beam[aimed],
                                           self._pose, t)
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
        self._recovery, target, recovering = recover(
            self.file.recovery, self._recovery, t, self._pose, self._index,
            self._waypoints[0, self._index], seen, beam[aimed], obstacles, self.robot.radius_m,
            nav.waypoint_reach_m, ~arrived)
        out = self.navigator.step(self._pose, self._speed, target, arrived, obstacles,
                                  self._mode, recovering)
        self._mode = out.mode
        robot = self.robot if dt is None else replace(self.robot, control_period_s=dt)
        self._wheels = limit_wheel_speeds(robot, out.wheel_speeds_mps, self._wheels)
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
    ) -> str | None:
        """Take the outside pose, or dead-reckon the ticks; estimate the forward speed V_p.

        Returns the fault of an impossible encoder jump (then latched until reset), else None.
        """
        if pose is not None and ticks is not None:
            raise ValueError("give either pose or ticks, not both")
        previous = self._pose
        if pose is not None:
            p = _position(_floats(pose, "pose"), "pose")
            if p.shape != (3,):
                raise ValueError(f"pose must be three finite numbers, got {bounded_repr(pose)}")
            self._pose = p[None].copy()
            if dt is not None:
                d = self._pose[0, :2] - previous[0, :2]
                heading = previous[0, 2]
                self._speed = np.array([(d[0] * math.cos(heading) + d[1] * math.sin(heading)) / dt])
            return None
        if ticks is None:
            raise ValueError("step() needs the pose or the encoder ticks")
        k = self._counts(ticks)  # raw counts, within the counter width
        if self._ticks is None or self._lost is not None:
            self._ticks = k
            return None
        bits = self.robot.encoder_bits
        half = 1 << (bits - 1)
        dticks = np.array([[(now - last + half) % (1 << bits) - half  # (1, 2) unwrapped [tick]
                            for now, last in zip(k, self._ticks, strict=True)]], dtype=float)
        self._ticks = k
        if dt is not None:
            window = max(dt, _ENCODER_WINDOW_S)
            limit = (_ENCODER_SLACK * self.robot.max_wheel_speed_mps * window
                     / self.robot.metres_per_tick + _ENCODER_MARGIN_TICKS)
            if np.any(np.abs(dticks) > limit):
                self._lost = (f"encoders: a jump of {dticks[0].astype(int).tolist()} ticks "
                              f"(more than {limit:.0f}: {_ENCODER_SLACK:g} x robot."
                              f"max_wheel_speed_mps over {window:.3g} s); the pose is lost "
                              "until reset")
                return None
        self._pose = dead_reckon(self.robot, self._pose, dticks)
        if dt is not None:
            self._speed = dticks.mean(axis=1) * self.robot.metres_per_tick / dt
        return None

    def _counts(self, ticks: Sequence[int]) -> tuple[int, int]:
        """Raw counts (left, right), checked against the declared counter width."""
        bits = self.robot.encoder_bits
        low, high = -(1 << (bits - 1)), (1 << bits) - 1  # int<bits> or uint<bits> counters
        try:
            values = list(ticks)
        except TypeError:
            values = []
        if len(values) != 2:
            raise ValueError(f"ticks must be two counts (left, right), got {bounded_repr(ticks)}")
        out = []
        for v in values:
            if isinstance(v, bool | str | bytes) or not isinstance(v, int | float | np.number):
                raise ValueError(f"ticks must be two integer counts, got {bounded_repr(ticks)}")
            if isinstance(v, float | np.floating):
                if not (math.isfinite(v) and float(v).is_integer()):
                    raise ValueError(f"ticks must be two integer counts, got {bounded_repr(ticks)}")
                v = int(v)
            v = int(v)
            if not low <= v <= high:
                raise ValueError(f"ticks must fit the {bits}-bit counters (robot.encoder_bits) "
                                 f"in [{low}, {high}], got {bounded_repr(ticks)}")
            out.append(v)
        return out[0], out[1]


def _scalar(value: object, name: str) -> float:
    """A finite float, or ValueError naming ``name``."""
    if isinstance(value, bool | str | bytes):
        raise ValueError(f"{name} must be a finite number, got {bounded_repr(value)}")
    try:
        x = float(value)  # type: ignore[arg-type]
    except (TypeError, ValueError, OverflowError):
        raise ValueError(f"{name} must be a finite number, got {bounded_repr(value)}") from None
    if not math.isfinite(x):
        raise ValueError(f"{name} must be a finite number, got {x}")
    return x


def _position(a: np.ndarray, name: str) -> np.ndarray:
    """``a`` (a pose or waypoints) if its x and y lie within ``_MAX_POSITION_M``."""
    xy = a[..., :2] if a.ndim >= 1 else a
    if np.any(np.abs(xy) > _MAX_POSITION_M):
        raise ValueError(f"{name}: positions must lie within {_MAX_POSITION_M:g} m of the origin")
    return a


def _floats(value: object, name: str, finite: bool = True) -> np.ndarray:
    """A float array of ``value`` (finite unless told), or ValueError naming ``name``."""
    if isinstance(value, str | bytes):
        raise ValueError(f"{name} must be numbers, got {bounded_repr(value)}")
    try:
        a = np.asarray(value, dtype=float)
    except (TypeError, ValueError, OverflowError):
        raise ValueError(f"{name} must be numbers, got {bounded_repr(value)}") from None
    if finite and not np.all(np.isfinite(a)):
        raise ValueError(f"{name} must be finite numbers, got {bounded_repr(value)}")
    return a
