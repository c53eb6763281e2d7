"""Domain randomisation: each drawn quantity has its effect, draws lie in their ranges and belong
to the scenario, a degenerate range is the nominal setting, and both backends agree."""

from __future__ import annotations

from dataclasses import fields, replace

import numpy as np
import pytest

from fuzzynav.robot import LidarParams
from fuzzynav.sim.backend import numba_available
from fuzzynav.sim.noise import ScenarioNoise
from fuzzynav.sim.perception import PerceptionParams
from fuzzynav.sim.randomize import RandomizeParams, draw_variation
from fuzzynav.sim.rollout import (
    MODE_TFLC,
    Action,
    Observation,
    RolloutConfig,
    init_state,
    rollout,
    step,
)
from fuzzynav.sim.world import Obstacles, World, rectangles_to_segments, stack_worlds

R = 16
CONFIG = RolloutConfig(lidar=LidarParams(n_beams=R), perception=PerceptionParams(n_slots=3),
                       max_time_s=6.0, sensor_noise=False)
EVERYTHING = RandomizeParams(range_noise_std_m=(0.0, 0.03), dropout_prob=(0.0, 0.05),
                             mount_offset_deg=(-2.0, 2.0), wheel_slip_std=(0.0, 0.05),
                             encoder_jitter_ticks=(0.0, 2.0), wheel_accel_factor=(0.5, 1.0),
                             command_latency_s=(0.0, 0.1), n_beams=(12, 24))


def _room(batch: int = 1, heading_rad: float = 0.3) -> World:
    """A lopsided room with one disc, the robot off-centre: no scan of it is symmetric."""
    walls = rectangles_to_segments(np.array([[-2.0, -3.0, 8.0, 5.0]]))[None]
    obs = Obstacles.empty(1, 1)
    obs = Obstacles(**{**obs.__dict__, "start_xy": np.array([[[2.5, 1.0]]]),
                       "radius_m": np.full((1, 1), 0.4), "valid": np.ones((1, 1), bool)})
    world = World(walls=walls, wall_valid=np.ones((1, 4), bool), obstacles=obs,
                  start_pose=np.array([[0.3, -0.4, heading_rad]]),
                  waypoints=np.array([[[6.0, 3.0]]]), n_waypoints=np.array([1]))
    return stack_worlds([world] * batch)


def _constant(wheels_mps: float):
    def policy(obs: Observation) -> Action:
        b = obs.est_pose.shape[0]
        return Action(np.full((b, 2), wheels_mps), np.full(b, MODE_TFLC, np.int8))
    return policy


def _first_scan(config: RolloutConfig, world: World, noise: ScenarioNoise) -> np.ndarray:
    _, obs, _ = step(config, world, init_state(config, world), _constant(0.0), noise)
    return obs.ranges_m


def test_draws_lie_in_their_ranges_and_belong_to_the_scenario() -> None:
    seeds = [11, 12, 13]
    one = draw_variation(EVERYTHING, ScenarioNoise(seeds, 4), 12)
    for f in fields(RandomizeParams):
        name = "mount_offset_rad" if f.name == "mount_offset_deg" else f.name
        low, high = getattr(EVERYTHING, f.name)
        values = getattr(one, name)
        if name == "mount_offset_rad":
            values = np.degrees(values)
        assert values.shape == (3,)  # one per scenario, shared by the 4 candidates
        assert np.all((low <= values) & (values <= high)), f.name
        if f.name == "n_beams":
            assert values.dtype == np.int64
        else:
            assert len(set(values.tolist())) == 3, f.name  # the scenarios differ
    # scenario 13 draws the same robot whatever shares its batch, and however many repeat it
    alone = draw_variation(EVERYTHING, ScenarioNoise([13], 1), 1)
    swapped = draw_variation(EVERYTHING, ScenarioNoise([13, 11], 2), 4)
    for name in ("range_noise_std_m", "mount_offset_rad", "command_latency_s"):
        assert getattr(alone, name)[0] == getattr(one, name)[2] == getattr(swapped, name)[0]
    # setting one range leaves the draws of another as they are
    latency_only = draw_variation(RandomizeParams(command_latency_s=(0.0, 0.1)),
                                  ScenarioNoise(seeds, 1), 3)
    assert np.array_equal(latency_only.command_latency_s, one.command_latency_s)
    assert latency_only.range_noise_std_m is None


