"""The numpy-only runtime: imports, inputs as a driver delivers them, pose sources, errors."""

from __future__ import annotations

import json
import math
import subprocess
import sys

import numpy as np
import pytest

from fuzzynav.controller_file import ControllerFile, save_controller
from fuzzynav.controllers import paper_baseline
from fuzzynav.params import ControllerLimits
from fuzzynav.runtime import Controller


@pytest.fixture()
def ctrl(tmp_path) -> Controller:
    path = tmp_path / "controller.json"
    save_controller(path, ControllerFile.from_params(paper_baseline(), ControllerLimits()))
    c = Controller.load(path)
    c.reset(pose=(0.0, 0.0, 0.0), waypoints=[(2.0, 1.0), (4.0, 0.0)])
    return c


def test_runtime_imports_numpy_alone():
    code = (
        "import sys, fuzzynav.runtime\n"
        "heavy = [m for m in ('optuna', 'cvxpy', 'scipy', 'skfuzzy', 'matplotlib', 'serial',"
        " 'rplidar', 'yaml', 'joblib', 'numba') if m in sys.modules]\n"
        "print(','.join(heavy))\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == ""


def test_invalid_returns_are_no_returns(ctrl, tmp_path):
    """inf, NaN, below range_min and at/above range_max all read as an empty scan."""
    n = 400
    empty = np.full(n, np.inf)
    junk = empty.copy()
    junk[0:50] = np.nan
    junk[50:100] = 0.05  # below range_min
    junk[100:150] = 12.0  # at range_max
    junk[150:200] = 30.0  # beyond
    other = Controller(ctrl.file)
    other.reset(pose=(0.0, 0.0, 0.0), waypoints=[(2.0, 1.0), (4.0, 0.0)])
    for k in range(5):
        a = ctrl.step(empty, 0.1 * k, ticks=(20 * k, 22 * k))
        b = other.step(junk, 0.1 * k, ticks=(20 * k, 22 * k))
        assert a == b


def test_angles_given_three_ways_agree(ctrl):
    n = 360
    ranges = np.full(n, np.inf)
    ranges[:5] = ranges[-5:] = 0.9  # something ahead
    layouts = [
        {},
        {"angles": np.arange(n) * (2 * np.pi / n)},
        {"angle_min": 0.0, "angle_increment": 2 * np.pi / n},
    ]
    commands = []
    for layout in layouts:
        c = Controller(ctrl.file)
        c.reset(pose=(0.0, 0.0, 0.0), waypoints=[(4.0, 0.0)])
        commands.append(
            [c.step(ranges, 0.1 * k, pose=(0.04 * k, 0.0, 0.0), **layout) for k in range(4)]
        )
    for other in commands[1:]:
        for a, b in zip(commands[0], other, strict=True):
            assert a.mode == b.mode
            assert (a.v_left, a.v_right) == pytest.approx((b.v_left, b.v_right), abs=1e-9)


def test_ticks_are_dead_reckoned(ctrl):
    per_tick = ctrl.robot.metres_per_tick
    cmd = None
    for k in range(11):
        cmd = ctrl.step(np.full(400, np.inf), 0.1 * k, ticks=(100 * k, 100 * k))
    assert cmd.pose[0] == pytest.approx(1000 * per_tick, abs=1e-12)
    assert cmd.pose[1] == pytest.approx(0.0, abs=1e-12)


def test_steers_toward_the_target_and_respects_limits(ctrl):
    limit = ctrl.robot.max_wheel_speed_mps
    cmd = None
    for k in range(30):
        cmd = ctrl.step(np.full(400, np.inf), 0.1 * k, pose=(0.0, 0.0, 0.0))
        assert 0.0 <= cmd.v_left <= limit and 0.0 <= cmd.v_right <= limit
    assert cmd.mode == "TFLC"
    assert cmd.v_right > cmd.v_left  # the first waypoint is to the left
    assert cmd.omega == pytest.approx((cmd.v_right - cmd.v_left) / ctrl.robot.track_width_m)


def test_irregular_scan_intervals_are_accepted(ctrl):
    times = [0.0, 0.07, 0.21, 0.26, 0.5]
    for k, t in enumerate(times):
        cmd = ctrl.step(np.full(400, np.inf), t, ticks=(30 * k, 30 * k))
    assert math.isfinite(cmd.v_left) and cmd.mode == "TFLC"


def test_arrival_stops_the_wheels(ctrl):
    ctrl.reset(pose=(0.0, 0.0, 0.0), waypoints=[(0.05, 0.0)])
    cmd = ctrl.step(np.full(400, np.inf), 0.0, pose=(0.0, 0.0, 0.0))
    assert cmd.arrived and cmd.mode == "ARRIVED" and cmd.v_left == cmd.v_right == 0.0


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"t": 0.0}, "increase"),  # the same time twice
        ({"t": 1.0, "pose": (0, 0, 0), "ticks": (0, 0)}, "either pose or ticks"),
        ({"t": 1.0}, "pose or the encoder ticks"),
        ({"t": 1.0, "ticks": (0, float("nan"))}, "ticks"),
        ({"t": 1.0, "ticks": (0, 0), "angles": [0.0, 1.0]}, "one entry per range"),
        ({"t": 1.0, "ticks": (0, 0), "angle_min": 0.0}, "go together"),
    ],
)
def test_bad_step_input_is_a_clear_error(ctrl, kwargs, message):
    ctrl.step(np.full(400, np.inf), 0.0, ticks=(0, 0))
    t = kwargs.pop("t")
    with pytest.raises(ValueError, match=message):
        ctrl.step(np.full(400, np.inf), t, **kwargs)


