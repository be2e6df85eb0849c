"""The plant's statistics say where each frame's wall time went (a scripted ArduPilot peer on a
real UDP socket drives it frame by frame)."""

from __future__ import annotations

import socket
import struct

import pytest
import test_plant_protocols

from mavbridge.plant.vehicle import PHASES

running = test_plant_protocols.running


def test_every_frame_is_counted_and_its_time_is_charged_to_its_phases(running):
    p = running(autopilot="ardupilot", speed=0)
    port = p.vehicle.port()
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as ap:
        ap.settimeout(5)
        for count in range(1, 601):  # motors changing every frame: the FMU's inputs are set each time
            pwm = (1000 + count % 7, 1100, 1200, 1300)
            ap.sendto(struct.pack("<HHI16H", 18458, 1200, count, *pwm, *([0] * 12)), ("127.0.0.1", port))
            ap.recvfrom(65536)
    stats = p.close()
    v = stats["vehicles"][0]
    assert v["frames"] == v["steps"] == 600
    assert set(v["frame_us"]) == set(PHASES)
    assert all(v["frame_us"][k] > 0.0 for k in ("receive", "fmu_set", "fmu_step", "fmu_get", "encode", "send"))
    # The phases, the waiting and the rest of the loop add up to the wall time.
    total = sum(stats["frame_us"].values()) * v["frames"] * 1e-6
    assert total == pytest.approx(stats["wall_time"], rel=1e-6)
    assert stats["frame_us"]["wait"] > 0.0
