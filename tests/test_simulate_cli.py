"""``fuzzynav simulate`` draws a scenario, with the baseline or a controller file."""

from __future__ import annotations

import pytest

from fuzzynav.cli import main
from fuzzynav.controller_file import ControllerFile, save_controller
from fuzzynav.controllers import paper_baseline
from fuzzynav.params import ControllerLimits


def test_simulate_draws_the_baseline(tmp_path, capsys):
    out = tmp_path / "a.png"
    assert main(["simulate", "paper_a", "--max-time", "3", "--out", str(out)]) == 0
    assert out.stat().st_size > 10_000
    assert "paper_a (seed 0), paper baseline: timed out" in capsys.readouterr().out


def test_simulate_a_controller_file_with_a_gif(tmp_path):
    path = tmp_path / "c.json"
    save_controller(path, ControllerFile.from_params(paper_baseline(), ControllerLimits()))
    out = tmp_path / "c.png"
    assert main(["simulate", "paper_c", "--controller", str(path), "--max-time", "2",
                 "--out", str(out), "--gif"]) == 0
    assert out.exists() and out.with_suffix(".gif").stat().st_size > 0


def test_unknown_scenario_and_bad_file_are_clear_errors(tmp_path, capsys):
    assert main(["simulate", "office"]) == 2
    assert "unknown scenario 'office'" in capsys.readouterr().err
    bad = tmp_path / "bad.json"
    bad.write_text("{}")
    assert main(["simulate", "paper_a", "--controller", str(bad)]) == 2
    assert "format" in capsys.readouterr().err


def test_simulate_a_map_config_draws_the_map(tmp_path, capsys):
    config = tmp_path / "floor.yaml"
    config.write_text("name: f\nscenarios:\n  generators:\n    - type: map\n"
                      "      n_people: 0\n      n_forklifts: 0\n      n_pallets: 0\n")
    out = tmp_path / "f.png"
    assert main(["simulate", str(config), "--max-time", "2", "--out", str(out)]) == 0
    assert out.stat().st_size > 10_000
    assert "floor.yaml (seed 0), paper baseline" in capsys.readouterr().out
    bad = tmp_path / "bad.yaml"
    bad.write_text("name: f\nscenarios:\n  generators:\n    - type: map\n"
                   "      map: nowhere.yaml\n")
    assert main(["simulate", str(bad)]) == 2
    assert "no such file" in capsys.readouterr().err


def test_simulate_a_config_drives_its_simulation_settings(tmp_path, capsys):
    """A config's `simulation` section (time limit, noise, randomisation, people's model) is the
    episode's, as in `fuzzynav evaluate`; --max-time still overrides its time limit."""
    config = tmp_path / "short.yaml"
    config.write_text("name: s\nscenarios:\n  generators:\n    - type: paper_a\n"
                      "simulation:\n  max_time_s: 2.5\n")
    out = tmp_path / "s.png"
    assert main(["simulate", str(config), "--out", str(out)]) == 0
    assert "short.yaml (seed 0), paper baseline: timed out at 2.5 s" in capsys.readouterr().out
    assert main(["simulate", str(config), "--max-time", "1.5", "--out", str(out)]) == 0
    assert "timed out at 1.5 s" in capsys.readouterr().out
    config.write_text("name: s\nscenarios:\n  generators:\n    - type: paper_a\n"
                      "simulation:\n  max_time_s: -1\n")
    assert main(["simulate", str(config)]) == 2
    assert "simulation.max_time_s" in capsys.readouterr().err


def test_without_the_application_a_config_gives_its_first_generator(tmp_path, capsys,
                                                                     monkeypatch):
    """The library alone (no `fuzzynav.configs` reader installed) still draws a config's first
    generator, checked field by field."""
    import importlib.metadata

    monkeypatch.setattr(importlib.metadata, "entry_points", lambda **_: [])
    config = tmp_path / "alone.yaml"
    config.write_text("name: s\nscenarios:\n  generators:\n    - type: paper_a\n")
    assert main(["simulate", str(config), "--max-time", "2", "--out", str(tmp_path / "a.png")]) == 0
    assert "alone.yaml (seed 0), paper baseline: timed out at 2.0 s" in capsys.readouterr().out
    config.write_text("name: s\nscenarios:\n  generators:\n    - type: paper_a\n      speed: 1\n")
    assert main(["simulate", str(config)]) == 2
    assert "scenarios.generators[0]" in capsys.readouterr().err


def test_simulate_warehouse_drives_the_shipped_controller_into_an_output_folder(
        tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    assert main(["simulate", "warehouse", "--max-time", "3", "--gif"]) == 0
    out = capsys.readouterr()
    assert "results/warehouse/controller.json" in out.out
    assert (tmp_path / "simulations" / "warehouse-seed0.png").stat().st_size > 10_000
    assert (tmp_path / "simulations" / "warehouse-seed0.gif").stat().st_size > 0
    # off a terminal the GIF's progress is plain lines, the last one at 100 %
    lines = [ln for ln in out.err.splitlines() if "frame" in ln]
    assert lines and lines[-1].endswith("(100 %)") and "\r" not in out.err
    assert main(["simulate", "warehouse", "--max-time", "3", "--baseline"]) == 0
    assert "paper baseline" in capsys.readouterr().out


def test_simulate_writes_an_mcap_log(tmp_path):
    pytest.importorskip("mcap_ros2")
    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory

    log = tmp_path / "c.mcap"
    assert main(["simulate", "paper_c", "--max-time", "2", "--out", str(tmp_path / "c.png"),
                 "--log", str(log)]) == 0
    with log.open("rb") as f:
        topics = {channel.topic for _s, channel, _m, _d in
                  make_reader(f, decoder_factories=[DecoderFactory()]).iter_decoded_messages()}
    assert {"/scan", "/odom", "/ground_truth/odom", "/fuzzynav/zones", "/cmd_vel"} <= topics
