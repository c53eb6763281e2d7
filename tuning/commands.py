"""The application's subcommands of ``fuzzynav``, plugged into ``fuzzynav.cli``.

``pyproject.toml`` names :data:`COMMANDS` as an entry point of the group
``fuzzynav.commands``; the library's command line reads it without importing anything else of
this package (the modules are imported when their subcommand runs).
"""

from __future__ import annotations

__all__ = ["COMMANDS"]

# subcommand name -> (module, one-line help), as ``fuzzynav.cli``'s own table
COMMANDS: dict[str, tuple[str, str]] = {
    "tune": ("tuning.cli", "Tune a controller with the config's sampler; rerun to resume."),
    "tune-baseline": ("tuning.baseline_tuning", "Tune a baseline's weights like a controller."),
    "evaluate": ("tuning.evaluate_cli", "Compare controllers and baselines, paired seeds."),
    "bench": ("tuning.bench", "Time the engine, simulator, a generation and the runtime."),
}
