"""The ground-station client of one run: a reader thread that keeps the latest of each message,
the autopilot's estimate (LOCAL_POSITION_NED) and its texts; the mission protocol; commands.

Arming and modes are judged from HEARTBEAT (base_mode armed bit, custom_mode), not from
COMMAND_ACKs: at several times real time an autopilot's telemetry outruns a reader for moments
and single messages may drop, heartbeats keep coming.
"""

from __future__ import annotations

import math
import queue
import threading
import time
from collections.abc import Callable

from pymavlink import mavutil

from .plan import LAND, Mission

M = mavutil.mavlink
HEARTBEAT_SIM = 0.5  # s of simulation time between our heartbeats (the autopilot's link-loss timers run on it)
# PX4's SITL ground-station link streams a dozen messages at 50 Hz of simulated time: at several
# times real time that is thousands a wall second, parsed by this client in the plant's process
# (and its interpreter lock). The run needs the position estimate, heartbeats and texts: message
# id -> rate in Hz of simulated time (0: off).
PX4_RATES = {M.MAVLINK_MSG_ID_LOCAL_POSITION_NED: 10.0, M.MAVLINK_MSG_ID_GLOBAL_POSITION_INT: 2.0,
             M.MAVLINK_MSG_ID_ATTITUDE: 2.0, M.MAVLINK_MSG_ID_ATTITUDE_QUATERNION: 0,
             M.MAVLINK_MSG_ID_ATTITUDE_TARGET: 0, M.MAVLINK_MSG_ID_POSITION_TARGET_LOCAL_NED: 0,
             M.MAVLINK_MSG_ID_SERVO_OUTPUT_RAW: 0, M.MAVLINK_MSG_ID_RC_CHANNELS: 0,
             M.MAVLINK_MSG_ID_OPTICAL_FLOW_RAD: 0, M.MAVLINK_MSG_ID_HIGHRES_IMU: 0, M.MAVLINK_MSG_ID_VFR_HUD: 2.0}


class GcsError(RuntimeError):
    pass


