"""What a sweep runs: `NAME=LO:HI[:N]` ranges made into a full grid or uniform random draws.

NAME is any FMU parameter (a start value: kp, m, phi0, control_start_time, ...) or an input
the scenario holds constant (efficiency1, thrust_ref, ...). Each run is a dict NAME -> value
applied to the scenario with Scenario.with_overrides.
"""

from __future__ import annotations

import itertools
import math
from dataclasses import dataclass

import numpy as np

from .spec import INPUTS, INT32, PARAMETERS, VARIABLES, Scenario, ScenarioError

DEFAULT_POINTS = 5
MAX_RUNS = 1_000_000


class DesignError(ValueError):
    """A --vary range or a sampling option is invalid (the message names the bad value)."""


@dataclass(frozen=True)
class Vary:
    name: str
    lo: float
    hi: float
    n: int = DEFAULT_POINTS
    integer: bool = False

    def points(self) -> list:
        """N evenly spaced values, ends included (integers for Integer variables)."""
        values = np.linspace(self.lo, self.hi, self.n)
        if self.integer:
            return [int(v) for v in values]
        return [float(v) for v in values]


def parse_vary(text: str, scenario: Scenario | None = None) -> Vary:
    """Parse NAME=LO:HI[:N]; with a scenario, NAME must be one of its parameters or constant inputs."""
    name, sep, rng = text.partition("=")
    name = name.strip()
    if not sep or not name:
        raise DesignError(f"--vary {text!r}: expected NAME=LO:HI[:N], e.g. kp=4:12:5")
    parts = rng.split(":")
    if len(parts) not in (2, 3):
        raise DesignError(f"--vary {text!r}: the range must be LO:HI or LO:HI:N, got {rng!r}")
    try:
        lo, hi = float(parts[0]), float(parts[1])
    except ValueError:
        raise DesignError(f"--vary {text!r}: LO and HI must be numbers, got {parts[0]!r} and {parts[1]!r}") from None
    if not (math.isfinite(lo) and math.isfinite(hi)):
        raise DesignError(f"--vary {text!r}: LO and HI must be finite")
    if lo > hi:
        raise DesignError(f"--vary {text!r}: LO ({lo:g}) is greater than HI ({hi:g})")
    n = DEFAULT_POINTS if lo != hi else 1
    if len(parts) == 3:
        try:
            n = int(parts[2])
        except ValueError:
            raise DesignError(f"--vary {text!r}: N must be a whole number, got {parts[2]!r}") from None
        if n < 1 or (n == 1 and lo != hi):
            raise DesignError(f"--vary {text!r}: N must be >= 2 (or 1 with LO == HI), got {n}")
    var = VARIABLES.get(name)
    if var is None or var.causality not in ("parameter", "input"):
        import difflib

        hint = difflib.get_close_matches(name, [*PARAMETERS, *INPUTS], n=1)
        what = "an output" if var is not None else "no FMU parameter or input has this name"
        raise DesignError(f"--vary {text!r}: unknown variable {name!r} ({what})"
                          + (f"; did you mean '{hint[0]}'?" if hint else ""))
    if var.type == "Boolean":
        raise DesignError(f"--vary {text!r}: {name} is Boolean; only numbers can be varied")
    integer = var.type == "Integer"
    if integer:
        values = np.linspace(lo, hi, n)
        if not (lo.is_integer() and hi.is_integer()) or not np.allclose(values, np.round(values)):
            raise DesignError(f"--vary {text!r}: {name} is an Integer; LO, HI and the N grid points must be whole "
                              f"numbers (e.g. {name}={int(lo)}:{int(hi)}:{int(hi - lo) + 1})")
        if not (INT32[0] <= lo and hi <= INT32[1]):
            raise DesignError(f"--vary {text!r}: {name} is an FMU Integer; LO and HI must fit its 32-bit range")
    if scenario is not None and name in scenario.table_inputs:
        raise DesignError(f"--vary {text!r}: {name} is a table input of scenario '{scenario.name}'; "
                          "only parameters and constant inputs can be varied")
    return Vary(name, lo, hi, n, integer)


def check_unique(varies: list[Vary]) -> None:
    seen = set()
    for v in varies:
        if v.name in seen:
            raise DesignError(f"--vary {v.name}: given more than once")
        seen.add(v.name)


def grid(varies: list[Vary]) -> list[dict]:
    """The full grid: every combination of every Vary's N points."""
    check_unique(varies)
    total = math.prod(v.n for v in varies) if varies else 0
    if total > MAX_RUNS:
        raise DesignError(f"the grid has {total} runs (more than {MAX_RUNS}); use fewer points or --samples")
    names = [v.name for v in varies]
    return [dict(zip(names, combo)) for combo in itertools.product(*(v.points() for v in varies))]


def samples(varies: list[Vary], n: int, seed: int | None = 0) -> list[dict]:
    """n random draws, uniform in each range (integers uniform over LO..HI)."""
    check_unique(varies)
    if n < 1 or n > MAX_RUNS:
        raise DesignError(f"--samples {n}: must be between 1 and {MAX_RUNS}")
    rng = np.random.default_rng(seed)
    columns = {}
    for v in varies:
        if v.integer:
            columns[v.name] = [int(x) for x in rng.integers(int(v.lo), int(v.hi) + 1, size=n)]
        else:
            columns[v.name] = [float(x) for x in rng.uniform(v.lo, v.hi, size=n)]
    return [{name: col[i] for name, col in columns.items()} for i in range(n)]


def design(scenario: Scenario, vary: list[str], n_samples: int | None = None, seed: int | None = 0) -> list[dict]:
    """The runs of a sweep from --vary texts (a grid, or n_samples random draws)."""
    if not vary:
        raise DesignError("give at least one --vary NAME=LO:HI[:N]")
    varies = [parse_vary(v, scenario) for v in vary]
    runs = samples(varies, n_samples, seed) if n_samples is not None else grid(varies)
    for run in runs[:1]:  # types are uniform over a design: one run checks them all
        try:
            scenario.with_overrides(run, source="--vary")
        except ScenarioError as error:
            raise DesignError(str(error)) from None
    return runs
