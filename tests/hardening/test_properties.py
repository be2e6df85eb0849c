"""Property-based tests (hypothesis) over scenario files, FMU parameters and
inputs, and MAVLink messages to the bridge. Each has a bounded example count and no deadline
(machines are shared); none may raise anything but the component's own error, crash, hang, or
accept nonsense silently.
"""

from __future__ import annotations

import math
import tomllib

import pytest
from fmpy.fmi1 import FMICallException
from fmuhost import FMI_DISCARD, MESSAGES, Quad
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from pymavlink.dialects.v20 import development as M

from mavbridge.autopilot.core import Autopilot, AutopilotConfig
from mavbridge.contract import FmuParameter
from mavbridge.wire.codec import Decoder
from quadfmu.core import InputError, Inputs, Params, QuadError, Vehicle
from quadfmu.fmu.variables import QUAD_VARIABLES
from quadfmu.scenarios.spec import SCENARIO_DIR, ScenarioError, parse_scenario

FEW = settings(max_examples=100, deadline=None, database=None, suppress_health_check=[HealthCheck.too_slow])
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


# --- FMU parameters and inputs -----------------------------------------------------------------
PARAMETERS = [v for v in QUAD_VARIABLES if v.causality == "parameter" and v.type == "Real"]
INPUTS = [v for v in QUAD_VARIABLES if v.causality == "input" and v.type == "Real"]
doubles = st.one_of(st.floats(allow_nan=True, allow_infinity=True),
                    st.floats(-1e3, 1e3), st.sampled_from([0.0, -1.0, 1e-9, 1e9, 1e300]))


@pytest.fixture(scope="module")
def one_quad(quad_fmu):
    instance = Quad(quad_fmu, name="property")
    yield instance
    instance.free()


def _core_verdict(start: dict) -> str:
    """Would the physics core itself refuse these values? The reason, or ""."""
    fields = set(Params.__dataclass_fields__)
    try:
        params = Params(**{**{k: v.start for k, v in ((v.name, v) for v in QUAD_VARIABLES) if k in fields},
                           **{k: v for k, v in start.items() if k in fields}})
        inputs = Inputs(mode=int(start.get("mode", 1)))
        for v in INPUTS:
            if v.name in start and not math.isfinite(start[v.name]):
                raise InputError(v.name, start[v.name])
        inputs.validate()
        del params
    except QuadError as error:
        return str(error)
    return ""


@FEW
@given(st.dictionaries(st.sampled_from([v.name for v in PARAMETERS + INPUTS]), doubles, max_size=4),
       st.integers(-(2**31), 2**31 - 1))
def test_fmu_takes_any_parameters_and_inputs_without_fatal_or_silence(one_quad, values, mode):
    quad = one_quad
    quad.reset()
    start = {**values, "mode": mode}
    quad.start(**start)
    refused = _core_verdict(start)
    mark = len(MESSAGES)
    statuses = []
    for _ in range(3):
        try:
            quad.slave.doStep(currentCommunicationPoint=quad.t, communicationStepSize=0.004)
            statuses.append(0)
            quad.t += 0.004
        except FMICallException as error:
            statuses.append(error.status)
            break
    assert all(s in (0, FMI_DISCARD) for s in statuses), statuses  # never fmi2Error/Fatal
    logged = [m.text for m in MESSAGES[mark:] if m.instance == quad.name and m.category == "logStatusError"]
    if refused:  # nonsense is never accepted silently
        assert statuses[0] == FMI_DISCARD and logged, (start, refused)
    if FMI_DISCARD in statuses:
        assert logged  # every refusal says why
    outputs = quad.get("x", "z", "phi", "qw")
    assert statuses[0] == FMI_DISCARD or all(math.isfinite(v) for v in outputs)


# --- MAVLink messages to the bridge ------------------------------------------------------------
INCOMING = [M.MAVLink_heartbeat_message, M.MAVLink_manual_control_message, M.MAVLink_set_attitude_target_message,
            M.MAVLink_set_position_target_local_ned_message, M.MAVLink_rc_channels_override_message,
            M.MAVLink_set_actuator_control_target_message, M.MAVLink_command_long_message,
            M.MAVLink_command_int_message, M.MAVLink_param_set_message, M.MAVLink_param_request_read_message,
            M.MAVLink_param_request_list_message, M.MAVLink_mission_request_list_message,
            M.MAVLink_mission_count_message, M.MAVLink_request_data_stream_message]
