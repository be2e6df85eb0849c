"""Hostile input: garbage, truncated and bit-flipped datagrams, floods, unsigned and replayed packets."""

from __future__ import annotations

import math
import random
import time

import pytest
from mavbridge_gcs import M, free_port

pytestmark = pytest.mark.slow  # real time, subprocesses or clusters: outside `-m "not slow"`

KEY = bytes.fromhex("8f" * 16 + "3c" * 16)


def packet(mav, msg) -> bytes:
    data = bytes(msg.pack(mav))
    mav.seq = (mav.seq + 1) % 256
    return data


def harmless(mav) -> list[bytes]:
    return [packet(mav, m) for m in (
        M.MAVLink_heartbeat_message(M.MAV_TYPE_GCS, M.MAV_AUTOPILOT_INVALID, 0, 0, 0, 3),
        M.MAVLink_param_request_read_message(1, 1, b"QUAD_KP", -1),
        M.MAVLink_command_long_message(1, 1, M.MAV_CMD_REQUEST_MESSAGE, 0, M.MAVLINK_MSG_ID_HOME_POSITION,
                                       0, 0, 0, 0, 0, 0),
        M.MAVLink_attitude_message(1, 0.1, 0.2, 0.3, 0, 0, 0),
        M.MAVLink_set_position_target_local_ned_message(0, 1, 1, 1, 0b1111_1111_1000, 1, 2, -3, 0, 0, 0, 0, 0, 0,
                                                        0, 0),
        M.MAVLink_manual_control_message(1, 0, 0, 500, 0, 0),
        M.MAVLink_param_request_list_message(1, 1),
        M.MAVLink_mission_request_list_message(1, 1, 0),
    )]


