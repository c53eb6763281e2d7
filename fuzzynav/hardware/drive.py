"""The drive loop: one controller step per lidar scan, and every way of stopping the wheels.

:func:`drive` runs on the robot. A reader thread pulls revolutions from the lidar into a queue;
the loop takes the newest one, reads the encoder ticks, asks the controller for wheel speeds
(the runtime dead-reckons the ticks, Eqs. 7-9) and sends them to the motor board. The motors are
stopped

- when no scan has arrived for ``watchdog_s`` (real time): :class:`WatchdogTimeout`;
- when either serial link fails: :class:`~fuzzynav.hardware.lidar.LidarError`,
  :class:`~fuzzynav.hardware.motors.MotorBoardError`;
- on any exception, in the controller or elsewhere, on Ctrl-C (SIGINT: ``KeyboardInterrupt``),
  SIGTERM and SIGHUP (``SystemExit``): :func:`drive` installs these handlers itself while it runs
  (in the main thread), so a drive started with SIGINT ignored, as a background job is, still
  stops on it; a SIGHUP that the parent ignores (``nohup``) stays ignored;
- on a controller fault (a scan that blinds the robot, encoder counts that lose it:
  ``Command.fault``): the command is STOP while it lasts, each step logs the fault, and
  a fault lasting ``fault_timeout_s`` ends the drive (:class:`DriveFault`);
- on arrival, and at the optional time limit;

always from a ``finally``, so no exit path leaves the wheels turning; the motor board's own
watchdog covers a host that hangs without raising. Every step, and the start and the stop with
its reason, is one JSON line in the log (:class:`DriveLog`; :func:`read_drive_log` reads it back).
"""

from __future__ import annotations

import contextlib
import json
import math
import queue
import signal
import threading
import time
from collections.abc import Callable, Iterator, Sequence
from dataclasses import asdict, dataclass, is_dataclass
from pathlib import Path
from typing import IO, Any, Protocol

import numpy as np

from fuzzynav.hardware.lidar import LidarError, Scan
from fuzzynav.hardware.motors import MotorBoardError

__all__ = [
    "DriveConfig",
    "DriveError",
    "DriveFault",
    "DriveLog",
    "DriveResult",
    "WatchdogTimeout",
    "drive",
    "read_drive_log",
    "scan_summary",
    "stop_signals",
]

LOG_FORMAT = "fuzzynav-drive-log/1"
FRONT_HALF_ANGLE_RAD = math.radians(30.0)  # the sector a scan summary calls "front" [rad]


class DriveError(Exception):
    """The drive stopped for a reason other than a device or controller exception."""


class WatchdogTimeout(DriveError):
    """No lidar scan arrived in time."""


class DriveFault(DriveError):
    """The controller reported a fault (``Command.fault``) for longer than the config allows."""


class ScanStream(Protocol):
    """What :func:`drive` needs of a lidar (:class:`~fuzzynav.hardware.lidar.RPLidarA2`)."""

    def scans(self) -> Iterator[Scan]: ...
    def interrupt(self) -> None: ...


class MotorLink(Protocol):
    """What :func:`drive` needs of a motor board (:class:`~fuzzynav.hardware.motors.MotorBoard`)."""

    def set_speeds(self, v_left_mps: float, v_right_mps: float) -> tuple[float, float]: ...
    def read_ticks(self) -> Any: ...
    def stop(self) -> None: ...
    def set_watchdog(self, timeout_s: float) -> float: ...


@dataclass(frozen=True)
class DriveConfig:
    """How the loop guards the robot."""

    watchdog_s: float = 0.5  # stop when no scan arrives for this long [s, real time]
    startup_timeout_s: float = 5.0  # wait this long for the first scan (motor spin-up) [s]
    board_watchdog_s: float = 0.3  # the motor board's own watchdog, set at start [s]
    max_time_s: float | None = None  # stop after this long on the scan clock [s]; None: never
    fault_timeout_s: float = 2.0  # end the drive when a fault lasts this long [s, scan clock]
    warm_up: bool = True  # one dry step on an empty scan before the wheels may move

    def __post_init__(self) -> None:
        for name in ("watchdog_s", "startup_timeout_s", "board_watchdog_s", "fault_timeout_s"):
            if not _finite_positive(getattr(self, name)):
                raise ValueError(f"drive.{name} must be a finite number > 0, got "
                                 f"{getattr(self, name)!r}")
        if self.max_time_s is not None and not _finite_positive(self.max_time_s):
            raise ValueError(f"drive.max_time_s must be a finite number > 0 or None, got "
                             f"{self.max_time_s!r}")


