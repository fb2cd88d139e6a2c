"""docs/method.md, the method as implemented: it exists, every "docs/method.md §N.M" citation points at one of
its section headings, and no file cites METHOD.md (a design note outside the project) any more."""

from __future__ import annotations

import re
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
METHOD = ROOT / "docs" / "method.md"
THIS = Path(__file__).resolve()

#: files allowed to cite METHOD.md: none (every citation now points at docs/method.md)
NOT_YET_UPDATED: set[str] = set()
NOT_YET_UPDATED_GLOBS: tuple[str, ...] = ()

TEXT_SUFFIXES = {".py", ".toml", ".md", ".txt", ".rst", ".cfg", ".ini", ".json", ".yaml", ".yml"}

#: "docs/method.md §3.2", "docs/method.md §3.2-3.5, §5.2", "docs/method.md\n§12" (a line break inside a docstring)
CITATION = re.compile(r"docs/method\.md((?:\s*(?:,|and)?\s*§\s*\d+(?:\.\d+)?(?:\s*-\s*\d+(?:\.\d+)?)?)*)")
NUMBER = re.compile(r"\d+(?:\.\d+)?")
#: links from the other pages of docs/: [method.md §8.3](method.md#s8.3)
LINK = re.compile(r"\]\(method\.md(?:#([^)\s]*))?\)")


def _sections() -> set[str]:
    """'3' for '## 3. Title', '3.2' for '### 3.2 Title'."""
    out = set()
    for line in METHOD.read_text().splitlines():
        m = re.match(r"#{2,3} (\d+(?:\.\d+)?)\.?\s", line)
        if m:
            out.add(m.group(1))
    return out


def _anchors() -> set[str]:
    return set(re.findall(r'<a id="([^"]+)"></a>', METHOD.read_text()))


def _files(*tops: str):
    for top in tops:
        base = ROOT / top
        paths = [base] if base.is_file() else base.rglob("*")
        for path in paths:
            if not path.is_file() or path.suffix not in TEXT_SUFFIXES:
                continue
            if path == THIS or any(part == "__pycache__" or part.endswith(".egg-info") for part in path.parts):
                continue
            yield path


def _rel(path: Path) -> str:
    return path.relative_to(ROOT).as_posix()


def _exempt(rel: str) -> bool:
    return rel in NOT_YET_UPDATED or any(Path(rel).match(g) for g in NOT_YET_UPDATED_GLOBS)


def test_method_page_exists_with_numbered_sections():
    assert METHOD.is_file()
    sections = _sections()
    assert {"2", "3", "4", "5", "6", "7", "9", "10", "12"} <= sections
    assert len(sections) > 50
    # every numbered section carries its stable anchor s<number> on the line before the heading
    lines = METHOD.read_text().splitlines()
    for k, line in enumerate(lines):
        m = re.match(r"#{2,3} (\d+(?:\.\d+)?)\.?\s", line)
        if m:
            assert lines[k - 1] == f'<a id="s{m.group(1)}"></a>', line


def test_every_citation_points_at_a_section():
    sections = _sections()
    bad = []
    n = 0
    for path in _files("src", "tests", "README.md", "docs"):
        text = path.read_text(errors="replace")
        for m in CITATION.finditer(text):
            refs = NUMBER.findall(m.group(1))
            line = text.count("\n", 0, m.start()) + 1
            if not refs and path.suffix in (".py", ".toml"):
                bad.append(f"{_rel(path)}:{line}: docs/method.md cited without a section")
            for ref in refs:
                n += 1
                if ref not in sections:
                    bad.append(f"{_rel(path)}:{line}: §{ref} is no section of docs/method.md")
    assert n >= 50, n  # the docstrings do cite the page
    assert not bad, "\n".join(bad)


def test_links_from_other_pages_reach_an_anchor():
    anchors = _anchors()
    bad = []
    for path in _files("docs", "README.md"):
        for m in LINK.finditer(path.read_text()):
            if m.group(1) and m.group(1) not in anchors:
                bad.append(f"{_rel(path)}: #{m.group(1)}")
    assert not bad, bad


def test_nothing_cites_the_external_method_note():
    bad = [_rel(p) for p in _files("src", "tests", "docs", "README.md")
           if not _exempt(_rel(p)) and "METHOD.md" in p.read_text(errors="replace")]
    assert not bad, bad
