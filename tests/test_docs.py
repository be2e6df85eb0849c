"""The front door and the house: a short README whose links all resolve, a docs site whose nav
lists every page, and no document that points at a file the repository does not have."""

from __future__ import annotations

import re
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
LINK = re.compile(r"\]\(([^)#\s]+)(?:#[^)]*)?\)")


def test_readme_is_short_and_its_links_resolve():
    text = (REPO / "README.md").read_text()
    assert len(text.splitlines()) <= 200
    for target in LINK.findall(text):
        if "://" not in target:
            assert (REPO / target).exists(), target


def test_docs_links_resolve_and_the_nav_lists_every_page():
    nav = (REPO / "mkdocs.yml").read_text()
    for page in (REPO / "docs").rglob("*.md"):
        assert f": {page.relative_to(REPO / 'docs').as_posix()}" in nav, f"{page} is not in mkdocs.yml's nav"
        for target in LINK.findall(page.read_text()):
            if "://" not in target:
                assert (page.parent / target).exists(), (page.name, target)
    for included in re.findall(r'--8<-- "([^"]+)"', "".join(p.read_text() for p in (REPO / "docs").rglob("*.md"))):
        assert (REPO / included).is_file(), included


def test_license_matches_pyproject():
    assert (REPO / "LICENSE").read_text().startswith("MIT License")
    assert 'license = { text = "MIT" }' in (REPO / "pyproject.toml").read_text()


def test_the_benchmarks_page_shows_every_benchmark_the_report_runs():
    import sys

    sys.path.insert(0, str(REPO / "benchmarks"))
    try:
        from report import BENCHMARKS
    finally:
        sys.path.remove(str(REPO / "benchmarks"))
    page = (REPO / "docs" / "benchmarks.md").read_text()
    shown = re.findall(r"^python benchmarks/(\w+)\.py", page, flags=re.M)
    assert shown == [*BENCHMARKS, "report"]
    assert all((REPO / "benchmarks" / f"{name}.py").is_file() for name in BENCHMARKS)
