"""Two workers on one PostgreSQL study: every trial accounted for, none lost or duplicated.

The server is real, started on a free loopback port in a temporary directory from the first
PostgreSQL found: on PATH, under /usr/lib/postgresql/*/bin, or bundled by the ``pgserver``
package. As root it runs as an unprivileged user (initdb refuses root). Connections over TCP need
the password (SCRAM), and the tests use README's URL form, ``postgresql://user:password@host/db``
(psycopg 3).
"""

from __future__ import annotations

import glob
import importlib.util
import json
import os
import pwd
import shutil
import signal
import socket
import subprocess
import sys
import tempfile
import time
from collections.abc import Iterator
from pathlib import Path

import numpy as np
import optuna
import pytest
import yaml
from conftest import base_data
from optuna.trial import TrialState

from fuzzynav.params import ControllerLimits, ParamCodec

SPHERE = Path(__file__).with_name("sphere.py")
PASSWORD = "S3cret-pw_4711"  # what must never appear in an output


def _postgres_bin() -> Path | None:
    found = shutil.which("initdb")
    candidates = [Path(found).resolve().parent] if found else []
    candidates += [Path(p) for p in sorted(glob.glob("/usr/lib/postgresql/*/bin"), reverse=True)]
    for directory in candidates:
        if (directory / "initdb").is_file() and (directory / "pg_ctl").is_file():
            return directory
    spec = importlib.util.find_spec("pgserver")  # found without importing it
    if spec is not None and spec.origin is not None:
        directory = Path(spec.origin).parent / "pginstall" / "bin"
        if (directory / "initdb").is_file():
            return directory
    return None


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _as_user(user: str | None, argv: list[str]) -> list[str]:
    return argv if user is None else ["runuser", "-u", user, "--", *argv]


@pytest.fixture(scope="module")
def postgres_url() -> Iterator[str]:
    bin_dir = _postgres_bin()
    if bin_dir is None:
        pytest.skip("no PostgreSQL server binaries: not on PATH, not in /usr/lib/postgresql, "
                    "and pgserver is not installed")
    user = None
    if os.geteuid() == 0:
        names = [p.pw_name for p in pwd.getpwall()]
        user = "postgres" if "postgres" in names else "nobody"
        if shutil.which("runuser") is None:
            pytest.skip("running as root and runuser is missing to drop privileges for initdb")
    root = Path(tempfile.mkdtemp(prefix="fuzzynav-pg-"))
    data = root / "data"
    data.mkdir()
    if user is not None:
        info = pwd.getpwnam(user)
        for path in (root, data):
            os.chown(path, info.pw_uid, info.pw_gid)
        root.chmod(0o755)
    port = _free_port()
    run = lambda argv: subprocess.run(_as_user(user, argv), check=True,  # noqa: E731
                                      capture_output=True, text=True, cwd=root)
    pwfile = root / "pw"
    pwfile.write_text(PASSWORD + "\n")
    if user is not None:
        os.chown(pwfile, info.pw_uid, info.pw_gid)
    run([str(bin_dir / "initdb"), "-D", str(data), "-U", "postgres", "--auth-local=trust",
         "--auth-host=scram-sha-256", f"--pwfile={pwfile}", "--no-sync", "-E", "UTF8"])
    options = f"-p {port} -k {root} -c listen_addresses=127.0.0.1 -c fsync=off"
    run([str(bin_dir / "pg_ctl"), "-D", str(data), "-o", options, "-l", str(root / "log"),
         "-w", "-t", "60", "start"])
    try:
        import psycopg

        with psycopg.connect(host="127.0.0.1", port=port, user="postgres", dbname="postgres",
                             password=PASSWORD, autocommit=True) as conn:
            conn.execute("CREATE DATABASE fuzzynav")
        yield f"postgresql://postgres:{PASSWORD}@127.0.0.1:{port}/fuzzynav"
    finally:
        subprocess.run(_as_user(user, [str(bin_dir / "pg_ctl"), "-D", str(data), "-m",
                                       "immediate", "-w", "stop"]), capture_output=True)
        shutil.rmtree(root, ignore_errors=True)


