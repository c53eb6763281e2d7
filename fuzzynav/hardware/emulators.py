"""Emulated devices on pseudo-terminals: an RPLIDAR A2 and the motor board, over a simulated robot.

Each emulator owns a pty pair (``os.openpty``) and serves its slave path, :attr:`port`, from a
daemon thread, so the real clients (``rplidar.RPLidar``, :class:`~fuzzynav.hardware.MotorBoard`)
open it with pyserial exactly as they would open ``/dev/ttyUSB0``.

- :class:`RPLidarA2Emulator` speaks the RPLIDAR serial protocol (request ``A5 cmd``, response
  descriptor ``A5 5A len mode type``, 5-byte scan packets) and streams the scans that a
  *scan source* ``source(t) -> (angles (R,) [rad, CCW body], ranges (R,) [m])`` returns.
- :class:`MotorBoardEmulator` speaks ``docs/motor-protocol.md`` and drives a
  :class:`SimulatedRobot` (the simulator's kinematics and encoders, ``fuzzynav.sim.kinematics``),
  whose encoders it reports, with the board's own watchdog.
- :func:`world_scan_source` is the simulator's lidar over a simulated world, as a scan source.
- :class:`EmulatorClock` is their shared simulated time; it may run faster than real time.
- :class:`EmulatedRig` is the three together over one episode of a simulated world (what
  ``fuzzynav drive --emulate SCENARIO`` and the hardware tests drive).

Faults for the tests: :meth:`RPLidarA2Emulator.silence` (the lidar stops talking) and
``close_port()`` on either device (the device disappears, as when its cable is pulled; the
motor board, like a real one, keeps running its own watchdog and stops the wheels).
``close()`` stops the thread and frees the pty; both emulators are context managers.
"""

from __future__ import annotations

import errno
import math
import os
import select
import threading
import time
import tty
from collections.abc import Callable
from dataclasses import dataclass, replace

import numpy as np

from fuzzynav.hardware.motors import (
    DEFAULT_WATCHDOG_S,
    FLAG_STOPPED,
    FLAG_WATCHDOG,
    MAX_LINE_BYTES,
    MAX_SPEED_MM_S,
    PROTOCOL_VERSION,
    ChecksumError,
    FrameError,
    decode_frame,
    encode_frame,
)
from fuzzynav.robot import LidarParams, RobotParams
from fuzzynav.sim.kinematics import EncoderState, arc_step, encoder_step, limit_wheel_speeds
from fuzzynav.sim.lidar import beam_angles, cast_rays
from fuzzynav.sim.lidar import scan as sim_scan
from fuzzynav.sim.obstacles import obstacle_state
from fuzzynav.sim.world import World, take_episodes

__all__ = [
    "EmulatedRig",
    "EmulatorClock",
    "MotorBoardEmulator",
    "RPLidarA2Emulator",
    "ScanSource",
    "SimulatedRobot",
    "StopEvent",
    "pack_scan",
    "world_scan_source",
]

ScanSource = Callable[[float], tuple[np.ndarray, np.ndarray]]
"""``source(t [s]) -> (angles (R,) [rad, CCW in the body frame], ranges (R,) [m], inf = none)``."""

_INT32 = 1 << 32


class EmulatorClock:
    """Simulated time [s] that runs ``scale`` times as fast as ``time.monotonic``, from 0."""

    def __init__(self, scale: float = 1.0) -> None:
        if not scale > 0:
            raise ValueError(f"clock scale must be > 0, got {scale}")
        self.scale = float(scale)
        self._t0 = time.monotonic()

    def now(self) -> float:
        return (time.monotonic() - self._t0) * self.scale

    __call__ = now

    def real_seconds(self, sim_s: float) -> float:
        """How long ``sim_s`` simulated seconds take in real time [s]."""
        return sim_s / self.scale


# -- the simulated robot ---------------------------------------------------------------------------


@dataclass(frozen=True)
class StopEvent:
    """The wheels were commanded to zero: when (real and simulated) and why."""

    real_s: float  # time.monotonic() [s]
    sim_s: float  # emulator clock [s]
    reason: str  # "STOP", "SPD" (a zero speed command) or "watchdog"


