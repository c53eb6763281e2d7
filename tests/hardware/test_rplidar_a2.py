"""The RPLIDAR A2 emulator against the real ``rplidar`` client, and the driver on top of it."""

from __future__ import annotations

import threading
import time

import numpy as np
import pytest

from fuzzynav.hardware.emulators import EmulatorClock, RPLidarA2Emulator, pack_scan
from fuzzynav.hardware.lidar import LidarError, RPLidarA2, _a2_client_class, measurements_to_scan

rplidar = pytest.importorskip("rplidar")

ANGLE_Q_RAD = np.radians(1.0 / 64.0)  # the protocol's angle step (q6 degrees) [rad]
RANGE_Q_M = 0.00025  # the protocol's distance step (q2 millimetres) [m]


def _source(n: int = 60, drift_mps: float = 0.1):
    angles = np.linspace(0.0, 2 * np.pi, n, endpoint=False) + 0.013  # (R,) CCW [rad]

    def source(t: float):
        ranges = 1.0 + 0.5 * np.cos(angles) + drift_mps * t  # (R,) [m]
        ranges[::7] = np.inf  # no return
        ranges[3] = np.nan  # invalid
        return angles, ranges

    return angles, source


def _client(port: str):
    """The package's own client (with the A1's DTR line optional, see the driver)."""
    return _a2_client_class(rplidar)(port, timeout=1.0)


def test_info_and_health_through_the_real_client() -> None:
    with RPLidarA2Emulator(_source()[1], health=(1, 0x1234)) as emu:
        client = _client(emu.port)
        try:
            info = client.get_info()
            assert info["model"] == 0x28
            assert info["firmware"] == (1, 29)
            assert info["hardware"] == 5
            assert info["serialnumber"] == emu.serial_number.hex().upper()
            status, code = client.get_health()
            assert status == "Warning"
            # The device sends the code little-endian; rplidar 0.9.2 reads it big-endian.
            assert code in (0x1234, 0x3412)
        finally:
            client.disconnect()
        assert emu.motor_pwm == rplidar.DEFAULT_MOTOR_PWM
        assert rplidar.SET_PWM_BYTE[0] in emu.requests


def test_scan_matches_the_source_within_quantisation() -> None:
    angles, source = _source(drift_mps=0.0)
    clock = EmulatorClock(4.0)
    with RPLidarA2Emulator(source, clock) as emu:
        client = _client(emu.port)
        try:
            measurements = []
            started = False
            for new_scan, quality, angle_deg, dist_mm in client.iter_measurments():
                if new_scan and started:
                    break
                started = started or new_scan
                if started:
                    measurements.append((quality, angle_deg, dist_mm))
            client.stop()
        finally:
            client.disconnect()
        assert emu.scanning is False
    assert len(measurements) == len(angles)
    scan = measurements_to_scan(measurements, t=0.0)
    expect_angles = np.pi - np.mod(np.pi - angles, 2 * np.pi)
    order = np.argsort(expect_angles)
    np.testing.assert_allclose(scan.angles, expect_angles[order], atol=ANGLE_Q_RAD)
    _, ranges = source(0.0)
    ranges = ranges[order]
    invalid = ~np.isfinite(ranges)
    assert np.array_equal(np.isinf(scan.ranges), invalid)
    np.testing.assert_allclose(scan.ranges[~invalid], ranges[~invalid],
                               atol=RANGE_Q_M / 2 + 1e-9)


def test_pack_scan_flags_and_order() -> None:
    packets = np.frombuffer(pack_scan(np.array([0.5, -0.5, 0.0]), np.array([1.0, np.inf, 2.0])),
                            dtype=np.uint8).reshape(-1, 5)
    assert packets[0, 0] & 0b11 == 0b01 and all(p & 0b11 == 0b10 for p in packets[1:, 0])
    assert all(packets[:, 1] & 1)
    angle_deg = ((packets[:, 1] >> 1) + (packets[:, 2].astype(int) << 7)) / 64.0
    # clockwise degrees, in rotation order: 0 (ahead), 28.6 (right), 331.4 (left)
    np.testing.assert_allclose(angle_deg, [0.0, 28.65, 331.35], atol=0.02)
    distance_mm = (packets[:, 3] + (packets[:, 4].astype(int) << 8)) / 4.0
    assert list(distance_mm) == [2000.0, 0.0, 1000.0]
    assert packets[1, 0] >> 2 == 0  # no return: quality 0


def test_driver_yields_ccw_scans_with_inf_for_invalid() -> None:
    angles, source = _source()
    clock = EmulatorClock(4.0)
    with RPLidarA2Emulator(source, clock) as emu, \
            RPLidarA2(emu.port, clock=clock, mount_yaw_rad=0.0) as lidar:
        assert lidar.health == ("Good", 0)
        scans = []
        for scan in lidar.scans():
            scans.append(scan)
            if len(scans) == 3:
                break
    for scan in scans:
        assert scan.angles.shape == scan.ranges.shape == (len(angles),)
        assert np.all(np.diff(scan.angles) > 0)
        assert np.all((scan.angles > -np.pi) & (scan.angles <= np.pi))
        assert np.isinf(scan.ranges).sum() == len(range(0, len(angles), 7)) + 1
    times = np.array([s.t for s in scans])
    assert np.all(np.diff(times) > 0.05)  # about one revolution (0.1 s) apart, on the sim clock
    # Each revolution is the source at its own start: ranges grow 0.1 m per simulated second.
    valid = np.isfinite(scans[0].ranges)
    growth = np.median(scans[2].ranges[valid] - scans[0].ranges[valid])
    np.testing.assert_allclose(growth, 0.1 * (times[2] - times[0]), atol=0.1 * 0.1)


