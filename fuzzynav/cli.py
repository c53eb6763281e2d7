"""The ``fuzzynav`` command.

Each subcommand lives in its own module, imported only when that subcommand runs, so that
``fuzzynav --help`` stays fast and the heavy dependencies (optuna, cvxpy, matplotlib, pyserial)
load only where they are used. A subcommand module provides::

    HELP: str                                   # one line for ``fuzzynav --help``
    def add_arguments(parser: argparse.ArgumentParser) -> None
    def run(args: argparse.Namespace) -> int    # the exit code

The library's own subcommands are listed here. The application on top of it (``tuning``: tune,
tune-baseline, evaluate, bench) plugs its own table in as an entry point of the group
``fuzzynav.commands`` (``pyproject.toml``), so the library never names the package above it.
"""

from __future__ import annotations

import argparse
import importlib
import sys
from collections.abc import Sequence
from importlib.metadata import entry_points

from fuzzynav import __version__
from fuzzynav.provenance import pin_numerics

# The library's subcommands: name -> (module, one-line help). The help is repeated here so that
# ``fuzzynav --help`` imports nothing heavy. Adding a subcommand is one entry.
_SUBCOMMANDS: dict[str, tuple[str, str]] = {
    "drive": ("fuzzynav.hardware.cli", "Drive the robot to a goal with a controller file."),
    "plot-log": ("fuzzynav.plots.drive_log", "Draw a drive log as a PNG."),
    "export": ("fuzzynav.export_cli", "Write a controller's fuzzy systems as FLL or .fis files."),
    "simulate": ("fuzzynav.simulate_cli", "Drive a controller through a scenario and draw it."),
    "replay": ("fuzzynav.replay_cli", "Replay a controller over a recorded log; compare commands."),
}
PLUGIN_GROUP = "fuzzynav.commands"  # entry points: tables like _SUBCOMMANDS of installed packages


def subcommands() -> dict[str, tuple[str, str]]:
    """Every subcommand, name -> (module, one-line help): the installed plug-ins' tables
    (``PLUGIN_GROUP``), then the library's own."""
    found: dict[str, tuple[str, str]] = {}
    for ep in sorted(entry_points(group=PLUGIN_GROUP), key=lambda ep: ep.name):
        found.update(ep.load())
    return {**found, **_SUBCOMMANDS}


def _build_parser(commands: dict[str, tuple[str, str]]) -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="fuzzynav",
        description="Tune fuzzy navigation controllers for mobile robots and ship them as JSON.",
    )
    parser.add_argument("--version", action="version", version=f"fuzzynav {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    for name, (_module, help_text) in commands.items():
        sub.add_parser(name, help=help_text, description=help_text, add_help=False)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the ``fuzzynav`` console script (and of ``python -m fuzzynav``)."""
    argv = list(sys.argv[1:] if argv is None else argv)
    commands = subcommands()
    parser = _build_parser(commands)
    if not argv or argv[0] not in commands:
        args = parser.parse_args(argv)
        parser.print_help()
        return 0 if args.command is None and not argv else 2
    name, rest = argv[0], argv[1:]
    pin_numerics()  # before numpy loads: the same BLAS kernels on every CPU
    module_name, help_text = commands[name]
    module = importlib.import_module(module_name)
    sub_parser = argparse.ArgumentParser(prog=f"fuzzynav {name}", description=help_text)
    module.add_arguments(sub_parser)
    args = sub_parser.parse_args(rest)
    try:
        return int(module.run(args) or 0)
    except KeyboardInterrupt:
        print("interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":
    raise SystemExit(main())