class SimulatedRobot:
    """The simulator's differential-drive robot, stepped in real (or emulated) time.

    Uses ``fuzzynav.sim.kinematics`` as the batch simulator does: each substep of ``step_s`` the
    wheels move toward the commanded speeds under the speed and acceleration limits, the pose
    takes the Euler step of Eqs. (4)-(6) and the encoders count whole pulses of each wheel's
    travel. A command takes effect at the next substep. Thread-safe: the lidar source reads the
    pose while the motor board sets speeds.
    """

    def __init__(self, params: RobotParams, pose: tuple[float, float, float] = (0.0, 0.0, 0.0),
                 clock: Callable[[], float] | None = None, step_s: float = 0.01,
                 record: bool = True) -> None:
        self.params = params
        self.record = record  # keep every substep's (t, x, y, theta) for trajectory()
        self.step_s = step_s  # integration substep [s]
        self._substep_params = replace(params, control_period_s=step_s)
        self._clock = clock or EmulatorClock()
        self._lock = threading.Lock()
        self._t = self._clock()
        self._pose = np.array([pose], dtype=float)  # (1, 3) x [m], y [m], theta [rad]
        self._speeds = np.zeros((1, 2))  # (1, 2) actual wheel speeds, left, right [m/s]
        self._command = np.zeros((1, 2))  # (1, 2) commanded wheel speeds [m/s]
        self._encoders = EncoderState.zeros(1)
        self._history: list[tuple[float, float, float, float]] = [(self._t, *self._pose[0])]

    def _advance(self, t: float) -> None:
        while self._t + self.step_s <= t:
            self._speeds = limit_wheel_speeds(self._substep_params, self._command, self._speeds)
            travel = self._speeds * self.step_s  # (1, 2) [m]
            self._pose = arc_step(self._pose, travel, self.params.track_width_m)
            self._encoders, _ = encoder_step(self.params, self._encoders, travel)
            self._t += self.step_s
            if self.record:
                self._history.append((self._t, *self._pose[0]))

    def set_wheel_speeds(self, v_left_mps: float, v_right_mps: float) -> None:
        """Command both wheels [m/s]; the wheels follow within the acceleration limit."""
        with self._lock:
            self._advance(self._clock())
            self._command = np.array([[v_left_mps, v_right_mps]], dtype=float)

    def state(self) -> tuple[float, np.ndarray, np.ndarray, np.ndarray]:
        """(t [s], pose (3,), actual wheel speeds (2,) [m/s], ticks (2,) int) at the clock's now."""
        with self._lock:
            self._advance(self._clock())
            return (self._t, self._pose[0].copy(), self._speeds[0].copy(),
                    self._encoders.ticks[0].copy())

    def pose(self) -> np.ndarray:
        """(3,) x [m], y [m], theta [rad] now."""
        return self.state()[1]

    def ticks(self) -> tuple[int, int]:
        """Cumulative encoder ticks (left, right) now."""
        ticks = self.state()[3]
        return int(ticks[0]), int(ticks[1])

    def trajectory(self) -> np.ndarray:
        """(T, 4) t [s], x [m], y [m], theta [rad] of every substep so far (if ``record``)."""
        with self._lock:
            self._advance(self._clock())
            return np.array(self._history, dtype=float).reshape(-1, 4)

    @property
    def command(self) -> tuple[float, float]:
        """The commanded wheel speeds (left, right) [m/s]."""
        with self._lock:
            return float(self._command[0, 0]), float(self._command[0, 1])


def world_scan_source(world: World, robot: SimulatedRobot, lidar: LidarParams | None = None,
                      rng: np.random.Generator | None = None, episode: int = 0,
                      backend: str | None = "numpy") -> ScanSource:
    """The simulator's lidar over episode ``episode`` of ``world``, seen from ``robot``'s pose.

    At time t the obstacles are where ``fuzzynav.sim.obstacles`` puts them and the ranges are
    the exact ray cast through ``fuzzynav.sim.lidar.scan`` (noise and dropouts if ``rng``).
    ``backend`` is the ray caster's (``fuzzynav.sim.backend``); numpy by default, because the
    device thread must keep time and a compiled kernel's first call compiles for seconds.
    """
    lidar = lidar or LidarParams()
    one = take_episodes(world, slice(episode, episode + 1))
    angles = beam_angles(lidar)  # (R,)

    def source(t: float) -> tuple[np.ndarray, np.ndarray]:
        pose = robot.pose()[None, :]  # (1, 3)
        obstacles = obstacle_state(one.obstacles, t)
        exact = cast_rays(pose, angles, one.walls, one.wall_valid, obstacles.centre_xy,
                          obstacles.radius_m, obstacles.active, backend=backend)  # (1, R)
        return angles, sim_scan(lidar, exact, rng)[0]

    return source


