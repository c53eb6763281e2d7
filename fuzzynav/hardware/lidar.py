"""An RPLIDAR A2 read through the ``rplidar`` package, as scans in the controller's frame.

The device reports each measurement as (quality, angle in degrees *clockwise*, distance in mm,
0 = no return) and marks the first one of every revolution. :class:`RPLidarA2` groups one
revolution into a :class:`Scan` of angles in radians *counter-clockwise* in the body frame (after
the mounting yaw), ranges in metres with every invalid return as +inf, stamped with the time the
revolution completed. ``rplidar`` is the optional ``fuzzynav[hardware]`` extra, imported on open.
"""

from __future__ import annotations

import errno
import time
from collections.abc import Callable, Iterator
from typing import Any, NamedTuple

import numpy as np

__all__ = ["LidarError", "RPLidarA2", "Scan", "measurements_to_scan"]


class LidarError(Exception):
    """The lidar could not be opened, reported a failure, or its link broke."""


class Scan(NamedTuple):
    """One revolution. Unpacks as ``angles, ranges, t = scan``."""

    angles: np.ndarray  # (R,) [rad], CCW in the body frame, ascending in (-pi, pi]
    ranges: np.ndarray  # (R,) [m], +inf where the device reported no valid return
    t: float  # when the revolution completed, on the reader's clock [s]


def measurements_to_scan(measurements: list[tuple[int, float, float]], t: float,
                         mount_yaw_rad: float = 0.0) -> Scan:
    """(quality, angle [deg, CW], distance [mm]) tuples of one revolution -> a :class:`Scan`.

    ``mount_yaw_rad`` is the direction of the device's 0 degrees in the body frame (CCW from
    the robot's forward axis).
    """
    raw = np.asarray(measurements, dtype=float).reshape(-1, 3)  # (R, 3)
    angles = mount_yaw_rad - np.radians(raw[:, 1])  # clockwise degrees -> CCW radians
    angles = np.pi - np.mod(np.pi - angles, 2.0 * np.pi)  # wrap to (-pi, pi]
    ranges = np.where((raw[:, 0] > 0) & (raw[:, 2] > 0), raw[:, 2] / 1000.0, np.inf)
    order = np.argsort(angles, kind="stable")
    return Scan(angles[order], ranges[order], float(t))


def _import_rplidar() -> Any:
    try:
        import rplidar
    except ImportError as err:
        raise ImportError("reading an RPLIDAR needs the 'rplidar' package: "
                          "pip install 'fuzzynav[hardware]'") from err
    return rplidar


def _a2_client_class(rplidar: Any) -> type:
    """``rplidar.RPLidar`` with the A1's DTR motor line made optional.

    The client drives the motor both ways, PWM (the A2) and the DTR line (the A1). Ports without
    modem-control lines, such as pseudo-terminals and some USB-UART bridges, refuse the DTR
    ioctl (ENOTTY / EINVAL); for an A2, whose motor follows the PWM command, that is harmless.
    Everything else is the package's own code.
    """

    class _RPLidarA2Client(rplidar.RPLidar):
        def _set_dtr(self, level: bool) -> None:
            try:
                self._serial_port.setDTR(level)
            except OSError as err:
                if err.errno not in (errno.ENOTTY, errno.EINVAL):
                    raise

        def start_motor(self) -> None:
            self._set_dtr(False)
            self.set_pwm(rplidar.DEFAULT_MOTOR_PWM)
            self.motor_running = True

        def stop_motor(self) -> None:
            self.set_pwm(0)
            time.sleep(0.001)
            self._set_dtr(True)
            self.motor_running = False

    return _RPLidarA2Client


