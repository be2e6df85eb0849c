"""Range checks as data: one `Rule` per check, in the order they are checked.

Params, SensorConfig and Inputs validate through tables of Rules (params.PARAM_RULES,
sensors.SENSOR_RULES, vehicle.INPUT_RULES), so every FMU built from this core applies the same
checks with the same words: quad.fmu runs them here, and quad_native.fmu's C reads the same
tables, generated into its header (docs/native.md). A message that carries a number is a
`str.format` template whose fields are named (`{h:g}`, `{t:.6g}`); `printf_template` turns one
into the C format string with its fields in order.
"""

from __future__ import annotations

import math
import re
from collections.abc import Callable, Mapping
from dataclasses import dataclass

from .errors import QuadError

# op -> does `value` pass against `bound`?
_TESTS: dict[str, Callable[[object, object], bool]] = {
    "finite": lambda v, b: not isinstance(v, bool) and isinstance(v, (int, float)) and math.isfinite(v),
    ">": lambda v, b: v > b,
    ">=": lambda v, b: v >= b,
    "<": lambda v, b: v < b,
    "<=": lambda v, b: v <= b,
    "one_of": lambda v, b: v in b,
    "integer_in": lambda v, b: not isinstance(v, bool) and isinstance(v, int) and b[0] <= v < b[1],
}
OPS = tuple(_TESTS)
FINITE = "must be a finite number"


@dataclass(frozen=True)
class Rule:
    """`name` must satisfy `op` against `bound` (a number; a tuple of values for one_of; [low,
    high) for integer_in), or it is refused with `reason`."""

    name: str
    op: str
    bound: float | tuple = 0.0
    reason: str = FINITE

    def __post_init__(self) -> None:
        if self.op not in _TESTS:
            raise ValueError(f"unknown rule op {self.op!r} (one of {OPS})")

    def holds(self, value: object) -> bool:
        return _TESTS[self.op](value, self.bound)


def finite(*names: str) -> tuple[Rule, ...]:
    return tuple(Rule(n, "finite") for n in names)


def at_least(bound: float, *names: str) -> tuple[Rule, ...]:
    return tuple(Rule(n, ">=", bound, f"must be >= {bound:g}") for n in names)


def above(bound: float, *names: str) -> tuple[Rule, ...]:
    return tuple(Rule(n, ">", bound, f"must be > {bound:g}") for n in names)


def check(rules: tuple[Rule, ...], values: Mapping[str, object],
          error: Callable[[str, object, str], QuadError]) -> None:
    """Raise `error(name, value, reason)` for the first rule `values` break."""
    for rule in rules:
        value = values[rule.name]
        if not rule.holds(value):
            raise error(rule.name, value, rule.reason)


def first_broken(rules: tuple[Rule, ...], values: Mapping[str, object]) -> Rule | None:
    """The first rule `values` break, or None."""
    return next((r for r in rules if not r.holds(values[r.name])), None)


_FIELD = re.compile(r"\{(\w+)(?::([^}]*))?\}")


def printf_template(template: str) -> tuple[str, tuple[str, ...]]:
    """A `str.format` template as a C format string and the names of its fields, in order.
    `{x:.6g}` becomes `%.6g`; a field without a format (`{value}`) becomes `%s`, for the C to
    pass Python's repr of the value."""
    names: list[str] = []

    def replace(match: re.Match) -> str:
        names.append(match.group(1))
        return "%" + (match.group(2) or "s")

    text = _FIELD.sub(replace, template.replace("%", "%%"))
    if "{" in text or "}" in text:
        raise ValueError(f"a template with a brace that is not a field: {template!r}")
    return text, tuple(names)