def _finite_positive(value: Any) -> bool:
    return (isinstance(value, int | float) and not isinstance(value, bool)
            and math.isfinite(value) and value > 0)


@dataclass(frozen=True)
class DriveResult:
    """How a drive that did not raise ended."""

    reason: str  # "arrived" or "time_limit"
    steps: int  # controller steps taken
    duration_s: float  # first to last scan, on the scan clock [s]
    pose: tuple[float, float, float] | None  # the controller's last pose estimate, if it has one


def scan_summary(scan: Scan) -> dict[str, Any]:
    """What the log keeps of a scan: beam count, valid returns, nearest return overall and ahead."""
    ranges = np.asarray(scan.ranges, dtype=float)
    angles = np.asarray(scan.angles, dtype=float)
    valid = np.isfinite(ranges) & (ranges > 0)
    summary: dict[str, Any] = {"n": int(ranges.size), "valid": int(valid.sum()),
                               "min_range_m": None, "min_angle_rad": None, "front_min_m": None}
    if valid.any():
        i = int(np.argmin(np.where(valid, ranges, np.inf)))
        summary["min_range_m"] = float(ranges[i])
        summary["min_angle_rad"] = float(angles[i])
        front = valid & (np.abs(angles) <= FRONT_HALF_ANGLE_RAD)
        if front.any():
            summary["front_min_m"] = float(ranges[front].min())
    return summary


class DriveLog:
    """JSON-lines log of one drive, flushed line by line so a crash leaves it readable.

    Records, one per line, told apart by ``event``:

    - ``start`` (first): ``format`` (``fuzzynav-drive-log/1``), ``wall_time``, ``waypoints``
      (W, 2) [m], ``start_pose`` [m, m, rad], ``config`` (:class:`DriveConfig`), ``robot``
      (the controller's RobotParams) and the caller's extras (controller file, ports).
    - ``step`` (one per controller step): ``step``, ``t`` (scan time [s]), ``latency_ms`` (scan
      arrival to command sent), ``skipped_scans`` (older scans dropped because the loop fell
      behind), ``lidar_dropped`` (measurements the lidar client discarded so far because the
      host fell behind, or null), ``scan`` (:func:`scan_summary`), ``ticks`` (left, right since
      the start),
      ``pose`` (the controller's estimate, or null), ``mode``, ``arrived``, the commanded
      ``v_left``, ``v_right``, ``v`` [m/s], ``omega`` [rad/s], ``applied`` (what the board
      accepted after its clamp) [m/s], ``fault`` (why the command is STOP, or null) and, for
      emulated hardware, ``true_pose`` [m, m, rad].
    - ``stop`` (last): ``reason`` (arrived, time_limit, watchdog, lidar_error, motor_error,
      fault, exception, interrupted, terminated), ``error``, ``stop_error`` (if even STOP
      failed), ``steps``, ``t``, ``pose``.
    """

    def __init__(self, path: str | Path) -> None:
        self.path = Path(path)
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self._file: IO[str] | None = self.path.open("w", encoding="utf-8")

    def write(self, record: dict[str, Any]) -> None:
        if self._file is None:
            return
        self._file.write(json.dumps(record, allow_nan=False, default=_jsonable) + "\n")
        self._file.flush()

    def close(self) -> None:
        if self._file is not None:
            self._file.close()
            self._file = None

    def __enter__(self) -> DriveLog:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


def read_drive_log(path: str | Path) -> list[dict[str, Any]]:
    """Every record of a drive log, in order (a torn last line, from a crash, is skipped)."""
    records = []
    with Path(path).open(encoding="utf-8") as f:
        for line in f:
            line = line.strip()
            if not line:
                continue
            try:
                records.append(json.loads(line))
            except json.JSONDecodeError:
                continue
    if not records or records[0].get("format") != LOG_FORMAT:
        raise ValueError(f"{path} is not a fuzzynav drive log")
    return records


