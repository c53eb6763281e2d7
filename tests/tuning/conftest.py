from __future__ import annotations

import os
import sys
from collections.abc import Callable
from pathlib import Path
from typing import Any

import pytest

sys.path.insert(0, str(Path(__file__).parent))  # the sphere module, here and in subprocesses

from sphere import DummyGeneratorParams  # noqa: E402,F401  (registers the 'dummy' generator)

from tuning.config import TuneConfig, config_from_data  # noqa: E402


def base_data(tmp_path: Path, **sections: Any) -> dict[str, Any]:
    data: dict[str, Any] = {
        "name": "sphere",
        "results_dir": str(tmp_path / "results"),
        "scenarios": {"generators": [{"type": "dummy"}],
                      "train": {"count": 4, "seed": 1, "resample": True},
                      "validation": {"count": 6, "seed": 2},
                      "test": {"count": 8, "seed": 3}},
        "search": {"sampler": {"type": "cmaes", "sigma0": 0.2}, "generations": 4,
                   "population": 6, "seed": 0},
    }
    for key, value in sections.items():
        if isinstance(value, dict) and isinstance(data.get(key), dict):
            data[key] = {**data[key], **value}
        else:
            data[key] = value
    return data


@pytest.fixture
def make_config(tmp_path: Path) -> Callable[..., TuneConfig]:
    def make(**sections: Any) -> TuneConfig:
        return config_from_data(base_data(tmp_path, **sections))

    return make


@pytest.fixture
def subprocess_env() -> dict[str, str]:
    env = dict(os.environ)
    here = str(Path(__file__).parent)
    env["PYTHONPATH"] = os.pathsep.join([here, env.get("PYTHONPATH", "")])
    return env
