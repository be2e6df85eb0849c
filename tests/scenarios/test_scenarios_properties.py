"""Property-based tests (hypothesis) of scenario files. Each has a bounded example count and no
deadline (machines are shared); none may raise anything but the component's own error, crash,
hang, or accept nonsense silently.
"""

from __future__ import annotations

import math
import tomllib

from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from quadfmu.fmu.variables import QUAD_VARIABLES
from quadfmu.scenarios.spec import SCENARIO_DIR, ScenarioError, parse_scenario

SOME = settings(max_examples=300, deadline=None, database=None, suppress_health_check=[HealthCheck.too_slow])

numbers = st.one_of(st.floats(allow_nan=True, allow_infinity=True), st.integers(-(2**70), 2**70),
                    st.sampled_from([0.0, -0.0, 1e-300, 1e300, -1.0, 0.5, 1e-12]))
toml_values = st.recursive(
    st.one_of(numbers, st.booleans(), st.text(max_size=20), st.none()),
    lambda inner: st.one_of(st.lists(inner, max_size=4), st.dictionaries(st.text(max_size=12), inner, max_size=4)),
    max_leaves=12,
)
SHIPPED = {p.stem: tomllib.loads(p.read_text()) for p in sorted(SCENARIO_DIR.glob("*.toml"))}


def _paths(data, prefix=()):
    """Every (path, value) in a nested scenario dict, tables and array items included."""
    items = data.items() if isinstance(data, dict) else enumerate(data) if isinstance(data, list) else ()
    for key, value in items:
        yield prefix + (key,), value
        yield from _paths(value, prefix + (key,))


def _replace(data, path, value):
    if not path:
        return value
    copy = dict(data) if isinstance(data, dict) else list(data)
    copy[path[0]] = _replace(copy[path[0]], path[1:], value)
    return copy


@st.composite
def mutated_scenarios(draw):
    """A shipped scenario with one value anywhere in it replaced by anything TOML can hold."""
    data = SHIPPED[draw(st.sampled_from(sorted(SHIPPED)))]
    paths = [p for p, _ in _paths(data)]
    path = draw(st.sampled_from(paths))
    return _replace(data, path, draw(toml_values))


@SOME
@given(st.one_of(mutated_scenarios(), st.dictionaries(st.text(max_size=12), toml_values, max_size=5)))
def test_scenario_files_load_or_name_their_problem(data):
    try:
        scenario = parse_scenario(data, "fuzz.toml")
    except ScenarioError as error:
        assert str(error).startswith("fuzz.toml: ") and error.problem
        return
    assert scenario.stop_time > 0 and math.isfinite(scenario.stop_time)
    assert scenario.stop_time / scenario.output_interval <= 1_000_000
    for name, value in scenario.start_values.items():  # what reaches the FMU has the FMU's types
        var = next(v for v in QUAD_VARIABLES if v.name == name)
        assert isinstance(value, {"Real": float, "Integer": int, "Boolean": bool}[var.type])
        assert var.type != "Integer" or -(2**31) <= value < 2**31
