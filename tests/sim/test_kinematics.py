"""Exact and Euler kinematics, wheel limits, encoder quantisation and dead-reckoning."""

from __future__ import annotations

import numpy as np

from fuzzynav.robot import RobotParams
from fuzzynav.sim.kinematics import (
    EncoderState,
    arc_step,
    dead_reckon,
    encoder_step,
    euler_step,
    limit_wheel_speeds,
)

PARAMS = RobotParams()


def test_euler_step_hand_computed():
    pose = np.array([[1.0, 2.0, 0.0], [0.0, 0.0, np.pi / 2]])
    travel = np.array([[0.1, 0.1], [-0.036, 0.036]])  # straight 0.1 m; spin 0.2 rad in place
    out = euler_step(pose, travel, PARAMS.track_width_m)
    np.testing.assert_allclose(out[0], [1.1, 2.0, 0.0], atol=1e-15)
    np.testing.assert_allclose(out[1], [0.0, 0.0, np.pi / 2 + 0.2], atol=1e-15)


def test_wheel_limits():
    current = np.array([[0.0, 0.0], [0.5, 0.5], [0.0, 0.0]])
    command = np.array([[1.0, -1.0], [0.55, 0.45], [np.nan, 0.05]])
    out = limit_wheel_speeds(PARAMS, command, current)
    dv = PARAMS.max_wheel_accel_mps2 * PARAMS.control_period_s
    np.testing.assert_allclose(out, [[dv, -dv], [0.55, 0.45], [0.0, 0.05]])
    big = limit_wheel_speeds(PARAMS, np.full((1, 2), 9.0), np.full((1, 2), 0.59))
    np.testing.assert_allclose(big, [[PARAMS.max_wheel_speed_mps] * 2])


def test_encoder_carries_sub_tick_remainder():
    mpt = PARAMS.metres_per_tick
    state = EncoderState.zeros(1)
    total = np.zeros(2)
    rotation = np.array([[0.37 * mpt, -1.61 * mpt]])  # [m] per period
    for _ in range(100):
        state, dticks = encoder_step(PARAMS, state, rotation)
        total += rotation[0]
        assert dticks.dtype == np.int64
    # The count plus the carried fraction is the cumulative rotation, to rounding.
    np.testing.assert_allclose(state.ticks[0] + state.remainder[0], total / mpt, atol=1e-9)
    assert np.all((state.remainder >= 0) & (state.remainder < 1))


def test_noiseless_dead_reckoning_within_tick_quantisation():
    rng = np.random.default_rng(3)
    batch, steps = 4, 300
    true = np.zeros((batch, 3))
    est = np.zeros((batch, 3))
    enc = EncoderState.zeros(batch)
    speeds = np.zeros((batch, 2))
    path = np.zeros(batch)
    mpt = PARAMS.metres_per_tick
    for k in range(steps):
        if k % 30 == 0:
            command = rng.uniform(-0.3, 0.6, (batch, 2))
        speeds = limit_wheel_speeds(PARAMS, command, speeds)
        travel = speeds * PARAMS.control_period_s
        new_true = euler_step(true, travel, PARAMS.track_width_m)
        path += np.hypot(*(new_true[:, :2] - true[:, :2]).T)
        true = new_true
        enc, dticks = encoder_step(PARAMS, enc, travel)
        est = dead_reckon(PARAMS, est, dticks)
    dtheta = np.abs((est[:, 2] - true[:, 2] + np.pi) % (2 * np.pi) - np.pi)
    # Each wheel's cumulative count is within one pulse of its rotation, so the heading is within
    # one pulse over the track; each step's travel is within one pulse, the position within the
    # heading error over the path plus one pulse per step.
    assert np.all(dtheta <= mpt / PARAMS.track_width_m + 1e-12)
    bound = path * mpt / PARAMS.track_width_m + steps * mpt
    assert np.all(np.hypot(*(est[:, :2] - true[:, :2]).T) <= bound)
    assert np.any(est != true)  # quantisation did happen


def test_straight_line_dead_reckoning_within_one_tick():
    true = np.zeros((1, 3))
    est = np.zeros((1, 3))
    enc = EncoderState.zeros(1)
    travel = np.array([[0.0123, 0.0123]])
    for _ in range(500):
        true = euler_step(true, travel, PARAMS.track_width_m)
        enc, dticks = encoder_step(PARAMS, enc, travel)
        est = dead_reckon(PARAMS, est, dticks)
    assert 0 <= true[0, 0] - est[0, 0] < PARAMS.metres_per_tick
    assert est[0, 1] == 0.0 and est[0, 2] == 0.0