def _jsonable(value: Any) -> Any:
    if isinstance(value, np.generic):
        return value.item()
    if isinstance(value, np.ndarray):
        return value.tolist()
    if is_dataclass(value) and not isinstance(value, type):
        return asdict(value)
    raise TypeError(f"not JSON serialisable: {type(value).__name__}")


def _finite_or_none(value: float) -> float | None:
    return float(value) if math.isfinite(value) else None


class _ScanReader:
    """Moves scans from the lidar to a queue in a daemon thread, and its failure too."""

    _END = object()

    def __init__(self, lidar: ScanStream) -> None:
        self._lidar = lidar
        self._queue: queue.Queue[Any] = queue.Queue(maxsize=8)
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, name="lidar-reader", daemon=True)

    def start(self) -> None:
        self._thread.start()

    def _put(self, item: Any) -> None:
        while not self._stop.is_set():
            try:
                self._queue.put(item, timeout=0.05)
                return
            except queue.Full:
                try:  # the loop fell behind: the oldest scan is the one to lose
                    self._queue.get_nowait()
                except queue.Empty:
                    pass

    def _run(self) -> None:
        try:
            for scan in self._lidar.scans():
                if self._stop.is_set():
                    return
                self._put(scan)
            self._put(self._END)
        except BaseException as err:  # noqa: BLE001 - handed to the loop, which re-raises it
            self._put(err)

    def next(self, timeout_s: float) -> tuple[Scan, int]:
        """The newest scan (and how many older ones were skipped), waiting ``timeout_s``."""
        try:
            item = self._queue.get(timeout=max(0.0, timeout_s))
        except queue.Empty:
            raise WatchdogTimeout from None
        skipped = 0
        while True:
            if isinstance(item, BaseException):
                raise item
            if item is self._END:
                raise LidarError("the lidar stopped delivering scans")
            try:
                newer = self._queue.get_nowait()
            except queue.Empty:
                return item, skipped
            item, skipped = newer, skipped + 1

    def close(self, timeout_s: float = 2.0) -> None:
        self._stop.set()
        try:
            self._lidar.interrupt()
        except Exception:  # noqa: BLE001 - the lidar may already be gone
            pass
        if self._thread.ident is not None:
            self._thread.join(timeout_s)


def _stop_reason(err: BaseException) -> str:
    if isinstance(err, WatchdogTimeout):
        return "watchdog"
    if isinstance(err, DriveFault):
        return "fault"
    if isinstance(err, LidarError):
        return "lidar_error"
    if isinstance(err, MotorBoardError):
        return "motor_error"
    if isinstance(err, KeyboardInterrupt):
        return "interrupted"
    if isinstance(err, SystemExit):
        return "terminated"
    return "exception"


def _controller_pose(controller: Any, cmd: Any = None) -> tuple[float, float, float] | None:
    """The pose the controller used: the runtime's ``Command.pose``, else ``controller.pose``."""
    pose = getattr(cmd, "pose", None)
    if pose is None:
        pose = getattr(controller, "pose", None)
    if pose is None:
        return None
    try:
        x, y, theta = (float(v) for v in pose)
    except (TypeError, ValueError):
        return None
    return x, y, theta


def _warm_up(controller: Any, start_pose: Sequence[float], route: list[tuple[float, float]]
             ) -> None:
    """One step on an empty scan, then forgotten by the caller's reset.

    A runtime's first step may be slow (a compiled kernel compiles on its first call); paid
    here, with the wheels stopped and before the lidar streams, it cannot starve the loop.
    """
    lidar = getattr(controller, "lidar", None)
    n_beams = int(getattr(lidar, "n_beams", 360))
    angles = -np.pi + 2.0 * np.pi * np.arange(n_beams) / n_beams  # (R,)
    controller.reset(pose=tuple(start_pose), waypoints=route)
    controller.step(np.full(n_beams, np.inf), 0.0, angles=angles, ticks=(0, 0))


def _raise_exit(signum: int, frame: Any) -> None:
    raise SystemExit(128 + signum)


