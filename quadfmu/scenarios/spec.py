"""Scenario files: load a TOML experiment and validate it strictly against quad.fmu's variables.

A scenario file (scenarios/NAME.toml) has four tables:

    [scenario]      name, description, stop_time, output_interval (s); optional paper
    [start_values]  FMU parameters (docs/fmu.md), e.g. phi0 = -0.8
    [inputs]        constant FMU inputs, e.g. mode = 0, omega1 = 684.87; optionally
                    interpolation = "hold" | "linear" and [[inputs.table]] rows
                    (time = ..., plus the same input names in every row)
    [expect]        behaviour (text) and [[expect.check]] items (see checks.py)

Every problem raises ScenarioError whose message names the file, the field and the problem.
"""

from __future__ import annotations

import difflib
import math
import re
import tomllib
from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np

from ..fmu.variables import QUAD_VARIABLES, Var
from .shipped import shipped_dir

SCENARIO_DIR = shipped_dir()
VARIABLES: dict[str, Var] = {v.name: v for v in QUAD_VARIABLES}
PARAMETERS = {n: v for n, v in VARIABLES.items() if v.causality == "parameter"}
INPUTS = {n: v for n, v in VARIABLES.items() if v.causality == "input"}
OUTPUTS = {n: v for n, v in VARIABLES.items() if v.causality == "output"}
# Quantities the checks may use besides the FMU outputs (metrics.py computes them).
DERIVED = {
    "tilt": "angle between body z and inertial z (rad)",
    "horizontal_distance": "distance in x-y from the start position (m)",
    "position_error": "distance from the position setpoint (mode 2) or the start position (m)",
}
METRICS = {
    "final": "value at the end of the window",
    "max": "largest value in the window",
    "min": "smallest value in the window",
    "max_abs": "largest |value| over the window and all the variables",
    "min_step": "smallest increase between consecutive samples (>= 0: non-decreasing)",
    "settling_time": "time after `from` until all |variables| stay within `tolerance`",
}
INTERPOLATIONS = ("hold", "linear")
# Limits (docs/robustness.md): a run records at most MAX_SAMPLES rows (stop_time = 1e308 or a
# tiny output interval would run forever and fill the memory); FMU Integers are 32-bit.
MAX_SAMPLES = 1_000_000
INT32 = (-(2**31), 2**31 - 1)
# A scenario's name becomes file names (NAME.png, NAME_ref.csv): one plain path component.
NAME_PATTERN = re.compile(r"[A-Za-z0-9][A-Za-z0-9_.-]{0,63}")


class ScenarioError(ValueError):
    """A scenario file (or an override of it) is invalid: names the file, the field and the problem."""

    def __init__(self, source: str | Path, field_name: str, problem: str) -> None:
        self.source = str(source)
        self.field = field_name
        self.problem = problem
        where = f"{self.source}: {field_name}: " if field_name else f"{self.source}: "
        super().__init__(where + problem)


@dataclass(frozen=True)
class CheckSpec:
    """One expected-behaviour item: metric(variables over [start, end]) within [min, max]."""

    metric: str
    variables: tuple[str, ...]
    start: float | None = None  # window start (s); None = start of the run
    end: float | None = None  # window end (s); None = end of the run
    tolerance: float | None = None
    min: float | None = None
    max: float | None = None
    label: str = ""

    def describe(self) -> str:
        if self.label:
            return self.label
        window = ""
        if self.start is not None or self.end is not None:
            window = f" on [{self.start or 0:g}, {'end' if self.end is None else format(self.end, 'g')}] s"
        return f"{self.metric}({', '.join(self.variables)}){window}"


