"""Hardware in the loop with the real runtime: ``fuzzynav drive`` with the paper baseline drives
the emulated robot through the paper's scenario (c), and stops it on SIGINT and SIGTERM."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import numpy as np
import pytest
from hardware_rig import close_rig, make_rig, room_world

from fuzzynav.cli import main
from fuzzynav.controller_file import ControllerFile, save_controller
from fuzzynav.controllers import paper_baseline
from fuzzynav.hardware.drive import read_drive_log
from fuzzynav.params import ControllerLimits
from fuzzynav.robot import LidarParams
from fuzzynav.runtime import Controller
from fuzzynav.sim.obstacles import obstacle_state
from fuzzynav.sim.policies import navigator_policy
from fuzzynav.sim.rollout import RolloutConfig, rollout
from fuzzynav.sim.scenarios import get_scenario

TIME_SCALE = 3.0  # simulated seconds per real second
BOARD_WATCHDOG_S = 1.0  # simulated seconds; a loaded machine may stall the loop for a moment
# Emulated hardware vs batch simulator, closest approach [m]; runs differ by ~0.05-0.1 m with
# the timing of the asynchronous loop.
CLEARANCE_TOL_M = 0.2


@pytest.fixture(scope="module")
def baseline_json(tmp_path_factory) -> Path:
    path = tmp_path_factory.mktemp("controller") / "paper_baseline.json"
    save_controller(path, ControllerFile.from_params(paper_baseline(), ControllerLimits()))
    return path


def _clearance(trajectory: np.ndarray, world, robot_radius_m: float) -> float:
    """Smallest gap between the robot's disc and any obstacle disc along ``trajectory`` [m]."""
    gaps = []
    for t, x, y, _ in trajectory[::5]:
        obs = obstacle_state(world.obstacles, float(t))
        centre, radius = obs.centre_xy[0][obs.active[0]], obs.radius_m[0][obs.active[0]]
        if len(centre):
            gaps.append(np.min(np.hypot(*(centre - [x, y]).T) - radius - robot_radius_m))
    return float(min(gaps))


def test_drive_brings_the_robot_to_the_goal_in_paper_c(baseline_json, tmp_path) -> None:
    world = get_scenario("paper_c")(1)
    # Noiseless ranges, as in the simulator run it is compared with.
    rig = make_rig(world, scale=TIME_SCALE, lidar_params=LidarParams(), rng=None)
    log_path = tmp_path / "paper_c.jsonl"
    (wx, wy), (gx, gy) = world.waypoints[0]
    try:
        code = main(["drive", str(baseline_json), "--lidar", rig.lidar.port,
                     "--motors", rig.board.port, "--waypoint", f"{wx},{wy}",
                     "--goal", f"{gx},{gy}", "--log", str(log_path),
                     "--time-scale", str(TIME_SCALE), "--board-watchdog", str(BOARD_WATCHDOG_S),
                     "--max-time", "120"])
        trajectory = rig.robot.trajectory()
        command = rig.robot.command
        board_watchdog_stops = [s for s in rig.board.stops if s.reason == "watchdog"]
    finally:
        close_rig(rig)
    records = read_drive_log(log_path)
    assert code == 0, records[-1]
    assert records[-1]["reason"] == "arrived"
    assert command == (0.0, 0.0)

    ctrl = Controller.load(baseline_json)
    x, y = trajectory[-1, 1:3]
    # The true robot, not its dead-reckoned estimate, is at the goal and went past the target.
    assert np.hypot(x - gx, y - gy) < ctrl.file.navigation.goal_tolerance_m + 0.15
    near_target = np.min(np.hypot(trajectory[:, 1] - wx, trajectory[:, 2] - wy))
    assert near_target < ctrl.file.navigation.waypoint_reach_m + 0.15
    # The loop over serial ports reproduces the batch simulator's run of the same controller
    # up to one revolution of extra latency, lidar quantisation and asynchronous timing: its
    # closest approach is the simulator's within CLEARANCE_TOL_M, so where the simulator
    # clears the oncoming robot by more than that, the emulated hardware does not collide.
    sim = rollout(world, navigator_policy(ctrl.navigator),
                  RolloutConfig(robot=ctrl.robot, lidar=ctrl.lidar, end_on_collision=False,
                                sensor_noise=False)).metrics
    gap = _clearance(trajectory, world, ctrl.robot.radius_m)
    assert bool(sim.arrived[0])
    print(f"closest approach: emulated hardware {gap:.3f} m, simulator "
          f"{float(sim.min_clearance_m[0]):.3f} m")
    steps = [r for r in records if r["event"] == "step"]
    # On an overloaded machine the host may fall behind the emulated clock (skipped scans,
    # the board's watchdog): a different closed loop, which need not match the simulator.
    # The rplidar client empties its buffer when the host lags (lidar_dropped): that is falling
    # behind too, with incomplete revolutions, and it is what made this comparison fail under
    # load while no whole scan was skipped.
    kept_up = (sum(s["skipped_scans"] for s in steps) == 0 and not board_watchdog_stops
               and steps[-1]["lidar_dropped"] == 0)
    if kept_up:
        sim_gap = float(sim.min_clearance_m[0])
        assert abs(gap - sim_gap) < CLEARANCE_TOL_M, (gap, sim_gap)
        if sim_gap > 0.1:  # a clear pass in the simulator is one on the hardware
            assert gap > 0.0, (gap, sim_gap)
    modes = {r["mode"] for r in records if r["event"] == "step"}
    assert "OAFLC" in modes  # the oncoming robot was avoided, not merely missed

    png = tmp_path / "paper_c.png"
    assert main(["plot-log", str(log_path), "--out", str(png)]) == 0
    assert png.stat().st_size > 1000


