"""mkdocs hook: pages say `<!-- variables: quad -->` (or `gateway`) where the FMU's variable table
goes, and get it generated from the code's own table, so the docs never type it a second time."""

from __future__ import annotations

import re
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))  # document this checkout's code

MARKER = re.compile(r"<!-- variables: (\w+) -->")


def _tables() -> dict:
    from mavbridge.gateway.variables import GATEWAY_VARIABLES
    from quadfmu.fmu.variables import QUAD_VARIABLES

    return {"quad": QUAD_VARIABLES, "gateway": GATEWAY_VARIABLES}


def _cell(value) -> str:
    text = "" if value is None else str(value)
    return text.replace("|", "\\|")


def variables_markdown(variables) -> str:
    """A markdown table of an FMU variable table (value reference = row index)."""
    rows = ["| vr | name | type | causality | variability | unit | start | description |",
            "|---|---|---|---|---|---|---|---|"]
    for vr, v in enumerate(variables):
        start = "" if v.start is None else repr(v.start) if isinstance(v.start, str) else v.start
        rows.append("| " + " | ".join(_cell(c) for c in (vr, f"`{v.name}`", v.type, v.causality, v.variability,
                                                         v.unit or "", start, v.description)) + " |")
    return "\n".join(rows)


def on_page_markdown(markdown: str, page, config, files) -> str:
    tables = None

    def table(match: re.Match) -> str:
        nonlocal tables
        tables = tables or _tables()
        if match.group(1) not in tables:
            raise ValueError(f"{page.file.src_path}: no variable table named {match.group(1)!r}")
        return variables_markdown(tables[match.group(1)])

    return MARKER.sub(table, markdown)
