"""The bridge under hostile input: flight failures reported whole, bounded input cost, plausible parameters.

Real bridges in a thread of this process, real UDP sockets, a pymavlink ground station.
"""

from __future__ import annotations

import math
import time

import pytest
from mavbridge_gcs import M

from mavbridge.autopilot.telemetry import statustext_chunks
from mavbridge.wire import codec
from mavbridge.wire.codec import Decoder

GCS = M.MAVLink(None, srcSystem=255, srcComponent=190)


def pack(msg) -> bytes:
    return bytes(msg.pack(GCS))


HEARTBEAT = pack(M.MAVLink_heartbeat_message(M.MAV_TYPE_GCS, M.MAV_AUTOPILOT_INVALID, 0, 0, 0, 3))


# --- class 5: the cost of a datagram is bounded before parsing ------------------------------------
def test_oversize_datagram_is_dropped_unparsed():
    d = Decoder()
    assert d.datagram(HEARTBEAT * 1000) == []
    assert d.counters.oversize == 1 and d.counters.messages == 0


def test_messages_per_datagram_are_bounded():
    d = Decoder()
    many = HEARTBEAT * (codec.MAX_DATAGRAM // len(HEARTBEAT))
    assert len(d.datagram(many)) == codec.MAX_MESSAGES_PER_DATAGRAM < many.count(HEARTBEAT)
    assert d.counters.oversize == 1


@pytest.mark.parametrize("garbage", [b"\xfe\x00" * 1000, b"\xfd\x00" * 1000, b"\xfd" * 2000])
def test_decode_attempts_per_datagram_are_bounded(garbage):
    d = Decoder()
    assert d.datagram(garbage) == []
    assert d.counters.bad <= 2 * codec.MAX_RESYNC + 2  # failed decodes and the garbage between them
    assert d.datagram(HEARTBEAT) and d.counters.messages == 1  # the next datagram parses


def test_stream_garbage_does_not_lose_the_next_packet():
    d = Decoder()
    assert d.stream(b"\xfe\x00" * 1000) == []
    assert len(d.stream(HEARTBEAT)) == 1


def _max_gap(gcs, mtype: str, t0: float, t1: float) -> float:
    times = [t0] + [t for t, m in gcs.log if t0 <= t <= t1 and m.get_type() == mtype] + [t1]
    return max(b - a for a, b in zip(times, times[1:]))


REQUEST = pack(M.MAVLink_command_long_message(1, 1, M.MAV_CMD_REQUEST_MESSAGE, 0,
                                             M.MAVLINK_MSG_ID_AUTOPILOT_VERSION, 0, 0, 0, 0, 0, 0))


@pytest.mark.slow
def test_a_burst_of_big_datagrams_does_not_silence_telemetry(flying):
    """20 datagrams of 64 kB (magic bytes throughout, or packed requests) used to stop telemetry
    for seconds: each cost the bridge 0.1 s or more, and the time was never made up."""
    hostile = [b"\xfe\x00" * 32_000, REQUEST * (64_000 // len(REQUEST))]
    with flying(speed=1.0) as (_bridge, gcs):
        gcs.spin(0.5)
        t0 = time.monotonic()
        for i in range(20):
            gcs.send_raw(hostile[i % len(hostile)])
            gcs.spin(0.01)  # the bridge reads each before the next (the kernel would drop a burst)
        gcs.spin(1.0)
        t1 = time.monotonic()
    gap = _max_gap(gcs, "ATTITUDE", t0, t1)
    sent = sum(1 for t, m in gcs.log if t0 <= t <= t1 and m.get_type() == "ATTITUDE")
    assert gap < 0.5, f"ATTITUDE stopped for {gap:.2f} s"  # 50 Hz: a normal gap is 0.02 s
    assert sent > 0.7 * 50 * (t1 - t0)  # and the rate held up


# --- class 5: PARAM_SET plausibility and type -----------------------------------------------------
def _param_set(gcs, name: str, value: float, ptype: int = M.MAV_PARAM_TYPE_REAL32):
    since = time.monotonic()
    gcs.mav.param_set_send(1, 1, name.encode(), value, ptype)
    answer = gcs.wait("PARAM_VALUE", lambda m: m.param_id == name, timeout=5, since=since)
    gcs.spin(0.2)
    texts = [m.text for t, m in gcs.log if t >= since and m.get_type() == "STATUSTEXT"]
    return answer.param_value, " ".join(texts)


@pytest.mark.slow
def test_implausible_and_mistyped_parameters_are_refused(flying):
    with flying(speed=2.0) as (_bridge, gcs):
        value, text = _param_set(gcs, "QUAD_M", 3e38)
        assert value == pytest.approx(0.468) and "QUAD_M rejected" in text and "outside" in text, text
        value, text = _param_set(gcs, "QUAD_K", 1e-6)  # plausible alone, but 4 k omega_max^2 < m g
        assert value == pytest.approx(2.98e-6) and "cannot lift" in text, text
        value, text = _param_set(gcs, "QUAD_KP", 12.0, M.MAV_PARAM_TYPE_INT32)
        assert value == pytest.approx(8.0) and "REAL32" in text, text
        value, text = _param_set(gcs, "QUAD_KP", 12.0)  # a good one still goes through
        assert value == pytest.approx(12.0)


@pytest.mark.slow
def test_arming_a_vehicle_that_cannot_lift_is_denied(flying):
    with flying(speed=2.0, parameters={"k": 1e-6}) as (_bridge, gcs):
        ack = gcs.arm()
        assert ack.result == M.MAV_RESULT_DENIED
        gcs.spin(0.3)
        texts = " ".join(m.text for _, m in gcs.log if m.get_type() == "STATUSTEXT")
        assert "cannot lift" in texts, texts


# --- class 4: flight failures reported whole, vehicle left where it failed -----------------------
def test_statustext_chunks_follow_the_mavlink_rules():
    assert statustext_chunks("short") == [b"short"]
    assert statustext_chunks("x" * 50) == [b"x" * 50]
    assert statustext_chunks("x" * 120) == [b"x" * 50, b"x" * 50, b"x" * 20]
    assert statustext_chunks("x" * 100) == [b"x" * 50, b"x" * 50, b""]  # a full last chunk is ended
    assert b"".join(statustext_chunks("é" * 40)).decode() == "é" * 40  # never splits a character


def reassembled(gcs) -> list[str]:
    """STATUSTEXTs as the ground station shows them: chunks with the same id joined in chunk_seq order."""
    out, parts = [], {}
    for _, m in gcs.log:
        if m.get_type() != "STATUSTEXT":
            continue
        if m.id == 0:
            out.append(m.text)
            continue
        parts.setdefault(m.id, {})[m.chunk_seq] = m.text
        if len(m.text) < 50:
            chunks = parts.pop(m.id)
            out.append("".join(chunks[i] for i in sorted(chunks)))
    return out


TUMBLING = {"z0": 30.0, "theta0": 1.3, "dtheta0": 4.0}  # pitching over, 30 m up


@pytest.mark.slow
def test_formulation_1_pitch_over_is_reported_whole_and_the_vehicle_stays(flying):
    with flying(speed=2.0, formulation=1, parameters=TUMBLING) as (_bridge, gcs):
        gcs.spin(1.5)
        texts = reassembled(gcs)
        position = gcs.latest("LOCAL_POSITION_NED")
        heartbeat = gcs.latest("HEARTBEAT")
    failure = [t for t in texts if "FMU" in t and "singularity" in t.lower()]
    assert failure, texts
    assert "formulation 2" in failure[0] and len(failure[0]) > 50  # whole, not cut at 50 characters
    assert not any("back at home" in t for t in texts)
    assert position.z < -25.0  # NED: still up where it failed, not reset to home on the ground
    assert not heartbeat.base_mode & M.MAV_MODE_FLAG_SAFETY_ARMED


@pytest.mark.slow
def test_the_default_formulation_flies_the_same_pitch_over(flying):
    with flying(speed=2.0, parameters=TUMBLING) as (_bridge, gcs):
        gcs.spin(1.0)
        texts = reassembled(gcs)
        attitude = gcs.latest("ATTITUDE")
    assert not any("FMU" in t for t in texts), texts
    assert all(math.isfinite(v) for v in (attitude.roll, attitude.pitch, attitude.yaw))


@pytest.mark.slow
def test_angles_over_mavlink_are_wrapped(flying):
    """Formulation 1 integrates phi without wrapping: a roll at 20 rad/s passes pi in 0.16 s."""
    with flying(speed=2.0, formulation=1, parameters={"z0": 200.0, "dphi0": 20.0, "dpsi0": 9.0}) as (_b, gcs):
        gcs.spin(1.5)
        attitudes = [m for _, m in gcs.log if m.get_type() == "ATTITUDE"]
    assert len(attitudes) > 20
    assert all(-math.pi <= a.roll <= math.pi and -math.pi / 2 <= a.pitch <= math.pi / 2
               and -math.pi <= a.yaw <= math.pi for a in attitudes)
    assert max(abs(a.roll) for a in attitudes) > 2.5  # it did roll through the wrap