@dataclass(frozen=True)
class Scenario:
    """A validated experiment: start values, input signals, run length and expected behaviour."""

    name: str
    description: str
    source: str
    stop_time: float
    output_interval: float
    start_values: dict = field(default_factory=dict)
    constants: dict = field(default_factory=dict)  # constant inputs
    table: tuple = ()  # rows (dicts with "time" and the table inputs)
    interpolation: str = "hold"
    behaviour: str = ""
    checks: tuple[CheckSpec, ...] = ()
    paper: str = ""

    # --- views ----------------------------------------------------------------------
    @property
    def table_inputs(self) -> tuple[str, ...]:
        return tuple(k for k in self.table[0] if k != "time") if self.table else ()

    def parameter(self, name: str):
        """A parameter's value for this scenario (its start value, else the FMU default)."""
        return self.start_values.get(name, PARAMETERS[name].start)

    def input_at(self, name: str, t):
        """An input's value at time(s) t as the FMU sees it (constant, table or FMU default)."""
        if name in self.constants:
            return np.broadcast_to(np.asarray(self.constants[name], dtype=float), np.shape(t)).copy()
        if name in self.table_inputs:
            times = np.array([r["time"] for r in self.table], dtype=float)
            values = np.array([r[name] for r in self.table], dtype=float)
            if self.interpolation == "linear":
                return np.interp(t, times, values)
            i = np.searchsorted(times, np.asarray(t, dtype=float) + 1e-9 * max(self.stop_time, 1.0), "right") - 1
            return values[np.clip(i, 0, len(values) - 1)]
        return np.broadcast_to(np.asarray(INPUTS[name].start, dtype=float), np.shape(t)).copy()

    def input_signals(self) -> np.ndarray:
        """The input table fmpy takes (structured array; `time`, then every FMU input in FMU order).

        Inputs the scenario does not mention keep their FMU default. "hold" tables become steps
        (two rows at each switching time), so the FMU sees piecewise-constant inputs. The same
        array is written as the CSV for `fmpy simulate --input-file`.
        """
        times = [0.0, self.stop_time]
        if self.table:
            times = []
            for i, r in enumerate(self.table):
                times += [r["time"]] * (2 if i and self.interpolation == "hold" else 1)
            if times[-1] < self.stop_time:
                times.append(self.stop_time)
        columns = {}
        for name in INPUTS:
            if name in self.table_inputs:
                values = [r[name] for r in self.table]
                column = []
                for i, v in enumerate(values):
                    column += [values[i - 1], v] if i and self.interpolation == "hold" else [v]
                column += [values[-1]] * (len(times) - len(column))
                columns[name] = column
            else:
                columns[name] = [self.constants.get(name, INPUTS[name].start)] * len(times)
        dtype = [("time", np.float64)] + [(n, np.float64) for n in columns]
        return np.array(list(zip(times, *columns.values())), dtype=dtype)

    def with_overrides(self, overrides: dict, source: str = "override") -> Scenario:
        """A copy with some parameters (start values) or constant inputs changed, type-checked."""
        start_values = dict(self.start_values)
        constants = dict(self.constants)
        for name, value in overrides.items():
            if name in self.table_inputs:
                raise ScenarioError(source, name, f"is a table input of scenario '{self.name}'; "
                                                  "only parameters and constant inputs can be varied")
            var = _variable(source, name, name, ("parameter", "input"))
            value = _typed(source, name, var, value)
            (start_values if var.causality == "parameter" else constants)[name] = value
        return replace(self, start_values=start_values, constants=constants)

    def with_stop_time(self, stop_time: float) -> Scenario:
        if not (math.isfinite(stop_time) and stop_time > 0):
            raise ScenarioError(self.source, "stop_time", f"must be a positive number, got {stop_time!r}")
        table = tuple(r for r in self.table if r["time"] <= stop_time)
        interval = min(self.output_interval, stop_time)
        _bounded_samples(self.source, stop_time, interval, "stop_time")
        return replace(self, stop_time=float(stop_time), output_interval=interval, table=table)


# --- loading ----------------------------------------------------------------------------
def scenario_path(name_or_path: str | Path) -> Path:
    """A scenario file from a path, or a name: a shipped one, else ./scenarios/NAME.toml (ScenarioError if none)."""
    p = Path(name_or_path)
    if p.suffix == ".toml" or p.exists():
        if not p.is_file():
            raise ScenarioError(p, "", "no such scenario file")
        return p
    for folder in (SCENARIO_DIR, Path.cwd() / "scenarios"):
        candidate = folder / f"{name_or_path}.toml"
        if candidate.is_file():
            return candidate
    known = [name for names in shipped_scenarios().values() for name in names]
    hint = difflib.get_close_matches(str(name_or_path), known, n=1)
    raise ScenarioError(name_or_path, "", "no scenario of this name"
                        + (f"; did you mean '{hint[0]}'?" if hint else "")
                        + f" (known: {', '.join(known)})")


def scenario_names() -> list[str]:
    """Names of the paper's experiments, the scenarios at the top of scenarios/."""
    return sorted(p.stem for p in SCENARIO_DIR.glob("*.toml"))


