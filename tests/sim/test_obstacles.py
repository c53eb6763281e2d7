"""Closed-form obstacle motion: static, appearing, constant velocity and patrol."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from fuzzynav.sim.obstacles import obstacle_state
from fuzzynav.sim.world import (
    KIND_CONSTANT_VELOCITY,
    KIND_PATROL,
    KIND_STATIC,
    Obstacles,
)


def _obstacles() -> Obstacles:
    patrol = np.zeros((1, 3, 4, 2))
    patrol[0, 2, :2] = [[0.0, 0.0], [2.0, 0.0]]  # back and forth along 2 m
    return Obstacles(
        start_xy=np.array([[[1.0, 1.0], [0.0, 0.0], [0.0, 0.0]]]),
        radius_m=np.full((1, 3), 0.3),
        kind=np.array([[KIND_STATIC, KIND_CONSTANT_VELOCITY, KIND_PATROL]], dtype=np.int8),
        velocity_xy=np.array([[[0.0, 0.0], [0.1, -0.2], [0.0, 0.0]]]),
        t_appear_s=np.array([[5.0, 1.0, 0.0]]),
        patrol_xy=patrol,
        n_patrol=np.array([[0, 0, 2]]),
        speed_mps=np.array([[0.0, 0.0, 0.5]]),
        valid=np.ones((1, 3), bool),
        go_s=np.zeros((1, 3)),
        pause_s=np.zeros((1, 3)),
        group=np.full((1, 3), -1),
    )


def test_motion_hand_computed():
    obs = _obstacles()
    at0 = obstacle_state(obs, 0.0)
    assert at0.active.tolist() == [[False, False, True]]
    at3 = obstacle_state(obs, 3.0)
    np.testing.assert_allclose(at3.centre_xy[0, 1], [0.2, -0.4])  # 2 s of motion
    np.testing.assert_allclose(at3.velocity_xy[0, 1], [0.1, -0.2])
    np.testing.assert_allclose(at3.centre_xy[0, 2], [1.5, 0.0])  # 1.5 m along the first leg
    np.testing.assert_allclose(at3.velocity_xy[0, 2], [0.5, 0.0])
    at5 = obstacle_state(obs, 5.0)
    assert at5.active.all()
    np.testing.assert_allclose(at5.centre_xy[0, 0], [1.0, 1.0])
    np.testing.assert_allclose(at5.centre_xy[0, 2], [1.5, 0.0])  # 2.5 m: on the way back
    np.testing.assert_allclose(at5.velocity_xy[0, 2], [-0.5, 0.0])
    np.testing.assert_allclose(obstacle_state(obs, 8.0).centre_xy[0, 2], [0.0, 0.0])


def test_inputs_not_mutated():
    obs = _obstacles()
    before = obs.start_xy.copy()
    obstacle_state(obs, 4.0)
    assert np.array_equal(obs.start_xy, before)


@pytest.mark.parametrize("backend", ["numpy", "numba"])
def test_stop_and_go_hand_computed(backend):
    """Walk 2 s, stand 1 s: after 4.5 s a walker has walked 2 + 1 s; paused, it stands still."""
    obs = _obstacles()
    obs = dataclasses.replace(obs, go_s=np.full((1, 3), 2.0), pause_s=np.full((1, 3), 1.0),
                              t_appear_s=np.zeros((1, 3)))
    walking = obstacle_state(obs, 4.5, backend)  # 3 + 1.5: walked 2 + 1.5 = 3.5 s
    np.testing.assert_allclose(walking.centre_xy[0, 1], [0.35, -0.7])
    np.testing.assert_allclose(walking.velocity_xy[0, 1], [0.1, -0.2])
    np.testing.assert_allclose(walking.centre_xy[0, 2], [1.75, 0.0])  # 1.75 m of the 2 m leg
    paused = obstacle_state(obs, 2.5, backend)  # walked 2 s, standing
    np.testing.assert_allclose(paused.centre_xy[0, 1], [0.2, -0.4])
    np.testing.assert_allclose(paused.velocity_xy[0, 1:], 0.0)
    np.testing.assert_allclose(obstacle_state(obs, 3.0, backend).centre_xy[0, 2], [1.0, 0.0])
