from __future__ import annotations

import json
from pathlib import Path

import optuna
import yaml
from conftest import base_data
from sphere import sphere_objective

import tuning.objective
from fuzzynav.cli import main
from tuning.config import load_config
from tuning.run import run_tuning


def test_a_run_writes_every_output(make_config) -> None:
    config = make_config(search={"generations": 3})
    result = run_tuning(config, sphere_objective(config), progress=False)
    out = result.run_dir
    for name in ("config.yaml", "journal.log", "metrics.json", "report.md", "run.json",
                 "history.png", "controller.json"):
        assert (out / name).is_file(), name
    assert load_config(out / "config.yaml") == config
    metrics = json.loads((out / "metrics.json").read_text())
    assert metrics["n_complete"] == config.search.budget and not metrics["interrupted"]
    assert metrics["test"]["tuned"]["n_scenarios"] == 8
    assert metrics["validation"]["baseline"]["n_scenarios"] == 6
    # chosen on validation among the best trials and the warm start, so never worse there
    assert metrics["validation"]["tuned"]["cost"] <= metrics["validation"]["baseline"]["cost"]
    assert "trial 0" in metrics["validation"]["candidates"]
    assert metrics["selected"] == f"trial {metrics['selected_trial']}"
    run = json.loads((out / "run.json").read_text())
    assert run["versions"]["optuna"] == optuna.__version__ and run["versions"]["numpy"]
    assert run["seeds"]["validation"] == 2 and len(run["seeds"]["generations"]) == 4
    report = (out / "report.md").read_text()
    assert "| test | tuned | 8 |" in report and "| validation | baseline | 6 |" in report
    controller = json.loads((out / "controller.json").read_text())
    assert set(controller["coordinates"]) == {"c0", "c1", "c2", "c3"}
    assert (out / "history.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_recombined_means_are_validated_and_can_be_exported(make_config) -> None:
    config = make_config(search={"generations": 3, "n_validate": 0, "mean_windows": [1, 3]})
    result = run_tuning(config, sphere_objective(config), progress=False)
    metrics = json.loads((result.run_dir / "metrics.json").read_text())
    candidates = metrics["validation"]["candidates"]
    assert candidates == ["mean of generation 3", "mean of generations 1-3", "trial 0"]
    assert len(metrics["validation"]["candidate_costs"]) == 3
    assert metrics["selected"] in candidates
    assert metrics["validation"]["tuned"]["cost"] == min(metrics["validation"]["candidate_costs"])
    assert result.selection is not None and result.selection.label == metrics["selected"]
    if metrics["selected_trial"] is None:  # a mean: no training row of its own
        assert metrics["train"]["tuned"] == {}
    report = (result.run_dir / "report.md").read_text()
    assert f"Selected {metrics['selected']} of" in report


def test_nsga2_run_exports_the_pareto_set(make_config) -> None:
    config = make_config(search={"generations": 3, "sampler": "nsga2",
                                 "objectives": ["path_ratio", "clearance"]})
    result = run_tuning(config, sphere_objective(config), progress=False)
    pareto = json.loads((result.run_dir / "pareto.json").read_text())
    assert pareto["objectives"] == ["path_ratio", "clearance"]
    front = pareto["trials"]
    assert len(front) >= 2
    numbers = {t["number"] for t in front}
    assert numbers == {t.number for t in result.outcome.study.best_trials}
    # no member of the set dominates another
    for a in front:
        for b in front:
            assert not (all(x <= y for x, y in zip(a["values"], b["values"], strict=True))
                        and a["values"] != b["values"])
    assert (result.run_dir / "pareto.png").is_file()
    assert json.loads((result.run_dir / "metrics.json").read_text())["selected_trial"] in numbers


def test_cli_tune_runs_and_resumes(tmp_path: Path, monkeypatch, capsys) -> None:
    path = tmp_path / "c.yaml"
    path.write_text(yaml.safe_dump(base_data(tmp_path, search={"generations": 2})))
    monkeypatch.setattr(tuning.objective, "build_objective", sphere_objective)
    out = tmp_path / "elsewhere" / "run1"
    args = ["tune", str(path), "--out", str(out), "--seed", "3", "--n-jobs", "1",
            "--no-progress"]
    assert main(args) == 0
    assert "13 complete trials in study 'sphere'" in capsys.readouterr().err
    assert load_config(out / "config.yaml").search.seed == 3
    assert main(args) == 0  # resumes a finished study: nothing new to evaluate
    study = optuna.load_study(study_name="sphere",
                              storage=optuna.storages.JournalStorage(
                                  optuna.storages.journal.JournalFileBackend(
                                      str(out / "journal.log"))))
    assert len(study.trials) == 13


def test_cli_reports_a_bad_config(tmp_path: Path, capsys) -> None:
    path = tmp_path / "c.yaml"
    path.write_text(yaml.safe_dump(base_data(tmp_path, search={"population": 2})))
    assert main(["tune", str(path)]) == 2
    assert "search.population must be >= 4, got 2" in capsys.readouterr().err


def test_cli_benchmark_times_one_generation(tmp_path: Path, monkeypatch, capsys) -> None:
    path = tmp_path / "c.yaml"
    path.write_text(yaml.safe_dump(base_data(tmp_path)))
    monkeypatch.setattr(tuning.objective, "build_objective", sphere_objective)
    assert main(["tune", str(path), "--benchmark"]) == 0
    out = capsys.readouterr().out
    assert "one generation (6 candidates x 4 scenarios)" in out and "speedup" in out
    assert not (tmp_path / "results" / "sphere").exists()  # nothing tuned, nothing written