# -- the pty device base ---------------------------------------------------------------------------


class _PtyDevice:
    """A device thread behind a pty: bytes in -> ``_on_bytes``, time passing -> ``_on_tick``."""

    _poll_s = 0.01  # longest sleep between two ticks [s, real]

    def __init__(self, name: str) -> None:
        self._master, self._slave = os.openpty()
        tty.setraw(self._slave)  # no echo, no newline translation, before any client opens it
        os.set_blocking(self._master, False)
        self.port: str = os.ttyname(self._slave)
        self._wake_r, self._wake_w = os.pipe()
        self._stop = threading.Event()
        self._close_port_request = threading.Event()
        self._port_closed = threading.Event()
        self._thread = threading.Thread(target=self._loop, name=name, daemon=True)
        self.error: BaseException | None = None  # what killed the thread, if anything

    def start(self) -> _PtyDevice:
        self._thread.start()
        return self

    def __enter__(self):  # noqa: ANN204 - returns the subclass
        if not self._thread.is_alive():
            self.start()
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    @property
    def port_open(self) -> bool:
        return not self._port_closed.is_set()

    def close_port(self, timeout_s: float = 2.0) -> None:
        """Close the device's end of the pty: the client sees its port disappear."""
        self._close_port_request.set()
        self._wake()
        if self._thread.is_alive():
            self._port_closed.wait(timeout_s)
        else:
            self._close_fds()

    def close(self) -> None:
        """Stop the thread and release the pty and pipes. Idempotent."""
        self._stop.set()
        self._wake()
        if self._thread.is_alive() and threading.current_thread() is not self._thread:
            self._thread.join(5.0)
        self._close_fds()
        for fd in (self._wake_r, self._wake_w):
            try:
                os.close(fd)
            except OSError:
                pass
        self._wake_r = self._wake_w = -1

    def _wake(self) -> None:
        try:
            os.write(self._wake_w, b"x")
        except OSError:
            pass

    def _close_fds(self) -> None:
        for fd in (self._master, self._slave):
            if fd >= 0:
                try:
                    os.close(fd)
                except OSError:
                    pass
        self._master = self._slave = -1
        self._port_closed.set()

    def _loop(self) -> None:
        try:
            while not self._stop.is_set():
                if self._close_port_request.is_set() and self.port_open:
                    self._close_fds()
                fds = [self._wake_r] + ([self._master] if self.port_open else [])
                ready, _, _ = select.select(fds, [], [], self._timeout())
                if self._wake_r in ready:
                    os.read(self._wake_r, 64)
                if self.port_open and self._master in ready:
                    try:
                        data = os.read(self._master, 4096)
                    except OSError as err:
                        if err.errno not in (errno.EAGAIN, errno.EIO):
                            raise
                        data = b""
                    if data:
                        self._on_bytes(data)
                self._on_tick()  # the device runs on whether or not its port is open
        except BaseException as err:  # noqa: BLE001 - kept for the tests to inspect
            self.error = err

    def _timeout(self) -> float:
        return self._poll_s

    def _send(self, data: bytes) -> None:
        """Write like a UART: what the pty cannot take now (nobody reading) is lost."""
        view = memoryview(data)
        while view and self.port_open:
            try:
                n = os.write(self._master, view)
            except OSError as err:
                if err.errno in (errno.EAGAIN, errno.EIO):
                    return
                raise
            view = view[n:]

    def _on_bytes(self, data: bytes) -> None:  # pragma: no cover - abstract
        raise NotImplementedError

    def _on_tick(self) -> None:
        pass


# -- RPLIDAR A2 ------------------------------------------------------------------------------------