@contextlib.contextmanager
def stop_signals() -> Iterator[None]:
    """SIGINT raises KeyboardInterrupt, SIGTERM and SIGHUP SystemExit(128 + signum), while the
    drive runs; the previous handlers afterwards. Only the main thread can set handlers.

    Python installs its SIGINT handler only if SIGINT was not ignored at start-up (a
    background job of a non-interactive shell ignores it); a robot must stop on Ctrl-C however
    its drive was started, so SIGINT is set whatever it was. A SIGHUP the parent chose to ignore
    (``nohup``: keep driving when the terminal goes) stays ignored.
    """
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    wanted: dict[int, Any] = {signal.SIGINT: signal.default_int_handler,
                              signal.SIGTERM: _raise_exit}
    if signal.getsignal(signal.SIGHUP) is not signal.SIG_IGN:
        wanted[signal.SIGHUP] = _raise_exit
    previous = {signum: signal.signal(signum, handler) for signum, handler in wanted.items()}
    try:
        yield
    finally:
        for signum, handler in previous.items():
            signal.signal(signum, handler if handler is not None else signal.SIG_DFL)


def _stop_motors(motors: MotorLink) -> str | None:
    """Stop the wheels, trying twice; the error text if both attempts failed."""
    error = None
    for _ in range(2):
        try:
            motors.stop()
            return None
        except Exception as err:  # noqa: BLE001 - the caller's exception matters more
            error = f"{type(err).__name__}: {err}"
    return error


def drive(controller: Any, lidar: ScanStream, motors: MotorLink,
          waypoints: Sequence[tuple[float, float]], *,
          start_pose: tuple[float, float, float] = (0.0, 0.0, 0.0),
          config: DriveConfig | None = None, log: DriveLog | None = None,
          clock: Callable[[], float] = time.monotonic,
          meta: dict[str, Any] | None = None,
          notify: Callable[[str], None] | None = None,
          true_pose: Callable[[], Sequence[float]] | None = None,
          on_step: Callable[[dict[str, Any]], None] | None = None,
          recorder: Callable[[Scan, tuple[int, int], Any, tuple[float, float]], None] | None
          = None) -> DriveResult:
    """Drive ``waypoints`` (the last is the goal) until arrival; stop the motors on every exit.

    Args:
        controller: a :class:`fuzzynav.runtime.Controller` (or anything with its ``reset`` and
            ``step``), fed ticks counted from the start of the drive.
        lidar: yields :class:`Scan` s stamped on ``clock``.
        motors: the motor board.
        waypoints: (W, 2) route [m], world frame.
        start_pose: x [m], y [m], theta [rad] at the start.
        clock: the scans' time base, for the time limit and the log [s].
        meta: extra fields for the log's start record (the controller file, the ports).
        notify: called with one line when a controller fault begins and when it clears.
        true_pose: the robot's true pose (emulated hardware), logged with each step.
        on_step: called with each step's log record (progress lines, other log writers).
        recorder: called each step with the full scan, the ticks, the controller's command and
            the applied speeds (``fuzzynav.logs.DriveRecorder.record`` writes MCAP).

    Returns:
        The :class:`DriveResult` of an arrival or a time limit.

    Raises:
        WatchdogTimeout, DriveFault, LidarError, MotorBoardError, KeyboardInterrupt,
        SystemExit (SIGTERM, SIGHUP), or whatever the controller raised; always after the
        motors were told to stop.
    """
    with stop_signals():
        return _drive(controller, lidar, motors, waypoints, start_pose, config or DriveConfig(),
                      log, clock, meta, notify, true_pose, on_step, recorder)


