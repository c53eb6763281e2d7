"""Euler kinematics, wheel limits, encoder quantisation and dead-reckoning."""

from __future__ import annotations

import numpy as np

from fuzzynav.robot import RobotParams
from fuzzynav.sim.kinematics import (
    EncoderState,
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
