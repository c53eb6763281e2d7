"""The paper's three scenarios (Section V, Figs. 7-8), driven by the paper baseline.

Each test asserts the behaviour the paper describes, on what the robot perceives (noisy lidar,
dead-reckoned pose), with the navigator's own zone tests recorded at every step.
"""

from __future__ import annotations

import numpy as np
import pytest

from fuzzynav.controllers import MODE_OAFLC, MODE_TFLC, FuzzyNavigator, paper_baseline
from fuzzynav.params import ControllerLimits
from fuzzynav.sim.rollout import Action, Observation, RolloutConfig, rollout
from fuzzynav.sim.scenarios import get_scenario


class _Recorder:
    """The navigator as a policy, keeping what it saw and decided at every step."""

    def __init__(self) -> None:
        self.nav = FuzzyNavigator.from_params(paper_baseline(), ControllerLimits())
        self.steps: list[tuple[Observation, object]] = []

    def __call__(self, obs: Observation) -> Action:
        speed = obs.est_wheel_speeds_mps.mean(axis=1)
        out = self.nav.step(obs.est_pose, speed, obs.target_xy, obs.arrived, obs.obstacles)
        self.steps.append((obs, out))
        return Action(wheel_speeds_mps=out.wheel_speeds_mps, mode=out.mode)


def _drive(name: str, seed: int = 0):
    scenario = get_scenario(name)
    world = scenario.generate(scenario.params_type(), 1, seed)
    rec = _Recorder()
    result = rollout(world, rec, RolloutConfig(max_time_s=90.0, record=True), rng=seed)
    return world, rec, result


def _slots_near(obs: Observation, xy, radius_m: float) -> np.ndarray:
    """(K,) perceived slots whose centre lies within ``radius_m`` of the true obstacle ``xy``."""
    d = np.hypot(*(obs.obstacles.centre_xy[0] - np.asarray(xy)).T)
    return obs.obstacles.valid[0] & (d < radius_m)


@pytest.mark.parametrize("seed", [0, 1])
def test_a_no_obstacle_reaches_the_goal_through_the_intermediate_target(seed):
    world, rec, result = _drive("paper_a", seed)
    m = result.metrics
    assert m.arrived[0] and not m.collided[0]
    assert m.waypoints_passed[0] == 1
    assert all(out.mode[0] == MODE_TFLC for _, out in rec.steps[:-1])
    assert m.goal_error_m[0] < 0.3  # dead-reckoning drift stays small on this route


@pytest.mark.parametrize("seed", [0, 1])
def test_b_first_obstacle_leaves_the_path_alone_second_is_avoided(seed):
    world, rec, result = _drive("paper_b", seed)
    params = get_scenario("paper_b").params_type()
    first, second = params.first_xy, params.second_xy
    first_avoid = second_avoid = 0  # steps with the obstacle in the avoiding zone
    for obs, out in rec.steps:
        near_first = _slots_near(obs, first, 0.4)
        near_second = _slots_near(obs, second, 0.4)
        first_avoid += int((out.in_avoiding_zone[0] & near_first).any())
        second_avoid += int((out.in_avoiding_zone[0] & near_second).any())
        if out.mode[0] == MODE_OAFLC:  # whatever engages OAFLC is the second obstacle
            assert near_second[out.obstacle[0]]
    # In closed loop the baseline slows to ~0.2 m/s at the intermediate target, where the safe
    # zone shrinks to the R1 disc (X = V_p dt < R1 - R2), so the first obstacle is not always
    # caught inside it; tests/sim/test_scenarios.py checks the zone facts at the paper's
    # nominal speed. What the paper describes holds either way: it never enters the avoiding
    # zone, so it never changes the path.
    assert first_avoid == 0, "the first obstacle entered the avoiding zone"
    assert second_avoid > 0, "the second obstacle never entered the avoiding zone"
    m = result.metrics
    assert m.arrived[0] and not m.collided[0]

    # Until OAFLC engages the path is the obstacle-free one of scenario (a).
    _, _, free = _drive("paper_a", seed)
    engaged = next(k for k, (_, out) in enumerate(rec.steps) if out.mode[0] == MODE_OAFLC)
    assert engaged * 0.1 >= params.second_appear_s
    np.testing.assert_allclose(
        result.trajectory.pose[0, : engaged + 1], free.trajectory.pose[0, : engaged + 1], atol=1e-12
    )
    # ... and it differs after: the robot goes around the second obstacle.
    gap = np.hypot(*(result.trajectory.pose[0, :, :2] - np.asarray(second)).T)
    assert gap[result.trajectory.running[0]].min() > params.obstacle_radius_m + 0.2


@pytest.mark.parametrize("seed", [0, 1])
def test_c_robot_coming_head_on_is_avoided(seed):
    world, rec, result = _drive("paper_c", seed)
    modes = np.array([out.mode[0] for _, out in rec.steps])
    assert (modes == MODE_OAFLC).any(), "OAFLC never engaged"
    first = int(np.argmax(modes == MODE_OAFLC))
    assert (modes[first:] == MODE_TFLC).any(), "TFLC never took over again"
    m = result.metrics
    assert m.arrived[0] and not m.collided[0]
    assert m.min_clearance_m[0] > 0.0
