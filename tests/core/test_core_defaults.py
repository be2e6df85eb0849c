"""Each default is defined once (core/params.py, core/vehicle.py's Inputs, core/codes.py) and every
user reads it: the FMU variable table, the gateway's mirrored parameters, mavbridge's fallbacks."""

from __future__ import annotations

from dataclasses import fields

from mavbridge.autopilot import core as autopilot
from mavbridge.autopilot import telemetry
from mavbridge.gateway.variables import GATEWAY_VARIABLES
from quadfmu.core import Inputs, Params
from quadfmu.core.codes import Formulation, Frame, Integrator, Mode
from quadfmu.core.params import FORMULATIONS, FRAMES, INTEGRATORS
from quadfmu.core.sensors import SensorConfig
from quadfmu.core.vehicle import MODES
from quadfmu.fmu.variables import QUAD_VARIABLES

QUAD = {v.name: v for v in QUAD_VARIABLES}


def test_fmu_parameter_starts_are_the_params_defaults():
    defaults = Params()
    for f in fields(Params):
        v = QUAD[f.name]  # every parameter of the core is an FMU parameter
        assert v.causality == "parameter", f.name
        default = getattr(defaults, f.name)
        assert v.start == default, f.name
        kind = "Boolean" if isinstance(default, bool) else "Integer" if isinstance(default, int) else "Real"
        assert v.type == kind, f.name


def test_fmu_sensor_parameter_starts_are_the_sensor_config_defaults():
    defaults = SensorConfig()
    for f in fields(SensorConfig):
        assert QUAD[f.name].causality == "parameter" and QUAD[f.name].start == getattr(defaults, f.name), f.name


def test_fmu_input_starts_are_the_inputs_defaults():
    u = Inputs()
    expected = {"mode": u.mode, "thrust_ref": u.thrust_ref,
                **{f"omega{i + 1}": w for i, w in enumerate(u.omega)},
                **dict(zip(("phi_ref", "theta_ref", "psi_ref"), u.eta_ref)),
                **dict(zip(("x_ref", "y_ref", "z_ref"), u.position_ref)),
                **{f"efficiency{i + 1}": e for i, e in enumerate(u.efficiency)},
                **{f"motor{i + 1}": c for i, c in enumerate(u.motors)}}
    inputs = {v.name: v.start for v in QUAD_VARIABLES if v.causality == "input"}
    assert {n: inputs[n] for n in expected} == expected


def test_gateway_and_mavbridge_read_the_same_defaults():
    gateway = {v.name: v for v in GATEWAY_VARIABLES}
    for name in ("m", "g", "k", "omega_max"):
        assert gateway[name].start == getattr(Params(), name), name
    for name in ("home_lat", "home_lon", "home_alt"):  # the gateway's home is quad.fmu's
        assert gateway[name].start == getattr(SensorConfig(), name), name
    assert autopilot.DEFAULTS == Params()
    context = {f.name: f.default for f in fields(telemetry.Context)}
    assert context["omega_max"] == Params().omega_max and context["max_thrust"] == Params().max_thrust


def test_the_enums_are_the_fmu_contract():
    assert FORMULATIONS.keys() == {f.value for f in Formulation} == {1, 2}
    assert INTEGRATORS.keys() == {i.value for i in Integrator} == {1, 2, 3, 4}
    assert FRAMES.keys() == {f.value for f in Frame} == {1, 2}
    assert (Mode.ROTOR_SPEEDS, Mode.ATTITUDE, Mode.POSITION, Mode.MOTORS) == (0, 1, 2, 3)
    for enum, variable in ((Formulation, "formulation"), (Integrator, "integrator"), (Frame, "frame"), (Mode, "mode")):
        for member in enum:  # the FMU's description documents each code
            assert f"{member.value} = " in QUAD[variable].description, (variable, member)
    assert MODES == tuple(Mode)