class Gcs:
    def __init__(self, url: str, sim_time: Callable[[], float], target: int) -> None:
        self.conn = mavutil.mavlink_connection(url, source_system=255, source_component=190, dialect="common")
        self.sim_time = sim_time
        self.target = target
        self.latest: dict = {}
        self.texts: list[tuple[float, int, str]] = []  # (sim time, severity, text)
        self.estimate: list[tuple] = []  # (time_boot s, north, east, down, vn, ve, vd)
        self.modes: list[tuple[float, int]] = []  # (sim time, custom_mode) at each change
        self.counts: dict[str, int] = {}  # messages received, per type
        self.wanted: queue.Queue = queue.Queue()
        self.watch: set[str] = set()
        self._stop = threading.Event()
        self.thread = threading.Thread(target=self._read, daemon=True, name="gcs")
        self.thread.start()

    def _read(self) -> None:
        next_wall, next_sim = 0.0, -math.inf
        while not self._stop.is_set():
            now, t = time.monotonic(), self.sim_time()
            if now >= next_wall or t >= next_sim:
                next_wall, next_sim = now + 1.0, t + HEARTBEAT_SIM
                try:
                    self.conn.mav.heartbeat_send(M.MAV_TYPE_GCS, M.MAV_AUTOPILOT_INVALID, 0, 0, 0)
                except OSError:
                    pass  # a UDP peer not up yet
            try:
                m = self.conn.recv_match(blocking=True, timeout=0.05)
            except Exception:  # noqa: BLE001 - the socket closed at the end, or a garbled packet
                if self._stop.is_set():
                    return
                continue
            if m is None or m.get_srcSystem() != self.target:
                continue
            kind = m.get_type()
            self.counts[kind] = self.counts.get(kind, 0) + 1
            if kind == "HEARTBEAT":
                if m.get_srcComponent() != 1:
                    continue
                if not self.modes or self.modes[-1][1] != m.custom_mode:
                    self.modes.append((self.sim_time(), m.custom_mode))
            elif kind == "LOCAL_POSITION_NED":
                self.estimate.append((m.time_boot_ms / 1000.0, m.x, m.y, m.z, m.vx, m.vy, m.vz))
            elif kind == "STATUSTEXT":
                self.texts.append((round(self.sim_time(), 3), m.severity, m.text))
            self.latest[kind] = m
            if kind in self.watch:
                self.wanted.put(m)

    def heartbeat(self):
        return self.latest.get("HEARTBEAT")

    def armed(self) -> bool:
        hb = self.heartbeat()
        return bool(hb and hb.base_mode & M.MAV_MODE_FLAG_SAFETY_ARMED)

    def mode(self) -> int | None:
        hb = self.heartbeat()
        return hb.custom_mode if hb else None

    def command(self, command: int, *params: float) -> None:
        p = list(params) + [0.0] * (7 - len(params))
        self.conn.mav.command_long_send(self.target, 1, command, 0, *p)

    def set_mode(self, custom_mode: int, custom_sub: int = 0) -> None:
        self.command(M.MAV_CMD_DO_SET_MODE, M.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, custom_mode, custom_sub)

    def set_rates(self, rates: dict[int, float]) -> None:
        """MAV_CMD_SET_MESSAGE_INTERVAL for each message id (rate in Hz; 0 turns it off)."""
        for message, hz in rates.items():
            self.command(M.MAV_CMD_SET_MESSAGE_INTERVAL, message, 1e6 / hz if hz > 0 else -1)

    def expect(self, types: set[str], timeout: float):
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            try:
                m = self.wanted.get(timeout=max(0.01, deadline - time.monotonic()))
            except queue.Empty:
                break
            if m.get_type() in types:
                return m
        raise GcsError(f"no {' or '.join(sorted(types))} within {timeout:g} s")

    def version(self, timeout: float = 10.0) -> str:
        """The autopilot's version from AUTOPILOT_VERSION: 'major.minor.patch (git hash)'."""
        self.watch.add("AUTOPILOT_VERSION")
        try:
            for _ in range(3):
                self.command(M.MAV_CMD_REQUEST_MESSAGE, M.MAVLINK_MSG_ID_AUTOPILOT_VERSION)
                try:
                    m = self.expect({"AUTOPILOT_VERSION"}, timeout / 3)
                    break
                except GcsError:
                    continue
            else:
                return "unknown"
        finally:
            self.watch.discard("AUTOPILOT_VERSION")
        v = m.flight_sw_version
        raw = bytes(m.flight_custom_version)
        text = raw.rstrip(b"\0")
        # ArduPilot sends its git hash as text, PX4 as the hash's first 8 bytes
        git = text.decode() if text and all(0x30 <= c < 0x7F for c in text) else raw[::-1].hex() if any(raw) else ""
        return f"{v >> 24 & 0xFF}.{v >> 16 & 0xFF}.{v >> 8 & 0xFF}" + (f" ({git})" if git else "")

    def upload(self, mission: Mission, home_first: bool, attempts: int = 3) -> None:
        """The mission protocol: MISSION_COUNT, a MISSION_ITEM_INT for each MISSION_REQUEST(_INT),
        MISSION_ACK. `home_first`: ArduPilot's item 0 is home (it overwrites it), as QGroundControl sends."""
        rows = [(M.MAV_CMD_NAV_WAYPOINT, (0.0, 0.0, 0.0, 0.0), *mission.home[:2], 0.0)] if home_first else []
        for item in mission.items:
            alt = 0.0 if item.command == LAND else item.alt
            rows.append((item.command, item.params, item.lat, item.lon, alt))
        kinds = {"MISSION_REQUEST", "MISSION_REQUEST_INT", "MISSION_ACK"}
        self.watch.update(kinds)
        try:
            for attempt in range(attempts):
                try:
                    self._upload_once(rows, kinds)
                    return
                except GcsError:
                    if attempt == attempts - 1:
                        raise
                    time.sleep(1.0)
        finally:
            self.watch.difference_update(kinds)

    def _upload_once(self, rows: list, kinds: set[str]) -> None:
        while not self.wanted.empty():
            self.wanted.get()
        self.conn.mav.mission_count_send(self.target, 1, len(rows), M.MAV_MISSION_TYPE_MISSION)
        while True:
            m = self.expect(kinds, 10)
            if m.get_type() == "MISSION_ACK":
                if m.type != M.MAV_MISSION_ACCEPTED:
                    raise GcsError(f"mission refused: MISSION_ACK type {m.type}")
                return
            if not 0 <= m.seq < len(rows):
                raise GcsError(f"the autopilot asked for mission item {m.seq} of {len(rows)}")
            command, params, lat, lon, alt = rows[m.seq]
            frame = M.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT if command != 178 else M.MAV_FRAME_MISSION
            self.conn.mav.mission_item_int_send(self.target, 1, m.seq, frame, command, 0, 1, *params,
                                                int(round(lat * 1e7)), int(round(lon * 1e7)), alt,
                                                M.MAV_MISSION_TYPE_MISSION)

    def close(self) -> None:
        self._stop.set()
        self.thread.join(timeout=2)
        self.conn.close()
