"""Scenario files: the shipped ones load; bad ones fail naming the file, the field and the problem."""

from __future__ import annotations

import numpy as np
import pytest

from quadfmu.fmu.variables import QUAD_VARIABLES
from quadfmu.scenarios.fmpy_cli import FMPY_DIR, input_csv_name
from quadfmu.scenarios.spec import ScenarioError, load_scenario, parse_scenario, scenario_names

PAPER = ("takeoff", "tumble", "step_response", "takeoff_recovery")

GOOD = """
[scenario]
name = "mini"
description = "a minimal scenario"
stop_time = 1.0
output_interval = 0.1

[start_values]
phi0 = 0.1

[inputs]
mode = 1

[expect]
behaviour = "levels out"

[[expect.check]]
metric = "max"
variable = "tilt"
max = 0.2
"""


def write(tmp_path, text: str, name: str = "mini.toml"):
    path = tmp_path / name
    path.write_text(text)
    return path


def test_shipped_scenarios_include_the_papers_four_plus_hover_and_position_step():
    names = scenario_names()
    for name in (*PAPER, "hover", "position_step"):
        assert name in names
    for name in names:
        s = load_scenario(name)
        assert s.name == name and s.checks and s.behaviour


def test_paper_settings_are_as_the_issue_states():
    import math

    m, g, k = 0.468, 9.81, 2.98e-6
    w = math.sqrt(((m * g + 1) / 4) / k)
    takeoff = load_scenario("takeoff")
    assert takeoff.constants["mode"] == 0 and takeoff.stop_time == 10.0
    assert all(takeoff.constants[f"omega{i}"] == pytest.approx(w, rel=1e-12) for i in range(1, 5))
    tumble = load_scenario("tumble")
    rates = tuple(tumble.start_values[n] for n in ("dphi0", "dtheta0", "dpsi0"))
    assert rates == (-0.3, -1.2, 1.5) and tumble.stop_time == 4.0
    step = load_scenario("step_response")
    assert tuple(step.start_values[n] for n in ("dphi0", "dtheta0", "dpsi0")) == tuple(2 * r for r in rates)
    assert (step.start_values["phi0"], step.start_values["theta0"]) == (-0.8, -0.28)
    recovery = load_scenario("takeoff_recovery")
    assert recovery.start_values["control_start_time"] == recovery.stop_time / 4
    e = recovery.constants
    assert e["efficiency1"] == e["efficiency2"] < 1 and "efficiency3" not in e and e["mode"] == 1
    assert load_scenario("position_step").constants["mode"] == 2


def test_load_by_path_and_parse(tmp_path):
    s = load_scenario(write(tmp_path, GOOD))
    assert s.start_values == {"phi0": 0.1} and s.constants == {"mode": 1}
    assert s.checks[0].metric == "max" and s.checks[0].variables == ("tilt",)


@pytest.mark.parametrize("edit, field, problem", [
    (("phi0 = 0.1", "phi_zero = 0.1"), "start_values.phi_zero", "unknown variable"),
    (("mode = 1", "modus = 1"), "inputs.modus", "unknown variable"),
    (("phi0 = 0.1", "x = 0.1"), "start_values.x", "is an FMU output"),
    (("phi0 = 0.1", "mode = 1"), "start_values.mode", "is an FMU input"),
    (('name = "mini"\n', ""), "scenario.name", "missing field"),
    (("stop_time = 1.0\n", ""), "scenario.stop_time", "missing field"),
    (('behaviour = "levels out"\n', ""), "expect.behaviour", "missing field"),
    (("phi0 = 0.1", 'phi0 = "tilted"'), "start_values.phi0", "wrong type"),
    (("mode = 1", "mode = 1.5"), "inputs.mode", "wrong type"),
    (("mode = 1", "mode = true"), "inputs.mode", "wrong type"),
    (("stop_time = 1.0", 'stop_time = "long"'), "scenario.stop_time", "wrong type"),
    (("stop_time = 1.0", "stop_time = -1.0"), "scenario.stop_time", "must be > 0"),
    (("[start_values]\nphi0 = 0.1", "[start_values]\nground_contact = 1"), "start_values.ground_contact",
     "wrong type"),
    (('metric = "max"', 'metric = "maximum"'), "expect.check[0].metric", "unknown metric"),
    (('variable = "tilt"', 'variable = "tilth"'), "expect.check[0].variable", "unknown variable"),
    (("max = 0.2", ""), "expect.check[0]", "missing field"),
    (("output_interval = 0.1", "output_interval = 0.1\nstep = 3"), "scenario.step", "unknown field"),
])
def test_bad_scenario_files_name_the_file_the_field_and_the_problem(tmp_path, edit, field, problem):
    old, new = edit
    assert old in GOOD
    path = write(tmp_path, GOOD.replace(old, new, 1))
    with pytest.raises(ScenarioError) as info:
        load_scenario(path)
    message = str(info.value)
    assert str(path) in message and field in message and problem in message, message
    assert info.value.field == field


