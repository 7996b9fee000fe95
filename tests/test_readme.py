"""The README against the repository: every table it marks as taken from a committed
file is in that file verbatim, and every file, figure or folder it links exists.
Read as text; nothing is run."""

from __future__ import annotations

import re
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
README = ROOT / "README.md"
#: the line before a table copied from a committed file: ``<!-- table from PATH -->``
SOURCE_MARK = re.compile(r"^<!-- table from (\S+) -->$")
LINK = re.compile(r"\]\(([^)\s]+)\)")


def marked_tables(text: str) -> list[tuple[int, str, str]]:
    """``(line number, source path, table text)`` for each marked table of ``text``:
    the ``|`` lines right after a mark (blank lines between them allowed)."""
    lines = text.splitlines()
    found = []
    for i, line in enumerate(lines):
        mark = SOURCE_MARK.match(line.strip())
        if not mark:
            continue
        j = i + 1
        while j < len(lines) and not lines[j].strip():
            j += 1
        rows = []
        while j < len(lines) and lines[j].startswith("|"):
            rows.append(lines[j])
            j += 1
        found.append((i + 1, mark.group(1), "\n".join(rows)))
    return found


def test_marked_tables_are_found() -> None:
    text = "a\n<!-- table from x.md -->\n\n| h |\n|---|\n| 1 |\nafter\n<!-- table from y.md -->\n"
    assert marked_tables(text) == [(2, "x.md", "| h |\n|---|\n| 1 |"), (8, "y.md", "")]


def test_readme_tables_are_copies_of_committed_files() -> None:
    tables = marked_tables(README.read_text())
    assert tables, "the README marks no table with '<!-- table from PATH -->'"
    for line, source, table in tables:
        path = ROOT / source
        assert path.is_file(), f"README.md:{line}: {source} does not exist"
        assert table, f"README.md:{line}: no table follows the mark"
        assert table in path.read_text(), (
            f"README.md:{line}: the table is not in {source} as it is now; copy it again from there")


def local_links(text: str) -> list[str]:
    """Targets of the markdown links and images of ``text`` inside the repository
    (no URL, no anchor of the same page), without their ``#anchor``."""
    targets = (m.group(1) for m in LINK.finditer(text))
    return sorted({t.split("#")[0] for t in targets if not re.match(r"[a-z]+:|#", t)})


def test_local_links_are_read() -> None:
    text = "[a](docs/x.md#y) ![b](fig.png) [c](https://e.org/z) [d](#here) [e](docs/x.md)"
    assert local_links(text) == ["docs/x.md", "fig.png"]


@pytest.mark.parametrize("target", local_links(README.read_text()))
def test_readme_links_exist(target: str) -> None:
    assert (ROOT / target).exists(), f"README.md links {target}, which is not in the repository"
