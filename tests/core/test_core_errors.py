"""Typed errors: bad parameters, inputs and initial conditions are refused by name and value
(the names are the FMU's, so the FMU and the bridge can pass them on)."""

import math

import pytest

from quadfmu.core import InitialConditions, InputError, Inputs, ParameterError, Params, QuadError, Vehicle

MUST_BE_POSITIVE = ("m", "Ixx", "Iyy", "Izz", "l", "k", "b", "omega_max", "h", "rtol")
NUMERIC = ("m", "g", "l", "k", "b", "Ixx", "Iyy", "Izz", "omega_max", "kp", "ki", "kd", "h", "rtol")


@pytest.mark.parametrize("name", MUST_BE_POSITIVE)
@pytest.mark.parametrize("value", [0.0, -1.0])
def test_non_positive_parameter(name, value):
    with pytest.raises(ParameterError) as info:
        Params(**{name: value})
    assert info.value.name == name and info.value.value == value
    assert f"{name}={value!r}" in str(info.value)
    assert isinstance(info.value, QuadError) and isinstance(info.value, ValueError)


@pytest.mark.parametrize("name", NUMERIC)
@pytest.mark.parametrize("value", [math.nan, math.inf, -math.inf])
def test_non_finite_parameter(name, value):
    with pytest.raises(ParameterError) as info:
        Params(**{name: value})
    assert info.value.name == name
    assert name in str(info.value) and repr(value) in str(info.value)


@pytest.mark.parametrize(("name", "value"), [("formulation", 3), ("formulation", 0), ("integrator", 5),
                                             ("integrator", 0), ("g", -9.81), ("kp", -1.0)])
def test_unknown_choice_or_negative_gain(name, value):
    with pytest.raises(ParameterError, match=f"{name}={value!r}"):
        Params(**{name: value})


def test_with_values_validates_too():
    with pytest.raises(ParameterError, match="k=-2"):
        Params().with_values(k=-2.0)
    with pytest.raises(ParameterError, match="Izz"):  # inertia that no rigid body has
        Params(Izz=1.0)


BAD_INPUTS = [
    ({"omega": (0.0, math.nan, 0.0, 0.0)}, "omega2"),
    ({"omega": (math.inf, 0.0, 0.0, 0.0)}, "omega1"),
    ({"eta_ref": (0.0, 0.0, math.nan)}, "psi_ref"),
    ({"eta_ref": (0.0, -math.inf, 0.0)}, "theta_ref"),
    ({"position_ref": (0.0, 0.0, math.nan)}, "z_ref"),
    ({"efficiency": (1.0, 1.0, 1.0, math.nan)}, "efficiency4"),
    ({"thrust_ref": math.inf}, "thrust_ref"),
    ({"thrust_ref": math.nan}, "thrust_ref"),
    ({"omega": (0.0, 0.0, -1.0, 0.0)}, "omega3"),  # negative rotor command
    ({"efficiency": (-0.5, 1.0, 1.0, 1.0)}, "efficiency1"),
    ({"thrust_ref": -1.0}, "thrust_ref"),
    ({"mode": 4}, "mode"),
]


@pytest.mark.parametrize(("fields", "name"), BAD_INPUTS, ids=[n for _, n in BAD_INPUTS])
def test_bad_input_is_refused_by_name_and_the_state_is_kept(fields, name):
    v = Vehicle(Params(), InitialConditions(position=(0.0, 0.0, 5.0)))
    v.advance(Inputs(mode=1), 0.1)
    before = v.snapshot()
    with pytest.raises(InputError) as info:
        v.advance(Inputs(**{"mode": 0, **fields}), 0.1)
    assert info.value.name == name
    assert name in str(info.value)
    assert v.snapshot() == before


@pytest.mark.parametrize(("fields", "name"), [
    ({"position": (0.0, math.nan, 0.0)}, "y0"),
    ({"velocity": (0.0, 0.0, math.inf)}, "vz0"),
    ({"euler": (math.nan, 0.0, 0.0)}, "phi0"),
    ({"euler_rates": (0.0, 0.0, -math.inf)}, "dpsi0"),
])
@pytest.mark.parametrize("formulation", [1, 2])
def test_non_finite_initial_condition(fields, name, formulation):
    with pytest.raises(InputError) as info:
        Vehicle(Params(formulation=formulation), InitialConditions(**fields))
    assert info.value.name == name
    assert name in str(info.value)


def test_non_finite_control_start_time():
    with pytest.raises(InputError, match="control_start_time"):
        Vehicle(Params(), control_start_time=math.nan)
