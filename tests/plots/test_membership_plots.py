"""Membership-function and rule-table pictures are written as non-empty PNGs."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from fuzzynav.controllers import paper_baseline
from fuzzynav.params import ParamCodec
from fuzzynav.plots.membership import (
    nearest_output_label,
    plot_membership_functions,
    plot_rule_tables,
)

PNG_MAGIC = b"\x89PNG\r\n\x1a\n"


def _is_png(path: Path) -> bool:
    data = path.read_bytes()
    return data.startswith(PNG_MAGIC) and len(data) > 10_000


def test_membership_functions_png_one_controller_and_two_overlaid(tmp_path: Path) -> None:
    codec = ParamCodec()
    tuned = codec.decode(np.random.default_rng(0).uniform(size=codec.dim))
    one = plot_membership_functions(paper_baseline(), tmp_path / "one.png")
    two = plot_membership_functions(
        [paper_baseline(), tuned], tmp_path / "sub" / "two.png", names=["before", "after"]
    )
    assert _is_png(one) and _is_png(two)


def test_rule_tables_png(tmp_path: Path) -> None:
    assert _is_png(plot_rule_tables(paper_baseline(), tmp_path / "rules.png", title="baseline"))


def test_plots_refuse_a_batch_and_mismatched_names(tmp_path: Path) -> None:
    batch = paper_baseline().stack(2)
    with pytest.raises(ValueError, match="one controller"):
        plot_rule_tables(batch, tmp_path / "x.png")
    with pytest.raises(ValueError, match="names"):
        plot_membership_functions([paper_baseline()] * 2, tmp_path / "x.png", names=["a"])


def test_nearest_output_label_rounds_to_the_evenly_spaced_singletons() -> None:
    from fuzzynav.fis import OutputVariable

    out = OutputVariable("LV", (0.0, 0.6), ("Z", "S", "NM", "M", "NH", "H", "VH"))
    got = nearest_output_label(out, np.array([0.0, 0.04, 0.06, 0.31, 0.6, 0.9, -1.0]))
    assert got.tolist() == ["Z", "Z", "S", "M", "VH", "VH", "Z"]
    signed = OutputVariable("LV", (-0.6, 0.6), ("Z", "S", "NM", "M", "NH", "H", "VH"))
    got = nearest_output_label(signed, np.array([0.0, -0.04, -0.06, 0.31, -0.31, -0.6, 0.6]))
    assert got.tolist() == ["Z", "Z", "-S", "M", "-M", "-VH", "VH"]


def test_the_core_does_not_import_matplotlib() -> None:
    """The engine, the controllers and the codec load without matplotlib."""
    code = (
        "import sys, fuzzynav.fis, fuzzynav.controllers, fuzzynav.params, fuzzynav.fis_bench;"
        "print('matplotlib' in sys.modules)"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "False"
