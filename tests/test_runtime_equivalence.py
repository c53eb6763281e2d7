"""The runtime on the robot gives the batch simulator's wheel commands, step for step.

Episodes of the paper's three scenarios and of random warehouse ones are run in the batch
simulator; the scans, times and cumulative encoder counts it produced are then fed to
``fuzzynav.runtime.Controller`` one scan at a time, and its commands must equal the wheel speeds
the simulator applied (within 1e-9) until each episode ends.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from fuzzynav.controller_file import ControllerFile, NavigationParams, save_controller
from fuzzynav.controllers import (
    MODE_NAMES,
    MODE_RECOVER,
    FuzzyNavigator,
    RecoveryParams,
    paper_baseline,
)
from fuzzynav.params import ControllerLimits, ParamCodec
from fuzzynav.runtime import Controller
from fuzzynav.sim.policies import navigator_policy
from fuzzynav.sim.rollout import RolloutConfig, init_state, step
from fuzzynav.sim.scenarios import get_scenario


def _controller_params(which: str):
    if which == "paper":
        return paper_baseline()
    codec = ParamCodec()
    return codec.decode(
        np.clip(
            codec.encode(paper_baseline())
            + 0.1 * np.random.default_rng(4).standard_normal(codec.dim),
            0.0,
            1.0,
        )
    )


def _record(name: str, n: int, params, config: RolloutConfig, seed: int):
    """Run n episodes; per step keep what the robot delivered and what the wheels did."""
    scenario = get_scenario(name)
    world = scenario.generate(scenario.params_type(), n, seed)
    policy = navigator_policy(FuzzyNavigator.from_params(params, ControllerLimits()))
    state = init_state(config, world)
    rng = np.random.default_rng(seed)
    steps = []
    while state.running.any() and state.k < config.n_steps:
        ticks = state.encoders.ticks.copy()  # counts at the time of this scan
        new, obs, _ = step(config, world, state, policy, rng)
        steps.append((obs, ticks, state.running.copy(), new.wheel_speeds_mps.copy(), new.mode))
        state = new
    return world, steps


@pytest.mark.parametrize(
    ("name", "n", "which"),
    [
        ("paper_a", 1, "paper"),
        ("paper_b", 1, "paper"),
        ("paper_c", 1, "paper"),
        ("warehouse", 3, "paper"),
        ("warehouse", 2, "perturbed"),
        ("warehouse", 2, "detours"),
    ],
)
def test_runtime_equals_the_simulator(tmp_path, name, n, which):
    """``detours``: a stall is 1.5 s without 0.3 m of progress, so detours come often."""
    params = _controller_params("perturbed" if which == "detours" else which)
    recovery = RecoveryParams(stall_time_s=1.5) if which == "detours" else RecoveryParams()
    config = RolloutConfig(max_time_s=40.0, recovery=recovery)
    world, steps = _record(name, n, params, config, seed=11)
    if which == "detours":
        assert sum(int((s[4] == MODE_RECOVER).sum()) for s in steps) >= 20
    path = tmp_path / "controller.json"
    perception = {
        k: v
        for k, v in dataclasses.asdict(config.perception).items()
        if k not in ("range_min_m", "range_max_m")
    }
    save_controller(
        path,
        ControllerFile.from_params(
            params,
            ControllerLimits(),
            robot=config.robot,
            lidar=config.lidar,
            navigation=NavigationParams(
                waypoint_reach_m=config.reach_m, goal_tolerance_m=config.goal_tolerance_m
            ),
            perception=perception,
            recovery=recovery,
        ),
    )
    compared = 0
    for b in range(n):
        ctrl = Controller.load(path)
        route = world.waypoints[b, : world.n_waypoints[b]]
        ctrl.reset(pose=world.start_pose[b], waypoints=route)
        for obs, ticks, running, wheels, mode in steps:
            if not running[b] or obs.arrived[b]:
                break
            cmd = ctrl.step(obs.ranges_m[b], obs.t_s, angles=obs.angles_rad, ticks=ticks[b])
            np.testing.assert_allclose(
                [cmd.v_left, cmd.v_right],
                wheels[b],
                atol=1e-9,
                err_msg=f"episode {b} at t = {obs.t_s:.1f} s",
            )
            np.testing.assert_allclose(cmd.pose, obs.est_pose[b], atol=1e-9)
            assert cmd.mode == MODE_NAMES[int(mode[b])]
            compared += 1
    assert compared >= 100 * n  # every episode ran for a while before it ended
