"""run.json's provenance: the machine, the libraries, the numerical code paths; and the
``fuzzynav`` command pins OpenBLAS before numpy loads."""

from __future__ import annotations

import json
import os
import subprocess
import sys

import numpy as np

from fuzzynav.provenance import PINNED_ENV, pin_numerics, provenance


def test_provenance_records_cpu_versions_and_numpy_features():
    doc = provenance()
    json.dumps(doc)  # plain JSON values
    assert doc["packages"]["numpy"] == np.__version__
    for name in ("numba", "llvmlite", "optuna", "cmaes"):
        assert name in doc["packages"]
    assert doc["python"] == sys.version.split()[0]
    if sys.platform.startswith("linux"):
        assert doc["cpu"]["model"] and doc["cpu"]["flags"]
    from numpy._core._multiarray_umath import __cpu_features__
    enabled = {k for k, v in __cpu_features__.items() if v}
    assert set(doc["numpy_cpu"]["enabled"]) == enabled
    if doc["packages"]["numba"] is not None:
        assert doc["numba_cpu"]["cpu_name"] and isinstance(doc["numba_cpu"]["svml"], bool)


def test_pin_numerics_keeps_a_users_setting(monkeypatch):
    monkeypatch.setenv("OPENBLAS_NUM_THREADS", "3")
    for key in PINNED_ENV:
        if key != "OPENBLAS_NUM_THREADS":
            monkeypatch.delenv(key, raising=False)
    assert pin_numerics() is False  # numpy is loaded here: too late for this process
    assert os.environ["OPENBLAS_NUM_THREADS"] == "3"
    assert os.environ["OPENBLAS_CORETYPE"] == PINNED_ENV["OPENBLAS_CORETYPE"]


def test_the_command_pins_openblas_before_numpy_loads():
    code = ("import contextlib, io, json\n"
            "from fuzzynav.cli import main\n"
            "with contextlib.redirect_stdout(io.StringIO()), contextlib.suppress(SystemExit):\n"
            "    main(['export', '--help'])\n"
            "from fuzzynav.provenance import provenance\n"
            "print(json.dumps(provenance()['blas'].get('openblas')))\n")
    env = {k: v for k, v in os.environ.items() if k not in PINNED_ENV}
    out = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True,
                         check=True)
    openblas = json.loads(out.stdout.strip().splitlines()[-1])
    if openblas is None:  # numpy on another BLAS: nothing to pin there
        return
    assert openblas["threads"] == 1
    by_hand = subprocess.run([sys.executable, "-c", "from fuzzynav.provenance import provenance;"
                              "import json; print(json.dumps(provenance()['blas']['openblas']))"],
                             env={**env, **PINNED_ENV}, capture_output=True, text=True,
                             check=True)
    assert json.loads(by_hand.stdout) == openblas  # as if the user had set them