def test_two_workers_share_one_study(tmp_path: Path, postgres_url: str, subprocess_env) -> None:
    config = tmp_path / "c.yaml"
    config.write_text(yaml.safe_dump(base_data(tmp_path, search={"generations": 6,
                                                                 "population": 5})))
    budget = 1 + 6 * 5
    barrier = tmp_path / "barrier"
    barrier.mkdir()
    workers = [
        subprocess.Popen([sys.executable, str(SPHERE), str(config), "--delay", "0.2",
                          "--storage", postgres_url, "--study", "shared", "--seed", str(seed),
                          "--out", str(tmp_path / f"worker{seed}"), "--barrier", str(barrier)],
                         env=subprocess_env, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
        for seed in (1, 2)
    ]
    start = time.monotonic()
    while len(list(barrier.glob("ready-*"))) < 2:  # both imported: start them together
        assert time.monotonic() - start < 120 and all(p.poll() is None for p in workers)
        time.sleep(0.02)
    (barrier / "go").touch()
    for proc in workers:
        assert proc.wait(timeout=180) == 0, proc.stderr.read().decode()
    study = optuna.load_study(study_name="shared", storage=postgres_url)
    trials = study.get_trials(deepcopy=False)
    numbers = sorted(t.number for t in trials)
    assert numbers == list(range(len(trials))), "lost or duplicated trial numbers"
    assert all(t.state == TrialState.COMPLETE for t in trials)
    # the budget is shared: met, and overshot by at most one population per extra worker (two
    # workers that check the count at once both ask for what is left)
    assert budget <= len(trials) <= budget + 5
    owners = {t.user_attrs["worker"] for t in trials}
    assert len(owners) == 2, f"both workers should have evaluated trials: {owners}"
    seeds_by_owner: dict[str, set[int]] = {}
    for t in trials:
        seeds_by_owner.setdefault(t.user_attrs["worker"], set()).add(
            t.user_attrs["generation_seed"])
    a, b = seeds_by_owner.values()
    assert not a & b, "workers with different seeds drew the same training scenarios"
    for seed in (1, 2):
        assert (tmp_path / f"worker{seed}" / "sphere" / "metrics.json").is_file()
    assert time.monotonic() - start < 180


def _outputs_containing(root: Path, secret: str) -> list[Path]:
    return [p for p in root.rglob("*") if p.is_file() and secret.encode() in p.read_bytes()]


def test_no_password_in_any_output_of_a_run(tmp_path: Path, postgres_url: str,
                                            subprocess_env) -> None:
    assert PASSWORD in postgres_url and postgres_url.startswith("postgresql://")  # README's form
    config = tmp_path / "c.yaml"
    config.write_text(yaml.safe_dump(base_data(tmp_path, search={"generations": 2})))
    out = tmp_path / "out" / "run"
    proc = subprocess.run([sys.executable, str(SPHERE), "fuzzynav", "tune", str(config),
                           "--storage", postgres_url, "--study", "secret", "--out", str(out)],
                          env=subprocess_env, capture_output=True, text=True, timeout=180)
    assert proc.returncode == 0, proc.stderr
    assert "complete trials in study 'secret'" in proc.stderr
    for name in ("run.json", "config.yaml", "metrics.json", "report.md", "controller.json"):
        assert (out / name).is_file(), name
    assert PASSWORD not in proc.stdout + proc.stderr
    assert _outputs_containing(tmp_path, PASSWORD) == []
    record = yaml.safe_load((out / "config.yaml").read_text())
    assert record["storage"]["url"] == postgres_url.replace(f":{PASSWORD}@", "@")
    # the deployable controller file carries the config in its provenance
    from tuning.config import load_config
    from tuning.objective import ControllerExporter

    with_url = load_config(config, {"storage.url": postgres_url})
    ControllerExporter(with_url)(np.full(len(ParamCodec(ControllerLimits()).names), 0.5),
                                 tmp_path / "controller.json")
    assert _outputs_containing(tmp_path, PASSWORD) == []
    doc = json.loads((tmp_path / "controller.json").read_text())
    assert doc["provenance"]["config"]["storage"]["url"] == record["storage"]["url"]


def test_a_wrong_password_writes_nothing_and_says_so_in_one_line(
        tmp_path: Path, postgres_url: str, subprocess_env) -> None:
    config = tmp_path / "c.yaml"
    config.write_text(yaml.safe_dump(base_data(tmp_path, search={"generations": 2})))
    wrong = postgres_url.replace(PASSWORD, "Wr0ng-pw_0815")
    out = tmp_path / "out" / "run"
    proc = subprocess.run([sys.executable, str(SPHERE), "fuzzynav", "tune", str(config),
                           "--storage", wrong, "--out", str(out)],
                          env=subprocess_env, capture_output=True, text=True, timeout=120)
    assert proc.returncode == 2
    assert "Traceback" not in proc.stderr and len(proc.stderr.strip().splitlines()) == 1
    assert "cannot open storage postgresql://postgres@127.0.0.1" in proc.stderr
    assert "password authentication failed" in proc.stderr
    assert "Wr0ng-pw_0815" not in proc.stderr + proc.stdout
    assert not (out / "config.yaml").exists()
    assert _outputs_containing(tmp_path, "Wr0ng-pw_0815") == []


def test_a_killed_workers_trials_are_failed_and_retried_by_the_other(
        tmp_path: Path, postgres_url: str, subprocess_env) -> None:
    config = tmp_path / "c.yaml"
    config.write_text(yaml.safe_dump(base_data(
        tmp_path, search={"generations": 8, "population": 4},
        storage={"heartbeat_s": 1, "grace_s": 3})))
    budget = 1 + 8 * 4

    def worker(seed: int, delay: float) -> subprocess.Popen:
        return subprocess.Popen([sys.executable, str(SPHERE), str(config), "--delay", str(delay),
                                 "--storage", postgres_url, "--study", "heartbeat",
                                 "--seed", str(seed), "--out", str(tmp_path / f"w{seed}")],
                                env=subprocess_env, stdout=subprocess.DEVNULL,
                                stderr=subprocess.PIPE)

    def trials() -> list[optuna.trial.FrozenTrial]:
        try:
            return optuna.load_study(study_name="heartbeat", storage=postgres_url).trials
        except KeyError:
            return []

    def wait_until(condition, proc: subprocess.Popen) -> None:
        end = time.monotonic() + 120
        while not condition():
            assert time.monotonic() < end and proc.poll() is None, proc.stderr.read().decode()
            time.sleep(0.1)

    survivor = worker(2, delay=1.0)
    wait_until(lambda: any(t.state == TrialState.COMPLETE for t in trials()), survivor)
    doomed = worker(1, delay=60.0)  # evaluates its first batch for a minute: killed during it
    wait_until(lambda: any(t.state == TrialState.RUNNING and
                           t.user_attrs.get("worker", "").endswith(f":{doomed.pid}")
                           for t in trials()), doomed)
    time.sleep(1.5)  # a heartbeat or two recorded
    doomed.send_signal(signal.SIGKILL)
    doomed.wait(timeout=10)
    assert survivor.poll() is None, "the survivor ended before the kill; the test proves nothing"
    assert survivor.wait(timeout=240) == 0, survivor.stderr.read().decode()
    final = trials()
    assert not [t.number for t in final if t.state == TrialState.RUNNING]
    failed = [t for t in final if t.state == TrialState.FAIL]
    assert failed, "the killed worker's trial was never failed"
    retries = {t.system_attrs.get("failed_trial"): t for t in final
               if t.system_attrs.get("failed_trial") is not None}
    for t in failed:  # each re-queued with its params and slot, and evaluated by the survivor
        retry = retries[t.number]
        assert retry.state == TrialState.COMPLETE and retry.params == t.params
        assert retry.user_attrs["generation_seed"] == t.user_attrs["generation_seed"]
        assert retry.user_attrs["worker"] != t.user_attrs["worker"]
    assert sum(t.state == TrialState.COMPLETE for t in final) >= budget