@pytest.mark.parametrize(("field", "value", "message"), [
    ("range_noise_std_m", (0.02, 0.01), r"range_noise_std_m must be \[low, high\] with 0 <= low"),
    ("dropout_prob", (0.0, 1.0), r"dropout_prob must be .* high < 1"),
    ("mount_offset_deg", (-11.0, 0.0), r"mount_offset_deg must be .* -10 <= low"),
    ("wheel_accel_factor", (0.0, 1.0), r"wheel_accel_factor must be"),
    ("command_latency_s", (0.0, float("nan")), r"command_latency_s must be"),
])
def test_ranges_are_validated(field: str, value: tuple, message: str) -> None:
    with pytest.raises(ValueError, match=message):
        RandomizeParams(**{field: value})


def test_a_latency_longer_than_the_control_period_is_refused() -> None:
    with pytest.raises(ValueError, match="command_latency_s must be at most the control period"):
        replace(CONFIG, randomize=RandomizeParams(command_latency_s=(0.0, 0.2)))


def test_a_degenerate_range_is_the_nominal_setting_to_the_bit() -> None:
    """[x, x] draws x for every scenario and the noise stream is the nominal one."""
    world = _room(3)
    seeds = [5, 6, 7]
    nominal = replace(CONFIG, sensor_noise=True, wheel_slip_std=0.02, record=True,
                      lidar=LidarParams(n_beams=R, range_noise_std_m=0.02, dropout_prob=0.03))
    drawn = replace(nominal, wheel_slip_std=0.0, randomize=RandomizeParams(
        range_noise_std_m=(0.02, 0.02), dropout_prob=(0.03, 0.03), wheel_slip_std=(0.02, 0.02),
        wheel_accel_factor=(1.0, 1.0)))
    a = rollout(world, _constant(0.3), nominal, ScenarioNoise(seeds, 1)).trajectory
    b = rollout(world, _constant(0.3), drawn, ScenarioNoise(seeds, 1)).trajectory
    assert np.array_equal(a.pose, b.pose) and np.array_equal(a.est_pose, b.est_pose)


def test_range_noise_and_dropouts_take_each_scenarios_level() -> None:
    config = replace(CONFIG, sensor_noise=True, lidar=LidarParams(n_beams=720),
                     randomize=RandomizeParams(range_noise_std_m=(0.0, 0.03),
                                               dropout_prob=(0.0, 0.05)))
    seeds = list(range(20, 26))
    world = _room(len(seeds))
    vary = draw_variation(config.randomize, ScenarioNoise(seeds, 1), len(seeds))
    exact = _first_scan(replace(config, sensor_noise=False, randomize=None), world,
                        ScenarioNoise(seeds, 1))
    noisy = _first_scan(config, world, ScenarioNoise(seeds, 1))
    for j in range(len(seeds)):
        dropped = np.isinf(noisy[j]) & np.isfinite(exact[j])
        error = (noisy[j] - exact[j])[~dropped]
        assert abs(error.std() - vary.range_noise_std_m[j]) < 0.2 * vary.range_noise_std_m[j]
        assert abs(dropped.mean() - vary.dropout_prob[j]) < 0.03