def test_mount_yaw_rotates_the_scan() -> None:
    raw = [(10, 90.0, 1000.0), (10, 270.0, 0.0)]
    scan = measurements_to_scan(raw, 1.0, mount_yaw_rad=np.pi / 2)
    np.testing.assert_allclose(scan.angles, [0.0, np.pi], atol=1e-12)
    assert scan.ranges[0] == 1.0 and np.isinf(scan.ranges[1])


def _first_scan_then(emu: RPLidarA2Emulator, lidar: RPLidarA2, fault) -> float:
    """Read one scan, inject ``fault``, and return how long until the driver raised."""
    it = lidar.scans()
    next(it)
    fault(emu)
    t0 = time.monotonic()
    with pytest.raises(LidarError):
        for _ in it:
            pass
    return time.monotonic() - t0


def test_closed_port_raises_lidar_error() -> None:
    with RPLidarA2Emulator(_source()[1], EmulatorClock(4.0)) as emu:
        lidar = RPLidarA2(emu.port)
        try:
            assert _first_scan_then(emu, lidar, RPLidarA2Emulator.close_port) < 1.0
        finally:
            lidar.close()


def test_silent_lidar_raises_after_the_client_timeout() -> None:
    with RPLidarA2Emulator(_source()[1], EmulatorClock(4.0)) as emu:
        lidar = RPLidarA2(emu.port, timeout_s=0.3)
        try:
            assert _first_scan_then(emu, lidar, RPLidarA2Emulator.silence) < 2.0
        finally:
            lidar.close()


def test_interrupt_ends_a_blocked_reader() -> None:
    with RPLidarA2Emulator(_source()[1], EmulatorClock(4.0)) as emu:
        lidar = RPLidarA2(emu.port, timeout_s=5.0)
        it = lidar.scans()
        next(it)
        emu.silence()
        done = threading.Event()
        worker = threading.Thread(target=lambda: (list(it), done.set()))
        worker.start()
        time.sleep(0.05)
        lidar.interrupt()
        worker.join(2.0)
        assert done.is_set()
        lidar.close()


def test_open_a_device_left_scanning() -> None:
    with RPLidarA2Emulator(_source()[1], EmulatorClock(4.0)) as emu:
        first = RPLidarA2(emu.port)
        next(first.scans())
        first._client.disconnect()  # the host dies without stopping the scan
        assert emu.scanning
        second = RPLidarA2(emu.port)
        try:
            assert second.info["model"] == 0x28
            assert next(second.scans()).ranges.size > 0
        finally:
            second.close()


def test_unhealthy_lidar_is_refused() -> None:
    with RPLidarA2Emulator(_source()[1], health=(2, 7)) as emu:
        with pytest.raises(LidarError, match="error"):
            RPLidarA2(emu.port)


def test_missing_port() -> None:
    with pytest.raises(LidarError):
        RPLidarA2("/dev/no-such-lidar")


def test_missing_rplidar_package_is_a_clear_error(monkeypatch) -> None:
    monkeypatch.setitem(__import__("sys").modules, "rplidar", None)
    with pytest.raises(ImportError, match=r"fuzzynav\[hardware\]"):
        RPLidarA2("/dev/ttyUSB0")


def test_hardware_package_imports_no_driver_or_plotting() -> None:
    import subprocess
    import sys

    code = ("import sys, fuzzynav.hardware\n"
            "print(','.join(m for m in ('serial', 'rplidar', 'matplotlib', 'fuzzynav.sim')"
            " if m in sys.modules))\n")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == ""


def test_partial_first_revolution_is_dropped() -> None:
    """Scanning starts wherever the rotor is; the driver yields only whole revolutions."""
    angles, source = _source()
    for _ in range(3):
        with RPLidarA2Emulator(source, EmulatorClock(4.0)) as emu, RPLidarA2(emu.port) as lidar:
            scans = [s for _, s in zip(range(2), lidar.scans(), strict=False)]
        assert [s.ranges.size for s in scans] == [len(angles)] * 2


def test_measurements_the_client_drops_are_counted(caplog) -> None:
    """A host that stops reading for a while: the client empties its buffer (a warning line
    each time, formerly); the driver counts the dropped measurements instead."""
    angles, source = _source(n=400)
    with RPLidarA2Emulator(source, EmulatorClock(1.0)) as emu:
        lidar = RPLidarA2(emu.port)
        try:
            scans = lidar.scans()
            next(scans)
            assert lidar.dropped_measurements == 0
            time.sleep(0.5)  # 2000 measurements arrive meanwhile, beyond the client's 500
            next(scans)
            dropped = lidar.dropped_measurements
        finally:
            lidar.close()
    assert dropped >= 500
    assert not [r for r in caplog.records if r.levelname == "WARNING"]
