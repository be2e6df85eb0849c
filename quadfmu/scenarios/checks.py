"""The scenario check: does a run show the behaviour its file's [expect] table describes?

Each [[expect.check]] item is one metric (metrics.py) of some variables over a time window,
with bounds. The check passes when every item is within its bounds; the result keeps the
numbers so a failure says by how much.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from .metrics import MissingVariable, metric
from .spec import CheckSpec, Scenario


@dataclass(frozen=True)
class CheckItem:
    spec: CheckSpec
    value: float
    passed: bool | None  # None: the result lacks a variable this item needs

    def __str__(self) -> str:
        s = self.spec
        bounds = []
        if s.min is not None:
            bounds.append(f">= {s.min:g}")
        if s.max is not None:
            bounds.append(f"<= {s.max:g}")
        mark = {True: "PASS", False: "FAIL", None: "n/a "}[self.passed]
        value = "missing variable" if self.passed is None else f"{self.value:.6g}"
        return f"{mark}  {s.describe()} = {value}  (want {' and '.join(bounds)})"


@dataclass(frozen=True)
class CheckResult:
    scenario: str
    behaviour: str
    items: tuple[CheckItem, ...]

    @property
    def passed(self) -> bool:
        """True when every item that could be evaluated passed (and at least one could)."""
        evaluated = [i.passed for i in self.items if i.passed is not None]
        return bool(evaluated) and all(evaluated)

    @property
    def failures(self) -> list[CheckItem]:
        return [i for i in self.items if i.passed is False]

    def summary(self) -> str:
        """One line: the failed items, or 'ok'."""
        if self.passed:
            return "ok"
        return "; ".join(f"{i.spec.describe()} = {i.value:.4g}" for i in self.failures) or "nothing evaluated"

    def __str__(self) -> str:
        head = f"{self.scenario}: {'PASS' if self.passed else 'FAIL'} - expected: {self.behaviour}"
        return "\n".join([head, *(f"  {i}" for i in self.items)])


def within(value: float, lo: float | None, hi: float | None) -> bool:
    if math.isnan(value):
        return False
    return (lo is None or value >= lo) and (hi is None or value <= hi)


def check(result, scenario: Scenario) -> CheckResult:
    """Evaluate the scenario's expected behaviour on a result."""
    items = []
    for spec in scenario.checks:
        try:
            value = metric(result, scenario, spec.metric, spec.variables, spec.start, spec.end, spec.tolerance)
        except MissingVariable:
            items.append(CheckItem(spec, math.nan, None))
            continue
        items.append(CheckItem(spec, value, within(value, spec.min, spec.max)))
    return CheckResult(scenario.name, scenario.behaviour, tuple(items))