_SYNC, _SYNC2 = 0xA5, 0x5A
_CMD_STOP, _CMD_RESET, _CMD_SCAN, _CMD_FORCE_SCAN = 0x25, 0x40, 0x20, 0x21
_CMD_GET_INFO, _CMD_GET_HEALTH, _CMD_SET_PWM = 0x50, 0x52, 0xF0
_TYPE_INFO, _TYPE_HEALTH, _TYPE_SCAN = 0x04, 0x06, 0x81
_MODE_SINGLE, _MODE_MULTI = 0, 1


def _descriptor(length: int, mode: int, data_type: int) -> bytes:
    """Response descriptor: A5 5A, 30-bit length and 2-bit send mode (LE), data type."""
    word = (length & 0x3FFFFFFF) | (mode << 30)
    return bytes([_SYNC, _SYNC2]) + word.to_bytes(4, "little") + bytes([data_type])


def pack_scan(angles_rad: np.ndarray, ranges_m: np.ndarray, quality: int = 47) -> bytes:
    """One revolution as RPLIDAR scan packets, in rotation (clockwise) order.

    Each packet is 5 bytes: ``quality << 2 | !S << 1 | S`` (S = first packet of a revolution),
    ``angle_q6 << 1 | 1`` as 15 bits over two bytes, ``distance_q2`` as uint16 LE. Angles are
    converted from CCW radians to the device's clockwise degrees; a range that is not finite,
    not positive or beyond the 16-bit field becomes distance 0, quality 0 (no return).

    Args:
        angles_rad: (R,) beam angles [rad], counter-clockwise in the body frame.
        ranges_m: (R,) ranges [m].
    """
    angles_deg = np.mod(-np.degrees(np.asarray(angles_rad, dtype=float)), 360.0)  # (R,) CW
    order = np.argsort(angles_deg, kind="stable")
    angle_q6 = np.round(angles_deg[order] * 64.0).astype(np.int64) % (360 * 64)  # (R,)
    ranges = np.asarray(ranges_m, dtype=float)[order]
    with np.errstate(invalid="ignore"):
        dist_q2 = np.where(np.isfinite(ranges), np.round(ranges * 4000.0), 0.0)  # [mm / 4]
    valid = (dist_q2 > 0) & (dist_q2 <= 0xFFFF)
    dist_q2 = np.where(valid, dist_q2, 0).astype(np.int64)
    packets = np.zeros((len(order), 5), dtype=np.uint8)  # (R, 5)
    start = np.zeros(len(order), dtype=np.int64)
    start[:1] = 1
    packets[:, 0] = (np.where(valid, quality, 0) << 2) | ((1 - start) << 1) | start
    packets[:, 1] = ((angle_q6 & 0x7F) << 1) | 1
    packets[:, 2] = angle_q6 >> 7
    packets[:, 3] = dist_q2 & 0xFF
    packets[:, 4] = dist_q2 >> 8
    return packets.tobytes()


@dataclass
class _Revolution:
    start_s: float  # simulated time the revolution began [s]
    n: int  # packets in a revolution
    sent: int = 0  # packets already written