@pytest.mark.parametrize(("signum", "exit_code"), [(signal.SIGINT, 130), (signal.SIGTERM, 143)])
def test_signal_to_the_drive_process_stops_the_motors(baseline_json, tmp_path, signum,
                                                      exit_code) -> None:
    rig = make_rig(room_world(goal=(2.5, 0.0)), scale=2.0)
    log_path = tmp_path / "drive.jsonl"
    env = {**os.environ, "PYTHONUNBUFFERED": "1"}
    # Started with SIGINT ignored, as a background job is, whatever the suite was started with:
    # the drive installs its own handlers.
    proc = subprocess.Popen(
        [sys.executable, "-m", "fuzzynav.cli", "drive", str(baseline_json),
         "--lidar", rig.lidar.port, "--motors", rig.board.port, "--goal", "2.5,0",
         "--log", str(log_path), "--time-scale", "2", "--board-watchdog", "5"],
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env,
        preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_IGN))
    try:
        deadline = time.monotonic() + 30.0
        while not any(c[0] == "SPD" and c[1:] != ["0", "0"] for c in rig.board.commands):
            assert proc.poll() is None, proc.communicate()
            assert time.monotonic() < deadline, "the drive never started moving"
            time.sleep(0.02)
        time.sleep(0.3)
        sent = time.monotonic()
        proc.send_signal(signum)
        _, err = proc.communicate(timeout=15.0)
        stop = next((s for s in rig.board.stops if s.real_s >= sent and s.reason == "STOP"),
                    None)
        command = rig.robot.command
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.communicate()
        close_rig(rig)
    assert proc.returncode == exit_code, err
    assert stop is not None and stop.real_s - sent < 0.5 + 0.5
    assert command == (0.0, 0.0)
    expected = "interrupted" if signum == signal.SIGINT else "terminated"
    assert read_drive_log(log_path)[-1]["reason"] == expected


