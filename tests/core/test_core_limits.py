"""The core's rule tables (core/limits.py): what they refuse, and that the quick paths the core
takes for valid input accept nothing a rule refuses."""

from __future__ import annotations

import math

import pytest

from quadfmu.core import InputError, Inputs, ParameterError, Params
from quadfmu.core.limits import Rule, first_broken, printf_template
from quadfmu.core.params import PARAM_RULES, PLAUSIBLE_MAX
from quadfmu.core.vehicle import INPUT_RULES, INPUT_VARIABLES

EDGES = (math.nan, math.inf, -math.inf, -1.0, -0.0, 0.0, 0.5, 1.0, 1e308)


@pytest.mark.parametrize("name", [n for names in INPUT_VARIABLES.values() for n in names if n != "mode"])
def test_the_quick_input_check_accepts_nothing_a_rule_refuses(name):
    for value in EDGES:
        inputs = Inputs()
        field = next(f for f, names in INPUT_VARIABLES.items() if name in names)
        if len(INPUT_VARIABLES[field]) == 1:
            setattr(inputs, field, value)
        else:
            items = list(getattr(inputs, field))
            items[INPUT_VARIABLES[field].index(name)] = value
            setattr(inputs, field, tuple(items))
        broken = first_broken(INPUT_RULES, inputs.values())
        if broken is None:
            inputs.validate()
        else:
            with pytest.raises(InputError, match=f"input {broken.name}="):
                inputs.validate()


@pytest.mark.parametrize("mode", [-1, 4, 2**31 - 1])
def test_an_unknown_mode_is_named_with_its_codes(mode):
    with pytest.raises(InputError, match=r"must be one of \(0, 1, 2, 3\)"):
        Inputs(mode=mode).validate()


@pytest.mark.parametrize("name", sorted(PLAUSIBLE_MAX))
def test_plausible_maxima_hold_at_the_bound_and_refuse_beyond(name):
    high, unit = PLAUSIBLE_MAX[name]
    extra = {"ground_contact": True} if name == "rotor_radius" else {}
    Params(**{name: high, **extra})
    with pytest.raises(ParameterError, match=f"parameter {name}=.*: must be <= {high:g} {unit}"):
        Params(**{name: math.nextafter(high, math.inf), **extra})


def test_every_numeric_parameter_must_be_finite_before_any_other_rule():
    from dataclasses import fields

    from quadfmu.core.params import NOT_NUMBERS

    numbers = [f.name for f in fields(Params) if f.name not in NOT_NUMBERS]
    assert "m" in numbers and "frame" in numbers
    first = PARAM_RULES[:len(numbers)]
    assert [r.name for r in first] == numbers and {r.op for r in first} == {"finite"}


def test_rules_refuse_unknown_ops_and_templates_turn_into_printf():
    with pytest.raises(ValueError, match="unknown rule op"):
        Rule("m", "~", 0.0)
    assert printf_template("at t = {t:.6g}: {state}; 100%") == ("at t = %.6g: %s; 100%%", ("t", "state"))
    with pytest.raises(ValueError, match="brace"):
        printf_template("a {b")
