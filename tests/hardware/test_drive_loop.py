"""The drive loop on emulated hardware with a test-double controller: arrival, the log, and every
way the motors must be stopped (silent lidar, closed ports, a controller exception, Ctrl-C)."""

from __future__ import annotations

import dataclasses
import math
import os
import signal
import sys
import threading
import time
import types
from contextlib import contextmanager, nullcontext

import numpy as np
import pytest
from hardware_rig import GoToGoal, Rig

from fuzzynav.cli import main
from fuzzynav.hardware.drive import (
    DriveConfig,
    DriveFault,
    DriveLog,
    WatchdogTimeout,
    drive,
    read_drive_log,
)
from fuzzynav.hardware.lidar import LidarError, RPLidarA2
from fuzzynav.hardware.motors import MotorBoard, MotorLinkError

WATCHDOG_S = 0.5
STOP_MARGIN_S = 0.5  # allowance for a loaded machine on top of the watchdog [s]


@contextmanager
def devices(rig: Rig):
    lidar = RPLidarA2(rig.lidar.port, clock=rig.clock)
    motors = MotorBoard.open(rig.board.port, timeout_s=0.5)
    try:
        yield lidar, motors
    finally:
        lidar.close()
        motors.close()


@contextmanager
def after(delay_s: float, action):
    """Run ``action`` in a timer thread ``delay_s`` after entering; record when it ran."""
    fired: list[float] = []

    def fire() -> None:
        fired.append(time.monotonic())
        action()

    timer = threading.Timer(delay_s, fire)
    timer.start()
    try:
        yield fired
    finally:
        timer.cancel()
        timer.join()


def _drive(rig: Rig, controller, log_path=None, goal=(2.0, 0.0), **config):
    log = DriveLog(log_path) if log_path else None
    try:
        with devices(rig) as (lidar, motors):
            return drive(controller, lidar, motors, [goal], config=DriveConfig(**config),
                         log=log, clock=rig.clock)
    finally:
        if log:
            log.close()


def _moving_then_stopped(rig: Rig, fault_real_s: float, limit_s: float,
                         reason: str | None = None) -> float:
    """Seconds from the fault to the first stop of the wheels (by ``reason``, if given);
    checks they were moving before."""
    assert any(c[0] == "SPD" and c[1:] != ["0", "0"] for c in rig.board.commands)
    stop = next((s for s in rig.board.stops if s.real_s >= fault_real_s
                 and reason in (None, s.reason)), None)
    assert stop is not None, "the motors were never stopped"
    assert rig.robot.command == (0.0, 0.0)
    elapsed = stop.real_s - fault_real_s
    assert elapsed < limit_s, f"stopped {elapsed:.3f} s after the fault"
    return elapsed


def test_drive_reaches_a_goal_and_logs_every_step(rig: Rig, tmp_path) -> None:
    log_path = tmp_path / "drive.jsonl"
    controller = GoToGoal(robot=rig.robot.params, speed_mps=0.3)
    result = _drive(rig, controller, log_path, goal=(1.0, 0.5))
    assert result.reason == "arrived"
    x, y, _ = rig.robot.pose()
    assert np.hypot(x - 1.0, y - 0.5) < 0.25
    assert rig.robot.command == (0.0, 0.0)
    assert rig.board.commands[-1] == ["STOP"]
    ticks = [c["ticks"] for c in controller.calls]
    assert ticks[0] == (0, 0) or max(abs(v) for v in ticks[0]) < 50  # counted from the start

    records = read_drive_log(log_path)
    steps = [r for r in records if r["event"] == "step"]
    assert records[0]["event"] == "start" and records[0]["waypoints"] == [[1.0, 0.5]]
    assert records[0]["robot"]["track_width_m"] == rig.robot.params.track_width_m
    assert records[-1]["event"] == "stop" and records[-1]["reason"] == "arrived"
    assert len(steps) == result.steps == len(controller.calls)
    assert steps[-1]["mode"] == "ARRIVED"
    first = steps[0]
    assert first["scan"]["n"] == 90 and first["scan"]["valid"] == 90
    assert 2.9 < first["scan"]["min_range_m"] < 3.1  # the room's walls are 3 m away
    assert set(first) >= {"t", "pose", "ticks", "mode", "v_left", "v_right", "v", "omega"}
    assert np.all(np.diff([s["t"] for s in steps]) > 0)