class RPLidarA2Emulator(_PtyDevice):
    """An RPLIDAR A2 on a pty, scanning the world that ``source`` describes.

    Implements what a host uses: GET_INFO (0x50), GET_HEALTH (0x52), SCAN (0x20) and FORCE_SCAN
    (0x21), STOP (0x25), RESET (0x40) and the A2's motor PWM (0xF0, with payload and checksum).
    Scanning streams one revolution every ``1 / scan_rate_hz`` simulated seconds in
    ``chunks_per_rev`` sectors; each sector is written when the rotor has swept it, with the
    ranges ``source`` gives at that moment (the rolling shutter of a spinning lidar), so the
    host, which knows a revolution is complete only when the next one starts, sees data 0.2 to
    1 revolution old.
    As on the device, nothing is measured while the motor PWM is 0, and a request that the host
    garbles (bad payload checksum) is ignored. RESET returns the emulator to its power-up state
    at once (stopped, PWM 0) and answers nothing.
    """

    model = 0x28  # A2M8: major 2, sub-model 8
    firmware = (1, 29)  # (major, minor)
    hardware = 5
    serial_number = bytes.fromhex("0123456789ABCDEF0123456789ABCDEF")

    def __init__(self, source: ScanSource, clock: EmulatorClock | None = None, *,
                 scan_rate_hz: float = 10.0, chunks_per_rev: int = 5, quality: int = 47,
                 health: tuple[int, int] = (0, 0)) -> None:
        super().__init__("rplidar-a2-emulator")
        self.source = source
        self.clock = clock or EmulatorClock()
        self.scan_rate_hz = scan_rate_hz  # revolutions per simulated second [Hz]
        self.chunks_per_rev = chunks_per_rev
        self.quality = quality  # reported for every valid return, 0..63
        self.health = health  # (status 0 good / 1 warning / 2 error, error code)
        self.motor_pwm = 0
        self.scanning = False
        self.revolutions = 0  # revolutions streamed so far
        self.requests: list[int] = []  # command bytes received, in order
        self._silent = threading.Event()
        self._rx = bytearray()
        self._rev: _Revolution | None = None
        self._n_packets = 0  # beams per revolution, from the source (set by start)

    def start(self) -> RPLidarA2Emulator:
        """Check the source once, in the caller's thread, then serve the port."""
        angles, ranges = self.source(self.clock())
        if np.shape(angles) != np.shape(ranges) or np.ndim(angles) != 1:
            raise ValueError(f"scan source must return (R,) angles and (R,) ranges, got "
                             f"{np.shape(angles)} and {np.shape(ranges)}")
        self._n_packets = int(np.size(ranges))
        super().start()
        return self

    def silence(self, silent: bool = True) -> None:
        """Stop (or resume) all output, as a lidar whose data link stalls."""
        if silent:
            self._silent.set()
        else:
            self._silent.clear()
            self._rev = None  # resume with a fresh revolution, not a backlog
        self._wake()

    @property
    def silent(self) -> bool:
        return self._silent.is_set()

    def _period(self) -> float:
        return 1.0 / self.scan_rate_hz

    def _timeout(self) -> float:
        if not (self.scanning and self.motor_pwm > 0) or self.silent:
            return self._poll_s
        return min(self._poll_s, self.clock.real_seconds(self._period() / self.chunks_per_rev))

    def _on_bytes(self, data: bytes) -> None:
        if self.silent:
            return
        self._rx.extend(data)
        while True:
            start = self._rx.find(bytes([_SYNC]))
            if start < 0:
                self._rx.clear()
                return
            del self._rx[:start]
            if len(self._rx) < 2:
                return
            cmd = self._rx[1]
            if cmd & 0x80:  # A5 cmd size payload checksum
                if len(self._rx) < 3 or len(self._rx) < 4 + self._rx[2]:
                    return
                size = self._rx[2]
                request = bytes(self._rx[: 4 + size])
                del self._rx[: 4 + size]
                check = 0
                for byte in request[:-1]:
                    check ^= byte
                if check != request[-1]:
                    continue  # garbled: the device ignores it
                self._handle(cmd, request[3:-1])
            else:
                del self._rx[:2]
                self._handle(cmd, b"")

    def _handle(self, cmd: int, payload: bytes) -> None:
        self.requests.append(cmd)
        if cmd == _CMD_GET_INFO:
            body = bytes([self.model, self.firmware[1], self.firmware[0], self.hardware])
            self._send(_descriptor(20, _MODE_SINGLE, _TYPE_INFO) + body + self.serial_number)
        elif cmd == _CMD_GET_HEALTH:
            status, code = self.health
            self._send(_descriptor(3, _MODE_SINGLE, _TYPE_HEALTH)
                       + bytes([status]) + int(code).to_bytes(2, "little"))
        elif cmd in (_CMD_SCAN, _CMD_FORCE_SCAN):
            self._send(_descriptor(5, _MODE_MULTI, _TYPE_SCAN))
            self.scanning = True
            self._rev = None
        elif cmd == _CMD_STOP:
            self.scanning = False
            self._rev = None
        elif cmd == _CMD_RESET:
            self.scanning = False
            self._rev = None
            self.motor_pwm = 0
        elif cmd == _CMD_SET_PWM and len(payload) == 2:
            self.motor_pwm = min(1023, int.from_bytes(payload, "little"))

    def _new_revolution(self, start_s: float) -> _Revolution:
        return _Revolution(start_s, self._n_packets)

    def _on_tick(self) -> None:
        if (not self.scanning or self.motor_pwm <= 0 or self.silent or not self.port_open
                or self._close_port_request.is_set()):
            return
        now = self.clock()
        period = self._period()
        if self._rev is None or now - self._rev.start_s > 3 * period:
            # Start (or skip a backlog after a stall) wherever the rotor is: the packets it has
            # already turned past in this revolution, its start flag included, are never sent.
            phase = (now * self.scan_rate_hz) % 1.0
            self._rev = self._new_revolution(now - phase * period)
            self._rev.sent = math.floor(phase * self._rev.n)
        rev = self._rev
        while True:
            frac = min(1.0, (now - rev.start_s) / period)
            swept = math.floor(frac * self.chunks_per_rev + 1e-9)  # whole sectors swept
            due = min(rev.n, math.ceil(rev.n * swept / self.chunks_per_rev))
            if due > rev.sent:
                angles, ranges = self.source(min(now, rev.start_s + period))
                self._send(pack_scan(angles, ranges, self.quality)[5 * rev.sent: 5 * due])
                rev.sent = due
            if rev.sent < rev.n:
                return
            self.revolutions += 1
            rev = self._rev = self._new_revolution(rev.start_s + period)


