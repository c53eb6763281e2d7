"""README.md and docs/controller-format.md agree with the one declaration of the tuned
navigator parameters (``fuzzynav.params.NavigatorScalars``) and with the package layout."""

from __future__ import annotations

import re
from pathlib import Path

from fuzzynav.params import NAVIGATOR_PARAMS, navigator_table

ROOT = Path(__file__).resolve().parents[1]


def _between(text: str, begin: str, end: str) -> str:
    start = text.index(begin) + len(begin)
    return text[start:text.index(end, start)]


def test_the_controller_format_table_is_the_declaration() -> None:
    doc = (ROOT / "docs" / "controller-format.md").read_text(encoding="utf-8")
    table = _between(doc, "<!-- navigator-table: begin -->", "<!-- navigator-table: end -->")
    assert table.strip() == navigator_table(), (
        "docs/controller-format.md's navigator table is stale; paste "
        "fuzzynav.params.navigator_table() between its markers")


def test_the_readme_names_every_tuned_parameter() -> None:
    readme = (ROOT / "README.md").read_text(encoding="utf-8")
    section = _between(readme, "## How the controller is parameterised", "\n## ")
    for param in NAVIGATOR_PARAMS:
        assert f"`{param.name}`" in section, param.name


def test_the_readme_layout_table_lists_paths_that_exist() -> None:
    readme = (ROOT / "README.md").read_text(encoding="utf-8")
    layout = _between(readme, "## Layout", "\n## ")
    paths = re.findall(r"`([A-Za-z_./]+)`", "\n".join(
        line.split("|")[1] for line in layout.splitlines() if line.startswith("| `")))
    assert len(paths) > 10
    for path in paths:
        assert (ROOT / path).exists(), path