def test_plot_log_writes_a_png(rig: Rig, tmp_path) -> None:
    log_path = tmp_path / "drive.jsonl"
    _drive(rig, GoToGoal(robot=rig.robot.params, speed_mps=0.4), log_path, goal=(0.6, -0.3))
    png = tmp_path / "plots" / "drive.png"
    assert main(["plot-log", str(log_path), "--out", str(png)]) == 0
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_silent_lidar_trips_the_watchdog(rig: Rig, tmp_path) -> None:
    log_path = tmp_path / "drive.jsonl"
    # The board's own watchdog would stop the wheels first; here the host's is under test.
    with after(0.6, rig.lidar.silence) as fired, pytest.raises(WatchdogTimeout):
        _drive(rig, GoToGoal(robot=rig.robot.params), log_path, goal=(2.5, 0.0),
               watchdog_s=WATCHDOG_S, board_watchdog_s=5.0)
    elapsed = _moving_then_stopped(rig, fired[0], WATCHDOG_S + STOP_MARGIN_S, reason="STOP")
    assert elapsed > WATCHDOG_S - 0.2  # not before the watchdog time (one revolution earlier)
    assert read_drive_log(log_path)[-1]["reason"] == "watchdog"


def test_board_watchdog_backs_up_a_silent_lidar(rig: Rig) -> None:
    with after(0.6, rig.lidar.silence) as fired, pytest.raises(WatchdogTimeout):
        _drive(rig, GoToGoal(robot=rig.robot.params), goal=(2.5, 0.0), board_watchdog_s=0.3)
    limit = rig.clock.real_seconds(0.3) + STOP_MARGIN_S
    _moving_then_stopped(rig, fired[0], limit, reason="watchdog")


def test_closed_lidar_port_stops_the_motors(rig: Rig, tmp_path) -> None:
    log_path = tmp_path / "drive.jsonl"
    with after(0.6, rig.lidar.close_port) as fired, pytest.raises(LidarError):
        _drive(rig, GoToGoal(robot=rig.robot.params), log_path, goal=(2.5, 0.0),
               board_watchdog_s=5.0)
    _moving_then_stopped(rig, fired[0], STOP_MARGIN_S, reason="STOP")
    assert read_drive_log(log_path)[-1]["reason"] == "lidar_error"


def test_controller_exception_stops_the_motors(rig: Rig, tmp_path) -> None:
    log_path = tmp_path / "drive.jsonl"
    controller = GoToGoal(robot=rig.robot.params, fail_at_step=8)
    t0 = time.monotonic()
    with pytest.raises(RuntimeError, match="controller failure"):
        _drive(rig, controller, log_path, goal=(2.5, 0.0), board_watchdog_s=5.0)
    _moving_then_stopped(rig, t0, 10.0, reason="STOP")
    assert rig.board.commands[-1] == ["STOP"]
    stop = read_drive_log(log_path)[-1]
    assert stop["reason"] == "exception" and "controller failure" in stop["error"]


@contextmanager
def sigint_ignored():
    """SIGINT ignored, as in a process started in the background (``cmd &``, nohup): Python
    then installs no KeyboardInterrupt handler. The drive must install its own."""
    previous = signal.signal(signal.SIGINT, signal.SIG_IGN)
    try:
        yield
    finally:
        signal.signal(signal.SIGINT, previous)


@pytest.mark.parametrize("started_with", ["python_default", "sigint_ignored"])
def test_keyboard_interrupt_stops_the_motors(rig: Rig, tmp_path, started_with) -> None:
    assert threading.current_thread() is threading.main_thread()
    log_path = tmp_path / "drive.jsonl"
    previous = signal.signal(signal.SIGINT, signal.default_int_handler)  # whatever pytest's was
    try:
        with sigint_ignored() if started_with == "sigint_ignored" else nullcontext():
            with after(0.6, lambda: os.kill(os.getpid(), signal.SIGINT)) as fired, \
                    pytest.raises(KeyboardInterrupt):
                _drive(rig, GoToGoal(robot=rig.robot.params), log_path, goal=(2.5, 0.0),
                       board_watchdog_s=5.0)
            after_drive = signal.getsignal(signal.SIGINT)
    finally:
        signal.signal(signal.SIGINT, previous)
    _moving_then_stopped(rig, fired[0], STOP_MARGIN_S, reason="STOP")
    assert read_drive_log(log_path)[-1]["reason"] == "interrupted"
    if started_with == "sigint_ignored":  # the drive's handler is gone with the drive
        assert after_drive is signal.SIG_IGN


