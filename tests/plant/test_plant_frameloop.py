"""ArduPilot's compiled frame loop (mavbridge/plant/c/ardupilot_loop.c) against the Python one,
the reference: the same servo packets from a real UDP peer get the same replies, byte for byte,
with quad.fmu and quad_native.fmu, through re-sends, gaps, garbage, a spoofed source, a low
frame rate and a restart; pacing, taps and the end of a flight fall on the same steps.
"""

from __future__ import annotations

import ctypes
import math
import random
import socket
import struct
import subprocess
import sys
import threading
import time
from pathlib import Path

import pytest
from mavbridge_gcs import free_port

from mavbridge.plant import frameloop
from mavbridge.plant.lockstep import Plant, PlantOptions
from mavbridge.plant.vehicle import PACE_SLACK
from mavbridge.tap import Tap


def _servo(count: int, pwm=(1000,) * 4, rate: int = 1200) -> bytes:
    return struct.pack("<HHI16H", 18458, rate, count, *pwm, *([0] * 12))


def _pwm(count: int) -> tuple:
    """Motors that change every frame after a quiet start (so every set is exercised)."""
    if count < 50:
        return (1000,) * 4
    return (1100 + (count * 7) % 800, 1500 + count % 90, 1600 - count % 70, 1590)


class Served:
    """A plant on one loop, stepped by a scripted ArduPilot on a real socket."""

    def __init__(self, fmu: Path, frame_loop: str, **options) -> None:
        self.plant = Plant(PlantOptions(autopilot="ardupilot", fmu=fmu, port=free_port(), frame_loop=frame_loop,
                                        parameters={"ground_contact": False, "z0": 10.0}, **options))
        self.vehicle = self.plant.vehicles[0]
        assert (self.vehicle.loop is not None) == (frame_loop == "compiled")
        self.port = self.vehicle.port()
        self.thread = threading.Thread(target=self.plant.run, daemon=True)
        self.thread.start()
        assert self.plant.running.wait(10)
        self.ap = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.ap.settimeout(10)

    def exchange(self, data: bytes, sock: socket.socket | None = None) -> bytes:
        sock = sock or self.ap
        sock.sendto(data, ("127.0.0.1", self.port))
        return sock.recvfrom(4096)[0]

    def stop(self) -> dict:
        """Stops the loop (the compiled one hands its account over when it returns); the stats."""
        self.ap.close()
        self.plant.stop()
        self.thread.join(timeout=10)
        assert not self.thread.is_alive()
        return self.plant.stats()

    def close(self) -> None:
        if self.thread.is_alive():
            self.stop()
        self.plant.close()


def _script(s: Served) -> list[bytes]:
    """Every case the compiled loop meets or hands back, in one flight; the replies in order."""
    replies = []
    spoof = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    try:
        for count in range(1, 700):
            replies.append(s.exchange(_servo(count, _pwm(count))))
            if count % 97 == 0:  # re-sent: the same answer, no step
                replies.append(s.exchange(_servo(count, _pwm(count))))
            if count == 300:
                s.ap.sendto(b"not a servo packet", ("127.0.0.1", s.port))
                spoof.sendto(_servo(1, (2000,) * 4), ("127.0.0.1", s.port))  # another source: not answered
        replies.append(s.exchange(_servo(710, _pwm(710))))  # frames lost: a gap of 10
        replies.append(s.exchange(_servo(711, _pwm(711), rate=400)))  # too slow to arm: a warning, still served
        replies += [s.exchange(_servo(count, _pwm(count))) for count in range(712, 800)]
        replies += [s.exchange(_servo(count, _pwm(count + 5))) for count in range(1, 300)]  # SITL restarted
    finally:
        spoof.close()
    return replies


@pytest.fixture(params=["quad", pytest.param("native", marks=pytest.mark.slow)])  # slow: builds quad_native
def fmu(request, quad_fmu):
    return quad_fmu if request.param == "quad" else request.getfixturevalue("native_fmu")


