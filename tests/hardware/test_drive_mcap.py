"""``fuzzynav drive --emulate paper_c --log x.mcap`` (paper scenario c): the log opens with
the mcap reader, every message decodes, and ``fuzzynav replay`` reproduces its commands to
1e-9."""

from __future__ import annotations

import json
from collections import Counter

import pytest

pytest.importorskip("mcap_ros2")

from mcap.reader import make_reader  # noqa: E402
from mcap_ros2.decoder import DecoderFactory  # noqa: E402

from fuzzynav.cli import main  # noqa: E402
from fuzzynav.controller_file import ControllerFile, save_controller  # noqa: E402
from fuzzynav.controllers import paper_baseline  # noqa: E402
from fuzzynav.params import ControllerLimits  # noqa: E402
from fuzzynav.sim.scenarios import get_scenario  # noqa: E402

TIME_SCALE = 3.0  # simulated seconds per real second


def test_drive_emulate_paper_c_writes_an_mcap_log_that_replays_to_1e9(tmp_path, capsys) -> None:
    """Exactly ``fuzzynav drive FILE --emulate paper_c --log x.mcap``, then ``fuzzynav replay``."""
    controller = tmp_path / "paper_baseline.json"
    save_controller(controller, ControllerFile.from_params(paper_baseline(), ControllerLimits()))
    log_path = tmp_path / "x.mcap"
    code = main(["drive", str(controller), "--emulate", "paper_c", "--time-scale",
                 str(TIME_SCALE), "--board-watchdog", "1.0", "--max-time", "120",
                 "--log", str(log_path)])
    assert code == 0, capsys.readouterr().err[-500:]
    counts: Counter[str] = Counter()
    with log_path.open("rb") as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        for _schema, channel, _message, decoded in reader.iter_decoded_messages():
            counts[channel.topic] += 1
            if channel.topic == "/fuzzynav/mode":
                last_mode = decoded.data
            if channel.topic == "/ground_truth/odom":
                truth = decoded.pose.pose.position
        notes = {m.name: m.metadata for m in reader.iter_metadata()}
    steps = counts["/scan"]
    assert steps > 100 and counts["/wheel_cmd"] == counts["/joint_states"] == steps
    assert counts["/ground_truth/odom"] == steps  # the emulated robot's own pose
    assert counts["/fuzzynav/zones"] == steps and counts["/fuzzynav/route"] == 1
    assert last_mode == "ARRIVED"
    assert json.loads(notes["drive_stop"]["reason"]) == "arrived"
    world = get_scenario("paper_c")(1, 0)
    goal = world.waypoints[0, int(world.n_waypoints[0]) - 1]
    assert abs(truth.x - goal[0]) + abs(truth.y - goal[1]) < 0.6
    capsys.readouterr()
    assert main(["replay", str(log_path), "--controller", str(controller),
                 "--tolerance", "1e-9", "--json", str(tmp_path / "replay.json")]) == 0
    report = json.loads((tmp_path / "replay.json").read_text())
    assert report["compared"] >= steps - 1 and report["max_abs_diff_mps"] <= 1e-9
    assert not report["differing"] and "agree" in capsys.readouterr().out
