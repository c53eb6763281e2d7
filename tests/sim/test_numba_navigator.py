"""The compiled navigator step equals ``FuzzyNavigator.step`` (the numpy reference) to 1e-12."""

from __future__ import annotations

import subprocess
import sys
from dataclasses import replace

import numpy as np
import pytest

from fuzzynav.controllers import (
    MODE_EVADE,
    MODE_OAFLC,
    MODE_RECOVER,
    FuzzyNavigator,
    ObstacleEstimates,
    paper_baseline,
)
from fuzzynav.params import ParamCodec
from fuzzynav.sim.backend import numba_available
from fuzzynav.sim.policies import navigator_policy
from tuning.config import load_config
from tuning.objective import build_objective
from tuning.simulation import SimulationEpisodes

needs_numba = pytest.mark.skipif(not numba_available(), reason="numba is not installed "
                                 "(the optional 'fast' extra)")
CODEC = ParamCodec()


def _scene(rng: np.random.Generator, b: int, k: int):
    """Obstacles all around, half of them moving, some slots empty, a few episodes arrived, a
    third evading the step before, a quarter recovering (OAFLC off)."""
    pose = np.column_stack([rng.uniform(-2, 2, (b, 2)), rng.uniform(-4, 4, b)])
    speed = rng.uniform(-0.1, 0.6, b)  # [m/s], reversing too
    target = rng.uniform(-5, 5, (b, 2))
    arrived = rng.random(b) < 0.1
    moving = rng.random((b, k, 1)) < 0.5
    obs = ObstacleEstimates(
        centre_xy=pose[:, None, :2] + rng.uniform(-2.0, 2.0, (b, k, 2)),
        radius_m=rng.uniform(0.05, 1.0, (b, k)),  # either side of R_o [m]
        velocity_xy=rng.normal(0.0, 0.4, (b, k, 2)) * moving,
        valid=rng.random((b, k)) < 0.8,
    )
    prev_mode = np.where(rng.random(b) < 1 / 3, MODE_EVADE, MODE_OAFLC).astype(np.int8)
    recovering = rng.random(b) < 0.25
    return pose, speed, target, arrived, obs, prev_mode, recovering


def _assert_same_step(nav: FuzzyNavigator, rng: np.random.Generator, b: int, k: int,
                      trials: int = 8) -> set[int]:
    from fuzzynav.sim import _numba_navigator

    packed = _numba_navigator.pack(nav)
    modes: set[int] = set()
    for trial in range(trials):
        args = _scene(rng, b, k)
        ref = nav.step(*args)
        wheels, mode = _numba_navigator.step(packed, *args)
        np.testing.assert_array_equal(mode, ref.mode, err_msg=f"trial {trial}")
        np.testing.assert_allclose(wheels, ref.wheel_speeds_mps, rtol=0, atol=1e-12,
                                   err_msg=f"trial {trial}")
        modes.update(mode.tolist())
    return modes


@needs_numba
def test_one_controller_per_episode_equals_numpy():
    """Random candidates of the codec, the corners of the box and the paper baseline."""
    rng = np.random.default_rng(0)
    b = 24
    u = rng.uniform(size=(b, CODEC.dim))
    u[0], u[1], u[2] = 0.0, 1.0, CODEC.encode(paper_baseline())
    nav = FuzzyNavigator.from_params(CODEC.decode(u), CODEC.limits)
    assert {0, 1, 2, MODE_RECOVER} <= _assert_same_step(nav, rng, b, k=4)


@needs_numba
def test_one_shared_controller_equals_numpy():
    """No batch axis on the systems (a controller file driving every episode)."""
    nav = FuzzyNavigator.from_params(paper_baseline(), CODEC.limits)
    assert MODE_OAFLC in _assert_same_step(nav, np.random.default_rng(1), b=16, k=3)