def test_the_compiled_loop_answers_every_frame_as_the_python_loop_does(fmu):
    served = {}
    for loop in ("python", "compiled"):
        s = Served(fmu, loop, speed=0)
        try:
            replies = _script(s)
            stats = s.stop()
            v = s.vehicle
            counters = (v.resends, v.missed, v.link.garbage, v.foreign, v.restarts, v.steps, v.frames, v.armed,
                        v.motors, v._rate_warned, v.time)
            outputs = v.read_outputs()
        finally:
            s.close()
        served[loop] = replies, counters, outputs, stats
    python, compiled = served["python"], served["compiled"]
    assert len(compiled[0]) == len(python[0]) == 699 + 7 + 1 + 1 + 88 + 299
    mismatch = next((i for i, (a, b) in enumerate(zip(python[0], compiled[0])) if a != b), None)
    assert mismatch is None, f"reply {mismatch}: {python[0][mismatch]!r} != {compiled[0][mismatch]!r}"
    assert compiled[1] == python[1]
    assert compiled[1][:5] == (7, 10, 1, 1, 1)  # resends, missed, garbage, foreign, restarts
    assert compiled[2] == python[2]
    # The compiled loop's frames are in its statistics like any other (its phases, its waiting).
    costs = compiled[3]["frame_us"]
    assert costs["fmu_step"] > 0 and costs["send"] > 0 and costs["wait"] > 0


def test_two_vehicles_in_one_loop_are_both_served_by_the_compiled_loop(quad_fmu):
    plant = Plant(PlantOptions(autopilot="ardupilot", fmu=quad_fmu, port=free_port(), instances=2, speed=0,
                               frame_loop="compiled"))
    thread = threading.Thread(target=plant.run, daemon=True)
    thread.start()
    assert plant.running.wait(10)
    socks = [socket.socket(socket.AF_INET, socket.SOCK_DGRAM) for _ in plant.vehicles]
    try:
        for sock in socks:
            sock.settimeout(10)
        for count in range(1, 400):
            for sock, v in zip(socks, plant.vehicles):
                sock.sendto(_servo(count, _pwm(count)), ("127.0.0.1", v.port()))
            for sock in socks:
                sock.recvfrom(4096)
    finally:
        for sock in socks:
            sock.close()
        plant.stop()
        thread.join(timeout=10)
    assert all(v.loop is not None and v.loop.block == 0 for v in plant.vehicles)
    assert [v.steps for v in plant.vehicles] == [399, 399]
    plant.close()


def test_paced_frames_never_run_ahead_of_the_wall_clock(quad_fmu):
    s = Served(quad_fmu, "compiled", speed=2)
    try:
        began = time.monotonic()
        for count in range(1, 1201):  # 1 s of simulation time: 0.5 s of wall time at speed 2
            s.exchange(_servo(count, _pwm(count)))
            ahead = s.vehicle.time / 2 - (time.monotonic() - began)
            assert ahead < PACE_SLACK + 0.005, f"{ahead:.4f} s ahead of the wall clock at frame {count}"
        s.stop()
        assert s.vehicle.pacer.n == 1200 and len(s.vehicle.pacer.lateness) == 1200
    finally:
        s.close()


def test_taps_and_the_end_of_a_flight_fall_on_the_same_steps(quad_fmu):
    taken = {}
    for loop in ("python", "compiled"):
        s = Served(quad_fmu, loop, speed=0, duration=0.5)
        samples: list[tuple] = []
        s.vehicle.add_tap(Tap(lambda t, values, into=samples: into.append((t, values["z"])), names=("z",),
                              sim_interval=0.05))
        try:
            for count in range(1, 601):
                reply = s.exchange(_servo(count, _pwm(count)))
            s.thread.join(timeout=10)  # the plant stops once its one vehicle's flight is over
            assert not s.thread.is_alive()
            assert s.vehicle.finished and reply == s.vehicle.last_reply
            steps = s.vehicle.steps
        finally:
            s.close()
        taken[loop] = samples, steps
    assert taken["compiled"] == taken["python"]
    assert taken["compiled"][1] == 600 and len(taken["compiled"][0]) == 10


