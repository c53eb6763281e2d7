"""Every registered baseline drives the simulator with valid commands."""

from __future__ import annotations

import numpy as np
import pytest

from fuzzynav.baselines import BASELINES, get_baseline, register_baseline
from fuzzynav.robot import LidarParams, RobotParams
from fuzzynav.sim.perception import PerceptionParams
from fuzzynav.sim.rollout import RolloutConfig, init_state, step
from fuzzynav.sim.scenarios import get_scenario

ROBOT = RobotParams()
CONFIG = RolloutConfig(robot=ROBOT, lidar=LidarParams(n_beams=16),
                       perception=PerceptionParams(n_slots=3), max_time_s=2.0)


@pytest.mark.parametrize("name", sorted(BASELINES))
def test_baseline_gives_actions_within_the_wheel_limits(name: str) -> None:
    world = get_scenario("warehouse")(4, rng=0)
    policy = get_baseline(name).policy(ROBOT)
    state = init_state(CONFIG, world)
    rng = np.random.default_rng(0)
    for _ in range(5):
        state, obs, action = step(CONFIG, world, state, policy, rng)
        assert action.wheel_speeds_mps.shape == (4, 2)
        assert action.mode.shape == (4,)
        assert np.all(np.isfinite(action.wheel_speeds_mps))
        assert np.all(np.abs(action.wheel_speeds_mps) <= ROBOT.max_wheel_speed_mps + 1e-12)
    assert np.all(np.abs(state.wheel_speeds_mps) <= ROBOT.max_wheel_speed_mps + 1e-12)


def test_registry_refuses_duplicates_and_names_unknown_ones() -> None:
    with pytest.raises(ValueError, match="already registered"):
        register_baseline("dwa", lambda robot, w: None, "again")
    with pytest.raises(KeyError, match="known"):
        get_baseline("nope")


def test_untunable_baseline_refuses_weights() -> None:
    with pytest.raises(ValueError, match="takes no weights"):
        get_baseline("straight").policy(ROBOT, {"heading_weight": 1.0})


@pytest.mark.parametrize("name", sorted(n for n, b in BASELINES.items() if b.tunable))
def test_tunable_weights_round_trip_through_codec_file_and_policy(name: str, tmp_path) -> None:
    import dataclasses

    baseline = get_baseline(name)
    codec = baseline.codec()
    x = np.random.default_rng(0).random(len(codec.names))
    params = codec.decode(x)
    np.testing.assert_allclose(codec.encode(params), x, atol=1e-12)
    baseline.save_weights(tmp_path / f"{name}.json", params, {"note": "test"})
    assert baseline.load_weights(tmp_path / f"{name}.json") == params
    assert callable(baseline.policy(ROBOT, dataclasses.asdict(params)))
    field = codec.names[0]
    with pytest.raises(ValueError, match=rf"{name}\.{field} must be"):
        baseline.weights(**{field: float(codec.high[0]) + 1.0})
    with pytest.raises(ValueError, match="takes no weights"):
        get_baseline("paper").codec()
