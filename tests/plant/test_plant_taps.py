"""Taps on the plant: copies of the true state at a chosen rate, taken between lockstep frames.

A scripted ArduPilot peer on a real UDP socket drives the plant frame by frame, so the number of
copies and their times are exact.
"""

from __future__ import annotations

import json
import socket
import struct
import threading

import pytest
from mavbridge_gcs import free_port

from mavbridge.plant.lockstep import Plant, PlantOptions
from mavbridge.tap import STATE_OUTPUTS, Tap


def _servo(count: int, pwm=(1000,) * 4) -> bytes:
    return struct.pack("<HHI16H", 18458, 1200, count, *pwm, *([0] * 12))


@pytest.fixture
def plant(quad_fmu):
    made = Plant(PlantOptions(autopilot="ardupilot", fmu=quad_fmu, port=free_port(), speed=0,
                              parameters={"ground_contact": False, "z0": 10.0}))
    yield made
    made.stop()
    made.close()


def _fly(plant: Plant, frames: range) -> list[dict]:
    thread = threading.Thread(target=plant.run, daemon=True)
    thread.start()
    assert plant.running.wait(10)
    replies = []
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as ap:
        ap.settimeout(5)
        for count in frames:
            ap.sendto(_servo(count), ("127.0.0.1", plant.vehicles[0].port()))
            replies.append(json.loads(ap.recvfrom(65536)[0]))
    plant.stop()
    thread.join(timeout=10)
    return replies


def test_a_sim_time_tap_copies_the_true_state_at_its_interval_and_starts_again_after_a_restart(plant):
    copies: list[tuple[float, dict]] = []
    plant.vehicles[0].add_tap(Tap(lambda t, values: copies.append((t, values)), sim_interval=0.1))
    # 1 s of free fall (rotors off, no ground), then ArduPilot "restarts": frame_count goes back.
    replies = _fly(plant, [*range(1, 1201), *range(1, 122)])
    times = [t for t, _ in copies]
    # 0.1 s apart over the first flight's 1 s, then from t = 0 again over the new flight's 0.1 s.
    assert times == pytest.approx([1 / 1200 + 0.1 * k for k in range(10)] + [1 / 1200, 121 / 1200], abs=1e-9)
    t, values = copies[9]
    assert set(STATE_OUTPUTS) <= set(values) and values["armed"] is False
    # The tap sees the FMU's true state: the fall under gravity, and the reply of that frame.
    assert values["z"] == pytest.approx(10.0 - 0.5 * 9.81 * t**2, abs=0.02)
    assert values["vz"] == pytest.approx(-9.81 * t, abs=0.02)
    reply = replies[round(t * 1200) - 1]
    assert reply["position"][2] == pytest.approx(-values["z"]) and reply["velocity"][2] == pytest.approx(-values["vz"])


def test_a_wall_time_tap_is_rate_limited_whatever_the_lockstep_speed(plant):
    copies: list[float] = []
    plant.vehicles[0].add_tap(Tap(lambda t, values: copies.append(t), names=("z",), wall_interval=3600.0))
    _fly(plant, range(1, 601))
    assert copies == [pytest.approx(1 / 1200)]  # the first step, then not again within the hour