def test_a_mount_offset_rotates_the_scan() -> None:
    """Beams cast at nominal + offset, reported at nominal: an offset of k beam spacings
    reports at beam i what the nominal lidar sees at beam i + k."""
    world = _room()
    base = replace(CONFIG, lidar=LidarParams(n_beams=360))  # 1 degree apart
    nominal = _first_scan(base, world, ScenarioNoise([1], 1))[0]
    for k in (1, 2, -2):
        offset_deg = float(np.degrees(k * 2.0 * np.pi / 360))
        config = replace(base, randomize=RandomizeParams(mount_offset_deg=(offset_deg,) * 2))
        turned = _first_scan(config, world, ScenarioNoise([1], 1))[0]
        np.testing.assert_allclose(turned, np.roll(nominal, -k), rtol=0, atol=1e-9)
        assert not np.allclose(turned, nominal)


def _drive(config: RolloutConfig, periods: int, wheels_mps: float = 0.3):
    world = _room(heading_rad=0.0)
    state = init_state(config, world)
    poses, speeds = [state.pose], [state.wheel_speeds_mps]
    for _ in range(periods):
        state, _, _ = step(config, world, state, _constant(wheels_mps), ScenarioNoise([2], 1))
        poses.append(state.pose)
        speeds.append(state.wheel_speeds_mps)
    return np.array(poses)[:, 0], np.array(speeds)[:, 0], state


def test_a_command_latency_delays_the_response_by_that_time() -> None:
    """Driving straight from rest: each period the previous speed holds for the latency, so
    the robot is where the nominal one was ``latency`` earlier (speeds linear in time)."""
    dt, latency = CONFIG.robot.control_period_s, 0.04
    x0 = _room().start_pose[0, 0]
    pose, speed, _ = _drive(CONFIG, 6)
    late_pose, late_speed, _ = _drive(
        replace(CONFIG, randomize=RandomizeParams(command_latency_s=(latency, latency))), 6)
    np.testing.assert_array_equal(late_speed, speed)  # the same commands, applied later
    travel = pose[:, 0] - x0
    late = late_pose[:, 0] - x0
    expected = np.concatenate([[0.0], np.cumsum(speed[:-1, 0] * latency
                                                + speed[1:, 0] * (dt - latency))])
    np.testing.assert_allclose(late, expected, rtol=0, atol=1e-12)
    np.testing.assert_allclose(travel, np.concatenate([[0.0], np.cumsum(speed[1:, 0] * dt)]),
                               rtol=0, atol=1e-12)
    # at a steady speed that is where the nominal robot was `latency` earlier
    assert speed[-1, 0] == speed[-2, 0] > 0
    np.testing.assert_allclose(late[-1], travel[-1] - latency * speed[-1, 0], rtol=0, atol=1e-12)


def test_the_acceleration_factor_scales_the_limit() -> None:
    _, speed, _ = _drive(replace(CONFIG, randomize=RandomizeParams(
        wheel_accel_factor=(0.5, 0.5))), 2, wheels_mps=0.6)
    dv = CONFIG.robot.max_wheel_accel_mps2 * CONFIG.robot.control_period_s  # [m/s] nominal
    np.testing.assert_allclose(speed[1:, 0], [0.5 * dv, 1.0 * dv], rtol=1e-12)


def test_encoder_jitter_miscounts_whole_pulses() -> None:
    _, _, clean = _drive(CONFIG, 20)
    _, _, jittered = _drive(replace(CONFIG, randomize=RandomizeParams(
        encoder_jitter_ticks=(3.0, 3.0))), 20)
    miss = jittered.encoders.ticks - clean.encoders.ticks  # the true motion is the same
    np.testing.assert_array_equal(jittered.pose, clean.pose)
    assert np.all(miss != 0) and np.all(np.abs(miss) < 6 * 3.0 * np.sqrt(20))
    assert not np.allclose(jittered.est_pose, clean.est_pose)
    assert np.array_equal(jittered.encoders.remainder, clean.encoders.remainder)


def test_wheel_slip_takes_each_scenarios_std() -> None:
    _, _, clean = _drive(CONFIG, 10)
    _, _, slipped = _drive(replace(CONFIG, randomize=RandomizeParams(
        wheel_slip_std=(0.05, 0.05))), 10)
    assert np.array_equal(slipped.est_pose, clean.est_pose)  # the wheels turned alike
    assert not np.allclose(slipped.pose, clean.pose)  # the ground did not follow them


