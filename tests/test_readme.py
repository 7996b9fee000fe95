"""The README and docs/ against the repository: every table they mark as taken from a
committed file is in that file verbatim, every file, figure or folder they link
exists, every ``#anchor`` into a markdown file names one of its headings, and the
README stays a user's page: the two set-up commands first, at most 200 lines.
Read as text; nothing is run."""

from __future__ import annotations

import re
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
README = ROOT / "README.md"
#: the pages checked: the README and the user's documentation
PAGES = [README, *sorted((ROOT / "docs").glob("*.md"))]
#: the README's length limit (issue 40: a newcomer reads it in five minutes)
README_MAX_LINES = 200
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


def page_id(page: Path) -> str:
    return str(page.relative_to(ROOT))


@pytest.mark.parametrize("page", PAGES, ids=page_id)
def test_marked_tables_are_copies_of_committed_files(page: Path) -> None:
    for line, source, table in marked_tables(page.read_text()):
        path = ROOT / source
        where = f"{page_id(page)}:{line}"
        assert path.is_file(), f"{where}: {source} does not exist"
        assert table, f"{where}: no table follows the mark"
        assert table in path.read_text(), (
            f"{where}: the table is not in {source} as it is now; copy it again from there")


def test_the_readme_copies_its_headline_tables() -> None:
    assert marked_tables(README.read_text()), "the README marks no table with '<!-- table from PATH -->'"


def local_links(text: str) -> list[str]:
    """Targets of the markdown links and images of ``text`` inside the repository
    (no URL, no anchor of the same page), with their ``#anchor`` if any."""
    targets = (m.group(1) for m in LINK.finditer(text))
    return sorted({t for t in targets if not re.match(r"[a-z]+:|#", t)})


def test_local_links_are_read() -> None:
    text = "[a](docs/x.md#y) ![b](fig.png) [c](https://e.org/z) [d](#here) [e](docs/x.md)"
    assert local_links(text) == ["docs/x.md", "docs/x.md#y", "fig.png"]


def heading_anchors(text: str) -> set[str]:
    """The anchors GitHub gives the headings of a markdown text: lower case, spaces
    to ``-``, every character but letters, digits, ``-`` and ``_`` dropped, a repeated
    anchor numbered ``-1``, ``-2``, ...; headings inside code blocks are not headings."""
    anchors: set[str] = set()
    seen: dict[str, int] = {}
    fenced = False
    for line in text.splitlines():
        if line.startswith("```"):
            fenced = not fenced
        heading = re.match(r"#{1,6} (.+)", line)
        if fenced or not heading:
            continue
        slug = re.sub(r"[^\w\- ]", "", heading.group(1).strip().lower()).replace(" ", "-")
        n = seen.get(slug, 0)
        seen[slug] = n + 1
        anchors.add(slug if n == 0 else f"{slug}-{n}")
    return anchors


def test_heading_anchors_follow_github() -> None:
    text = "# A `b` title\n## Results: the `quick` profile\n```\n# not one\n```\n## A `b` title\n"
    assert heading_anchors(text) == {"a-b-title", "results-the-quick-profile", "a-b-title-1"}


def page_links(page: Path) -> list[tuple[Path, str]]:
    return [(page, target) for target in local_links(page.read_text())]


@pytest.mark.parametrize(("page", "target"), [pl for page in PAGES for pl in page_links(page)],
                         ids=lambda v: page_id(v) if isinstance(v, Path) else v)
def test_links_exist(page: Path, target: str) -> None:
    path, _, anchor = target.partition("#")
    linked = (page.parent / path).resolve()
    assert linked.exists(), f"{page_id(page)} links {target}, which is not in the repository"
    if anchor and linked.suffix == ".md":
        assert anchor in heading_anchors(linked.read_text()), (
            f"{page_id(page)} links {target}: {path} has no heading with that anchor")


def test_anchors_of_the_same_page_exist() -> None:
    for page in PAGES:
        text = page.read_text()
        for anchor in re.findall(r"\]\(#([^)\s]+)\)", text):
            assert anchor in heading_anchors(text), (
                f"{page_id(page)} links #{anchor}, not one of its headings")


def test_the_readme_is_a_users_page() -> None:
    text = README.read_text()
    lines = text.splitlines()
    assert len(lines) <= README_MAX_LINES, (
        f"README.md has {len(lines)} lines, more than {README_MAX_LINES}: move the detail to docs/")
    first_block = text.split("```bash\n", 1)[1].split("```", 1)[0].splitlines()
    assert text.index("```bash") < text.index("\n## "), "the set-up commands come before any section"
    assert len(first_block) == 2, f"the README starts with exactly two set-up commands, not {first_block}"
    assert first_block[0].startswith("pip install torch==2.13.0 && ")
    assert first_block[1] == "pytest -q"