def test_step_before_reset_is_refused(ctrl):
    fresh = Controller(ctrl.file)
    with pytest.raises(RuntimeError, match="reset"):
        fresh.step(np.full(400, np.inf), 0.0, ticks=(0, 0))


def test_default_beam_layout_is_the_simulators(ctrl):
    from fuzzynav.robot import LidarParams
    from fuzzynav.sim.lidar import beam_angles

    np.testing.assert_array_equal(ctrl.beam_angles(400), beam_angles(LidarParams(n_beams=400)))


# -- faults: inputs that blind the robot or lose its pose (REP 117 conventions) -----------------


def _file_controller(tmp_path, **kwargs) -> Controller:
    from fuzzynav.robot import LidarParams, RobotParams

    path = tmp_path / "c.json"
    save_controller(path, ControllerFile.from_params(
        paper_baseline(), ControllerLimits(), robot=RobotParams(**kwargs.get("robot", {})),
        lidar=LidarParams(**kwargs.get("lidar", {}))))
    c = Controller.load(path)
    c.reset(pose=(0.0, 0.0, 0.0), waypoints=[(4.0, 0.0)])
    return c


def _up_to_speed(c: Controller, n: int = 400, steps: int = 20) -> float:
    """Drive toward the goal on an empty scan with an outside pose; the time of the last step."""
    for k in range(steps):
        cmd = c.step(np.full(n, np.inf), 0.1 * k, pose=(0.0, 0.0, 0.0))
    assert cmd.v > 0.3 and cmd.fault is None
    return 0.1 * (steps - 1)


@pytest.mark.parametrize("bad", [np.nan, 0.0, -1.0, -np.inf, 0.05])
def test_a_blind_scan_stops_the_robot_and_a_good_one_drives_again(tmp_path, bad):
    """A wall 0.3 m ahead that the lidar reports as NaN, 0, negative, -inf or below range_min
    on every beam: STOP at once (it used to read as free space and drive on at 0.57 m/s)."""
    c = _file_controller(tmp_path)
    t = _up_to_speed(c)
    cmd = c.step(np.full(400, bad), t + 0.1, pose=(0.0, 0.0, 0.0))
    assert cmd.mode == "STOP" and cmd.v_left == cmd.v_right == 0.0
    assert "scan: 0 of 400 beams valid" in cmd.fault
    cmd = c.step(np.full(400, np.inf), t + 0.2, pose=(0.0, 0.0, 0.0))
    assert cmd.fault is None and cmd.mode == "TFLC" and 0.0 < cmd.v < 0.3  # ramps up from 0