# The shipped scenarios by folder of scenarios/ ("" = its top): what each group is.
SCENARIO_GROUPS = {"": "the paper's experiments", "air": "wind, turbulence, drag and ground effect"}


def shipped_scenarios() -> dict[str, list[str]]:
    """Every shipped scenario's name (as `quadfmu run` takes it: air/dash), by group of SCENARIO_GROUPS."""
    return {group: sorted(f"{group}/{p.stem}" if group else p.stem for p in (SCENARIO_DIR / group).glob("*.toml"))
            for group in SCENARIO_GROUPS}


def load_scenario(name_or_path: str | Path) -> Scenario:
    """Read and validate a scenario (a name in scenarios/ or a path)."""
    path = scenario_path(name_or_path)
    try:
        data = tomllib.loads(path.read_text(encoding="utf-8"))
    except tomllib.TOMLDecodeError as error:
        raise ScenarioError(path, "", f"invalid TOML: {error}") from None
    except (OSError, UnicodeDecodeError) as error:
        raise ScenarioError(path, "", f"cannot read: {error}") from None
    except RecursionError:  # tomllib parses nested arrays and tables recursively
        raise ScenarioError(path, "", "arrays or tables nested too deeply to read") from None
    try:
        return parse_scenario(data, path)
    except RecursionError:
        raise ScenarioError(path, "", "arrays or tables nested too deeply") from None


def parse_scenario(data: dict, source: str | Path = "<scenario>") -> Scenario:
    """Validate the content of a scenario file (a dict as tomllib returns it)."""
    src = str(source)
    _keys(src, "", data, required=("scenario", "expect"), optional=("start_values", "inputs"))
    head = _table(src, "scenario", data["scenario"])
    _keys(src, "scenario", head, required=("name", "description", "stop_time", "output_interval"),
          optional=("paper",))
    name = _string(src, "scenario.name", head["name"])
    if not NAME_PATTERN.fullmatch(name) or ".." in name:
        raise ScenarioError(src, "scenario.name", f"{name!r} must be letters, digits, '_', '-' or '.' (at most 64, "
                                                  "no '..'): it names the scenario's files")
    stop_time = _positive(src, "scenario.stop_time", head["stop_time"])
    output_interval = _positive(src, "scenario.output_interval", head["output_interval"])
    if output_interval > stop_time:
        raise ScenarioError(src, "scenario.output_interval", f"{output_interval} is longer than stop_time {stop_time}")
    _bounded_samples(src, stop_time, output_interval)

    start_values = {}
    for key, value in _table(src, "start_values", data.get("start_values", {})).items():
        var = _variable(src, f"start_values.{key}", key, ("parameter",))
        start_values[key] = _typed(src, f"start_values.{key}", var, value)

    inputs = dict(_table(src, "inputs", data.get("inputs", {})))
    rows = inputs.pop("table", None)
    interpolation = inputs.pop("interpolation", "hold")
    if interpolation not in INTERPOLATIONS:
        raise ScenarioError(src, "inputs.interpolation", f"must be one of {INTERPOLATIONS}, got {interpolation!r}")
    constants = {}
    for key, value in inputs.items():
        var = _variable(src, f"inputs.{key}", key, ("input",))
        constants[key] = _typed(src, f"inputs.{key}", var, value)
    table = _input_table(src, rows, constants, stop_time) if rows is not None else ()

    expect = _table(src, "expect", data["expect"])
    _keys(src, "expect", expect, required=("behaviour", "check"))
    behaviour = _string(src, "expect.behaviour", expect["behaviour"])
    items = expect["check"]
    if not isinstance(items, list) or not items or not all(isinstance(c, dict) for c in items):
        raise ScenarioError(src, "expect.check", "must be one or more [[expect.check]] tables")
    checks = tuple(_check(src, f"expect.check[{i}]", c, stop_time) for i, c in enumerate(items))
    return Scenario(
        name=name, description=_string(src, "scenario.description", head["description"]), source=src,
        stop_time=stop_time, output_interval=output_interval, start_values=start_values, constants=constants,
        table=table, interpolation=interpolation, behaviour=behaviour, checks=checks,
        paper=_string(src, "scenario.paper", head.get("paper", ""), allow_empty=True),
    )


