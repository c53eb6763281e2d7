"""``fuzzynav drive --log x.mcap`` on the emulated robot (paper scenario c): the log opens with
the mcap reader, every message decodes, and ``fuzzynav replay`` reproduces its commands to
1e-9."""

from __future__ import annotations

import json
from collections import Counter

import pytest
from hardware_rig import close_rig, make_rig

pytest.importorskip("mcap_ros2")

from mcap.reader import make_reader  # noqa: E402
from mcap_ros2.decoder import DecoderFactory  # noqa: E402

from fuzzynav.cli import main  # noqa: E402
from fuzzynav.controller_file import ControllerFile, save_controller  # noqa: E402
from fuzzynav.controllers import paper_baseline  # noqa: E402
from fuzzynav.params import ControllerLimits  # noqa: E402
from fuzzynav.robot import LidarParams  # noqa: E402
from fuzzynav.sim.scenarios import get_scenario  # noqa: E402

TIME_SCALE = 3.0  # simulated seconds per real second


def test_drive_writes_an_mcap_log_that_replays_to_1e9(tmp_path, capsys) -> None:
    controller = tmp_path / "paper_baseline.json"
    save_controller(controller, ControllerFile.from_params(paper_baseline(), ControllerLimits()))
    world = get_scenario("paper_c")(1)
    rig = make_rig(world, scale=TIME_SCALE, lidar_params=LidarParams(), rng=None)
    log_path = tmp_path / "x.mcap"
    (wx, wy), (gx, gy) = world.waypoints[0]
    try:
        code = main(["drive", str(controller), "--lidar", rig.lidar.port,
                     "--motors", rig.board.port, "--waypoint", f"{wx},{wy}",
                     "--goal", f"{gx},{gy}", "--log", str(log_path),
                     "--time-scale", str(TIME_SCALE), "--board-watchdog", "1.0",
                     "--max-time", "120"])
    finally:
        close_rig(rig)
    assert code == 0
    counts: Counter[str] = Counter()
    with log_path.open("rb") as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        for _schema, channel, _message, decoded in reader.iter_decoded_messages():
            counts[channel.topic] += 1
            if channel.topic == "/fuzzynav/mode":
                last_mode = decoded.data
        notes = {m.name: m.metadata for m in reader.iter_metadata()}
    steps = counts["/scan"]
    assert steps > 100 and counts["/wheel_cmd"] == counts["/joint_states"] == steps
    assert counts["/fuzzynav/zones"] == steps and counts["/fuzzynav/route"] == 1
    assert last_mode == "ARRIVED"
    assert json.loads(notes["drive_stop"]["reason"]) == "arrived"
    capsys.readouterr()
    assert main(["replay", str(log_path), "--controller", str(controller),
                 "--tolerance", "1e-9", "--json", str(tmp_path / "replay.json")]) == 0
    report = json.loads((tmp_path / "replay.json").read_text())
    assert report["compared"] >= steps - 1 and report["max_abs_diff_mps"] <= 1e-9
    assert not report["differing"] and "agree" in capsys.readouterr().out