def fuzz_datagrams(rng: random.Random, valid: list[bytes], n: int) -> list[bytes]:
    out = []
    for i in range(n):
        kind = i % 4
        if kind == 0:  # random bytes, sometimes with a MAVLink magic byte up front
            d = bytearray(rng.randbytes(rng.randint(1, 300)))
            if rng.random() < 0.5:
                d[0] = rng.choice((0xFD, 0xFE))
        elif kind == 1:  # truncated valid packet
            v = rng.choice(valid)
            d = bytearray(v[:rng.randint(1, len(v) - 1)])
        elif kind == 2:  # 1-3 flipped bits in a valid packet
            d = bytearray(rng.choice(valid))
            for _ in range(rng.randint(1, 3)):
                d[rng.randrange(len(d))] ^= 1 << rng.randrange(8)
        else:  # valid packets glued to garbage and a stray half packet
            a, b = rng.choice(valid), rng.choice(valid)
            d = bytearray(rng.randbytes(rng.randint(0, 20)) + a + b[:len(b) // 2])
        out.append(bytes(d))
    return out


def rate(gcs, mtype: str, t0: float, t1: float) -> float:
    return sum(1 for t, m in gcs.log if t0 <= t <= t1 and m.get_type() == mtype) / (t1 - t0)


def fly_short(gcs):
    assert gcs.arm().result == M.MAV_RESULT_ACCEPTED
    assert gcs.takeoff(1.5).result == M.MAV_RESULT_ACCEPTED
    gcs.wait_position(lambda m: abs(m.z + 1.5) < 0.2, timeout=10)
    assert gcs.land().result == M.MAV_RESULT_ACCEPTED
    gcs.wait("HEARTBEAT", lambda m: not m.base_mode & M.MAV_MODE_FLAG_SAFETY_ARMED, timeout=15)
    assert gcs.wait("EXTENDED_SYS_STATE").landed_state == M.MAV_LANDED_STATE_ON_GROUND


def test_fuzz_and_flood_leave_rates_and_flight_intact(start_bridge, ground_station):
    port = free_port()
    gcs = ground_station(port)
    proc = start_bridge(port, speed=1.0)
    gcs.connect(timeout=20)
    gcs.spin(0.5)
    rng = random.Random(20240605)
    valid = harmless(gcs.mav)
    datagrams = fuzz_datagrams(rng, valid, 10_000)
    flood = [rng.choice(valid) for _ in range(5_000)]
    t_start, sim_start = time.monotonic(), gcs.latest("ATTITUDE").time_boot_ms
    for i in range(0, len(datagrams), 100):
        for d in datagrams[i:i + 100]:
            gcs.send_raw(d)
        gcs.spin(0.02)
    t_fuzz = time.monotonic()
    for i in range(0, len(flood), 100):
        for d in flood[i:i + 100]:
            gcs.send_raw(d)
        gcs.spin(0.02)
    gcs.spin(1.0)
    t_end, sim_end = time.monotonic(), gcs.latest("ATTITUDE").time_boot_ms
    assert proc.proc.poll() is None, proc.output()
    assert t_fuzz - t_start > 1.0  # the fuzz took long enough for a rate to mean something
    for mtype in ("ATTITUDE", "LOCAL_POSITION_NED"):
        assert rate(gcs, mtype, t_start, t_end) > 45.0, mtype
    assert (sim_end - sim_start) / 1000.0 / (t_end - t_start) > 0.95  # still real time
    gcs.spin(1.5)
    sys_status = gcs.latest("SYS_STATUS")
    rtf = (sim_end - sim_start) / 1000.0 / (t_end - t_start)
    print(f"fuzz {t_fuzz - t_start:.2f} s, flood {t_end - t_fuzz:.2f} s: ATTITUDE "
          f"{rate(gcs, 'ATTITUDE', t_start, t_end):.1f} Hz, real-time factor {rtf:.4f}, bad {sys_status.errors_comm}")
    assert sys_status.errors_comm > 3000  # the garbage reached the parser and was counted
    # nothing slipped through: still disarmed, same mode, parameters untouched
    hb = gcs.latest("HEARTBEAT")
    assert not hb.base_mode & M.MAV_MODE_FLAG_SAFETY_ARMED
    gcs.trim(0)
    since = time.monotonic()
    gcs.mav.param_request_read_send(1, 1, b"QUAD_KP", -1)
    assert gcs.wait("PARAM_VALUE", lambda m: m.param_id == "QUAD_KP", since=since).param_value == 8.0
    fly_short(gcs)


def test_signing_rejects_unsigned_and_replayed_commands(start_bridge, ground_station):
    port = free_port()
    gcs = ground_station(port, key=KEY)
    start_bridge(port, "--signing-key", KEY.hex(), speed=2.0)
    hb = gcs.connect(timeout=20)
    assert hb._signed  # the vehicle signs what it sends
    # unsigned: ignored
    gcs.mav.signing.sign_outgoing = False
    since = time.monotonic()
    gcs.mav.command_long_send(1, 1, M.MAV_CMD_COMPONENT_ARM_DISARM, 0, 1, 0, 0, 0, 0, 0, 0)
    gcs.spin(1.0)
    assert not [m for t, m in gcs.log if t >= since and m.get_type() == "COMMAND_ACK"]
    assert not gcs.latest("HEARTBEAT").base_mode & M.MAV_MODE_FLAG_SAFETY_ARMED
    # signed: accepted
    gcs.mav.signing.sign_outgoing = True
    assert gcs.arm().result == M.MAV_RESULT_ACCEPTED
    signed_arm = gcs.sent[-1]
    assert gcs.arm(False).result == M.MAV_RESULT_ACCEPTED
    # the same signed ARM again (a replay): rejected, stays disarmed
    since = time.monotonic()
    gcs.send_raw(signed_arm)
    gcs.spin(1.0)
    assert not [m for t, m in gcs.log if t >= since and m.get_type() == "COMMAND_ACK"]
    gcs.wait("HEARTBEAT", timeout=2)
    assert not gcs.latest("HEARTBEAT").base_mode & M.MAV_MODE_FLAG_SAFETY_ARMED
    # a forged signature: rejected
    forged = bytearray(signed_arm)
    forged[-1] ^= 0xFF
    forged[-12:-6] = (int.from_bytes(forged[-12:-6], "little") + 10**6).to_bytes(6, "little")
    gcs.send_raw(bytes(forged))
    # counted: SYS_STATUS errors_count1 unsigned, 2 bad signature, 3 replayed
    st = gcs.wait("SYS_STATUS", lambda m: m.errors_count3 >= 1 and m.errors_count2 >= 1, timeout=4)
    assert st.errors_count1 >= 1
    assert math.isfinite(st.load)
