"""fmi2DeSerializeFMUstate of bytes that are not a state of this FMU answers fmi2Error with the
reason logged, through fmpy's low-level API on the real quad.fmu, and the instance goes on.

pythonfmu 0.7.0's binary as shipped answers fmi2OK whatever the bytes; the builder repairs that
(quadfmu/fmu/deserialize_error.py). The repair itself is tested here too: it is idempotent, it
changes only what it says, and it refuses a binary it does not know.
"""

from __future__ import annotations

import random
import struct
import sys
import zipfile
from pathlib import Path

import numpy as np
import pytest
from fmpy.fmi1 import FMICallException
from fmuhost import FMI_ERROR, MESSAGES, Quad, shipped_pythonfmu_binary

from quadfmu.fmu import deserialize_error, exit_hook

DT = 0.01


def _gateway_state(gateway_fmu) -> bytes:
    gateway = Quad(gateway_fmu, name="gateway_state").start()
    try:
        return bytes(gateway.slave.serializeFMUstate(gateway.slave.getFMUstate()))
    finally:
        gateway.free()


def _refused(quad: Quad, data: bytes, reason: str) -> None:
    mark = len(MESSAGES)
    with pytest.raises(FMICallException) as failure:
        quad.slave.deSerializeFMUstate(data)
    assert failure.value.status == FMI_ERROR
    errors = quad.errors_since(mark)
    assert errors and "fmi2DeSerializeFMUstate refused" in errors[-1] and reason in errors[-1], errors


@pytest.mark.parametrize("case", ["random bytes", "truncated state", "another FMU's state"])
def test_bytes_that_are_no_state_of_quad_fmu_are_an_error_and_the_instance_goes_on(quad, gateway_fmu, case):
    quad.start(phi0=0.3)
    quad.run(0.1, DT)
    good = bytes(quad.slave.serializeFMUstate(quad.slave.getFMUstate()))
    data, reason = {
        "random bytes": (random.Random(7).randbytes(1024), "not a state of this FMU"),
        "truncated state": (good[:len(good) // 2], "JSONDecodeError"),
        "another FMU's state": (_gateway_state(gateway_fmu), "its variables are not this FMU's"),
    }[case]
    before = quad.get("z", "phi", "dphi")
    _refused(quad, data, reason)
    assert quad.get("z", "phi", "dphi") == before  # nothing of it was taken

    # the instance goes on: it steps, and a good state still restores it bit for bit
    after = quad.run(0.2, DT, names=["z", "phi"])
    quad.slave.setFMUstate(quad.slave.deSerializeFMUstate(good))
    quad.t, quad.start_time, quad.n = 0.1, 0.1, 0
    again = quad.run(0.2, DT, names=["z", "phi"])
    for name in ("z", "phi"):
        assert np.array_equal(after[name], again[name])


def test_a_state_of_another_quad_fmu_instance_is_accepted(quad, quad_fmu):
    """The check is on what the bytes are, not where they come from."""
    other = Quad(quad_fmu, name="other").start(phi0=0.2)
    try:
        other.run(0.05, DT)
        blob = bytes(other.slave.serializeFMUstate(other.slave.getFMUstate()))
        expected = other.get("phi")
    finally:
        other.free()
    quad.start()
    quad.slave.setFMUstate(quad.slave.deSerializeFMUstate(blob))
    assert quad.get("phi") == expected


def test_the_repair_is_idempotent_and_changes_only_what_it_says():
    shipped = shipped_pythonfmu_binary()
    repaired = deserialize_error.with_deserialize_error(shipped)
    assert deserialize_error.with_deserialize_error(repaired) == repaired
    assert len(repaired) == len(shipped)
    changed = {i for i, (a, b) in enumerate(zip(shipped, repaired, strict=True)) if a != b}
    function, _ = exit_hook.symbol_location(shipped, deserialize_error.DESERIALIZE)
    _, decoder = exit_hook.symbol_location(shipped, deserialize_error.DECODER_CALL)
    phoff, = struct.unpack_from("<Q", shipped, 0x20)
    allowed = (set(range(phoff, phoff + 11 * 56))  # a segment's sizes
               | set(range(function, function + len(deserialize_error.SHIPPED)))  # the function
               | {decoder + deserialize_error.DECODER_SITE + len(deserialize_error.DECODER_BYTES) - 1}  # pClass_
               | set(range(0x38B20, 0x38B20 + deserialize_error.CAVE_SIZE)))  # the appended check
    assert changed <= allowed and changed & set(range(0x38B20, 0x38B3C))
    assert repaired[decoder + deserialize_error.DECODER_SITE + len(deserialize_error.DECODER_BYTES) - 1] == 0x70


def test_an_unknown_binary_is_refused_with_the_reason():
    with pytest.raises(exit_hook.UnknownBinary, match="not a little-endian 64-bit ELF"):
        deserialize_error.with_deserialize_error(b"MZ\x90\x00" + bytes(200))
    with pytest.raises(exit_hook.UnknownBinary, match="no symbol"):
        deserialize_error.with_deserialize_error(Path(sys.executable).resolve().read_bytes())
    shipped = bytearray(shipped_pythonfmu_binary())
    function, at = exit_hook.symbol_location(bytes(shipped), deserialize_error.DESERIALIZE)
    shipped[at + 0x0E] ^= 0x01  # another build: a different frame size
    with pytest.raises(exit_hook.UnknownBinary, match="not pythonfmu 0.7.0's"):
        deserialize_error.with_deserialize_error(bytes(shipped))


@pytest.mark.parametrize("which", ["quad_fmu", "gateway_fmu"])
def test_every_fmu_the_builder_makes_carries_the_repair(which, request):
    with zipfile.ZipFile(request.getfixturevalue(which)) as z:
        libraries = [n for n in z.namelist() if exit_hook.is_linux_library(n)]
        assert libraries
        for name in libraries:
            binary = z.read(name)
            assert deserialize_error.with_deserialize_error(binary) == binary  # nothing left to repair
            assert binary[:0x100] != shipped_pythonfmu_binary()[:0x100]  # the grown segment
