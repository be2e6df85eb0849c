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
        path, _, section = included.partition(":")  # a file, or a named section of it
        assert (REPO / path).is_file(), included
        if section:
            text = (REPO / path).read_text()
            assert f"--8<-- [start:{section}]" in text and f"--8<-- [end:{section}]" in text, included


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


def _layout_names(block: str) -> list[str]:
    """The quadfmu/ and mavbridge/ modules and folders a layout block names, as repository paths.

    A line at the left margin names a path; one indented by two spaces, names (comma-separated)
    inside the last top-level folder; a line indented further continues the description. In a
    description, outside parentheses, a lone lower-case word between commas, colons or
    semicolons (`tracer`, `emit_c.py`, `static/`) names a module or folder of that line's folder;
    anything of more words is prose."""
    entries: list[tuple[list[str], str]] = []
    top = ""
    for line in block.splitlines():
        indent = len(line) - len(line.lstrip())
        if indent > 4 and entries:
            entries[-1] = (entries[-1][0], entries[-1][1] + " " + line.strip())
            continue
        head = re.match(r"\s*([\w./]+(?:, [\w./]+)*)\s+(.*)", line)
        if head is None:
            continue
        paths = [p.strip() for p in head[1].split(",")]
        if indent == 0:
            top = paths[0] if paths[0].endswith("/") else ""
        else:
            paths = [top + p for p in paths]
        entries.append((paths, head[2]))
    names = []
    for paths, description in entries:
        names += paths
        folder = paths[0] if paths[0].endswith("/") else paths[0].rpartition("/")[0] + "/"
        prose = re.sub(r"\([^()]*\)", "", description)
        names += re.findall(r"(?<![\w./])((?:quadfmu|mavbridge)/[\w./]*\w/?)", description)
        names += [folder + item.strip() for item in re.split(r"[,;:]", prose)
                  if re.fullmatch(r"[a-z_][a-z0-9_]*(?:\.py|/)?", item.strip())]
    return [n for n in names if n.startswith(("quadfmu/", "mavbridge/"))]


def test_every_module_a_layout_names_exists():
    for page in ("README.md", "docs/index.md"):
        (block,) = [b for lang, b in re.findall(r"^```(\w*)\n(.*?)^```", (REPO / page).read_text(), re.M | re.S)
                    if not lang and b.startswith("quadfmu/")]
        names = _layout_names(block)
        assert len(names) > 20 and "quadfmu/native/" in names, (page, names)
        missing = [n for n in names if not ((REPO / n).exists() or (REPO / f"{n}.py").is_file())]
        assert missing == [], page


def test_the_layout_rule_finds_a_module_that_is_gone():
    names = _layout_names("quadfmu/native/     quad_native.fmu: tracer (on symbolic values), emit_c\n"
                          "mavbridge/          MAVLink, by role:\n  wire/             codec, links, a telemetry log\n")
    assert names == ["quadfmu/native/", "quadfmu/native/tracer", "quadfmu/native/emit_c", "mavbridge/",
                     "mavbridge/wire/", "mavbridge/wire/codec", "mavbridge/wire/links"]
