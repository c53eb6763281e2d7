"""Fuzzing ``fuzzynav.runtime.Controller.step``: strategies for what a driver (or a broken one)
can hand it, and the properties every step must keep.

Shared by the suite (``tests/test_runtime_fuzz.py``, a few hundred examples) and the long run
(``scripts/fuzz_runtime.py``, >= 100k examples).

Properties, for any sequence of steps after ``reset``:

- nothing but ``ValueError`` (the documented error of a bad argument) escapes ``step``;
- every command is finite and within ``robot.max_wheel_speed_mps``;
- whenever the scan is invalid (fewer valid beams than ``lidar.min_valid_fraction``, counted
  here independently: a beam is valid iff its angle is finite and its range is ``+inf`` or a
  finite number >= ``range_min``), the command is STOP with both wheels 0 and a ``scan`` fault.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
from hypothesis import strategies as st

from fuzzynav.controller_file import ControllerFile
from fuzzynav.controllers import MODE_NAMES, paper_baseline
from fuzzynav.params import ControllerLimits
from fuzzynav.runtime import Command, Controller

_SPECIAL = [math.nan, math.inf, -math.inf, 0.0, -0.0, -1.0, 1e-300, 1e300, 0.149, 0.15, 12.0]
_range = st.one_of(st.floats(0.0, 15.0), st.sampled_from(_SPECIAL),
                   st.floats(allow_nan=True, allow_infinity=True))
_number = st.one_of(st.floats(allow_nan=True, allow_infinity=True), st.integers(-10**30, 10**30),
                    st.sampled_from(_SPECIAL))
_junk = st.one_of(st.text(max_size=3), st.none(), st.booleans(), st.integers(-10**400, 10**400))


def _mostly(draw: Any, good: st.SearchStrategy, bad: st.SearchStrategy) -> Any:
    """A draw from ``good`` nine times in ten, else from ``bad``."""
    return draw(bad if draw(st.integers(0, 9)) == 0 else good)


@st.composite
def scans(draw: Any) -> dict[str, Any]:
    """One step's arguments: ranges, time increment, beam layout, pose source."""
    n = draw(st.sampled_from([1, 2, 3, 5, 16, 90, 400]))
    kind = draw(st.sampled_from(["clean", "noisy", "blind", "mixed"]))
    if kind == "blind":
        ranges = np.full(n, draw(st.sampled_from([math.nan, 0.0, -1.0, -math.inf, 0.05])))
    elif n <= 16:  # element by element: hypothesis shrinks these well
        ranges = np.array(draw(st.lists(st.floats(0.15, 12.5) if kind == "clean" else _range,
                                        min_size=n, max_size=n)))
    else:  # big scans from a seed (drawing 400 floats one by one is slow)
        rng = np.random.default_rng(draw(st.integers(0, 2**32 - 1)))
        ranges = rng.uniform(0.15, 12.5, n)
        if kind != "clean":
            special = rng.random(n) < draw(st.sampled_from([0.05, 0.3, 0.5, 0.6, 0.95]))
            ranges[special] = draw(st.sampled_from(_SPECIAL))
    if kind == "mixed":  # a block of one special value, as a covered sector
        ranges[draw(st.integers(0, n)):] = draw(st.sampled_from(_SPECIAL))
    step: dict[str, Any] = {"ranges": ranges,
                            "dt": _mostly(draw, st.sampled_from([0.1, 0.05, 1e-6, 3.0]),
                                          st.one_of(st.floats(-1.0, 5.0), _number, _junk))}
    layout = draw(st.sampled_from(["default", "angles", "angles", "min_inc", "min_inc", "bad"]))
    if layout == "angles":
        start = draw(st.floats(-4.0, 4.0))
        span = draw(st.sampled_from([2 * math.pi, math.pi, 0.5]))
        angles = start + span * np.arange(n) / n
        if draw(st.booleans()):  # some beams without an angle
            angles[draw(st.integers(0, n - 1)):] = draw(st.sampled_from([math.nan, math.inf]))
        step["angles"] = angles
    elif layout == "min_inc":
        step["angle_min"] = _mostly(draw, st.floats(-4.0, 4.0), _number)
        step["angle_increment"] = _mostly(
            draw, st.sampled_from([2 * math.pi / n, -2 * math.pi / n, math.pi / n]), _number)
    elif layout == "bad":
        step["angles"] = draw(st.one_of(_junk, st.lists(_number, max_size=4)))
    if draw(st.booleans()):
        step["range_max"] = _mostly(draw, st.floats(0.0, 40.0), st.one_of(_number, _junk))
    source = draw(st.sampled_from(["ticks"] * 5 + ["pose"] * 4 + ["junk"]))
    if source == "ticks":  # increments; a few impossible jumps and non-integers
        step["dticks"] = _mostly(draw, st.tuples(st.integers(-40, 40), st.integers(-40, 40)),
                                 st.one_of(st.tuples(st.integers(-2**33, 2**33),
                                                     st.integers(-2**33, 2**33)),
                                           st.tuples(_number, _number)))
    elif source == "pose":
        step["pose"] = _mostly(draw, st.tuples(st.floats(-5, 5), st.floats(-5, 5),
                                               st.floats(-4, 4)),
                               st.tuples(_number, _number, _number))
    else:
        step["ticks"] = draw(st.one_of(_junk, st.lists(_number, max_size=3)))
    return step


