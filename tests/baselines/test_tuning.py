"""``fuzzynav tune-baseline dwa|mppi``: the study loop over a baseline's weights, at a tiny
budget."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
import yaml

from fuzzynav.baselines import MppiCodec, load_dwa_weights, load_mppi_weights
from fuzzynav.cli import main
from tuning.baseline_tuning import BaselineEpisodes, build_baseline_objective
from tuning.config import load_config


def _config(tmp_path: Path) -> Path:
    data = {
        "name": "tiny",
        "results_dir": str(tmp_path / "results"),
        "scenarios": {"generators": [{"type": "paper_a"}],
                      "train": {"count": 2, "seed": 1, "resample": True},
                      "validation": {"count": 2, "seed": 2}, "test": {"count": 2, "seed": 3}},
        "lidar": {"n_beams": 16},
        "simulation": {"max_time_s": 2.0, "perception": {"n_slots": 3}},
        "search": {"sampler": {"type": "cmaes", "sigma0": 0.2}, "generations": 1,
                   "population": 4, "n_validate": 2},
        "n_jobs": 1,
    }
    path = tmp_path / "tiny.yaml"
    path.write_text(yaml.safe_dump(data))
    return path


def _no_constant(name: str) -> None:
    raise AssertionError(f"{name} in a JSON file")


@pytest.mark.parametrize("name", ["dwa", "mppi"])
def test_episodes_follow_the_contract(tmp_path: Path, name: str) -> None:
    objective = build_baseline_objective(load_config(_config(tmp_path)), name)
    episodes: BaselineEpisodes = objective.episodes
    X = np.stack([objective.x0, np.full(len(objective.names), 0.3)])
    seeds = np.array([11, 12], dtype=np.uint64)
    both = episodes(X, seeds, np.zeros(2, int))
    alone = episodes(X[1:], seeds[1:], np.zeros(1, int))
    assert both["path_ratio"].shape == (2, 2)
    for key, value in alone.items():
        np.testing.assert_array_equal(value[0], both[key][1, 1], err_msg=key)


@pytest.mark.parametrize("name", ["dwa", "mppi"])
def test_batched_population_equals_each_candidate_alone(tmp_path: Path, name: str) -> None:
    path = _config(tmp_path)
    data = yaml.safe_load(path.read_text())
    data["scenarios"]["generators"] = [{"type": "paper_a"}, {"type": "warehouse"}]
    data["simulation"]["max_time_s"] = 8.0  # long enough for the weights to matter
    path.write_text(yaml.safe_dump(data))
    objective = build_baseline_objective(load_config(path), name)
    episodes: BaselineEpisodes = objective.episodes
    X = np.vstack([objective.x0, np.random.default_rng(0).random((2, len(objective.names)))])
    seeds, kinds = np.array([11, 12], dtype=np.uint64), np.array([0, 1])
    population = episodes(X, seeds, kinds)  # one rollout of 3 x 2 episodes
    assert len(np.unique(population["smoothness"][:, 0])) == 3  # the candidates differ
    for i, x in enumerate(X):
        alone = episodes(x[None], seeds, kinds)  # one rollout of 1 x 2 episodes
        for key, value in alone.items():
            np.testing.assert_allclose(population[key][i], value[0], rtol=0, atol=1e-12,
                                       err_msg=key)


def test_tune_baseline_writes_valid_weights_and_resumes(tmp_path: Path) -> None:
    config = _config(tmp_path)
    assert main(["tune-baseline", "dwa", str(config), "--no-progress"]) == 0
    run_dir = tmp_path / "results" / "tiny"
    weights = load_dwa_weights(run_dir / "dwa.json")
    assert weights is not None
    doc = json.loads((run_dir / "dwa.json").read_text(), parse_constant=_no_constant)
    assert doc["provenance"]["complete_trials"] == 5  # warm start + 1 generation of 4
    assert (run_dir / "dwa-journal.log").is_file()
    report = (run_dir / "dwa-report.md").read_text()
    for heading in ("## validation (2 scenarios)", "## test (2 scenarios)", "| success rate |",
                    "| collision rate |", "| path-length ratio |", "| horizon_s |"):
        assert heading in report, heading
    assert not (run_dir / "journal.log").exists()  # the controller's study is not touched
    assert main(["tune-baseline", "dwa", str(config), "--no-progress"]) == 0
    doc = json.loads((run_dir / "dwa.json").read_text())
    assert doc["provenance"]["complete_trials"] == 5  # resumed a finished study: no new trials


def test_tune_baseline_validates_the_recombined_mean(tmp_path: Path) -> None:
    path = _config(tmp_path)
    data = yaml.safe_load(path.read_text())
    data["search"].update({"n_validate": 0, "mean_windows": [1]})
    path.write_text(yaml.safe_dump(data))
    assert main(["tune-baseline", "dwa", str(path), "--no-progress"]) == 0
    run_dir = tmp_path / "results" / "tiny"
    provenance = json.loads((run_dir / "dwa.json").read_text())["provenance"]
    assert provenance["selected"] in ("mean of generation 1", "defaults")
    assert provenance["trial"] is None and provenance["train_cost"] is None
    report = (run_dir / "dwa-report.md").read_text()
    assert ("selected mean of generation 1 on" in report
            or "selected the default weights on" in report)


def test_benchmark_times_a_generation_beside_the_controllers(tmp_path: Path, capsys) -> None:
    assert main(["tune-baseline", "dwa", str(_config(tmp_path)), "--benchmark"]) == 0
    out = capsys.readouterr().out
    assert "one generation (4 candidates x 2 scenarios, 1 process(es)): dwa " in out
    assert "fuzzy controller" in out
    assert not (tmp_path / "results" / "tiny" / "dwa-journal.log").exists()


def test_tune_baseline_mppi_writes_valid_weights(tmp_path: Path) -> None:
    config = _config(tmp_path)
    assert main(["tune-baseline", "mppi", str(config), "--no-progress"]) == 0
    run_dir = tmp_path / "results" / "tiny"
    weights = load_mppi_weights(run_dir / "mppi.json")
    doc = json.loads((run_dir / "mppi.json").read_text(), parse_constant=_no_constant)
    assert doc["format"] == "fuzzynav-mppi/1"
    assert doc["provenance"]["baseline"] == "mppi"
    assert doc["provenance"]["complete_trials"] == 5  # warm start + 1 generation of 4
    assert MppiCodec().decode(np.asarray(doc["provenance"]["unit_vector"])) == weights
    assert (run_dir / "mppi-journal.log").is_file()
    assert not (run_dir / "dwa-journal.log").exists()
    report = (run_dir / "mppi-report.md").read_text()
    for heading in ("# mppi: tuned weights", "## test (2 scenarios)", "| temperature |",
                    "| twirling_weight |"):
        assert heading in report, heading