class _DropCounter:
    """The client's logger, counting the measurements it throws away.

    When the host falls behind, ``rplidar`` empties its input buffer and says so only in a log
    warning ("Too many measurments in the input buffer: N/500. Clearing buffer..."). Those
    revolutions are incomplete, and a host that lags that far does not drive as it was tuned:
    the count is kept (:attr:`RPLidarA2.dropped_measurements`, in every drive log step) instead
    of a warning line per clear.
    """

    def __init__(self, logger: Any) -> None:
        self._logger = logger
        self.dropped = 0

    def warning(self, msg: str, *args: Any, **kwargs: Any) -> None:
        if msg.startswith("Too many measurments") and args:
            self.dropped += int(args[0])
            self._logger.debug(msg, *args, **kwargs)
            return
        self._logger.warning(msg, *args, **kwargs)

    def __getattr__(self, name: str) -> Any:
        return getattr(self._logger, name)


class RPLidarA2:
    """An RPLIDAR A2 on a serial port, yielding one :class:`Scan` per revolution.

    Opening checks the device's health (an ``Error`` status raises :class:`LidarError`); a
    device still streaming from an earlier session is stopped and its output drained first.
    """

    def __init__(self, port: str, *, baudrate: int = 115200, timeout_s: float = 1.0,
                 mount_yaw_rad: float = 0.0, min_points: int = 5,
                 clock: Callable[[], float] = time.monotonic) -> None:
        rplidar = _import_rplidar()
        self._errors: tuple[type[BaseException], ...] = (rplidar.RPLidarException, OSError,
                                                         _serial_exception())
        self.port = port
        self.mount_yaw_rad = mount_yaw_rad  # [rad]
        self.min_points = min_points  # shorter revolutions (start-up) are dropped
        self.clock = clock
        self._closing = False
        try:
            self._client = _a2_client_class(rplidar)(port, baudrate=baudrate, timeout=timeout_s)
        except self._errors as err:
            raise LidarError(f"cannot open the lidar on {port}: {err}") from err
        self._drops = _DropCounter(self._client.logger)
        self._client.logger = self._drops
        try:
            self._client.stop()  # a device left scanning would garble the next reply
            time.sleep(0.02)
            self._client.clear_input()
            self.info: dict[str, Any] = self._client.get_info()
            self.health: tuple[str, int] = self._client.get_health()
        except self._errors as err:
            self._client.disconnect()
            raise LidarError(f"the lidar on {port} does not answer: {err}") from err
        if self.health[0] == "Error":
            self._client.disconnect()
            raise LidarError(f"the lidar on {port} reports an error, code {self.health[1]}")

    @property
    def dropped_measurements(self) -> int:
        """Measurements the client discarded because the host fell behind, since opening."""
        return self._drops.dropped

    def __enter__(self) -> RPLidarA2:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def scans(self) -> Iterator[Scan]:
        """Start the motor and scanning; yield each complete revolution until closed.

        Raises:
            LidarError: the link broke or the device stopped answering (the client's read
                timeout), unless :meth:`close` was called.
        """
        batch: list[tuple[int, float, float]] = []
        started = False  # measurements before the first start flag are a partial revolution
        try:
            for new_scan, quality, angle, distance in self._client.iter_measurments():
                if new_scan:
                    if started and len(batch) >= self.min_points:
                        yield measurements_to_scan(batch, self.clock(), self.mount_yaw_rad)
                    batch, started = [], True
                if started:
                    batch.append((quality, angle, distance))
        except self._errors as err:
            if self._closing:
                return
            raise LidarError(f"lidar link on {self.port} failed: {err}") from err

    def interrupt(self) -> None:
        """Wake a thread blocked in :meth:`scans` (it returns); call from another thread."""
        self._closing = True
        port = getattr(self._client, "_serial_port", None)
        if port is not None and port.is_open:
            try:
                port.cancel_read()
            except (OSError, ValueError):
                pass

    def close(self) -> None:
        """Stop scanning and the motor, and close the port; safe on a dead link."""
        self._closing = True
        try:
            self._client.stop()
            self._client.stop_motor()
        except Exception:  # noqa: BLE001 - the port may already be gone
            pass
        try:
            self._client.disconnect()
        except Exception:  # noqa: BLE001
            pass


def _serial_exception() -> type[BaseException]:
    try:
        import serial
    except ImportError:  # pragma: no cover
        return OSError
    return serial.SerialException

