"""Metrics on cases that can be computed by hand."""

from __future__ import annotations

import numpy as np

from fuzzynav.sim.metrics import (
    END_ARRIVED,
    END_TIMEOUT,
    TURN_DEADBAND_RADPS,
    MetricsState,
    accumulate,
    clearance,
    finalize,
    route_length,
)
from fuzzynav.sim.obstacles import obstacle_state
from fuzzynav.sim.world import Obstacles, World


def _world(batch=2) -> World:
    walls = np.array([[[[0.0, -1.0], [4.0, -1.0]]]] * batch)  # y = -1 from x = 0 to 4
    obs = Obstacles.empty(batch, 1)
    obs = Obstacles(**{**obs.__dict__, "start_xy": np.array([[[3.0, 1.0]]] * batch),
                       "radius_m": np.full((batch, 1), 0.5), "valid": np.ones((batch, 1), bool)})
    return World(walls=walls, wall_valid=np.ones((batch, 1), bool), obstacles=obs,
                 start_pose=np.zeros((batch, 3)),
                 waypoints=np.array([[[3.0, 0.0], [3.0, 4.0]]] * batch),
                 n_waypoints=np.array([2, 1]))


def test_clearance_hand_computed():
    w = _world()
    gap = clearance(w, obstacle_state(w.obstacles, 0.0), np.array([[1.0, 0.0], [3.0, 0.3]]), 0.2)
    # Episode 0: wall 1 m below, disc centre sqrt(5) away minus 0.5; episode 1: disc 0.7 - 0.5.
    np.testing.assert_allclose(gap, [min(1.0, np.sqrt(5) - 0.5) - 0.2, 0.2 - 0.2], atol=1e-12)
    beyond = clearance(w, obstacle_state(w.obstacles, 0.0), np.array([[-3.0, -1.0], [0, 0]]), 0.0)
    assert beyond[0] == 3.0  # nearest point of the wall is its end


def test_route_length_respects_n_waypoints():
    np.testing.assert_allclose(route_length(_world()), [7.0, 3.0])


def test_accumulate_and_finalize_hand_computed():
    dt = 0.1
    m = MetricsState.start(np.array([1.0, 1.0]))
    speeds = [0.1, 0.2, 0.2, 0.2]  # accelerate at 1 m/s^2 for two periods, then cruise
    modes = [0, 1, 1, 0]
    gaps = [0.8, 0.5, -0.1, 0.3]
    for k, (v, mode, gap) in enumerate(zip(speeds, modes, gaps, strict=True)):
        running = np.array([True, k < 2])
        m = accumulate(m, running, np.full(2, v * dt), np.full(2, v), np.full(2, 0.5 * k),
                       np.full(2, gap), np.full(2, mode, np.int8), (k + 1) * dt, dt)
    out = finalize(m, np.array([END_ARRIVED, END_TIMEOUT]), np.array([0.4, 0.2]),
                   np.zeros(2), np.array([0.07, 1.0]), np.array([1, 0]))
    np.testing.assert_allclose(out.path_length_m, [0.07, 0.03])
    np.testing.assert_allclose(out.path_ratio, [1.0, 0.03])
    # jerk: a = 1, 1, 0, 0 -> j = 10, 0, -10, 0 -> mean |j| = 5 over 4 periods; 10 over 1 + 0.
    np.testing.assert_allclose(out.mean_abs_jerk_mps3, [5.0, 5.0])
    # omega 0, 0.5, 1.0, 1.5 -> |alpha| = 0, 5, 5, 5
    np.testing.assert_allclose(out.mean_abs_angular_accel_radps2, [3.75, 2.5])
    assert out.n_collisions.tolist() == [1, 0]
    np.testing.assert_allclose(out.first_collision_s[0], 0.3)
    assert np.isnan(out.first_collision_s[1])
    np.testing.assert_allclose(out.min_clearance_m, [-0.1, 0.5])
    assert out.n_mode_switches.tolist() == [2, 1]
    np.testing.assert_allclose(out.oaflc_fraction, [0.5, 0.5])
    assert out.arrived.tolist() == [True, False] and out.timeout.tolist() == [False, True]
    np.testing.assert_allclose(out.time_to_goal_s[0], 0.4)
    assert np.isnan(out.time_to_goal_s[1])


def _loop_turn_reversals(omega_radps: np.ndarray, running: np.ndarray) -> np.ndarray:
    """Per episode: the sign changes of the turn rate beyond the deadband, one step at a time."""
    out = np.zeros(omega_radps.shape[1], np.int64)
    for b in range(omega_radps.shape[1]):
        last = 0
        for k in range(omega_radps.shape[0]):
            w = omega_radps[k, b]
            if not running[k, b] or abs(w) <= TURN_DEADBAND_RADPS:
                continue
            sign = 1 if w > 0 else -1
            out[b] += last != 0 and sign != last
            last = sign
    return out


def test_wiggle_counts_turn_reversals_per_metre_as_the_loop_reference():
    rng = np.random.default_rng(2)
    steps, batch, dt = 60, 5, 0.1
    omega = rng.normal(0.0, 0.3, (steps, batch))  # [rad/s]
    omega[:, 0] = 0.4 * np.sign(np.sin(np.arange(steps) * dt * 2 * np.pi))  # a sawtooth, 1 Hz
    omega[:, 1] = 0.02 * (-1.0) ** np.arange(steps)  # jitter inside the deadband: straight
    omega[:, 2] = 0.3  # one steady turn
    running = np.ones((steps, batch), bool)
    running[40:, 3] = False
    m = MetricsState.start(np.ones(batch))
    for k in range(steps):
        m = accumulate(m, running[k], np.full(batch, 0.05), np.full(batch, 0.5), omega[k],
                       np.ones(batch), np.zeros(batch, np.int8), (k + 1) * dt, dt)
    out = finalize(m, np.full(batch, END_TIMEOUT), np.full(batch, steps * dt), np.zeros(batch),
                   np.ones(batch), np.zeros(batch))
    ref = _loop_turn_reversals(omega, running)
    assert m.n_turn_reversals.tolist() == ref.tolist()
    assert ref[0] == 11 and ref[1] == 0 and ref[2] == 0 and ref[4] > 5
    path = 0.05 * running.sum(axis=0)  # [m]
    np.testing.assert_allclose(out.turn_reversals_per_m, ref / np.maximum(path, 1.0))
