"""Property-based tests (hypothesis) of MAVLink messages and bytes to the bridge's built-in
autopilot. Each has a bounded example count and no deadline (machines are shared); none may
raise anything but the component's own error, crash, hang, or accept nonsense silently.
"""

from __future__ import annotations

import math

from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from pymavlink.dialects.v20 import development as M

from mavbridge.autopilot.core import Autopilot, AutopilotConfig
from mavbridge.contract import FmuParameter
from mavbridge.wire.codec import Decoder
from quadfmu.core import Params, Vehicle
from quadfmu.fmu.variables import QUAD_VARIABLES

SOME = settings(max_examples=300, deadline=None, database=None, suppress_health_check=[HealthCheck.too_slow])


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
