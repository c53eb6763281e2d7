"""Reactive pedestrians in the closed loop: they give way to the robot where non-yielding ones walk
into it, a batch equals its episodes run alone, and the backends agree."""

from __future__ import annotations

import numpy as np
import pytest

from fuzzynav.robot import LidarParams
from fuzzynav.sim.perception import PerceptionParams
from fuzzynav.sim.policies import go_to_target_policy
from fuzzynav.sim.rollout import Action, Observation, RolloutConfig, rollout
from fuzzynav.sim.scenarios import ObstacleSpec, episode, get_scenario
from fuzzynav.sim.world import KIND_PATROL, KIND_SOCIAL, stack_worlds, take_episodes

CONFIG = RolloutConfig(lidar=LidarParams(n_beams=16), perception=PerceptionParams(n_slots=3),
                       max_time_s=25.0, sensor_noise=False, end_on_collision=False,
                       record=True)


def _stand_still(obs: Observation) -> Action:
    return Action(np.zeros((len(obs.running), 2)), np.zeros(len(obs.running), np.int8))


def _head_on(kind: int):
    """A pedestrian walking from the far end of a hall straight at a robot that stands."""
    walker = ObstacleSpec((9.0, 2.0), 0.3, kind=kind, patrol_xy=((9.0, 2.0), (-1.0, 2.0)),
                          speed_mps=0.3)
    return episode(np.zeros((0, 4)), [walker], (3.0, 2.0, 0.0), [(5.0, 2.0)],
                   (-3.0, -3.0, 12.0, 7.0))


def test_a_reactive_pedestrian_gives_way_where_a_patrol_walks_into_the_robot():
    out = {}
    for kind in (KIND_PATROL, KIND_SOCIAL):
        result = rollout(_head_on(kind), _stand_still, CONFIG)
        out[kind] = result
    assert out[KIND_PATROL].metrics.min_clearance_m[0] <= 0.0  # walked through the robot
    social = out[KIND_SOCIAL]
    assert social.metrics.min_clearance_m[0] > 0.05
    xy = social.trajectory.obstacle_xy[0, :, 0]
    assert xy[-1, 0] < 3.0 - 0.5  # ... and went on past it
    assert np.max(np.abs(xy[:, 1] - 2.0)) > 0.3  # by stepping aside


def _social_batch():
    from fuzzynav.sim.scenarios import MoverMix

    mix = MoverMix(straight=0.5, patrol=0.0, stop_and_go=0.0, crossing=0.0, group=0.0,
                   social=2.0, social_group=1.0)
    params = get_scenario("hall").params_type(movers=mix, n_people=(4, 6))
    world = get_scenario("hall").generate(params, 3, 5)
    assert ((world.obstacles.kind == KIND_SOCIAL) & world.obstacles.valid).sum() >= 6
    assert (world.obstacles.group >= 0).any()
    return world


def test_a_batch_with_reactive_pedestrians_equals_its_episodes_alone():
    world = _social_batch()
    config = RolloutConfig(**{**CONFIG.__dict__, "backend": "numpy", "max_time_s": 12.0})
    batch = rollout(world, go_to_target_policy(0.4), config)
    for b in range(world.batch):
        alone = rollout(take_episodes(world, [b]), go_to_target_policy(0.4), config)
        k = alone.trajectory.obstacle_xy.shape[2]
        np.testing.assert_allclose(batch.trajectory.obstacle_xy[b, :, :k],
                                   alone.trajectory.obstacle_xy[0], rtol=0, atol=1e-12)
        np.testing.assert_allclose(batch.trajectory.pose[b], alone.trajectory.pose[0],
                                   rtol=0, atol=1e-12)


@pytest.mark.parametrize("padded", [False, True])
def test_numba_and_numpy_move_reactive_pedestrians_alike(padded):
    world = _social_batch()
    if padded:  # a batch whose episodes have different wall and obstacle counts
        world = stack_worlds([world, get_scenario("corridor")(1, rng=2)])
    out = {}
    for backend in ("numpy", "numba"):
        config = RolloutConfig(**{**CONFIG.__dict__, "backend": backend, "max_time_s": 12.0})
        out[backend] = rollout(world, go_to_target_policy(0.4), config).trajectory
    np.testing.assert_allclose(out["numba"].obstacle_xy, out["numpy"].obstacle_xy, rtol=0,
                               atol=1e-9)