# -- motor board -----------------------------------------------------------------------------------


class MotorBoardEmulator(_PtyDevice):
    """The motor board of ``docs/motor-protocol.md`` on a pty, driving a :class:`SimulatedRobot`.

    Applies SPD speeds at once (clamped to ``max_speed_mps``), reports the robot's encoder
    ticks as int32 counters starting at ``tick_offset``, and stops the wheels when no valid SPD
    arrives for the watchdog time (simulated seconds). For the tests it records every command,
    every stop, and can garble or drop its next replies.
    """

    firmware = "fuzzynav-emu-1"

    def __init__(self, robot: SimulatedRobot, clock: EmulatorClock | None = None, *,
                 watchdog_s: float = DEFAULT_WATCHDOG_S, max_speed_mps: float | None = None,
                 tick_offset: tuple[int, int] = (0, 0)) -> None:
        super().__init__("motor-board-emulator")
        self.robot = robot
        self.clock = clock or EmulatorClock()
        self.watchdog_s = watchdog_s
        self.max_speed_mps = robot.params.max_wheel_speed_mps if max_speed_mps is None \
            else max_speed_mps
        self.tick_offset = tick_offset
        self.flags = FLAG_STOPPED
        self.commands: list[list[str]] = []  # every valid command, in order
        self.stops: list[StopEvent] = []
        self.corrupt_replies = 0  # garble the checksum of this many next replies
        self.drop_replies = 0  # do not answer this many next commands
        self._last_spd_s = self.clock()
        self._rx = bytearray()
        self._discarding = False
        self._lock = threading.Lock()

    def stopped_since(self, real_s: float) -> StopEvent | None:
        """The first stop at or after ``time.monotonic() == real_s``, if any."""
        with self._lock:
            return next((s for s in self.stops if s.real_s >= real_s), None)

    def _record_stop(self, reason: str) -> None:
        with self._lock:
            self.stops.append(StopEvent(time.monotonic(), self.clock(), reason))

    def _on_bytes(self, data: bytes) -> None:
        self._rx.extend(data)
        while True:
            newline = self._rx.find(b"\n")
            if newline < 0:
                if len(self._rx) > MAX_LINE_BYTES:
                    self._rx.clear()
                    self._discarding = True  # the rest of this line is garbage too
                    self._reply(["ERR", "FRAME"])
                return
            line = bytes(self._rx[: newline + 1])
            del self._rx[: newline + 1]
            if self._discarding:
                self._discarding = False
                continue
            if line.strip():
                self._reply(self._answer(line))

    def _answer(self, line: bytes) -> list[object]:
        try:
            fields = decode_frame(line[line.find(b"$"):] if b"$" in line else line)
        except ChecksumError:
            return ["ERR", "CHECKSUM"]
        except FrameError:
            return ["ERR", "FRAME"]
        cmd, args = fields[0], fields[1:]
        try:
            values = [int(a) for a in args]
        except ValueError:
            return ["ERR", "ARGS"]
        expected = {"PING": 0, "SPD": 2, "ENC": 0, "STOP": 0, "WDT": 1}
        if cmd not in expected:
            return ["ERR", "UNKNOWN"]
        if len(values) != expected[cmd]:
            return ["ERR", "ARGS"]
        with self._lock:
            self.commands.append(fields)
        if cmd == "PING":
            return ["PONG", PROTOCOL_VERSION, self.firmware]
        if cmd == "SPD":
            if any(abs(v) > MAX_SPEED_MM_S for v in values):
                return ["ERR", "RANGE"]
            limit = int(round(self.max_speed_mps * 1000))
            left, right = (max(-limit, min(limit, v)) for v in values)
            was_moving = any(self.robot.command)
            self.robot.set_wheel_speeds(left / 1000.0, right / 1000.0)
            self._last_spd_s = self.clock()
            self.flags = 0 if (left or right) else FLAG_STOPPED
            if was_moving and not (left or right):
                self._record_stop("SPD")
            return ["ACK", "SPD", left, right]
        if cmd == "ENC":
            left, right = self.robot.ticks()
            left, right = left + self.tick_offset[0], right + self.tick_offset[1]
            ms = int(self.clock() * 1000) % _INT32
            return ["ENC", _to_int32(left), _to_int32(right), ms, self.flags]
        if cmd == "STOP":
            self.robot.set_wheel_speeds(0.0, 0.0)
            self.flags |= FLAG_STOPPED
            self._record_stop("STOP")
            return ["ACK", "STOP"]
        (ms,) = values  # WDT
        if not 50 <= ms <= 5000:
            return ["ERR", "RANGE"]
        self.watchdog_s = ms / 1000.0
        return ["ACK", "WDT", ms]

    def _reply(self, fields: list[object]) -> None:
        if self.drop_replies > 0:
            self.drop_replies -= 1
            return
        frame = encode_frame(fields)
        if self.corrupt_replies > 0:
            self.corrupt_replies -= 1
            frame = frame[:-3] + (b"00" if frame[-3:-1] != b"00" else b"11") + b"\n"
        self._send(frame)

    def _on_tick(self) -> None:
        """The board's own watchdog; it runs with the port closed too, as on a real board."""
        if any(self.robot.command) and self.clock() - self._last_spd_s > self.watchdog_s:
            self.robot.set_wheel_speeds(0.0, 0.0)
            self.flags |= FLAG_WATCHDOG | FLAG_STOPPED
            self._record_stop("watchdog")