def test_invalid_toml_and_missing_files(tmp_path):
    path = write(tmp_path, "[scenario\nname = 1")
    with pytest.raises(ScenarioError, match="invalid TOML") as info:
        load_scenario(path)
    assert str(path) in str(info.value)
    with pytest.raises(ScenarioError, match="no scenario of this name; did you mean 'takeoff'"):
        load_scenario("takeof")


def test_input_table_rows_are_validated(tmp_path):
    table = GOOD + '\n[[inputs.table]]\ntime = 0.0\nz_ref = 0.0\n[[inputs.table]]\ntime = {t}\n{row}\n'
    cases = [
        (table.format(t=0.5, row="z_ref = 1.0"), None, None),
        (table.format(t=0.5, row="x_ref = 1.0"), "inputs.table[1]", "missing field(s) ['z_ref']"),
        (table.format(t=0.0, row="z_ref = 1.0"), "inputs.table[1].time", "times must increase"),
        (table.format(t=2.0, row="z_ref = 1.0"), "inputs.table[1].time", "after stop_time"),
        (table.format(t=0.5, row='z_ref = "up"'), "inputs.table[1].z_ref", "wrong type"),
        (table.format(t=0.5, row="z_ref = 1.0").replace("time = 0.0", "time = 0.2"), "inputs.table[0].time",
         "first row must be at time 0"),
    ]
    for text, field, problem in cases:
        path = write(tmp_path, text)
        if field is None:
            s = load_scenario(path)
            assert s.table_inputs == ("z_ref",)
            continue
        with pytest.raises(ScenarioError) as info:
            load_scenario(path)
        assert field in str(info.value) and problem in str(info.value), str(info.value)


def test_hold_tables_become_steps_and_every_input_is_in_the_signals():
    s = load_scenario("position_step")
    sig = s.input_signals()
    inputs = [v.name for v in QUAD_VARIABLES if v.causality == "input"]
    assert sig.dtype.names == ("time", *inputs)  # time + every FMU input
    assert list(sig["time"]) == [0.0, 1.0, 1.0, 15.0]
    assert list(sig["z_ref"]) == [0.0, 0.0, 1.0, 1.0]
    assert list(sig["mode"]) == [2.0] * 4 and list(sig["efficiency3"]) == [1.0] * 4
    assert s.input_at("z_ref", np.array([0.5, 0.999, 1.0, 7.0])).tolist() == [0.0, 0.0, 1.0, 1.0]


def test_overrides_are_type_checked_against_the_variable_table():
    s = load_scenario("step_response")
    t = s.with_overrides({"kp": 6, "efficiency1": 0.9, "mode": 1.0})
    assert t.start_values["kp"] == 6.0 and t.constants["efficiency1"] == 0.9 and t.constants["mode"] == 1
    with pytest.raises(ScenarioError, match="unknown variable"):
        s.with_overrides({"kpp": 1.0})
    with pytest.raises(ScenarioError, match="table input"):
        load_scenario("position_step").with_overrides({"z_ref": 2.0})


def test_shipped_fmpy_input_csvs_are_up_to_date():
    """scenarios/fmpy/NAME_in.csv is what `quadfmu export` writes from NAME.toml."""
    from fmpy.util import read_csv

    for name in scenario_names():
        s = load_scenario(name)
        shipped = read_csv(str(FMPY_DIR / input_csv_name(s)))
        fresh = s.input_signals()
        assert shipped.dtype.names == fresh.dtype.names, name
        for col in fresh.dtype.names:
            assert np.array_equal(shipped[col], fresh[col]), (name, col)


def test_parse_scenario_takes_a_dict_and_names_its_source():
    import tomllib

    data = tomllib.loads(GOOD)
    assert parse_scenario(data, "inline").name == "mini"
    del data["expect"]["check"]
    with pytest.raises(ScenarioError, match=r"^inline: expect.check: missing field$"):
        parse_scenario(data, "inline")
