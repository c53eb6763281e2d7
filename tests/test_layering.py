"""The library does not import the application: no module of ``fuzzynav/`` imports ``tuning``.

Walks every module's syntax tree (imports inside functions included) and every
``importlib.import_module("...")`` with a literal name; ``fuzzynav`` reaches the application's
subcommands through the ``fuzzynav.commands`` entry points alone.
"""

from __future__ import annotations

import ast
import subprocess
import sys
from pathlib import Path

import fuzzynav
from fuzzynav.cli import subcommands

PACKAGE = Path(fuzzynav.__file__).parent


def _imported_modules(tree: ast.AST) -> list[tuple[int, str]]:
    found = []
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            found += [(node.lineno, alias.name) for alias in node.names]
        elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
            found.append((node.lineno, node.module))
        elif (isinstance(node, ast.Call) and getattr(node.func, "attr", getattr(node.func, "id",
                                                                               None))
              in ("import_module", "__import__") and node.args
              and isinstance(node.args[0], ast.Constant) and isinstance(node.args[0].value, str)):
            found.append((node.lineno, node.args[0].value))
    return found


def test_the_walk_finds_an_import_of_tuning_in_a_function() -> None:
    tree = ast.parse("def f():\n    from tuning.parallel import x\n    import tuning\n"
                     "importlib.import_module('tuning.cli')\n")
    assert [name for _, name in _imported_modules(tree)] == ["tuning.parallel", "tuning",
                                                             "tuning.cli"]


def test_fuzzynav_never_imports_tuning() -> None:
    offenders = []
    for path in sorted(PACKAGE.rglob("*.py")):
        tree = ast.parse(path.read_text(encoding="utf-8"), filename=str(path))
        for line, name in _imported_modules(tree):
            if name == "tuning" or name.startswith("tuning."):
                offenders.append(f"{path.relative_to(PACKAGE.parent)}:{line} imports {name}")
    assert len(list(PACKAGE.rglob("*.py"))) > 40  # the walk saw the package
    assert not offenders, "\n".join(offenders)


def test_the_application_plugs_its_subcommands_in() -> None:
    commands = subcommands()
    for name in ("tune", "tune-baseline", "evaluate", "bench", "simulate", "drive"):
        assert name in commands, name
    assert commands["tune"][0] == "tuning.cli"


def test_python_dash_m_fuzzynav_is_the_command(tmp_path) -> None:
    def run(*argv: str) -> subprocess.CompletedProcess:
        return subprocess.run([sys.executable, "-m", "fuzzynav", *argv], capture_output=True,
                              text=True, cwd=tmp_path, timeout=120)

    helped = run("--help")
    assert helped.returncode == 0
    for name in ("tune", "evaluate", "simulate", "export"):
        assert f"    {name}" in helped.stdout, name
    assert run("--version").stdout.startswith("fuzzynav ")
    bad = run("no-such-command")
    assert bad.returncode == 2
    missing = run("export", str(tmp_path / "missing.json"), "--format", "fll")
    assert missing.returncode == 2 and "missing.json" in missing.stderr