def _to_int32(value: int) -> int:
    return (value + (1 << 31)) % _INT32 - (1 << 31)


# -- a whole rig ---------------------------------------------------------------------------------


@dataclass
class EmulatedRig:
    """A simulated robot in one episode of a world, with its emulated lidar and motor board on
    pseudo-terminals, sharing one clock. Start with :meth:`start`; :meth:`close` frees it all."""

    clock: EmulatorClock
    robot: SimulatedRobot
    lidar: RPLidarA2Emulator
    board: MotorBoardEmulator
    world: World

    @staticmethod
    def build(world: World, *, scale: float = 1.0, robot_params: RobotParams | None = None,
              lidar_params: LidarParams | None = None, rng: np.random.Generator | None = None,
              episode: int = 0, **board_kwargs) -> EmulatedRig:
        """A rig over episode ``episode`` of ``world`` (its start pose), not yet started.

        ``scale``: simulated seconds per real second; ``rng``: lidar noise and dropouts (None:
        exact ranges); ``board_kwargs`` go to :class:`MotorBoardEmulator`.
        """
        lidar_params = lidar_params or LidarParams()
        clock = EmulatorClock(scale)
        robot = SimulatedRobot(robot_params or RobotParams(),
                               tuple(float(v) for v in world.start_pose[episode]), clock)
        source = world_scan_source(world, robot, lidar_params, rng, episode)
        lidar = RPLidarA2Emulator(source, clock, scan_rate_hz=lidar_params.scan_rate_hz)
        board = MotorBoardEmulator(robot, clock, **board_kwargs)
        return EmulatedRig(clock, robot, lidar, board, world)

    def start(self) -> EmulatedRig:
        self.lidar.start()
        self.board.start()
        return self

    def close(self) -> None:
        """Stop both device threads and free the ptys (idempotent)."""
        self.lidar.close()
        self.board.close()

    def __enter__(self) -> EmulatedRig:
        return self.start()

    def __exit__(self, *exc: object) -> None:
        self.close()