def _input_table(src: str, rows, constants: dict, stop_time: float) -> tuple:
    where = "inputs.table"
    if not isinstance(rows, list) or not rows or not all(isinstance(r, dict) for r in rows):
        raise ScenarioError(src, where, "must be one or more [[inputs.table]] rows")
    names = [k for k in rows[0] if k != "time"]
    if not names:
        raise ScenarioError(src, f"{where}[0]", "a row needs `time` and at least one input")
    table = []
    last = -math.inf
    for i, row in enumerate(rows):
        here = f"{where}[{i}]"
        if "time" not in row:
            raise ScenarioError(src, f"{here}.time", "missing field")
        t = _number(src, f"{here}.time", row["time"])
        if i == 0 and t != 0.0:
            raise ScenarioError(src, f"{here}.time", f"the first row must be at time 0, got {t}")
        if t <= last:
            raise ScenarioError(src, f"{here}.time", f"times must increase, got {t} after {last}")
        if t > stop_time:
            raise ScenarioError(src, f"{here}.time", f"{t} is after stop_time {stop_time}")
        last = t
        keys = [k for k in row if k != "time"]
        if set(keys) != set(names):
            missing = sorted(set(names) - set(keys))
            extra = sorted(set(keys) - set(names))
            problem = (f"missing field(s) {missing}" if missing else "") + \
                      ("; " if missing and extra else "") + (f"field(s) {extra} not in the first row" if extra else "")
            raise ScenarioError(src, here, f"every row must give the same inputs as the first ({names}): {problem}")
        out = {"time": t}
        for k in names:
            var = _variable(src, f"{here}.{k}", k, ("input",))
            if k in constants:
                raise ScenarioError(src, f"{here}.{k}", "is also a constant input in [inputs]")
            out[k] = _typed(src, f"{here}.{k}", var, row[k])
        table.append(out)
    return tuple(table)


def _check(src: str, where: str, item: dict, stop_time: float) -> CheckSpec:
    _keys(src, where, item, required=("metric",),
          optional=("variable", "variables", "from", "to", "tolerance", "min", "max", "label"))
    metric = item["metric"]
    if not isinstance(metric, str) or metric not in METRICS:
        hint = difflib.get_close_matches(str(metric), METRICS, n=1)
        raise ScenarioError(src, f"{where}.metric", f"unknown metric {metric!r}"
                            + (f"; did you mean '{hint[0]}'?" if hint else "") + f" (one of {', '.join(METRICS)})")
    if ("variable" in item) == ("variables" in item):
        raise ScenarioError(src, where, "give exactly one of `variable` (a name) or `variables` (a list)")
    if "variable" in item:
        variables = (_string(src, f"{where}.variable", item["variable"]),)
    else:
        raw = item["variables"]
        if not isinstance(raw, list) or not raw:
            raise ScenarioError(src, f"{where}.variables", f"must be a non-empty list of names, got {raw!r}")
        variables = tuple(_string(src, f"{where}.variables", v) for v in raw)
    for v in variables:
        if v not in OUTPUTS and v not in DERIVED:
            known = [*OUTPUTS, *DERIVED]
            hint = difflib.get_close_matches(v, known, n=1)
            raise ScenarioError(src, f"{where}.variable", f"unknown variable {v!r} (not an FMU output nor one of "
                                f"{', '.join(DERIVED)})" + (f"; did you mean '{hint[0]}'?" if hint else ""))
        if OUTPUTS.get(v) is not None and OUTPUTS[v].type != "Real":
            raise ScenarioError(src, f"{where}.variable", f"{v!r} is {OUTPUTS[v].type}; checks take Real outputs")
    if metric in ("final", "max", "min", "min_step") and len(variables) != 1:
        raise ScenarioError(src, f"{where}.variables", f"metric {metric!r} takes one variable")
    start = _number(src, f"{where}.from", item["from"]) if "from" in item else None
    end = _number(src, f"{where}.to", item["to"]) if "to" in item else None
    for key, t in (("from", start), ("to", end)):
        if t is not None and not 0.0 <= t <= stop_time:
            raise ScenarioError(src, f"{where}.{key}", f"{t} is outside the run [0, {stop_time}]")
    if start is not None and end is not None and end < start:
        raise ScenarioError(src, f"{where}.to", f"{end} is before `from` {start}")
    tolerance = _positive(src, f"{where}.tolerance", item["tolerance"]) if "tolerance" in item else None
    if metric == "settling_time" and tolerance is None:
        raise ScenarioError(src, f"{where}.tolerance", "missing field (settling_time needs a tolerance)")
    if metric != "settling_time" and tolerance is not None:
        raise ScenarioError(src, f"{where}.tolerance", f"only settling_time takes a tolerance, not {metric!r}")
    lo = _number(src, f"{where}.min", item["min"]) if "min" in item else None
    hi = _number(src, f"{where}.max", item["max"]) if "max" in item else None
    if lo is None and hi is None:
        raise ScenarioError(src, where, "missing field: give `min`, `max` or both")
    if lo is not None and hi is not None and hi < lo:
        raise ScenarioError(src, f"{where}.max", f"{hi} is below min {lo}")
    label = _string(src, f"{where}.label", item.get("label", ""), allow_empty=True)
    return CheckSpec(metric, variables, start, end, tolerance, lo, hi, label)


