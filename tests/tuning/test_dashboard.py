"""optuna-dashboard reads a run's journal file as README says: ``optuna-dashboard DIR/journal.log``.

The dashboard's own command is started on a free loopback port and asked for the study and
its trials over its HTTP API.
"""

from __future__ import annotations

import json
import shutil
import socket
import subprocess
import sys
import time
import urllib.request
from pathlib import Path

import pytest
from sphere import sphere_objective

from tuning.run import run_tuning

pytest.importorskip("optuna_dashboard")


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def _get(url: str, deadline: float) -> dict:
    while True:
        try:
            with urllib.request.urlopen(url, timeout=5) as response:
                return json.loads(response.read())
        except OSError:
            if time.monotonic() > deadline:
                raise
            time.sleep(0.3)


def test_optuna_dashboard_opens_the_journal_of_a_run(make_config) -> None:
    config = make_config(search={"generations": 2})
    out = run_tuning(config, sphere_objective(config), progress=False).run_dir
    journal = out / "journal.log"
    assert journal.is_file()
    command = shutil.which("optuna-dashboard") or str(Path(sys.executable).parent
                                                      / "optuna-dashboard")
    port = _free_port()
    proc = subprocess.Popen([command, str(journal), "--port", str(port), "--host", "127.0.0.1",
                             "--server", "wsgiref", "--quiet"],
                            stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    try:
        deadline = time.monotonic() + 60
        studies = _get(f"http://127.0.0.1:{port}/api/studies", deadline)["study_summaries"]
        assert [s["study_name"] for s in studies] == [config.study_name]
        study_id = studies[0]["study_id"]
        detail = _get(f"http://127.0.0.1:{port}/api/studies/{study_id}", deadline)
        complete = [t for t in detail["trials"] if t["state"] == "Complete"]
        assert len(complete) == config.search.budget
    finally:
        proc.terminate()
        proc.wait(timeout=10)
