"""A run killed at any moment (SIGKILL) or stopped with Ctrl-C (SIGINT) loses no finished trial."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import optuna
import yaml
from conftest import base_data
from optuna.trial import TrialState

from tuning.storage import open_storage

SPHERE = Path(__file__).with_name("sphere.py")


def _config(tmp_path: Path, generations: int, n_jobs: int = 1) -> tuple[Path, Path]:
    data = base_data(tmp_path, search={"generations": generations, "population": 5},
                     n_jobs=n_jobs)
    path = tmp_path / "c.yaml"
    path.write_text(yaml.safe_dump(data))
    return path, tmp_path / "results" / "sphere"


def _trials(run_dir: Path) -> list[optuna.trial.FrozenTrial]:
    if not (run_dir / "journal.log").exists():
        return []
    try:
        study = optuna.load_study(study_name="sphere", storage=open_storage(None, run_dir))
    except KeyError:  # the study is not created yet
        return []
    return study.get_trials(deepcopy=False)


def _start(config: Path, env: dict[str, str], delay: float,
           new_session: bool = False) -> subprocess.Popen:
    return subprocess.Popen([sys.executable, str(SPHERE), str(config), "--delay", str(delay)],
                            env=env, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE,
                            start_new_session=new_session)


def _wait_for(run_dir: Path, n_complete: int, proc: subprocess.Popen, timeout: float = 60) -> None:
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        done = sum(t.state == TrialState.COMPLETE for t in _trials(run_dir))
        if done >= n_complete:
            return
        assert proc.poll() is None, proc.stderr.read().decode() if proc.stderr else ""
        time.sleep(0.05)
    raise AssertionError(f"fewer than {n_complete} complete trials after {timeout} s")


def test_kill_9_at_random_moments_then_resume(tmp_path: Path, subprocess_env) -> None:
    config, run_dir = _config(tmp_path, generations=8)
    budget = 1 + 8 * 5
    rng = np.random.default_rng(0)
    finished: dict[int, float] = {}
    counts, left_running = [], 0
    for kill in range(3):
        proc = _start(config, subprocess_env, delay=0.02)
        _wait_for(run_dir, len(finished) + 2, proc)
        time.sleep(float(rng.uniform(0.0, 0.15)))  # land anywhere: ask, evaluate, tell
        proc.send_signal(signal.SIGKILL)
        proc.wait(timeout=10)
        assert proc.returncode == -signal.SIGKILL, f"run {kill} ended before the kill"
        trials = _trials(run_dir)
        now = {t.number: t.value for t in trials if t.state == TrialState.COMPLETE}
        assert all(now.get(n) == v for n, v in finished.items()), "a finished trial changed"
        finished = now
        counts.append(len(now))
        left_running += sum(t.state == TrialState.RUNNING for t in trials)
    assert counts == sorted(counts)
    assert left_running > 0, "no kill landed inside a generation; the test proved nothing"
    proc = _start(config, subprocess_env, delay=0.0)
    assert proc.wait(timeout=120) == 0, proc.stderr.read().decode()
    trials = _trials(run_dir)
    numbers = [t.number for t in trials]
    assert numbers == list(range(len(trials))), "lost or duplicated trial numbers"
    assert {t.state for t in trials} <= {TrialState.COMPLETE, TrialState.FAIL}
    complete = {t.number: t.value for t in trials if t.state == TrialState.COMPLETE}
    assert len(complete) == budget
    assert all(complete[n] == v for n, v in finished.items())
    assert json.loads((run_dir / "metrics.json").read_text())["n_complete"] == budget


def test_ctrl_c_finishes_the_generation_and_exports(tmp_path: Path, subprocess_env) -> None:
    # Two processes per generation, and SIGINT to the whole process group, as a terminal sends.
    config, run_dir = _config(tmp_path, generations=50, n_jobs=2)
    proc = subprocess.Popen([sys.executable, str(SPHERE), "fuzzynav", "--delay", "0.1", "tune",
                             str(config), "--no-progress"], env=subprocess_env,
                            stdout=subprocess.DEVNULL, stderr=subprocess.PIPE,
                            start_new_session=True)
    _wait_for(run_dir, 6, proc)
    os.killpg(proc.pid, signal.SIGINT)
    assert proc.wait(timeout=60) == 130, proc.stderr.read().decode()  # and still exported:
    trials = _trials(run_dir)
    assert all(t.state == TrialState.COMPLETE for t in trials)
    assert (len(trials) - 1) % 5 == 0 and len(trials) < 1 + 50 * 5
    metrics = json.loads((run_dir / "metrics.json").read_text())
    assert metrics["interrupted"] and metrics["n_complete"] == len(trials)
    assert (run_dir / "controller.json").is_file()


def _run_to_the_end(config: Path, env: dict[str, str], run_dir: Path) -> None:
    proc = _start(config, env, delay=0.0)
    assert proc.wait(timeout=120) == 0, proc.stderr.read().decode()


def test_a_run_killed_anywhere_resumes_to_the_uninterrupted_controller(
        tmp_path: Path, subprocess_env) -> None:
    generations = 10
    reference = tmp_path / "reference"
    reference.mkdir()
    config, ref_dir = _config(reference, generations)
    _run_to_the_end(config, subprocess_env, ref_dir)
    killed = tmp_path / "killed"
    killed.mkdir()
    config, run_dir = _config(killed, generations)
    rng = np.random.default_rng(1)
    landed = {"creating": 0, "evaluating": 0}
    for _ in range(14):
        if landed["creating"] and landed["evaluating"] and sum(landed.values()) >= 4:
            break
        done = sum(t.state == TrialState.COMPLETE for t in _trials(run_dir))
        if done >= 1 + (generations - 2) * 5:
            break  # leave the last generations to the final run
        proc = subprocess.Popen([sys.executable, str(SPHERE), str(config), "--delay", "0.08",
                                 "--create-delay", "0.03"], env=subprocess_env,
                                stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
        _wait_for(run_dir, done + 1, proc)
        time.sleep(float(rng.uniform(0.0, 0.25)))  # making a generation or evaluating it
        proc.send_signal(signal.SIGKILL)
        proc.wait(timeout=10)
        assert proc.returncode == -signal.SIGKILL
        trials = _trials(run_dir)
        last = max(t.user_attrs.get("generation", 0) for t in trials)
        slots = [t for t in trials if t.user_attrs.get("generation", last) == last]
        if len(slots) < 5 or any(set(t.params) != {"c0", "c1", "c2", "c3"} for t in slots):
            landed["creating"] += 1
        elif any(t.state == TrialState.RUNNING for t in slots):
            landed["evaluating"] += 1
    assert landed["creating"] and landed["evaluating"], landed
    _run_to_the_end(config, subprocess_env, run_dir)
    assert (run_dir / "controller.json").read_bytes() == (ref_dir / "controller.json").read_bytes()
    ours, theirs = (json.loads((d / "metrics.json").read_text()) for d in (run_dir, ref_dir))
    for split in ("validation", "test"):
        assert ours[split] == theirs[split]
    assert ours["selected"] == theirs["selected"]
    assert json.loads((run_dir / "run.json").read_text())["resumed"] is True
    assert json.loads((ref_dir / "run.json").read_text())["resumed"] is False
    by_slot = {}
    for t in _trials(ref_dir):
        by_slot[(t.user_attrs["generation"], t.user_attrs.get("index", 0))] = (t.params, t.value)
    resumed = {(t.user_attrs["generation"], t.user_attrs.get("index", 0)): (t.params, t.value)
               for t in _trials(run_dir) if t.state == TrialState.COMPLETE}
    assert resumed == by_slot


def _children(pid: int) -> list[int]:
    out = []
    for stat in Path("/proc").glob("[0-9]*/stat"):
        try:
            fields = stat.read_text().rsplit(")", 1)[1].split()
        except OSError:
            continue
        if int(fields[1]) == pid:
            out.append(int(stat.parent.name))
    return out


def _alive(pid: int) -> bool:
    try:
        state = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0]
    except OSError:
        return False
    return state != "Z"


def test_worker_processes_do_not_outlive_a_killed_run(tmp_path: Path, subprocess_env) -> None:
    config, run_dir = _config(tmp_path, generations=50, n_jobs=2)
    proc = _start(config, subprocess_env, delay=0.3)
    _wait_for(run_dir, 6, proc)
    workers = [p for p in _children(proc.pid)
               if b"loky" in Path(f"/proc/{p}/cmdline").read_bytes()
               or b"joblib" in Path(f"/proc/{p}/cmdline").read_bytes()]
    assert workers, "no worker processes found"
    proc.send_signal(signal.SIGKILL)
    proc.wait(timeout=10)
    end = time.monotonic() + 60
    while any(_alive(p) for p in workers):
        assert time.monotonic() < end, "worker processes still alive a minute after the kill"
        time.sleep(0.5)