def test_the_numbers_are_written_as_python_writes_them():
    library = frameloop.load()
    library.ardupilot_number.argtypes = [ctypes.c_double, ctypes.c_int, ctypes.c_char_p, ctypes.c_int]
    text = ctypes.create_string_buffer(64)
    rng = random.Random(17)
    numbers = [0.0, -0.0, 1.0, -9.80665, 1e9, 999999999.5, 1234567885.0, 0.5, 2.5e-10, 1e-5, 1e100, 1e-300,
               5e-324, math.inf, -math.inf, math.nan, 123456789.5, 0.00012345678949999999]
    for _ in range(20000):
        numbers.append(rng.uniform(-1, 1) * 10 ** rng.uniform(-12, 8))
        numbers.append(struct.unpack("d", struct.pack("Q", rng.getrandbits(64)))[0])
        numbers.append(rng.randint(-10**10, 10**10) / 10 ** rng.randint(0, 12))  # near ties
    times = [k / 1200 for k in range(20000)] + [rng.uniform(0, 1e5) for _ in range(20000)]
    times += [0.0, -0.0, 1e6, 1e7, 5e-10, 1.5e-9, math.nan, math.inf, -1.0]
    for fixed, form, values in ((0, "%.9g", numbers), (1, "%.9f", times)):
        for x in values:
            n = library.ardupilot_number(x, fixed, text, 64)
            assert text.raw[:n].decode() == form % x, (x, form)


def test_asking_for_the_compiled_loop_where_it_cannot_build_is_an_error_that_says_why(tmp_path, quad_fmu):
    # No compiler: neither $CC nor cc, gcc or clang on this PATH; a cache without the loop in it.
    (tmp_path / "bin").mkdir()
    env = {"PATH": str(tmp_path / "bin"), "CC": "no-such-cc", "QUADFMU_CACHE": str(tmp_path / "cache"),
           "HOME": str(tmp_path)}
    refused = subprocess.run([sys.executable, "-m", "mavbridge", "--autopilot", "ardupilot", "--fmu", str(quad_fmu),
                              "--frame-loop", "compiled"], capture_output=True, text=True, timeout=120, env=env)
    assert refused.returncode == 1, refused.stdout + refused.stderr
    assert "the compiled frame loop is not available: no C compiler found" in refused.stdout
    assert "Traceback" not in refused.stdout + refused.stderr
    px4 = subprocess.run([sys.executable, "-m", "mavbridge", "--autopilot", "px4", "--frame-loop", "python"],
                         capture_output=True, text=True, timeout=120, env=env)
    assert px4.returncode == 2 and "--frame-loop python is for --autopilot ardupilot" in px4.stderr


def test_without_a_compiler_the_python_loop_serves_and_says_so(tmp_path, monkeypatch, caplog, quad_fmu):
    (tmp_path / "bin").mkdir()
    monkeypatch.setenv("PATH", str(tmp_path / "bin"))
    monkeypatch.setenv("CC", "no-such-cc")
    monkeypatch.setenv("QUADFMU_CACHE", str(tmp_path / "cache"))
    monkeypatch.setattr(frameloop, "_library", None)  # as in a process that has not built it yet
    with caplog.at_level("INFO", logger="mavbridge"):
        s = Served(quad_fmu, "auto", speed=0)
    try:
        assert s.vehicle.loop is None
        assert "the Python frame loop serves ArduPilot (the compiled one is not available: no C compiler" in caplog.text
        assert s.exchange(_servo(1)).startswith(b'\n{"timestamp":0.000833333,')
    finally:
        s.close()
