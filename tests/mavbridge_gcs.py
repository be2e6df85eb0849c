"""A minimal pymavlink ground station for the bridge tests: a real UDP socket, bounded waits.

It listens like `udpin:` (the bridge sends to it first), parses with pymavlink itself (not the
bridge's codec) and records every message with its arrival time.
"""

from __future__ import annotations

import math
import select
import socket
import time

from pymavlink.dialects.v20 import development as M

from mavbridge.autopilot.param_service import BRIDGE_PARAMETERS
from quadfmu.fmu.variables import QUAD_VARIABLES

N_PARAMS = sum(v.causality == "parameter" for v in QUAD_VARIABLES) + len(BRIDGE_PARAMETERS)


class Timeout(AssertionError):
    pass


class _Out:
    def __init__(self, gcs: GroundStation) -> None:
        self.gcs = gcs

    def write(self, data: bytes) -> None:
        self.gcs.send_raw(bytes(data))


class GroundStation:
    def __init__(self, port: int, sysid: int = 255, compid: int = 190, key: bytes | None = None,
                 heartbeat: bool = False) -> None:
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 1 << 21)
        self.sock.bind(("127.0.0.1", port))
        self.sock.setblocking(False)
        self.port = port
        self.peer = None
        self.mav = M.MAVLink(_Out(self), srcSystem=sysid, srcComponent=compid)
        self.rx = M.MAVLink(None)
        self.rx.robust_parsing = True
        if key is not None:
            self.mav.signing.secret_key = key
            self.mav.signing.sign_outgoing = True
            self.mav.signing.link_id = 7
            self.mav.signing.timestamp = int((time.time() - 1420070400) * 1e5)
            self.rx.signing.secret_key = key
        self.log: list = []  # (arrival time, message)
        self.bad = 0
        self.heartbeat = heartbeat
        self._next_hb = 0.0
        self.sent: list[bytes] = []

    def close(self) -> None:
        self.sock.close()

    # --- I/O --------------------------------------------------------------------------------
    def send_raw(self, data: bytes) -> None:
        if self.peer is None:
            raise AssertionError("no peer yet: wait for the bridge first")
        self.sent.append(data)
        self.sock.sendto(data, self.peer)

    def pump(self, timeout: float = 0.0) -> int:
        n = 0
        if self.heartbeat and self.peer is not None and time.monotonic() >= self._next_hb:
            self._next_hb = time.monotonic() + 1.0
            self.mav.heartbeat_send(M.MAV_TYPE_GCS, M.MAV_AUTOPILOT_INVALID, 0, 0, M.MAV_STATE_ACTIVE)
        r, _, _ = select.select([self.sock], [], [], max(timeout, 0.0))
        if not r:
            return 0
        while True:
            try:
                data, addr = self.sock.recvfrom(65535)
            except BlockingIOError:
                break
            self.peer = addr
            now = time.monotonic()
            for m in self.rx.parse_buffer(data) or []:
                if m.get_type() == "BAD_DATA":
                    self.bad += 1
                    continue
                self.log.append((now, m))
                n += 1
        return n

    def wait(self, mtype: str, pred=None, timeout: float = 5.0, since: float | None = None):
        """The first message of `mtype` (matching pred) that arrived after `since` (default: now)."""
        start = time.monotonic() if since is None else since
        deadline = time.monotonic() + timeout
        i = 0
        while True:
            while i < len(self.log):
                t, m = self.log[i]
                i += 1
                if t >= start and m.get_type() == mtype and (pred is None or pred(m)):
                    return m
            left = deadline - time.monotonic()
            if left <= 0:
                raise Timeout(f"no {mtype} within {timeout} s")
            self.pump(min(left, 0.05))

    def collect(self, seconds: float) -> list:
        """All messages arriving in the next `seconds`, as (time, message)."""
        start = time.monotonic()
        k = len(self.log)
        while time.monotonic() - start < seconds:
            self.pump(min(0.05, seconds - (time.monotonic() - start)))
        return [(t, m) for t, m in self.log[k:] if t >= start]

    def spin(self, seconds: float) -> None:
        self.collect(seconds)

    def latest(self, mtype: str):
        for _, m in reversed(self.log):
            if m.get_type() == mtype:
                return m
        return None

    def trim(self, keep: int = 2000) -> None:
        if len(self.log) > keep:
            del self.log[:-keep]

    # --- protocol helpers -------------------------------------------------------------------------
    def connect(self, timeout: float = 20.0):
        return self.wait("HEARTBEAT", timeout=timeout, since=0.0)

    def command(self, command: int, *params: float, target: int = 1, component: int = 1, confirmation: int = 0,
                timeout: float = 3.0):
        p = list(params) + [0.0] * (7 - len(params))
        since = time.monotonic()
        self.mav.command_long_send(target, component, command, confirmation, *p)
        return self.wait("COMMAND_ACK", lambda m: m.command == command, timeout=timeout, since=since)

    def arm(self, arm: bool = True, **kw):
        return self.command(M.MAV_CMD_COMPONENT_ARM_DISARM, 1.0 if arm else 0.0, **kw)

    def takeoff(self, altitude: float, **kw):
        return self.command(M.MAV_CMD_NAV_TAKEOFF, 0, 0, 0, math.nan, math.nan, math.nan, altitude, **kw)

    def land(self, **kw):
        return self.command(M.MAV_CMD_NAV_LAND, 0, 0, 0, math.nan, math.nan, math.nan, 0, **kw)

    def set_mode(self, custom_mode: int, **kw):
        return self.command(M.MAV_CMD_DO_SET_MODE, M.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, custom_mode, **kw)

    def wait_position(self, pred, timeout: float):
        return self.wait("LOCAL_POSITION_NED", pred, timeout=timeout)


def free_port() -> int:
    """A UDP port on 127.0.0.1 that nothing is bound to right now."""
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def free_port_pair() -> int:
    """A UDP port P on 127.0.0.1 such that P and P + 1 are both free."""
    for _ in range(200):
        with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as a:
            a.bind(("127.0.0.1", 0))
            p = a.getsockname()[1]
            if p >= 65535:
                continue
            with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as b:
                try:
                    b.bind(("127.0.0.1", p + 1))
                except OSError:
                    continue
                return p
    raise RuntimeError("no free port pair")
