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


# A repository path as pages and docstrings name them: from a top-level folder to a file.
NAMED_FILE = re.compile(r"(?<![\w./-])((?:quadfmu|mavbridge|tests|docs|scenarios|benchmarks|examples|\.ci)/"
                        r"[\w./-]*\w\.(?:py|md|toml|csv|c|h|ssd|params|parm|png|yml|txt))\b")


PLACEHOLDERS = ("NAME", "/x.toml")  # patterns a page explains (scenarios/NAME.toml), not files


def _docstrings(path: Path) -> str:
    import ast

    tree = ast.parse(path.read_text(encoding="utf-8"))
    nodes = [tree, *(n for n in ast.walk(tree) if isinstance(n, ast.FunctionDef | ast.AsyncFunctionDef | ast.ClassDef))]
    return "\n".join(ast.get_docstring(n) or "" for n in nodes)


def test_every_file_a_page_or_docstring_names_exists():
    texts = {page: page.read_text() for page in [REPO / "README.md", *(REPO / "docs").rglob("*.md")]}
    for top in ("quadfmu", "mavbridge", "tests", "benchmarks", "examples"):
        for source in (REPO / top).rglob("*.py"):
            texts[source] = _docstrings(source)
    missing = sorted({f"{where.relative_to(REPO)}: {name}" for where, text in texts.items()
                      for name in NAMED_FILE.findall(text)
                      if not (REPO / name).exists() and not any(p in name for p in PLACEHOLDERS)})
    assert missing == []