class Blinding(GoToGoal):
    """The go-to-goal double whose command carries the runtime's ``fault`` for steps in
    ``[fault_from, fault_to)``."""

    fault_from: int = 5
    fault_to: int = 10**9

    def step(self, *args, **kwargs):
        cmd = super().step(*args, **kwargs)
        faulty = self.fault_from <= self.steps - 1 < self.fault_to
        return dataclasses.replace(cmd, fault="scan: 0 of 90 beams valid" if faulty else None,
                                   mode="STOP" if faulty else cmd.mode)


def test_a_passing_fault_stops_the_wheels_and_is_logged(rig: Rig, tmp_path) -> None:
    log_path = tmp_path / "drive.jsonl"
    controller = Blinding(robot=rig.robot.params, speed_mps=0.3)
    controller.fault_from, controller.fault_to = 6, 9
    lines: list[str] = []
    with devices(rig) as (lidar, motors), DriveLog(log_path) as log:
        result = drive(controller, lidar, motors, [(1.0, 0.0)], log=log, clock=rig.clock,
                       notify=lines.append)
    assert result.reason == "arrived"
    steps = [r for r in read_drive_log(log_path) if r["event"] == "step"]
    faulty = [s for s in steps if s["fault"]]
    assert [s["step"] for s in faulty] == [6, 7, 8]
    assert all(s["applied"] == [0.0, 0.0] and s["v_left"] == 0.0 for s in faulty)
    assert steps[5]["applied"] != [0.0, 0.0] and steps[9]["fault"] is None
    assert lines == ["fault, the robot is stopped: scan: 0 of 90 beams valid",
                     "fault cleared, driving again"]


def test_a_lasting_fault_ends_the_drive(rig: Rig, tmp_path) -> None:
    log_path = tmp_path / "drive.jsonl"
    with pytest.raises(DriveFault, match="scan: 0 of 90"):
        _drive(rig, Blinding(robot=rig.robot.params, speed_mps=0.3), log_path, goal=(2.5, 0.0),
               fault_timeout_s=1.0)
    records = read_drive_log(log_path)
    assert records[-1]["reason"] == "fault"
    faulty = [r for r in records if r["event"] == "step" and r["fault"]]
    assert faulty[-1]["t"] - faulty[0]["t"] >= 1.0
    assert rig.robot.command == (0.0, 0.0)


@pytest.mark.parametrize("value", ["0", "nan", "-1", "inf", "x"])
@pytest.mark.parametrize("option", ["--watchdog", "--board-watchdog", "--max-time",
                                    "--time-scale"])
def test_cli_drive_refuses_bad_durations(option, value, capsys) -> None:
    with pytest.raises(SystemExit) as exit_:
        main(["drive", "c.json", "--lidar", "/dev/null", "--motors", "/dev/null",
              "--goal", "1,1", option, value])
    assert exit_.value.code == 2
    err = capsys.readouterr().err
    assert "Traceback" not in err
    assert err.splitlines()[-1].startswith(f"fuzzynav drive: error: argument {option}")


@pytest.mark.parametrize(("option", "value"), [("--lidar-yaw", "nan"), ("--lidar-yaw", "inf"),
                                               ("--start", "0,nan,0"), ("--goal", "inf,0")])
def test_cli_drive_refuses_non_finite_geometry(option, value, capsys) -> None:
    args = ["drive", "c.json", "--lidar", "/dev/null", "--motors", "/dev/null", "--goal", "1,1"]
    with pytest.raises(SystemExit) as exit_:
        main([*args, option, value])
    assert exit_.value.code == 2 and option in capsys.readouterr().err


@pytest.mark.parametrize("field", ["watchdog_s", "board_watchdog_s", "max_time_s",
                                   "fault_timeout_s", "startup_timeout_s"])
