"""Simulated episodes as MCAP: every message decodes with the mcap reader's ROS 2 decoder, and
``replay`` over the log (MCAP, ROS 1 bag, ROS 2 bag) gives the recorded commands."""

from __future__ import annotations

import dataclasses
import math
from collections import Counter

import numpy as np
import pytest

pytest.importorskip("mcap_ros2")
pytest.importorskip("rosbags")

from mcap.reader import make_reader  # noqa: E402
from mcap_ros2.decoder import DecoderFactory  # noqa: E402

from fuzzynav.controller_file import ControllerFile, NavigationParams, save_controller  # noqa: E402
from fuzzynav.controllers import MODE_NAMES, FuzzyNavigator, paper_baseline  # noqa: E402
from fuzzynav.logs import (  # noqa: E402
    Topics,
    ZoneGeometry,
    mcap_to_bag,
    read_log,
    replay,
    write_simulated_episode,
)
from fuzzynav.logs.messages import TOPICS  # noqa: E402
from fuzzynav.params import ControllerLimits, ParamCodec  # noqa: E402
from fuzzynav.runtime import Controller  # noqa: E402
from fuzzynav.sim.policies import navigator_policy  # noqa: E402
from fuzzynav.sim.rollout import RolloutConfig, rollout  # noqa: E402
from fuzzynav.sim.scenarios import get_scenario  # noqa: E402


@pytest.fixture(scope="module")
def episode(tmp_path_factory):
    """paper_c (a robot coming head-on) for 12 s, logged, with its controller file."""
    tmp = tmp_path_factory.mktemp("log")
    config = RolloutConfig(max_time_s=12.0, wheel_slip_std=0.01)
    params = paper_baseline()
    perception = {k: v for k, v in dataclasses.asdict(config.perception).items()
                  if k not in ("range_min_m", "range_max_m")}
    file = ControllerFile.from_params(
        params, ControllerLimits(), robot=config.robot, lidar=config.lidar,
        navigation=NavigationParams(waypoint_reach_m=config.reach_m,
                                    goal_tolerance_m=config.goal_tolerance_m),
        perception=perception)
    save_controller(tmp / "controller.json", file)
    scenario = get_scenario("paper_c")
    world = scenario.generate(scenario.params_type(), 1, np.random.default_rng(5))
    policy = navigator_policy(FuzzyNavigator.from_params(params, ControllerLimits()))
    path = tmp / "episode.mcap"
    final = write_simulated_episode(path, world, policy, config, np.random.default_rng(5),
                                    zones=ZoneGeometry.of_controller_file(file))
    reference = rollout(world, policy, dataclasses.replace(config, record=True),
                        np.random.default_rng(5))
    return tmp, path, final, reference


def test_the_episode_is_the_rollouts(episode):
    _, _, final, reference = episode
    np.testing.assert_array_equal(final.pose, reference.final.pose)
    assert final.k == reference.final.k


def test_every_message_decodes_with_the_mcap_reader(episode):
    _, path, final, reference = episode
    counts: Counter[str] = Counter()
    with path.open("rb") as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        summary = reader.get_summary()
        assert summary is not None and summary.statistics.message_count > 0
        for schema, channel, _message, decoded in reader.iter_decoded_messages():
            assert schema.encoding == "ros2msg" and channel.message_encoding == "cdr"
            assert schema.name == TOPICS[channel.topic]
            counts[channel.topic] += 1
            if channel.topic == "/scan":
                assert len(decoded.ranges) == 400 and decoded.range_max == pytest.approx(12.0)
                assert decoded.header.frame_id == "laser"
            if channel.topic == "/ground_truth/odom" and counts[channel.topic] == 1:
                p = decoded.pose.pose
                start = reference.trajectory.pose[0, 0]
                assert (p.position.x, p.position.y) == (start[0], start[1])
                assert 2 * math.atan2(p.orientation.z, p.orientation.w) == pytest.approx(start[2])
            if channel.topic == "/fuzzynav/obstacles":
                assert decoded.markers[0].action == 3  # DELETEALL, then this step's markers
            if channel.topic == "/fuzzynav/mode":
                assert decoded.data in MODE_NAMES
        metadata = {m.name for m in reader.iter_metadata()}
    steps = int(final.k)
    per_step = [t for t in TOPICS if t not in ("/fuzzynav/route", "/tf_static")]
    assert {t: counts[t] for t in per_step} == {t: steps for t in per_step}
    assert counts["/fuzzynav/route"] == counts["/tf_static"] == 1
    assert {"fuzzynav", "episode"} <= metadata
    oaflc = sum(1 for m in reference.trajectory.mode[0] if m == 1)
    assert oaflc > 0  # the head-on robot made the controller switch: the zones mattered


@pytest.mark.parametrize("form", ["mcap", "ros1", "ros2"])
def test_replay_reproduces_the_recorded_commands(episode, form):
    tmp, path, final, _ = episode
    if form != "mcap":
        path = mcap_to_bag(path, tmp / (f"episode-{form}.bag" if form == "ros1"
                                        else f"episode-{form}"), 1 if form == "ros1" else 2)
    log = read_log(path)
    assert len(log.steps) == int(final.k) and log.route is not None
    report = replay(log, Controller.load(tmp / "controller.json"), tolerance_mps=1e-9)
    assert report.compared >= 100 and report.agrees, report.summary()
    assert report.max_abs_diff_mps <= 1e-9


def test_replay_from_laser_scan_and_odometry_alone(episode):
    """A foreign log: float32 LaserScan, Odometry as the pose, Twist as the command."""
    tmp, path, _, _ = episode
    topics = Topics(scan_exact="/none", joints="/none", wheel_cmd="/none")
    log = read_log(path, topics, track_width_m=0.36)
    assert all(s.wheel_rad is None and s.pose is not None for s in log.steps)
    report = replay(log, Controller.load(tmp / "controller.json"), tolerance_mps=1e-3)
    assert report.compared == len(log.steps) - (report.arrived_at_s is not None)
    assert report.max_abs_diff_mps < 0.05  # float32 ranges, odometry speed: close, not equal


def test_a_different_controller_is_reported_where_it_differs(episode):
    tmp, path, _, _ = episode
    codec = ParamCodec()
    x = codec.encode(paper_baseline()) + 0.1 * np.random.default_rng(4).standard_normal(codec.dim)
    ctrl = Controller.load(tmp / "controller.json")
    ctrl.navigator = FuzzyNavigator.from_params(codec.decode(np.clip(x, 0.0, 1.0)),
                                                ControllerLimits())
    report = replay(read_log(path), ctrl, tolerance_mps=1e-6)
    assert not report.agrees and report.differing and report.max_abs_diff_mps > 1e-3
    assert "differs from t =" in report.summary()


def test_the_zone_outline_encloses_the_hull_area():
    from fuzzynav.controllers.zones import hull_area
    from fuzzynav.logs.messages import hull_outline

    for r1, x, r2 in ((0.8, 1.0, 0.3), (0.5, 1.2, 0.9), (0.6, 0.0, 0.4), (0.6, 0.1, 0.9)):
        pts = hull_outline((1.0, -2.0), 0.7, r1, x, r2, n=400)
        area = 0.5 * abs(np.sum(pts[:-1, 0] * pts[1:, 1] - pts[1:, 0] * pts[:-1, 1]))
        assert area == pytest.approx(float(hull_area(np.array(r1), np.array(x),
                                                     np.array(r2))), rel=1e-3)
