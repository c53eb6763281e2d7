"""Tuning: configs, the batched objective, Optuna samplers and storage, the search loop, exports.

``fuzzynav tune CONFIG`` is :func:`tuning.run.run_tuning` on :func:`tuning.objective.
build_objective`. The config and objective interfaces import numpy and pyyaml only; the search
(optuna), the process pool (joblib) and the plots (matplotlib) load when first used.
"""

from __future__ import annotations

import importlib
from typing import Any

__all__ = [
    "BatchObjective",
    "ConfigError",
    "Evaluation",
    "Objective",
    "TuneConfig",
    "dump_config",
    "export_results",
    "load_config",
    "run_search",
    "run_tuning",
]

# Everything loads when first used, so that ``fuzzynav``'s command line can read
# ``tuning.commands`` without the config, the objective or the search.
_LAZY = {"ConfigError": "tuning.config", "TuneConfig": "tuning.config",
         "dump_config": "tuning.config", "load_config": "tuning.config",
         "BatchObjective": "tuning.objective", "Evaluation": "tuning.objective",
         "Objective": "tuning.objective", "run_search": "tuning.study", "run_tuning": "tuning.run",
         "export_results": "tuning.export"}


def __getattr__(name: str) -> Any:
    if name in _LAZY:
        return getattr(importlib.import_module(_LAZY[name]), name)
    raise AttributeError(f"module 'tuning' has no attribute {name!r}")
