"""The README and docs/*.md: every relative link and #anchor resolves, every path of the repository
they name exists, the README stays a guide of at most 600 lines, docs/architecture.md names every
module, and what the docs show is true (scenario files load, every summary.json key is described)."""

from __future__ import annotations

import re
from pathlib import Path
from urllib.parse import unquote

import pytest

from tests.helpers import REPO

README_MAX_LINES = 600
PAGES = [REPO / "README.md", *sorted((REPO / "docs").glob("*.md"))]
FENCE = re.compile(r"^\s*(```|~~~)")
# [text](target) and ![alt](target); a target ends at whitespace or the closing parenthesis
LINK = re.compile(r"!?\[(?:[^\]\\]|\\.)*\]\(\s*<?([^)\s>]+)>?(?:\s+\"[^\"]*\")?\s*\)")
HEADING = re.compile(r"^(#{1,6})\s+(.*?)\s*#*\s*$")
TOP = ("bench", "bus_runtime", "bus_schemas", "controller", "docs", "orchestrator", "plant", "tests")
# a path in the repository: one of its top-level folders, then anything up to a space, ':', '#', '<', '*', ...
REPO_PATH = re.compile(rf"(?<![\w/.-])(?:{'|'.join(TOP)})/[\w./-]*")
ARCHITECTURE = REPO / "docs" / "architecture.md"


def _prose(text: str) -> list[str]:
    """The lines outside fenced code blocks, with inline code spans kept (headings use them)."""
    lines, fenced = [], False
    for line in text.splitlines():
        if FENCE.match(line):
            fenced = not fenced
            continue
        if not fenced:
            lines.append(line)
    return lines


def slug(heading: str) -> str:
    """GitHub's anchor of a heading: lowercase, punctuation dropped (letters, digits, '_', '-' and
    spaces kept), spaces to '-'."""
    text = re.sub(r"!?\[([^\]]*)\]\([^)]*\)", r"\1", heading)  # a link in a heading: its text
    text = text.strip().lower()
    text = re.sub(r"[^\w\- ]", "", text)
    return text.replace(" ", "-")


def anchors(path: Path) -> set[str]:
    """Every anchor a page has, duplicates numbered as GitHub does (x, x-1, x-2, ...)."""
    seen: dict[str, int] = {}
    out = set()
    for line in _prose(path.read_text()):
        m = HEADING.match(line)
        if not m:
            continue
        base = slug(m.group(2))
        n = seen.get(base, 0)
        seen[base] = n + 1
        out.add(base if n == 0 else f"{base}-{n}")
    return out


def links(path: Path) -> list[str]:
    found = []
    for line in _prose(path.read_text()):
        line = re.sub(r"`[^`]*`", "", line)  # code spans are not links
        found += LINK.findall(line)
    return found


def test_slug_follows_githubs_rules():
    assert slug("The paper's controller, as implemented") == "the-papers-controller-as-implemented"
    assert slug("Performance: cosim bench") == "performance-cosim-bench"
    assert slug("`[[static]]` explicit static obstacles") == "static-explicit-static-obstacles"
    assert slug("The cost of act()") == "the-cost-of-act"
    assert slug("summary.json") == "summaryjson"


@pytest.mark.parametrize("page", PAGES, ids=lambda p: str(p.relative_to(REPO)))
def test_every_relative_link_and_anchor_resolves(page: Path):
    broken = []
    for target in links(page):
        if re.match(r"^[a-z][a-z0-9+.-]*:", target, re.I):  # https:, mailto:, ...
            continue
        file_part, _, anchor = target.partition("#")
        dest = page if not file_part else (page.parent / unquote(file_part)).resolve()
        if not dest.exists():
            broken.append(f"{target}: no such file")
            continue
        if anchor and (dest.suffix != ".md" or anchor not in anchors(dest)):
            broken.append(f"{target}: no heading with the anchor #{anchor}")
    assert not broken, f"{page.relative_to(REPO)}: " + "; ".join(broken)


def code(path: Path) -> list[str]:
    """The code of a page: its inline code spans and the lines of its fenced blocks."""
    found, fenced = [], False
    for line in path.read_text().splitlines():
        if FENCE.match(line):
            fenced = not fenced
        elif fenced:
            found.append(line)
        else:
            found += re.findall(r"`([^`]+)`", line)
    return found


def repo_paths(path: Path) -> set[str]:
    """Every repository path a page names in its code (``plant/world.py``, ``orchestrator/batch/``,
    ``tests/x.py`` of ``tests/x.py::test_y``); a trailing full stop is not part of it."""
    return {p.rstrip(".") for text in code(path) for p in REPO_PATH.findall(text)}


def test_repo_paths_are_found_in_code_only():
    assert REPO_PATH.findall("python bench/bench_act.py --seeds 0-9") == ["bench/bench_act.py"]
    assert REPO_PATH.findall("tests/deploy/test_secure.py::test_a") == ["tests/deploy/test_secure.py"]
    assert REPO_PATH.findall("bus_schemas/scenarios/*.toml, .venv/bin/python, runs/x, cosim/<run>/obs") == [
        "bus_schemas/scenarios/"]


@pytest.mark.parametrize("page", PAGES, ids=lambda p: str(p.relative_to(REPO)))
def test_every_repository_path_a_page_names_exists(page: Path):
    missing = sorted(p for p in repo_paths(page) if not (REPO / p).exists())
    assert not missing, f"{page.relative_to(REPO)} names paths that do not exist: {missing}"


def test_the_architecture_page_names_every_module():
    """docs/architecture.md is a listing of the tree: every module of the packages and of bench/ (but
    the packages' __init__.py) is named there."""
    named = repo_paths(ARCHITECTURE)
    modules = [p.relative_to(REPO).as_posix() for top in ("bench", "bus_runtime", "bus_schemas", "controller",
               "orchestrator", "plant") for p in sorted((REPO / top).rglob("*.py")) if p.name != "__init__.py"]
    assert modules and not [m for m in modules if m not in named]


def test_the_readme_is_a_guide_of_at_most_600_lines():
    n = len((REPO / "README.md").read_text().splitlines())
    assert n <= README_MAX_LINES, f"README.md has {n} lines; move reference or results to docs/"


def test_every_docs_page_is_linked_from_the_readme():
    linked = {(REPO / t.partition("#")[0]).resolve() for t in links(REPO / "README.md") if t.partition("#")[0]}
    assert not [p.name for p in PAGES[1:] if p.resolve() not in linked]


def test_every_scenario_file_shown_in_the_docs_loads(tmp_path):
    from bus_schemas.scenario import load

    shown = 0
    for page in PAGES:
        for i, block in enumerate(re.findall(r"```toml\n(.*?)```", page.read_text(), re.S)):
            path = tmp_path / f"{page.stem}_{i}.toml"
            path.write_text(block)
            load(str(path))  # raises with the key and what is wrong
            shown += 1
    assert shown >= 2  # the README's short file and docs/scenarios.md's example


def test_docs_cli_describes_every_summary_json_key():
    from tests.orchestrator.test_summary import KEYS

    text = (REPO / "docs" / "cli.md").read_text().split("\n### summary.json\n", 1)[1].split("\n## ", 1)[0]
    assert not sorted(k for k in KEYS if f"`{k}`" not in text)