def test_drive_emulate_paper_c_reaches_the_goal(baseline_json, tmp_path, capsys) -> None:
    """``fuzzynav drive --emulate paper_c``: the drive loop, the rplidar client and the motor
    protocol against emulated devices on ptys, with the scenario's route and start."""
    log_path = tmp_path / "emulated.jsonl"
    code = main(["drive", str(baseline_json), "--emulate", "paper_c", "--time-scale",
                 str(TIME_SCALE), "--board-watchdog", str(BOARD_WATCHDOG_S), "--max-time", "120",
                 "--log", str(log_path)])
    records = read_drive_log(log_path)
    assert code == 0, records[-1]
    out, err = capsys.readouterr()
    assert "arrived after" in out and "emulating paper_c" in err and "step 0:" in err
    start, steps = records[0], [r for r in records if r["event"] == "step"]
    assert start["emulated"] == {"scenario": "paper_c", "seed": 0}
    assert start["lidar_port"].startswith("/dev/pts/")
    world = get_scenario("paper_c")(1, 0)
    goal = world.waypoints[0, int(world.n_waypoints[0]) - 1]
    assert start["waypoints"][-1] == pytest.approx(goal.tolist())
    assert start["start_pose"] == pytest.approx(world.start_pose[0].tolist())
    x, y, _ = steps[-1]["true_pose"]  # the emulated robot itself, not its estimate
    ctrl = Controller.load(baseline_json)
    assert np.hypot(x - goal[0], y - goal[1]) < ctrl.file.navigation.goal_tolerance_m + 0.15
    assert "OAFLC" in {s["mode"] for s in steps}


@pytest.mark.parametrize(("extra", "message"), [
    (["--emulate", "no_such_scenario"], "unknown scenario"),
    (["--emulate", "paper_c", "--lidar", "/dev/null"], "leave out --lidar"),
    ([], "--emulate SCENARIO"),
])
def test_drive_emulate_bad_arguments(baseline_json, capsys, extra, message) -> None:
    assert main(["drive", str(baseline_json), *extra]) == 2
    assert message in capsys.readouterr().err


def test_a_covered_lidar_stops_the_real_runtime_and_the_log_says_why(baseline_json,
                                                                      tmp_path) -> None:
    """The real runtime on emulated hardware: 1 s into the drive every return reads 0.05 m (a
    cover on the lidar, below range_min). The next revolutions are a fault: STOP, logged with
    the reason, and the drive ends after fault_timeout_s with the wheels stopped."""
    from fuzzynav.hardware.drive import DriveConfig, DriveFault, DriveLog, drive
    from fuzzynav.hardware.lidar import RPLidarA2
    from fuzzynav.hardware.motors import MotorBoard

    rig = make_rig(room_world(goal=(2.5, 0.0)), scale=2.0)
    seeing = rig.lidar.source
    covered: list[float] = []

    def source(t: float):
        angles, ranges = seeing(t)
        if covered:
            return angles, np.full_like(ranges, 0.05)
        return angles, ranges

    rig.lidar.source = source
    log_path = tmp_path / "covered.jsonl"
    lidar = RPLidarA2(rig.lidar.port, clock=rig.clock)
    motors = MotorBoard.open(rig.board.port, timeout_s=0.5)
    try:
        with DriveLog(log_path) as log, pytest.raises(DriveFault, match="0 of 90 beams valid"):
            timer = threading.Timer(1.0, lambda: covered.append(time.monotonic()))
            timer.start()
            drive(Controller.load(baseline_json), lidar, motors, [(2.5, 0.0)], log=log,
                  clock=rig.clock, config=DriveConfig(board_watchdog_s=5.0, fault_timeout_s=1.0))
        stop = next((s for s in rig.board.stops if s.real_s >= covered[0]), None)
        command = rig.robot.command
    finally:
        timer.cancel()
        lidar.close()
        motors.close()
        close_rig(rig)
    assert stop is not None and stop.reason == "SPD" and command == (0.0, 0.0)
    assert any(c[0] == "SPD" and c[1:] != ["0", "0"] for c in rig.board.commands)
    latency = stop.real_s - covered[0]
    print(f"covered lidar -> wheels commanded 0: {latency:.3f} s")
    assert latency < 1.0  # a revolution or two of the emulated lidar, plus the loop
    records = read_drive_log(log_path)
    faulty = [r for r in records if r["event"] == "step" and r["fault"]]
    assert faulty and all(r["mode"] == "STOP" and r["applied"] == [0.0, 0.0] for r in faulty)
    assert "below range_min" in faulty[0]["fault"]
    assert records[-1]["reason"] == "fault"
