"""Corrupt a real serialized FMU state N times and offer each to the FMU; print one line per case
and a summary. Used by test_fmu_state_corruption.py, in a fresh process, so that a crash or a
hang shows as that process's exit or timeout with the case it was at.

    python state_corruption.py FMU N SEED

Each case: deserialize (fmi2Error is an answer), and if that was accepted, set the state, take a
step and read outputs; then the good state is set again.
"""

from __future__ import annotations

import ctypes
import random
import struct
import sys
from collections import Counter
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

import fmuhost
from fmpy.fmi1 import FMICallException

START = {"h": 0.00125, "turbulence_intensity": 1.0, "sensor_noise": True, "phi0": 0.2, "mode": 1}
DOUBLES = (float("nan"), float("inf"), -float("inf"), 1e308, -2e9, 1e8, 1e-12, 5e-324, 0.0, -1.0)
INTEGERS = (-2_000_000_000, 100_000_000, -1, 2**31 - 1, 625, 1 << 24)


def deserialize(quad: fmuhost.Quad, data: bytes):
    state = ctypes.c_void_p()
    buffer = (ctypes.c_char * len(data)).from_buffer_copy(data)
    try:
        quad.slave.fmi2DeSerializeFMUstate(quad.slave.component, buffer, len(data), ctypes.byref(state))
    except FMICallException as error:
        return error.status, None
    return 0, state


def offer(quad: fmuhost.Quad, data: bytes) -> str:
    status, state = deserialize(quad, data)
    if status:
        return f"deserialize {status} | {quad.messages()[-1].text[:200]}"
    quad.slave.setFMUstate(state)
    quad.slave.freeFMUstate(state)
    try:
        quad.slave.doStep(currentCommunicationPoint=quad.t, communicationStepSize=0.01)
        outcome = "stepped"
    except FMICallException as error:
        outcome = f"step {error.status}"
    quad.get("x", "z", "acc_z", "gps_lat")
    return outcome


def corrupt(blob: bytes, rng: random.Random, header: int) -> bytes:
    data = bytearray(blob)
    kind = rng.randrange(3)
    for _ in range(rng.randint(1, 6)):
        if kind == 0:
            at = rng.randrange(header, len(data))
            data[at] = rng.randrange(256)
        elif kind == 1:
            at = header + 8 * rng.randrange((len(data) - header) // 8)
            value = rng.choice(DOUBLES) if rng.random() < 0.8 else struct.unpack("<d", rng.randbytes(8))[0]
            data[at:at + 8] = struct.pack("<d", value)
        else:
            at = header + 4 * rng.randrange((len(data) - header) // 4)
            value = rng.choice(INTEGERS) if rng.random() < 0.8 else rng.randrange(-2**31, 2**31)
            data[at:at + 4] = struct.pack("<i", value)
    return bytes(data)


def named(blob: bytes) -> dict[str, bytes]:
    """Corruptions of known fields, found by their values: h = 1e-12, the step count 1e8."""
    h, steps = struct.pack("<d", START["h"]), struct.pack("<q", 160)
    return {"h=1e-12": blob.replace(h, struct.pack("<d", 1e-12)),
            "steps=1e8": blob.replace(steps, struct.pack("<q", 10**8))}


def main(fmu: str, n: int, seed: int) -> None:
    quad = fmuhost.Quad(fmu, name="corrupted")
    quad.start(**START)
    quad.run(0.2, 0.01)
    good = quad.slave.getFMUstate()
    blob = bytes(quad.slave.serializeFMUstate(good))
    header = 72 if quad.native else 0  # magic, size and GUID: checked as a whole
    rng = random.Random(seed)
    cases = {**named(blob), **{f"random {i}": corrupt(blob, rng, header) for i in range(n)}}
    outcomes: Counter = Counter()
    for name, data in cases.items():
        print(name, end=": ", flush=True)
        outcome = offer(quad, data)
        print(outcome, flush=True)
        outcomes[outcome.split(" | ")[0]] += 1
        quad.slave.setFMUstate(good)
    quad.slave.freeFMUstate(good)
    quad.free()
    print("done", dict(sorted(outcomes.items())), flush=True)


if __name__ == "__main__":
    main(sys.argv[1], int(sys.argv[2]), int(sys.argv[3]))