def _drive(controller: Any, lidar: ScanStream, motors: MotorLink,
           waypoints: Sequence[tuple[float, float]], start_pose: tuple[float, float, float],
           config: DriveConfig, log: DriveLog | None, clock: Callable[[], float],
           meta: dict[str, Any] | None, notify: Callable[[str], None] | None,
           true_pose: Callable[[], Sequence[float]] | None,
           on_step: Callable[[dict[str, Any]], None] | None,
           recorder: Callable[[Scan, tuple[int, int], Any, tuple[float, float]], None] | None
           ) -> DriveResult:
    route = [(float(x), float(y)) for x, y in waypoints]
    if not route:
        raise ValueError("drive needs at least the goal")
    reader = _ScanReader(lidar)
    steps, t_first, t_last, cmd = 0, None, None, None
    fault_since: float | None = None  # scan time the current fault began [s]
    reason, error_text = "exception", None
    log_meta: dict[str, Any] = {"format": LOG_FORMAT, "event": "start",
                                "wall_time": time.strftime("%Y-%m-%dT%H:%M:%S%z"),
                                "waypoints": route, "start_pose": list(start_pose),
                                "config": asdict(config), **(meta or {})}
    robot = getattr(controller, "robot", None)
    if robot is not None and is_dataclass(robot):
        log_meta["robot"] = asdict(robot)
    try:
        motors.stop()
        motors.set_watchdog(config.board_watchdog_s)
        ticks0 = motors.read_ticks()
        if config.warm_up:
            _warm_up(controller, start_pose, route)
        controller.reset(pose=tuple(start_pose), waypoints=route)
        if log is not None:
            log.write(log_meta)
        reader.start()
        last_scan_real = time.monotonic()
        wait_s = config.startup_timeout_s
        while True:
            try:
                scan, skipped = reader.next(wait_s - (time.monotonic() - last_scan_real))
            except WatchdogTimeout:
                raise WatchdogTimeout(f"no lidar scan for {wait_s:.2f} s") from None
            last_scan_real = time.monotonic()
            wait_s = config.watchdog_s
            enc = motors.read_ticks()
            ticks = (enc.left - ticks0.left, enc.right - ticks0.right)
            cmd = controller.step(scan.ranges, scan.t, angles=scan.angles, ticks=ticks)
            arrived = bool(cmd.arrived) or cmd.mode == "ARRIVED"
            v_left, v_right = float(cmd.v_left), float(cmd.v_right)
            if not (math.isfinite(v_left) and math.isfinite(v_right)):
                raise DriveError(f"the controller commanded non-finite speeds {v_left}, {v_right}")
            fault = getattr(cmd, "fault", None)
            if fault is not None:
                v_left = v_right = 0.0
                if fault_since is None:
                    fault_since = scan.t
                    if notify is not None:
                        notify(f"fault, the robot is stopped: {fault}")
            elif fault_since is not None:
                fault_since = None
                if notify is not None:
                    notify("fault cleared, driving again")
            if arrived:
                motors.stop()
                applied: tuple[float, float] = (0.0, 0.0)
            else:
                applied = motors.set_speeds(v_left, v_right)
            t_first = scan.t if t_first is None else t_first
            t_last = scan.t
            if log is not None or on_step is not None:
                record = {"event": "step", "step": steps, "t": scan.t,
                          "latency_ms": 1000.0 * (time.monotonic() - last_scan_real),
                          "skipped_scans": skipped,
                          "lidar_dropped": getattr(lidar, "dropped_measurements", None),
                          "scan": scan_summary(scan),
                          "ticks": list(ticks), "pose": _controller_pose(controller, cmd),
                          "mode": str(cmd.mode), "arrived": arrived,
                          "v_left": v_left, "v_right": v_right,
                          "v": _finite_or_none(float(cmd.v)),
                          "omega": _finite_or_none(float(cmd.omega)),
                          "applied": list(applied), "fault": fault}
                if true_pose is not None:
                    record["true_pose"] = [float(v) for v in true_pose()]
                if log is not None:
                    log.write(record)
                if on_step is not None:
                    on_step(record)
            if recorder is not None:
                recorder(scan, ticks, cmd, applied)
            steps += 1
            if fault_since is not None and scan.t - fault_since >= config.fault_timeout_s:
                raise DriveFault(f"a fault lasted {scan.t - fault_since:.1f} s: {fault}")
            if arrived:
                reason = "arrived"
                break
            if config.max_time_s is not None and t_last - t_first >= config.max_time_s:
                reason = "time_limit"
                break
    except BaseException as err:
        reason, error_text = _stop_reason(err), f"{type(err).__name__}: {err}"
        raise
    finally:
        stop_error = _stop_motors(motors)
        reader.close()
        if log is not None:
            log.write({"event": "stop", "reason": reason, "error": error_text,
                       "stop_error": stop_error, "steps": steps, "t": t_last,
                       "pose": _controller_pose(controller, cmd)})
    duration = 0.0 if t_first is None or t_last is None else t_last - t_first
    return DriveResult(reason, steps, duration, _controller_pose(controller, cmd))
