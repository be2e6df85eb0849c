"""The shell commands a documentation page shows, exactly as a user would paste them.

    commands(page) -> ["quadfmu build", "fmpy simulate quad.fmu ...", ...]

Read from the page's ```bash blocks (and, with `recipe=`, from a `<!-- NAME recipe ... -->` block
of console lines, typed at a prompt that does not know `#`: there the comments go): one command a
line, backslash continuations joined, comment-only lines dropped.
A trailing `# comment` stays, as bash ignores it when a user pastes the line. `typed(command,
places)` replaces the documented placeholders (PLACEHOLDERS) by real paths and values, and
changes nothing else: what runs is what the page shows.
"""

from __future__ import annotations

import re
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]

# Each placeholder a page uses for something only the user knows -> the key of `places` whose
# value typed() puts there (`{name}` inside a fixed text: only that part varies).
PLACEHOLDERS = {
    "path/to/my_scenario.toml": "scenario",
    "path/to/quad.fmu": "quad_fmu",
    "path/to/arducopter": "arducopter",
    "path/to/px4": "px4",
    "/path/to/sitl": "sitl",
    "$HOME/sitl": "sitl",
    "tcp://HOST:": "tcp://{host}:",
    "RUN_ID": "run_id",
}


def _blocks(text: str, fence: str) -> list[str]:
    return re.findall(rf"^```{fence}\n(.*?)^```", text, re.M | re.S)


def _lines(block: str) -> list[str]:
    joined = re.sub(r"\\\n\s*", "", block)
    return [line.strip() for line in joined.splitlines() if line.strip() and not line.strip().startswith("#")]


def commands(page: Path | str, recipe: str | None = None) -> list[str]:
    """The page's shell commands in page order; with `recipe`, the lines of its `<!-- RECIPE recipe` block."""
    page = REPO / page if not Path(page).is_absolute() else Path(page)
    text = page.read_text()
    if recipe is None:
        return [line for block in _blocks(text, "bash") for line in _lines(block)]
    found = re.search(rf"<!-- {re.escape(recipe)} recipe[^>]*-->\s*```\w*\n(.*?)^```", text, re.M | re.S)
    if found is None:
        raise ValueError(f"{page}: no {recipe!r} recipe block")
    return [words(line) for line in _lines(found[1])]  # a console, unlike bash, would read the comment


def words(command: str) -> str:
    """The command without its trailing comment: what bash runs of it."""
    return re.sub(r"\s+#.*$", "", command).strip()


def typed(command: str, places: dict[str, str]) -> str:
    """The command with each documented placeholder it holds replaced by `places[...]`; a
    placeholder without a value is an error, not left for bash to trip over."""
    for placeholder, key in PLACEHOLDERS.items():
        if placeholder not in command:
            continue
        if "{" in key:  # a placeholder inside a fixed text (tcp://HOST:PORT): only the name varies
            name = key[key.index("{") + 1:key.index("}")]
            if name not in places:
                raise KeyError(f"{command!r}: no value for {name}")
            command = command.replace(placeholder, key.format(**{name: places[name]}))
            continue
        if key not in places:
            raise KeyError(f"{command!r}: no value for {placeholder}")
        command = command.replace(placeholder, places[key])
    return command
