"""The numpy-only runtime: imports, inputs as a driver delivers them, pose sources, errors."""

from __future__ import annotations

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
