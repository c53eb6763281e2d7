from __future__ import annotations

import hashlib
import json
import re
import subprocess
import sys
import time
from pathlib import Path

import optuna
import yaml
from conftest import base_data
from sphere import sphere_objective

import tuning.objective
from fuzzynav.cli import main
from tuning.config import load_config
from tuning.run import run_tuning
from tuning.storage import open_storage

SPHERE = Path(__file__).with_name("sphere.py")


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


def _cli(args: list[str], env: dict[str, str], **kwargs) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, str(SPHERE), "fuzzynav", *args], env=env,
                          capture_output=True, text=True, timeout=120, **kwargs)


def test_tune_writes_runs_name_by_default_and_never_results(tmp_path: Path,
                                                             subprocess_env) -> None:
    data = base_data(tmp_path, search={"generations": 1})
    del data["results_dir"]
    (tmp_path / "configs").mkdir()
    (tmp_path / "configs" / "sphere.yaml").write_text(yaml.safe_dump(data))
    proc = _cli(["tune", "configs/sphere.yaml"], subprocess_env, cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr
    assert (tmp_path / "runs" / "sphere" / "controller.json").is_file()
    assert not (tmp_path / "results").exists()


def test_outputs_are_one_consistent_set_and_exported_once(make_config, tmp_path: Path,
                                                           subprocess_env) -> None:
    path = tmp_path / "c.yaml"
    path.write_text(yaml.safe_dump(base_data(tmp_path, search={"generations": 2})))
    first = _cli(["tune", str(path)], subprocess_env)
    assert first.returncode == 0, first.stderr
    out = tmp_path / "results" / "sphere"
    run = json.loads((out / "run.json").read_text())
    metrics = json.loads((out / "metrics.json").read_text())
    assert run["run_id"] == metrics["run_id"] and run["run_id"] in (out / "report.md").read_text()
    assert {"controller.json", "metrics.json", "report.md", "history.png"} <= set(run["outputs"])
    for name, digest in run["outputs"].items():
        assert hashlib.sha256((out / name).read_bytes()).hexdigest() == digest, name
    assert not list(out.glob(".export-*")) and not list(out.glob(".*.tmp"))
    exported = [*run["outputs"], "run.json"]
    before = {name: (out / name).stat().st_mtime_ns for name in exported}
    again = _cli(["tune", str(path)], subprocess_env)
    assert again.returncode == 0 and "nothing to do" in again.stderr
    assert {name: (out / name).stat().st_mtime_ns for name in exported} == before
    (out / "metrics.json").write_text("{}")  # a mixed set (a kill mid-export) is exported again
    third = _cli(["tune", str(path)], subprocess_env)
    assert third.returncode == 0 and "nothing to do" not in third.stderr
    assert json.loads((out / "metrics.json").read_text())["run_id"] == json.loads(
        (out / "run.json").read_text())["run_id"]


def test_a_second_tune_on_the_same_folder_refuses(tmp_path: Path, subprocess_env) -> None:
    path = tmp_path / "c.yaml"
    path.write_text(yaml.safe_dump(base_data(tmp_path, search={"generations": 40})))
    first = subprocess.Popen([sys.executable, str(SPHERE), "fuzzynav", "--delay", "0.2", "tune",
                              str(path), "--no-progress"], env=subprocess_env,
                             stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
    out = tmp_path / "results" / "sphere"
    try:
        end = time.monotonic() + 60
        while not (out / "config.yaml").exists():
            assert time.monotonic() < end and first.poll() is None
            time.sleep(0.05)
        second = _cli(["tune", str(path)], subprocess_env)
        assert second.returncode == 2
        assert f"{out} is in use by another fuzzynav tune (pid {first.pid})" in second.stderr
        assert "its own --out and the same --storage and --study" in second.stderr
        assert len(second.stderr.strip().splitlines()) == 1
    finally:
        first.kill()
        first.wait()


def test_a_torn_last_journal_line_is_cut_off_with_a_backup(make_config, tmp_path: Path,
                                                           subprocess_env) -> None:
    path = tmp_path / "c.yaml"
    path.write_text(yaml.safe_dump(base_data(tmp_path, search={"generations": 1})))
    assert _cli(["tune", str(path)], subprocess_env).returncode == 0
    out = tmp_path / "results" / "sphere"
    journal = out / "journal.log"
    whole = journal.read_bytes()
    fragment = b'{"op_code": 6, "worker_id": "x", "trial_id": 3, "state": 1, "val'
    journal.write_bytes(whole + fragment)
    (out / "journal.log.lock0123abcd.rename").write_text("")  # left by a killed writer
    path.write_text(yaml.safe_dump(base_data(tmp_path, search={"generations": 2})))
    proc = _cli(["tune", str(path)], subprocess_env)
    assert proc.returncode == 0, proc.stderr
    assert f"{journal}: the last line was cut ({len(fragment)} bytes" in proc.stderr
    backups = list(out.glob("journal.log.torn-*"))
    assert len(backups) == 1 and backups[0].read_bytes() == whole + fragment
    assert journal.read_bytes().startswith(whole) and journal.read_bytes().endswith(b"\n")
    assert not list(out.glob("journal.log.lock*"))
    study = optuna.load_study(study_name="sphere", storage=open_storage(None, out))
    assert sum(t.state == optuna.trial.TrialState.COMPLETE for t in study.trials) == 13


def test_tune_with_stderr_piped_prints_progress_for_every_phase(tmp_path: Path,
                                                                 subprocess_env) -> None:
    config = tmp_path / "c.yaml"
    config.write_text(yaml.safe_dump(base_data(tmp_path, search={"generations": 3})))
    env = {**subprocess_env, "FUZZYNAV_PROGRESS_S": "0"}
    proc = subprocess.run([sys.executable, str(SPHERE), "fuzzynav", "tune",
                           str(config)], env=env, capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0, proc.stderr
    lines = proc.stderr.splitlines()
    search = [line for line in lines if line.startswith("sphere: ")]
    assert search[0] == "sphere: 0/19 trials (0%), elapsed 0s"
    assert any("generation 2, best " in line and ", mean " in line and "ETA " in line
               for line in search), search
    assert search[-1].startswith("sphere: 19/19 trials (100%)") and search[-1].endswith("(done)")
    assert any(re.fullmatch(r"validation: \d+ controllers x 6 scenarios \.\.\.", line)
               for line in lines), lines
    for start in ("test: 2 controllers x 8 scenarios ...", "pictures ..."):
        assert start in lines, lines
    assert "\r" not in proc.stderr and "\x1b" not in proc.stderr