def test_beams_without_an_angle_are_invalid(tmp_path):
    c = _file_controller(tmp_path)
    t = _up_to_speed(c, n=360)
    angles = np.arange(360) * (2 * np.pi / 360)
    cmd = c.step(np.full(360, 2.0), t + 0.1, angles=np.full(360, np.nan), pose=(0, 0, 0))
    assert cmd.mode == "STOP" and "0 of 360" in cmd.fault
    half = np.where(np.arange(360) < 200, np.nan, angles)  # 160 of 360 beams have an angle
    cmd = c.step(np.full(360, np.inf), t + 0.2, angles=half, pose=(0, 0, 0))
    assert cmd.mode == "STOP" and "160 of 360" in cmd.fault


def test_the_valid_fraction_is_the_files_and_validated(tmp_path):
    from fuzzynav.controller_file import ControllerFileError, load_controller

    c = _file_controller(tmp_path, lidar={"min_valid_fraction": 0.9})
    ranges = np.full(400, np.inf)
    ranges[:60] = np.nan  # 85 % valid
    assert c.step(ranges, 0.0, pose=(0, 0, 0)).fault is not None
    c = _file_controller(tmp_path, lidar={"min_valid_fraction": 0.8})
    assert c.step(ranges, 0.0, pose=(0, 0, 0)).fault is None
    doc = json.loads((tmp_path / "c.json").read_text())
    for bad in (0.0, 1.5, "half", None):
        doc["lidar"]["min_valid_fraction"] = bad
        (tmp_path / "bad.json").write_text(json.dumps(doc))
        with pytest.raises(ControllerFileError, match="lidar.min_valid_fraction"):
            load_controller(tmp_path / "bad.json")


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"angle_min": 0.0, "angle_increment": math.inf}, "angle_increment"),
        ({"angle_min": 0.0, "angle_increment": math.nan}, "angle_increment"),
        ({"angle_min": 0.0, "angle_increment": 0.0}, "angle_increment"),
        ({"angle_min": 0.0, "angle_increment": 0.1}, "within one turn"),  # 400 x 0.1 rad
        ({"angle_min": math.nan, "angle_increment": 0.01}, "angle_min"),
        ({"range_max": math.nan}, "range_max"),
        ({"range_max": 0.0}, "range_max"),
        ({"range_max": "12"}, "range_max"),
        ({"angles": np.arange(400)[::-1] * 0.01}, "counter-clockwise"),
    ],
)
def test_geometry_that_is_not_finite_and_positive_is_refused(ctrl, kwargs, message):
    with pytest.raises(ValueError, match=message):
        ctrl.step(np.full(400, np.inf), 0.0, ticks=(0, 0), **kwargs)


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (((math.nan, 0.0, 0.0), [(1.0, 0.0)]), "pose"),
        (((0.0, 0.0, math.inf), [(1.0, 0.0)]), "pose"),
        (((0.0, 0.0, 0.0), [(1.0, math.nan)]), "waypoints"),
        (((0.0, 0.0, 0.0), []), "waypoints"),
        (((10**400, 0.0, 0.0), [(1.0, 0.0)]), "pose"),
        (("abc", [(1.0, 0.0)]), "pose"),
    ],
)
def test_reset_refuses_geometry_that_is_not_finite(ctrl, args, message):
    with pytest.raises(ValueError, match=message):
        ctrl.reset(*args)


def test_a_clockwise_scan_is_reversed(ctrl):
    n = 360
    ranges = np.full(n, np.inf)
    ranges[40:50] = 0.9  # something ahead and to the left
    ccw, cw = Controller(ctrl.file), Controller(ctrl.file)
    for c in (ccw, cw):
        c.reset(pose=(0.0, 0.0, 0.0), waypoints=[(4.0, 0.0)])
    step = 2 * np.pi / n
    for k in range(4):
        a = ccw.step(ranges, 0.1 * k, angle_min=0.0, angle_increment=step, pose=(0, 0, 0))
        b = cw.step(ranges[::-1], 0.1 * k, angle_min=(n - 1) * step, angle_increment=-step,
                    pose=(0, 0, 0))
        assert (a.v_left, a.v_right, a.mode) == pytest.approx((b.v_left, b.v_right, b.mode))


def test_an_empty_scan_is_refused(ctrl):
    with pytest.raises(ValueError, match="empty scan"):
        ctrl.step([], 0.0, ticks=(0, 0))