def _arc_loop(pose: np.ndarray, travel: np.ndarray, track_width_m: float) -> np.ndarray:
    """The closed-form arc, one episode at a time (a straight line when the wheels agree)."""
    out = np.empty_like(pose)
    for b in range(pose.shape[0]):
        x, y, theta = pose[b]
        left, right = travel[b]
        d = 0.5 * (left + right)
        dtheta = (right - left) / track_width_m
        if dtheta == 0.0:
            x, y = x + d * np.cos(theta), y + d * np.sin(theta)
        else:
            radius = d / dtheta  # signed turn radius of the centre [m]
            x = x + radius * (np.sin(theta + dtheta) - np.sin(theta))
            y = y - radius * (np.cos(theta + dtheta) - np.cos(theta))
        out[b] = [x, y, (theta + dtheta + np.pi) % (2 * np.pi) - np.pi]
    return out


def _fine_euler(pose: np.ndarray, travel: np.ndarray, track_width_m: float,
                substeps: int) -> np.ndarray:
    """The motion integrated by ``substeps`` Euler steps of equal wheel travel."""
    for _ in range(substeps):
        pose = euler_step(pose, travel / substeps, track_width_m)
    return pose


def test_arc_step_equals_loop_reference():
    rng = np.random.default_rng(11)
    pose = rng.uniform([-5, -5, -np.pi], [5, 5, np.pi], (64, 3))
    travel = rng.uniform(-0.08, 0.08, (64, 2))
    travel[:8, 1] = travel[:8, 0]  # straight
    travel[8:16, 1] = -travel[8:16, 0]  # on the spot
    travel[16:20, 1] = travel[16:20, 0] + 1e-12  # a turn far below rounding of the radius form
    out = arc_step(pose, travel, PARAMS.track_width_m)
    ref = _arc_loop(pose, travel, PARAMS.track_width_m)
    np.testing.assert_allclose(out[:16], ref[:16], atol=1e-12)
    np.testing.assert_allclose(out[20:], ref[20:], atol=1e-10)
    np.testing.assert_allclose(out[16:20, :2], ref[16:20, :2], atol=1e-6)  # ref loses digits
    straight = euler_step(pose[:8], travel[:8], PARAMS.track_width_m)
    np.testing.assert_allclose(out[:8], straight, atol=1e-15)


def test_arc_step_is_the_limit_of_fine_integration():
    rng = np.random.default_rng(5)
    pose = rng.uniform([-1, -1, -np.pi], [1, 1, np.pi], (16, 3))
    travel = rng.uniform(-0.06, 0.06, (16, 2))  # up to 0.33 rad per period
    exact = arc_step(pose, travel, PARAMS.track_width_m)
    fine = _fine_euler(pose, travel, PARAMS.track_width_m, 20000)
    coarse = euler_step(pose, travel, PARAMS.track_width_m)
    # Euler's error shrinks as 1 / substeps: 20000 substeps are within 1e-6 m of the arc.
    np.testing.assert_allclose(exact[:, :2], fine[:, :2], atol=2e-7)
    np.testing.assert_allclose(exact[:, 2], fine[:, 2], atol=1e-12)
    # One Euler step is not: its error is about d * dtheta / 2 per period.
    assert np.max(np.hypot(*(coarse[:, :2] - exact[:, :2]).T)) > 1e-3


def test_arc_step_drift_of_the_euler_step_over_ten_metres():
    # A gentle curve at 0.5 m/s: 200 periods of 0.1 s. The Euler truth drifts several cm from
    # the exact arc; the arc stays on the circle of the commanded radius.
    travel = np.array([[0.049, 0.051]])  # [m] per period
    euler = exact = np.zeros((1, 3))
    for _ in range(200):
        euler = euler_step(euler, travel, PARAMS.track_width_m)
        exact = arc_step(exact, travel, PARAMS.track_width_m)
    radius = 0.05 / (0.002 / PARAMS.track_width_m)  # [m] centre at (0, radius)
    assert abs(np.hypot(exact[0, 0], exact[0, 1] - radius) - radius) < 1e-9
    assert np.hypot(*(euler[0, :2] - exact[0, :2])) > 0.02