episodes = st.lists(scans(), min_size=1, max_size=6)


def make_controller() -> Controller:
    return Controller(ControllerFile.from_params(paper_baseline(), ControllerLimits()))


def scan_is_invalid(ctrl: Controller, ranges: np.ndarray, angles: np.ndarray) -> bool:
    """The test's own count of valid beams (REP 117), against lidar.min_valid_fraction."""
    with np.errstate(invalid="ignore"):
        valid = np.isfinite(angles) & ((ranges == np.inf) | (
            np.isfinite(ranges) & (ranges >= ctrl.lidar.range_min_m)))
    return int(valid.sum()) < ctrl.lidar.min_valid_fraction * ranges.size


def _layout(ctrl: Controller, step: dict[str, Any]) -> np.ndarray:
    n = step["ranges"].size
    if "angles" in step:
        return np.asarray(step["angles"], dtype=float)
    if "angle_min" in step:
        return float(step["angle_min"]) + float(step["angle_increment"]) * np.arange(n)
    return ctrl.beam_angles(n)


def run_episode(ctrl: Controller, steps: list[dict[str, Any]]) -> tuple[int, int]:
    """Drive ``steps`` through a fresh route; check every property. (commands, ValueErrors)."""
    ctrl.reset(pose=(0.0, 0.0, 0.0), waypoints=[(2.0, 1.0), (4.0, 0.0)])
    t, ticks = 0.0, [0, 0]
    vmax = ctrl.robot.max_wheel_speed_mps
    n_cmd = n_err = 0
    for step in steps:
        kwargs = {k: step[k] for k in ("angles", "angle_min", "angle_increment", "range_max",
                                       "pose", "ticks") if k in step}
        if "dticks" in step:
            try:
                ticks = [int(a + b) for a, b in zip(ticks, step["dticks"], strict=True)]
            except (TypeError, ValueError, OverflowError):
                ticks = list(step["dticks"])
            kwargs["ticks"] = tuple(ticks)
        try:
            t_next = t + step["dt"]
        except (TypeError, OverflowError):
            t_next = step["dt"]
        try:
            cmd = ctrl.step(step["ranges"], t_next, **kwargs)
        except ValueError:
            n_err += 1
            continue
        t = t_next
        n_cmd += 1
        check_command(ctrl, cmd, vmax)
        try:
            angles = _layout(ctrl, step)
        except (TypeError, ValueError, OverflowError):
            continue
        if angles.shape == step["ranges"].shape and scan_is_invalid(ctrl, step["ranges"], angles):
            assert cmd.mode == "STOP" and cmd.v_left == cmd.v_right == 0.0, cmd
            assert cmd.fault is not None and "scan" in cmd.fault, cmd
    return n_cmd, n_err


def check_command(ctrl: Controller, cmd: Command, vmax: float) -> None:
    for name in ("v_left", "v_right", "v", "omega"):
        value = getattr(cmd, name)
        assert isinstance(value, float) and math.isfinite(value), (name, cmd)
    assert abs(cmd.v_left) <= vmax + 1e-12 and abs(cmd.v_right) <= vmax + 1e-12, cmd
    assert cmd.mode in MODE_NAMES, cmd
    assert all(math.isfinite(v) for v in cmd.pose), cmd
    if cmd.fault is not None:
        assert cmd.mode == "STOP" and cmd.v_left == cmd.v_right == 0.0, cmd