def _drive_ticks(c: Controller, counts) -> list:
    return [c.step(np.full(400, np.inf), 0.1 * k, ticks=tk) for k, tk in enumerate(counts)]


@pytest.mark.parametrize(("bits", "low", "start"), [
    (32, -(2**31), 2**31 - 150),  # int32
    (16, 0, 2**16 - 150),  # uint16
    (16, -(2**15), 2**15 - 100),  # int16
])
def test_wrapping_counters_are_unwrapped(tmp_path, bits, low, start):
    """Counters that wrap mid-drive dead-reckon as unbounded counts do."""
    c = _file_controller(tmp_path, robot={"encoder_bits": bits})
    raw = [((start + 60 * k - low) % (1 << bits) + low,) * 2 for k in range(6)]
    reference = _file_controller(tmp_path, robot={"encoder_bits": 64})
    want = _drive_ticks(reference, [(60 * k, 60 * k) for k in range(6)])
    got = _drive_ticks(c, raw)
    assert any(r[0] < raw[0][0] for r in raw)  # the counter did wrap
    for a, b in zip(got, want, strict=True):
        assert a.fault is None
        assert a.pose == pytest.approx(b.pose, abs=1e-12)
        assert (a.v_left, a.v_right) == pytest.approx((b.v_left, b.v_right), abs=1e-12)


def test_an_impossible_encoder_jump_stops_the_robot_until_reset(ctrl):
    ctrl.reset(pose=(0.0, 0.0, 0.0), waypoints=[(4.0, 0.0)])
    cmds = _drive_ticks(ctrl, [(0, 0), (80, 80), (160, 160), (1_000_160, 160), (240, 240)])
    assert all(c.fault is None for c in cmds[:3]) and cmds[2].v > 0
    for c in cmds[3:]:  # the pose is lost: every later step is STOP, even with sane counts
        assert c.mode == "STOP" and c.v_left == c.v_right == 0.0 and "encoders" in c.fault
    assert cmds[3].pose == cmds[2].pose  # the jump did not move the estimate by metres
    ctrl.reset(pose=(0.0, 0.0, 0.0), waypoints=[(4.0, 0.0)])
    assert all(c.fault is None for c in _drive_ticks(ctrl, [(0, 0), (80, 80)]))


@pytest.mark.parametrize(
    ("ticks", "message"),
    [
        ((10**30, 0), "32-bit counters"),
        ((2**32, 0), "32-bit counters"),
        ((-(2**31) - 1, 0), "32-bit counters"),
        (("12", 0), "integer counts"),
        ((b"1", 0), "integer counts"),
        ((1.5, 0), "integer counts"),
        ((True, 0), "integer counts"),
        ((None, 0), "integer counts"),
        ((1, 2, 3), "two counts"),
        (5, "two counts"),
        ("ab", "integer counts"),
    ],
)
def test_bad_counts_are_a_clear_error(ctrl, ticks, message):
    with pytest.raises(ValueError, match=message):
        ctrl.step(np.full(400, np.inf), 0.0, ticks=ticks)


@pytest.mark.parametrize(
    ("ranges", "t", "message"),
    [
        (["a"] * 400, 0.0, "ranges"),
        ([10**400] * 400, 0.0, "ranges"),
        ([[1.0, 2.0], [3.0]], 0.0, "ranges"),
        (np.full(400, np.inf), 10**400, "t"),
        (np.full(400, np.inf), "0.1", "t"),
        (np.full(400, np.inf), math.nan, "t"),
    ],
    ids=["strings", "huge-ranges", "ragged", "huge-t", "string-t", "nan-t"],
)
def test_bad_numbers_are_a_clear_error(ctrl, ranges, t, message):
    with pytest.raises(ValueError, match=message):
        ctrl.step(ranges, t, ticks=(0, 0))


def test_counts_read_late_after_close_scans_are_not_a_jump(ctrl):
    """A loaded drive loop took two scans 0.016 s apart but read the counts 259 ticks apart
    (its reading lags the scans): within a second of travel at the wheel limit, not a fault."""
    cmds = [ctrl.step(np.full(400, np.inf), t, ticks=tk)
            for t, tk in ((0.0, (0, 0)), (0.1, (40, 40)), (0.1157, (299, 294)))]
    assert all(c.fault is None for c in cmds)