_INTS = {"int8_t": (-128, 127), "uint8_t": (0, 255), "int16_t": (-32768, 32767), "uint16_t": (0, 65535),
         "int32_t": (-(2**31), 2**31 - 1), "uint32_t": (0, 2**32 - 1), "int64_t": (-(2**63), 2**63 - 1),
         "uint64_t": (0, 2**64 - 1)}
COMMANDS = [M.MAV_CMD_COMPONENT_ARM_DISARM, M.MAV_CMD_NAV_TAKEOFF, M.MAV_CMD_NAV_LAND, M.MAV_CMD_DO_SET_MODE,
            M.MAV_CMD_SET_MESSAGE_INTERVAL, M.MAV_CMD_REQUEST_MESSAGE, M.MAV_CMD_PREFLIGHT_REBOOT_SHUTDOWN]


def _field(kind: str, length: int, name: str):
    if kind == "char":
        if name == "param_id":
            return st.one_of(st.sampled_from([b"QUAD_M", b"QUAD_KP", b"QUAD_H", b"MIS_TAKEOFF_ALT"]),
                             st.binary(max_size=length))
        return st.binary(max_size=length)
    if kind in ("float", "double"):
        one = st.floats(allow_nan=True, allow_infinity=True, width=32 if kind == "float" else 64)
    else:
        lo, hi = _INTS[kind]
        one = st.integers(lo, hi)
        if name == "command":
            one = st.one_of(st.sampled_from(COMMANDS), one)
        if name in ("target_system", "target_component"):
            one = st.one_of(st.just(1), one)
    return st.lists(one, min_size=length, max_size=length) if length else one


@st.composite
def messages(draw):
    cls = draw(st.sampled_from(INCOMING))
    lengths = dict(zip(cls.ordered_fieldnames, cls.array_lengths))
    args = [draw(_field(kind, lengths[name], name)) for name, kind in zip(cls.fieldnames, cls.fieldtypes)]
    return cls(*args)


def _autopilot() -> Autopilot:
    parameters = [FmuParameter(v.name, v.type, v.variability == "tunable", float(v.start))
                  for v in QUAD_VARIABLES if v.causality == "parameter"]
    return Autopilot(AutopilotConfig(), parameters, Vehicle(Params(ground_contact=True)).outputs())


@SOME
@given(st.lists(messages(), min_size=1, max_size=8))
def test_any_mavlink_messages_get_answers_and_only_sane_fmu_commands(batch):
    ap = _autopilot()
    state = Vehicle(Params(ground_contact=True)).outputs()
    gcs = M.MAVLink(None, srcSystem=255, srcComponent=190)
    decoder = Decoder()
    t = 0.0
    for msg in batch:
        received = decoder.datagram(bytes(msg.pack(gcs)))
        for m in received:
            ap.handle(m, t, t)
        out = ap.take_outgoing()
        for m in received:
            addressed = m.get_type() in ("COMMAND_LONG", "COMMAND_INT") and m.target_system == 1
            if addressed and m.target_component in (0, 1):
                acks = [a for a in out if a.get_type() == "COMMAND_ACK" and a.command == m.command]
                assert len(acks) == 1, (m, out)  # exactly one answer
        command = ap.update(state, t, t)
        ap.take_outgoing()
        t += 0.004
        for name, value in command.inputs.items():  # what would go to quad.fmu is never nonsense
            assert isinstance(value, (int, float)) and math.isfinite(value), (name, value, batch)
        assert command.inputs.get("mode", 1) in (0, 1, 2, 3)
        for name, value in command.parameters:
            assert math.isfinite(value), (name, value)
        ap.parameters_applied([])


@SOME
@given(st.binary(max_size=4096))
def test_any_bytes_are_parsed_without_raising(data):
    decoder = Decoder()
    decoder.datagram(data)
    decoder.stream(data)
    assert decoder.counters.messages <= 64