@pytest.mark.parametrize("value", [0.0, -1.0, math.nan, math.inf])
def test_drive_config_refuses_durations_that_are_not_finite_and_positive(field, value) -> None:
    with pytest.raises(ValueError, match=f"drive.{field}"):
        DriveConfig(**{field: value})


def test_motor_link_failure_is_reported(rig: Rig, tmp_path) -> None:
    log_path = tmp_path / "drive.jsonl"
    with after(0.6, rig.board.close_port), pytest.raises(MotorLinkError):
        _drive(rig, GoToGoal(robot=rig.robot.params), log_path, goal=(2.5, 0.0))
    stop = read_drive_log(log_path)[-1]
    assert stop["reason"] == "motor_error" and stop["stop_error"]


def test_silent_lidar_at_open_is_refused(rig: Rig) -> None:
    rig.lidar.silence()
    with pytest.raises(LidarError):  # the client cannot even read the device's health
        _drive(rig, GoToGoal(robot=rig.robot.params))
    assert rig.robot.command == (0.0, 0.0)


def test_time_limit(rig: Rig) -> None:
    result = _drive(rig, GoToGoal(robot=rig.robot.params, speed_mps=0.05), goal=(2.5, 0.0),
                    max_time_s=0.5)
    assert result.reason == "time_limit" and 0.5 <= result.duration_s < 1.5
    assert rig.robot.command == (0.0, 0.0)


@pytest.fixture
def double_runtime(monkeypatch, rig: Rig):
    """``fuzzynav.runtime`` replaced by a module whose Controller.load gives the test double."""
    loaded: list[GoToGoal] = []

    class Controller:
        @staticmethod
        def load(path):
            controller = GoToGoal(robot=rig.robot.params, speed_mps=0.3)
            loaded.append(controller)
            return controller

    monkeypatch.setitem(sys.modules, "fuzzynav.runtime",
                        types.SimpleNamespace(Controller=Controller))
    return loaded


def test_cli_drive_wires_ports_route_and_log(rig: Rig, double_runtime, tmp_path) -> None:
    log_path = tmp_path / "cli.jsonl"
    code = main(["drive", str(tmp_path / "controller.json"), "--lidar", rig.lidar.port,
                 "--motors", rig.board.port, "--waypoint", "0.8,0.4", "--goal", "1.2,0.0",
                 "--log", str(log_path), "--time-scale", str(rig.clock.scale)])
    assert code == 0
    records = read_drive_log(log_path)
    assert records[0]["waypoints"] == [[0.8, 0.4], [1.2, 0.0]]
    assert records[0]["lidar_port"] == rig.lidar.port
    assert records[-1]["reason"] == "arrived"
    assert rig.robot.command == (0.0, 0.0)


def test_cli_drive_exit_code_on_watchdog(rig: Rig, double_runtime, tmp_path, capsys) -> None:
    with after(0.6, rig.lidar.silence):
        code = main(["drive", "c.json", "--lidar", rig.lidar.port, "--motors", rig.board.port,
                     "--goal", "2.5,0", "--time-scale", str(rig.clock.scale)])
    assert code == 1
    assert "no lidar scan" in capsys.readouterr().err
    assert rig.robot.command == (0.0, 0.0)


def test_cli_drive_refuses_a_bad_controller_file(tmp_path, capsys) -> None:
    bad = tmp_path / "bad.json"
    bad.write_text("{}")
    code = main(["drive", str(bad), "--lidar", "/dev/null", "--motors", "/dev/null",
                 "--goal", "1,1"])
    assert code == 2
    assert "cannot load" in capsys.readouterr().err


def test_slow_first_step_is_paid_before_driving(rig: Rig) -> None:
    """A runtime whose first step compiles for a while neither trips the watchdog nor drives
    blind: the warm-up takes it with the wheels stopped."""

    class SlowStart(GoToGoal):
        first = True

        def step(self, *args, **kwargs):
            if SlowStart.first:
                SlowStart.first = False
                time.sleep(1.0)
            return super().step(*args, **kwargs)

    result = _drive(rig, SlowStart(robot=rig.robot.params, speed_mps=0.3), goal=(0.8, 0.0))
    assert result.reason == "arrived"