# --- field helpers ----------------------------------------------------------------------
def _keys(src: str, where: str, table: dict, required=(), optional=()) -> None:
    prefix = f"{where}." if where else ""
    for key in required:
        if key not in table:
            raise ScenarioError(src, prefix + key, "missing field")
    allowed = (*required, *optional)
    for key in table:
        if key not in allowed:
            hint = difflib.get_close_matches(key, allowed, n=1)
            raise ScenarioError(src, prefix + key, "unknown field" + (f"; did you mean '{hint[0]}'?" if hint else "")
                                + f" (allowed: {', '.join(allowed)})")


def _table(src: str, where: str, value) -> dict:
    if not isinstance(value, dict):
        raise ScenarioError(src, where, f"must be a table ([{where}]), got {type(value).__name__}")
    return value


def _variable(src: str, where: str, name: str, causalities: tuple[str, ...]) -> Var:
    var = VARIABLES.get(name)
    kind = " or ".join(causalities)
    if var is None or var.causality not in causalities:
        pool = [n for n, v in VARIABLES.items() if v.causality in causalities]
        hint = difflib.get_close_matches(name, pool, n=1)
        what = (f"is an FMU {var.causality}, not a {kind}" if var is not None
                else f"unknown variable (no FMU {kind} of quad.fmu has this name)")
        raise ScenarioError(src, where, what + (f"; did you mean '{hint[0]}'?" if hint else ""))
    return var


def _typed(src: str, where: str, var: Var, value):
    """Check a value against the variable's type; returns it as that type."""
    if var.type == "Real":
        return _number(src, where, value, f"Real {var.name}")
    if var.type == "Integer":
        if isinstance(value, float) and value.is_integer():
            value = int(value)
        if isinstance(value, bool) or not isinstance(value, int):
            raise ScenarioError(src, where, f"wrong type: Integer {var.name} needs an integer, got {value!r}")
        if not INT32[0] <= value <= INT32[1]:
            raise ScenarioError(src, where, f"Integer {var.name} = {value} is outside the FMU's 32-bit range")
        return value
    if var.type == "Boolean":
        if not isinstance(value, bool):
            raise ScenarioError(src, where, f"wrong type: Boolean {var.name} needs true or false, got {value!r}")
        return value
    raise ScenarioError(src, where, f"{var.type} variables cannot be set by a scenario")


def _number(src: str, where: str, value, what: str = "a number") -> float:
    if isinstance(value, bool) or not isinstance(value, int | float | np.integer | np.floating):
        raise ScenarioError(src, where, f"wrong type: {what} needs a number, got {value!r}")
    value = float(value)
    if not math.isfinite(value):
        raise ScenarioError(src, where, f"must be finite, got {value!r}")
    return value


def _bounded_samples(src: str, stop_time: float, output_interval: float, where: str = "scenario") -> None:
    samples = stop_time / output_interval
    if samples > MAX_SAMPLES:
        raise ScenarioError(src, where, f"stop_time {stop_time:g} s / output_interval {output_interval:g} s = "
                                        f"{samples:.3g} samples; at most {MAX_SAMPLES} per run")


def _positive(src: str, where: str, value) -> float:
    value = _number(src, where, value)
    if value <= 0.0:
        raise ScenarioError(src, where, f"must be > 0, got {value!r}")
    return value


def _string(src: str, where: str, value, allow_empty: bool = False) -> str:
    if not isinstance(value, str):
        raise ScenarioError(src, where, f"wrong type: needs a string, got {value!r}")
    if not value.strip() and not allow_empty:
        raise ScenarioError(src, where, "must not be empty")
    return value