@needs_numba
def test_brake_off_in_some_rows_only_equals_numpy():
    rng = np.random.default_rng(2)
    u = rng.uniform(size=(12, CODEC.dim))
    nav = FuzzyNavigator.from_params(CODEC.decode(u), CODEC.limits)
    brake = np.where(np.arange(12) % 3 == 0, 0.0, np.asarray(nav.brake_time_s))
    _assert_same_step(replace(nav, brake_time_s=brake), rng, b=12, k=3)
    _assert_same_step(replace(nav, brake_time_s=np.zeros(12)), rng, b=12, k=3)


@needs_numba
def test_a_non_finite_input_is_an_error_naming_it():
    from fuzzynav.sim import _numba_navigator

    nav = FuzzyNavigator.from_params(paper_baseline(), CODEC.limits)
    pose, speed, target, arrived, obs, _, _ = _scene(np.random.default_rng(3), 4, 3)
    target[2, 0] = np.nan
    with pytest.raises(ValueError, match="tflc.*'error_angle'.*episode 2"):
        _numba_navigator.step(_numba_navigator.pack(nav), pose, speed, target, arrived, obs)
    with pytest.raises(ValueError, match="error_angle"):
        nav.step(pose, speed, target, arrived, obs)  # the reference refuses it too


WAREHOUSE = build_objective(load_config("configs/warehouse.yaml"))


def _episodes(backend: str) -> SimulationEpisodes:
    episodes = WAREHOUSE.episodes
    return replace(episodes, rollout_config=replace(episodes.rollout_config, backend=backend))


@needs_numba
def test_rollouts_with_either_navigator_agree():
    """Candidates x warehouse scenarios driven to the end by each backend: the same endings,
    and the same metrics to rounding."""
    rng = np.random.default_rng(4)
    ref_episodes = _episodes("numpy")
    X = np.clip(WAREHOUSE.x0 + 0.02 * rng.standard_normal((3, WAREHOUSE.x0.size)), 0.0, 1.0)
    seeds = np.array([11, 12, 13, 14], dtype=np.uint64)
    kinds = np.zeros(4, int)
    ref = ref_episodes(X, seeds, kinds)
    fast = _episodes("numba")(X, seeds, kinds)
    assert ref["oaflc_fraction"].max() > 0 and ref["arrived"].any()  # both controllers drove
    assert ref.keys() == fast.keys()
    for name in ref:
        np.testing.assert_allclose(fast[name], ref[name], rtol=1e-9, atol=1e-9, err_msg=name)


def test_navigator_policy_backend_numpy_does_not_import_numba():
    code = ("import sys\n"
            "from fuzzynav.controllers import FuzzyNavigator, paper_baseline\n"
            "from fuzzynav.params import ControllerLimits\n"
            "from fuzzynav.sim.policies import navigator_policy\n"
            "navigator_policy(FuzzyNavigator.from_params(paper_baseline(), ControllerLimits()),"
            " 'numpy')\n"
            "print('numba' in sys.modules)\n")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "False"


def test_navigator_policy_rejects_an_unknown_backend():
    nav = FuzzyNavigator.from_params(paper_baseline(), CODEC.limits)
    with pytest.raises(ValueError, match="backend must be one of"):
        navigator_policy(nav, "cuda")


@needs_numba
def test_evasion_equals_numpy():
    """Evasion on in every row, off in some, in scenes where movers come close."""
    from fuzzynav.controllers import MODE_EVADE

    rng = np.random.default_rng(4)
    u = rng.uniform(size=(16, CODEC.dim))
    nav = FuzzyNavigator.from_params(CODEC.decode(u), CODEC.limits)
    on = replace(nav, evade_time_s=np.full(16, 2.5), evade_speed_mps=rng.uniform(0, 0.5, 16))
    assert MODE_EVADE in _assert_same_step(on, rng, b=16, k=4, trials=20)
    some = np.where(np.arange(16) % 2 == 0, 0.0, np.asarray(on.evade_time_s))
    _assert_same_step(replace(on, evade_time_s=some), rng, b=16, k=4)