def test_candidates_of_a_scenario_meet_the_same_robot() -> None:
    """Two copies of three scenarios, randomised: each copy drives like the other."""
    seeds = [31, 32, 33]
    world = stack_worlds([_room(3)] * 2)
    config = replace(CONFIG, sensor_noise=True, randomize=EVERYTHING, record=True)
    result = rollout(world, _constant(0.3), config, ScenarioNoise(seeds, 2))
    pose = result.trajectory.pose
    assert np.array_equal(pose[:3], pose[3:])
    assert not np.allclose(pose[0], pose[1])  # the scenarios' robots differ


@pytest.mark.skipif(not numba_available(), reason="numba is not installed")
def test_both_backends_agree_with_everything_randomised() -> None:
    seeds = [41, 42, 43, 44]
    world = _room(4)
    config = replace(CONFIG, sensor_noise=True, randomize=EVERYTHING, record=True)
    ref = rollout(world, _constant(0.3), replace(config, backend="numpy"),
                  ScenarioNoise(seeds, 1))
    fast = rollout(world, _constant(0.3), replace(config, backend="numba"),
                   ScenarioNoise(seeds, 1))
    np.testing.assert_allclose(fast.trajectory.pose, ref.trajectory.pose, rtol=0, atol=1e-9)
    np.testing.assert_allclose(fast.trajectory.est_pose, ref.trajectory.est_pose, rtol=0,
                               atol=1e-9)
    assert np.array_equal(fast.final.end_reason, ref.final.end_reason)


def test_drawn_beam_counts_are_whole_and_each_equally_likely() -> None:
    seeds = np.arange(4000)
    counts = draw_variation(RandomizeParams(n_beams=(360, 363)), ScenarioNoise(seeds, 1),
                            len(seeds)).n_beams
    assert set(counts.tolist()) == {360, 361, 362, 363}
    assert np.all(np.abs(np.bincount(counts - 360) / len(seeds) - 0.25) < 0.03)


def test_each_scenario_drives_its_beam_count_as_a_lidar_of_that_count_would() -> None:
    """A batch whose scenarios draw different beam counts: each episode is, to the bit, the
    nominal rollout of its scenario alone with a lidar of its count (same noise stream)."""
    seeds = [51, 52, 53, 54, 55]
    world = _room(len(seeds))
    config = replace(CONFIG, sensor_noise=True, record=True,
                     randomize=RandomizeParams(n_beams=(12, 24)))
    counts = draw_variation(config.randomize, ScenarioNoise(seeds, 1), len(seeds)).n_beams
    assert len(set(counts.tolist())) >= 3
    result = rollout(world, _constant(0.3), config, ScenarioNoise(seeds, 1))
    state = init_state(config, world)
    _, obs, _ = step(config, world, state, _constant(0.0), ScenarioNoise(seeds, 1))
    for j, (seed, n) in enumerate(zip(seeds, counts, strict=True)):
        alone = replace(config, randomize=None, lidar=replace(config.lidar, n_beams=int(n)))
        one = _room(1)
        ref = rollout(one, _constant(0.3), alone, ScenarioNoise([seed], 1))
        assert np.array_equal(result.trajectory.pose[j], ref.trajectory.pose[0])
        assert np.array_equal(result.final.tracks.centre_xy[j], ref.final.tracks.centre_xy[0])
        _, ref_obs, _ = step(alone, one, init_state(alone, one), _constant(0.0),
                             ScenarioNoise([seed], 1))
        assert np.array_equal(obs.ranges_m[j, :n], ref_obs.ranges_m[0])
        assert np.array_equal(obs.angles_rad[j, :n], ref_obs.angles_rad)
        assert np.isnan(obs.ranges_m[j, n:]).all() and np.isnan(obs.angles_rad[j, n:]).all()
