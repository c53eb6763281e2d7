"""``fuzzynav export``: write a controller file's two fuzzy systems as fuzzylite FLL or MATLAB .fis.

Writes ``<stem>.tflc.<ext>`` and ``<stem>.oaflc.<ext>``: beside the controller file by default,
in ``--out DIR`` if that is a directory, or with the stem of ``--out FILE``. Exit status 0 on
success, 2 when the controller cannot be read or the output cannot be written.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

HELP = "Write a controller's fuzzy systems as fuzzylite FLL or MATLAB .fis files."

_EXTENSIONS = {"fll": ".fll", "fis": ".fis"}


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("controller", help="controller JSON written by 'fuzzynav tune'")
    parser.add_argument(
        "--format",
        required=True,
        choices=sorted(_EXTENSIONS),
        help="fll (fuzzylite) or fis (MATLAB Fuzzy Logic Toolbox)",
    )
    parser.add_argument(
        "--out",
        metavar="DIR|FILE",
        help="directory to write into, or a file name whose stem prefixes both "
        "files (default: beside the controller file)",
    )


def output_paths(controller: Path, fmt: str, out: str | None) -> dict[str, Path]:
    """System name -> the path it is written to."""
    ext = _EXTENSIONS[fmt]
    if out is None:
        folder, stem = controller.parent, controller.stem
    elif Path(out).is_dir() or out.endswith(("/", "\\")):
        folder, stem = Path(out), controller.stem
    else:
        path = Path(out)
        folder, stem = path.parent, path.stem if path.suffix == ext else path.name
    return {name: folder / f"{stem}.{name}{ext}" for name in ("tflc", "oaflc")}


def run(args: argparse.Namespace) -> int:
    from fuzzynav.controller_file import ControllerFileError, load_controller
    from fuzzynav.export import to_fis, to_fll

    try:
        ctrl = load_controller(args.controller)
    except ControllerFileError as exc:
        print(f"fuzzynav export: error: {exc}", file=sys.stderr)
        return 2
    write = to_fll if args.format == "fll" else to_fis
    paths = output_paths(Path(args.controller), args.format, args.out)
    try:
        for name, system in (("tflc", ctrl.tflc), ("oaflc", ctrl.oaflc)):
            text = write(system)
            paths[name].parent.mkdir(parents=True, exist_ok=True)
            paths[name].write_text(text)
            print(paths[name])
    except (OSError, ValueError) as exc:
        print(f"fuzzynav export: error: {exc}", file=sys.stderr)
        return 2
    return 0
