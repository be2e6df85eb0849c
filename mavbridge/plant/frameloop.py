"""The compiled frame loop of the ArduPilot plant (c/ardupilot_loop.c), built on first use.

ArduCopter asks for 1200 frames a second; in Python each costs ~60 us of the plant's own work
(receive, decode, three FMU calls, JSON, send, the loop), which is most of a frame. The C loop
does the common frame (the next frame_count from the ArduPilot served) in a few microseconds
plus the FMU's own step, and hands anything else back to ardupilot.py, whose rules it follows.

It is compiled once per machine and source into the FMU cache with the system's C compiler
(`cc`, or $CC). Without one, or on a platform without POSIX sockets, `load()` says why and the
plant runs its Python loop, which gives the same frames.
"""

from __future__ import annotations

import ctypes
import fcntl
import hashlib
import os
import subprocess
import sys
from pathlib import Path

SOURCE = Path(__file__).resolve().parent / "c" / "ardupilot_loop.c"
MAX_OUTPUTS, LATENESS, DATAGRAM, REPLY = 32, 256, 2048, 1024
# Why ardupilot_serve returned.
YIELDED, HANDED_BACK, SET_FAILED, STEP_FAILED, GET_FAILED, HELD = range(6)


class LoopState(ctypes.Structure):
    """c/ardupilot_loop.c's loop_state, field for field (the build checks the size)."""

    # Byte arrays are c_ubyte: a c_char array field reads as a copy (bytes), which memmove must not write.
    _fields_ = [
        ("fd", ctypes.c_int), ("component", ctypes.c_void_p),
        ("set_real", ctypes.c_void_p), ("do_step", ctypes.c_void_p), ("get_real", ctypes.c_void_p),
        ("in_refs", ctypes.c_uint * 4), ("out_refs", ctypes.c_uint * MAX_OUTPUTS), ("n_out", ctypes.c_int),
        ("motor_map", ctypes.c_int * 4), ("json_index", ctypes.c_int * 16),
        ("step_size", ctypes.c_double), ("poll_before_blocking", ctypes.c_double), ("block", ctypes.c_int),
        ("origin", ctypes.c_double), ("n", ctypes.c_int64), ("last_count", ctypes.c_int64),
        ("peer_addr", ctypes.c_uint32), ("peer_port", ctypes.c_uint16), ("has_peer", ctypes.c_int),
        ("min_rate", ctypes.c_double), ("motors", ctypes.c_double * 4), ("applied", ctypes.c_double * 4),
        ("armed", ctypes.c_int), ("out", ctypes.c_double * MAX_OUTPUTS), ("last_heard", ctypes.c_double),
        ("reply", ctypes.c_ubyte * REPLY), ("reply_len", ctypes.c_int),
        ("pace_start", ctypes.c_double), ("pace_n", ctypes.c_int64), ("period", ctypes.c_double),
        ("slack", ctypes.c_double), ("max_lag", ctypes.c_double), ("resyncs", ctypes.c_int64),
        ("lateness", ctypes.c_double * LATENESS), ("n_lateness", ctypes.c_int),
        ("yield_sim", ctypes.c_double), ("yield_wall", ctypes.c_double),
        ("frames", ctypes.c_int64), ("resends", ctypes.c_int64), ("missed", ctypes.c_int64),
        ("send_errors", ctypes.c_int64), ("phase", ctypes.c_double * 8), ("waited", ctypes.c_double),
        ("fmi_status", ctypes.c_int), ("held", ctypes.c_int), ("due_at", ctypes.c_double),
        ("datagram", ctypes.c_ubyte * DATAGRAM), ("datagram_len", ctypes.c_int),
        ("from_addr", ctypes.c_uint32), ("from_port", ctypes.c_uint16),
    ]


class FrameLoopUnavailable(RuntimeError):
    pass


_library: ctypes.CDLL | None = None


def _compiler() -> str:
    from quadfmu.native.build import NativeBuildError, compiler

    try:
        return compiler()
    except NativeBuildError as error:
        raise FrameLoopUnavailable(str(error)) from None


def _build(target: Path) -> None:
    partial = target.with_name(f".{target.name}.{os.getpid()}")
    command = [_compiler(), "-std=c99", "-D_POSIX_C_SOURCE=200809L", "-O2", "-fPIC", "-shared", "-Wall",
               "-o", str(partial), str(SOURCE), "-lm"]
    done = subprocess.run(command, capture_output=True, text=True)
    if done.returncode != 0:
        partial.unlink(missing_ok=True)
        raise FrameLoopUnavailable(f"compiling {SOURCE.name} failed ({' '.join(command)}):\n{done.stderr}")
    partial.replace(target)


def load() -> ctypes.CDLL:
    """The compiled loop (built into the FMU cache the first time); FrameLoopUnavailable says why not."""
    global _library
    if _library is not None:
        return _library
    if sys.platform not in ("linux", "darwin"):
        raise FrameLoopUnavailable(f"the compiled frame loop needs POSIX sockets; not on {sys.platform}")
    from quadfmu.fmu.cache import cache_dir

    key = hashlib.sha1(SOURCE.read_bytes()).hexdigest()[:12]
    folder = cache_dir()
    target = folder / f"ardupilot_loop-{key}.so"
    try:
        folder.mkdir(parents=True, exist_ok=True)
        with open(folder / f"ardupilot_loop-{key}.lock", "w") as lock:
            fcntl.flock(lock, fcntl.LOCK_EX)  # plants started together build it once
            if not target.exists():
                _build(target)
        library = ctypes.CDLL(str(target))  # CDLL: the GIL is released while it serves frames
    except OSError as error:
        raise FrameLoopUnavailable(f"cannot build or load {target}: {error}") from None
    library.ardupilot_serve.argtypes = [ctypes.POINTER(LoopState)]
    library.ardupilot_serve.restype = ctypes.c_int
    library.ardupilot_state_size.restype = ctypes.c_size_t
    if library.ardupilot_state_size() != ctypes.sizeof(LoopState):
        raise FrameLoopUnavailable(f"{target} does not match LoopState (a stale build?)")
    _library = library
    return library
