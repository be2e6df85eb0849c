"""Flights of real PX4 and ArduCopter SITL binaries on quad.fmu, for tests/plant and benchmarks.

Run inside a private network and mount namespace (both autopilots bind fixed ports on every
interface and PX4 keeps lock files in /tmp), as tests/plant/conftest.py's fly() does:

    QUADFMU_NETNS=1 unshare -n -m python sitl_flight.py SCENARIO --fmu quad.fmu [options]

Each scenario drives the autopilot over its own ground-station link with pymavlink while the
plant (mavbridge.plant) runs in a thread of this process, so every check can read the FMU's
true state, not only the autopilot's estimate. The last line printed is `RESULT {json}`.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import queue
import shlex
import shutil
import signal
import subprocess
import sys
import tempfile
import threading
import time
import traceback
from pathlib import Path

from pymavlink import mavutil

from mavbridge.air import air_start_values, parse_turbulence, parse_wind
from mavbridge.plant.launch import (
    default_ardupilot_defaults,
    read_param_file,
    start_ardupilot,
    start_px4,
    stop_process,
)
from mavbridge.plant.lockstep import Plant, PlantOptions

SHARED = Path(os.environ.get("QUADFMU_SITL", Path(__file__).resolve().parents[3] / "shared" / "sitl"))
PX4_DIR = SHARED / "px4"
ARDUCOPTER = SHARED / "ardupilot" / "arducopter"
PARAMS = Path(__file__).resolve().parents[2] / "mavbridge" / "plant" / "params"
MAVPROXY = Path(sys.executable).parent / "mavproxy.py"

# PX4 custom modes: main mode << 16 | sub mode << 24
PX4_AUTO, PX4_LOITER, PX4_MISSION, PX4_TAKEOFF, PX4_LAND = 4, 3, 4, 2, 6


class FlightError(AssertionError):
    pass


class Gcs:
    """A pymavlink ground station with a reader thread: the latest of each message, all STATUSTEXTs."""

    def __init__(self, url: str, target: int = 1) -> None:
        self.conn = mavutil.mavlink_connection(url, source_system=255, source_component=190, dialect="common")
        self.target = target
        self.latest: dict = {}
        self.texts: list[str] = []
        self.acks: list[tuple[int, int]] = []
        self.wanted: queue.Queue = queue.Queue()
        self.watch: set[str] = set()
        self._stop = threading.Event()
        self.thread = threading.Thread(target=self._read, daemon=True)
        self.thread.start()

    def _read(self) -> None:
        next_heartbeat = 0.0
        while not self._stop.is_set():
            if time.monotonic() >= next_heartbeat:  # a ground station announces itself once a second
                next_heartbeat = time.monotonic() + 1.0
                self.conn.mav.heartbeat_send(mavutil.mavlink.MAV_TYPE_GCS, mavutil.mavlink.MAV_AUTOPILOT_INVALID,
                                             0, 0, 0)
            try:
                m = self.conn.recv_match(blocking=True, timeout=0.2)
            except Exception:  # noqa: BLE001 - a closed socket at the end
                return
            if m is None or m.get_srcSystem() != self.target:
                continue
            t = m.get_type()
            if t == "HEARTBEAT" and m.get_srcComponent() != 1:
                continue
            self.latest[t] = m
            if t == "STATUSTEXT":
                self.texts.append(m.text)
            elif t == "COMMAND_ACK":
                self.acks.append((m.command, m.result))
            if t in self.watch:
                self.wanted.put(m)

    def heartbeat(self):
        return self.latest.get("HEARTBEAT")

    def armed(self) -> bool:
        hb = self.heartbeat()
        return bool(hb and hb.base_mode & mavutil.mavlink.MAV_MODE_FLAG_SAFETY_ARMED)

    def command(self, command: int, *params: float) -> None:
        p = list(params) + [0.0] * (7 - len(params))
        self.conn.mav.command_long_send(self.target, 1, command, 0, *p)

    def set_mode(self, custom_mode: int, custom_sub: int = 0) -> None:
        self.command(mavutil.mavlink.MAV_CMD_DO_SET_MODE, mavutil.mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED,
                     custom_mode, custom_sub)

    def expect(self, types: set[str], timeout: float):
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            try:
                m = self.wanted.get(timeout=max(0.01, deadline - time.monotonic()))
            except queue.Empty:
                break
            if m.get_type() in types:
                return m
        raise FlightError(f"no {types} within {timeout} s")

    def close(self) -> None:
        self._stop.set()
        self.thread.join(timeout=2)
        self.conn.close()


class Flight:
    """The plant in a thread, the autopilot as a process, and a clock to bound every wait."""

    def __init__(self, args, autopilot: str) -> None:
        self.args = args
        self.tmp = Path(tempfile.mkdtemp(prefix=f"{autopilot}_"))
        air = {**air_start_values(args.wind, args.turbulence),
               **{k: float(v) for k, v in (item.split("=", 1) for item in args.param)}}
        self.plant = Plant(PlantOptions(autopilot=autopilot, fmu=args.fmu, vehicle=args.vehicle, frame=args.frame,
                                        speed=args.speed, sensor_noise=args.noise, parameters=air))
        self.vehicle = self.plant.vehicles[0]
        self.thread = threading.Thread(target=self.plant.run, daemon=True)
        self.proc: subprocess.Popen | None = None
        self.events: list[tuple[float, str]] = []
        self.wall0 = time.monotonic()
        self.track: list[tuple] = []  # (t, x, y, z, psi, armed)
        self.gcs: Gcs | None = None
        self.mavproxy: subprocess.Popen | None = None

    # --- truth -------------------------------------------------------------------------------
    @property
    def t(self) -> float:
        return self.vehicle.time

    def truth(self) -> dict:
        return self.vehicle.outputs

    def on_ground(self) -> bool:
        """Resting on the FMU's ground plane, which sets height and vertical speed to exactly 0."""
        o = self.truth()
        return o["z"] == 0.0 and o["vz"] == 0.0

    def north_east_up(self) -> tuple[float, float, float]:
        o = self.truth()
        return o["y"], o["x"], o["z"]

    def yaw_ned(self) -> float:
        return math.degrees(math.pi / 2 - self.truth()["psi"]) % 360.0

    def note(self, text: str) -> None:
        self.events.append((round(self.t, 3), text))

    def wait(self, what: str, condition, sim_timeout: float, wall_timeout: float = 240.0) -> None:
        """Wait until condition() holds, at most sim_timeout of simulation time (and a wall bound)."""
        start, wall = self.t, time.monotonic()
        while not condition():
            if self.t - start > sim_timeout or time.monotonic() - wall > wall_timeout:
                hb = self.gcs.heartbeat() if self.gcs else None
                raise FlightError(f"{what}: not reached within {sim_timeout} s sim (t = {self.t:.1f} s, "
                                  f"truth NEU {tuple(round(v, 2) for v in self.north_east_up())}, "
                                  f"heartbeat {hb.custom_mode if hb else None:#x}/{hb.base_mode if hb else 0})")
            if self.proc is not None and self.proc.poll() is not None:
                raise FlightError(f"{what}: the autopilot exited with {self.proc.returncode}")
            time.sleep(0.02)
            self.sample()
        self.note(what)

    def hold(self, duration: float, check) -> float:
        """Run `duration` s of simulation time asserting check() throughout; returns the worst value."""
        end, worst = self.t + duration, 0.0
        wall = time.monotonic()
        while self.t < end:
            value = check()
            worst = max(worst, value)
            if time.monotonic() - wall > 120:
                raise FlightError("hold: simulation stopped advancing")
            time.sleep(0.01)
            self.sample()
        return worst

    def sample(self) -> None:
        if not self.track or self.t - self.track[-1][0] >= 0.1:
            n, e, u = self.north_east_up()
            self.track.append((round(self.t, 3), round(n, 3), round(e, 3), round(u, 3), round(self.yaw_ned(), 2),
                               self.vehicle.armed))

    def close(self) -> dict:
        if self.gcs is not None:
            self.gcs.close()
        if self.mavproxy is not None:
            stop_process(self.mavproxy, 5)
        if self.proc is not None and self.proc.poll() is None:
            self.proc.send_signal(signal.SIGCONT)  # a stall test may have left it stopped
            stop_process(self.proc)
        self.plant.stop()
        self.thread.join(timeout=5)
        stats = self.plant.stats()
        self.plant.close()
        shutil.rmtree(self.tmp, ignore_errors=True)  # the autopilot's working folder: 2-22 MB a flight
        return stats

    def log_tail(self) -> str:
        logs = sorted(self.tmp.rglob("*.log"))
        return "\n".join(p.read_text(errors="replace")[-3000:] for p in logs)


def start_mavproxy(master: str, out: str, home: Path) -> subprocess.Popen:
    """Headless MAVProxy between the autopilot and our client (it must pass everything through)."""
    env = dict(os.environ, HOME=str(home))
    env.pop("DISPLAY", None)
    return subprocess.Popen([sys.executable, str(MAVPROXY), f"--master={master}", f"--out={out}", "--no-state",
                             "--non-interactive", "--cmd=set param_ftp 0"], stdin=subprocess.DEVNULL,
                            stdout=open(home / "mavproxy.log", "w"), stderr=subprocess.STDOUT, env=env,
                            cwd=str(home))


# --- PX4 ---------------------------------------------------------------------------------------
def px4_mission(args) -> dict:
    """Boot, arm, take off to 2.5 m, hold 10 s, fly a 10 m mission with a yaw to east, land, disarm."""
    f = Flight(args, "px4")
    result: dict = {"events": f.events}
    try:
        params = read_param_file(PARAMS / "px4_paper.params") if f.vehicle.vehicle == "paper" else {}
        f.thread.start()
        f.proc = start_px4(PX4_DIR, 0, f.tmp, params)
        url = "udpin:127.0.0.1:14550"
        if args.mavproxy:
            f.mavproxy = start_mavproxy("udpin:127.0.0.1:14550", "udpout:127.0.0.1:14551", f.tmp)
            url = "udpin:127.0.0.1:14551"
        g = f.gcs = Gcs(url)
        f.wait("heartbeat", lambda: g.heartbeat() is not None, 30)
        home_lat, home_lon = f.truth()["gps_lat"], f.truth()["gps_lon"]
        _arm(f, g, 60)  # as soon as PX4 agrees (EKF ready, ~6 s of simulated time)
        result["armed_at"] = f.t
        g.command(mavutil.mavlink.MAV_CMD_NAV_TAKEOFF, math.nan, 0, 0, math.nan, math.nan, math.nan, math.nan)
        f.wait("at 2.5 m", lambda: f.north_east_up()[2] > 2.3, 30)
        f.wait("takeoff over", lambda: g.heartbeat().custom_mode == (PX4_AUTO << 16 | PX4_LOITER << 24), 30)
        hold_start = f.t
        result["hold_error"] = f.hold(10.0, lambda: abs(f.north_east_up()[2] - 2.5))
        result["hold_track"] = [p[3] for p in f.track if p[0] >= hold_start][::5]
        if args.stall:
            result["stall"] = stall_autopilot(f)
        # The mission: a waypoint 10 m north facing east, then land there.
        dlat = 10.0 / 111_132.0
        items = [(mavutil.mavlink.MAV_CMD_NAV_WAYPOINT, (0, 0.5, 0, 90.0), home_lat + dlat, home_lon, 2.5),
                 (mavutil.mavlink.MAV_CMD_NAV_LAND, (0, 0, 0, math.nan), home_lat + dlat, home_lon, 0.0)]
        upload_mission(g, items)
        f.note("mission uploaded")
        next_try = 0.0

        def in_mission() -> bool:  # PX4 checks a new mission before it offers the mode: ask until it does
            nonlocal next_try
            if time.monotonic() > next_try:
                g.set_mode(PX4_AUTO, PX4_MISSION)
                next_try = time.monotonic() + 0.5
            return g.heartbeat().custom_mode == (PX4_AUTO << 16 | PX4_MISSION << 24)

        f.wait("mission mode", in_mission, 10)
        f.wait("10 m north", lambda: f.north_east_up()[0] > 9.0, 40)
        f.wait("landed", f.on_ground, 40)
        result["landing_point"] = f.north_east_up()
        result["yaw_at_landing"] = f.yaw_ned()
        f.wait("disarmed", lambda: not g.armed(), 30)
        result["max_up"] = max(p[3] for p in f.track)
        result["texts"] = g.texts[-30:]
        if args.logs:
            result["logs"] = f.log_tail()
        result["ok"] = True
    except Exception as error:  # noqa: BLE001 - reported to the test with the logs
        result.update(ok=False, error=f"{type(error).__name__}: {error}", trace=traceback.format_exc(),
                      logs=f.log_tail(), texts=f.gcs.texts[-30:] if f.gcs else [],
                      acks=f.gcs.acks[-20:] if f.gcs else [])
    result["stats"] = f.close()
    result["track_tail"] = f.track[-5:]
    return result


def _stopped(pid: int) -> bool:
    """Every thread of the process is stopped (state T in /proc; a thread that has gone is not running)."""
    for task in Path(f"/proc/{pid}/task").iterdir():
        try:
            state = (task / "stat").read_text().rsplit(")", 1)[1].split()[0]
        except FileNotFoundError:
            continue
        if state not in "Tt":
            return False
    return True


def stall_autopilot(f: Flight) -> dict:
    """SIGSTOP the autopilot for 3 s: the plant must not step; then stop the plant: PX4's clock stops.

    The plant's time is read only once PX4 has stopped and what it sent before has been taken
    (an answer in flight releases one more step): between reading a clock and the signal taking
    effect, a loaded machine may run the lockstep on for any number of frames, all answered."""
    signalled = f.t
    f.proc.send_signal(signal.SIGSTOP)
    deadline = time.monotonic() + 5.0
    while not _stopped(f.proc.pid) and time.monotonic() < deadline:
        time.sleep(0.01)
    before = f.t
    while time.monotonic() < deadline:  # settled: no step for 1 s (the loop wakes every 0.2 s at most)
        time.sleep(1.0)
        if f.t == before:
            break
        before = f.t
    time.sleep(3.0)
    during = f.t
    stalls = f.vehicle.stalls
    f.proc.send_signal(signal.SIGCONT)
    f.wait("running again", lambda: f.t > during + 1.0, 5, wall_timeout=20)
    # The other side: the plant pauses; the autopilot's own clock (ATTITUDE.time_boot_ms) stops too.
    g = f.gcs
    g.watch.add("ATTITUDE")

    def drain() -> list[int]:
        got = []
        while not g.wanted.empty():
            got.append(g.wanted.get().time_boot_ms)
        return got

    time.sleep(0.5)
    before_pause = drain()
    f.plant.pause()
    paused_at = f.t
    time.sleep(0.5)  # what was on its way arrives
    drain()
    time.sleep(2.0)
    while_paused = drain()
    f.plant.resume()
    f.wait("resumed", lambda: f.t > paused_at + 1.0, 5, wall_timeout=20)
    time.sleep(0.3)
    after = drain()
    g.watch.discard("ATTITUDE")
    return {"sim_signalled": signalled, "sim_before": before, "sim_during": during, "stall_reports": stalls,
            "paused_at": paused_at,
            "attitude_before_pause": len(before_pause), "attitude_ms_while_paused": while_paused[:5],
            "attitude_ms_after": after[-3:]}


def upload_mission(g: Gcs, items) -> None:
    """The mission protocol: MISSION_COUNT, answer each MISSION_REQUEST(_INT), expect MISSION_ACK."""
    M = mavutil.mavlink
    g.watch.update({"MISSION_REQUEST", "MISSION_REQUEST_INT", "MISSION_ACK"})
    g.conn.mav.mission_count_send(g.target, 1, len(items), M.MAV_MISSION_TYPE_MISSION)
    while True:
        m = g.expect({"MISSION_REQUEST", "MISSION_REQUEST_INT", "MISSION_ACK"}, 10)
        if m.get_type() == "MISSION_ACK":
            if m.type != M.MAV_MISSION_ACCEPTED:
                raise FlightError(f"mission refused: {m.type}")
            break
        command, params, lat, lon, alt = items[m.seq]
        g.conn.mav.mission_item_int_send(g.target, 1, m.seq, M.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT, command, 0, 1,
                                         *params, int(lat * 1e7), int(lon * 1e7), alt, M.MAV_MISSION_TYPE_MISSION)
    g.watch.difference_update({"MISSION_REQUEST", "MISSION_REQUEST_INT", "MISSION_ACK"})


# --- ArduPilot -----------------------------------------------------------------------------------
AP_STABILIZE, AP_GUIDED, AP_LAND = 0, 4, 9


def ardupilot_flight(args) -> dict:
    """GUIDED: arm, take off to 5 m, yaw to east, fly to 10 m north, LAND, disarm.
    With --stabilize: arm in STABILIZE and fly up and down on RC sticks sent to UDP 5501."""
    f = Flight(args, "ardupilot")
    result: dict = {"events": f.events}
    rc = None
    try:
        f.thread.start()
        defaults = default_ardupilot_defaults(ARDUCOPTER, f.vehicle.frame)
        f.proc = start_ardupilot(ARDUCOPTER, 0, f.tmp, defaults, speedup=100 if args.speed == 0 else args.speed)
        url = "tcp:127.0.0.1:5760"
        if args.mavproxy:
            time.sleep(0.5)
            f.mavproxy = start_mavproxy("tcp:127.0.0.1:5760", "udpout:127.0.0.1:14551", f.tmp)
            url = "udpin:127.0.0.1:14551"
        g = f.gcs = _connect(url, f)
        f.wait("heartbeat", lambda: g.heartbeat() is not None, 30)
        if args.stabilize:
            import socket

            rc = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
            result.update(_stabilize(f, g, rc))
        else:
            result.update(_guided(f, g))
        result["texts"] = g.texts[-30:]
        result["ok"] = True
    except Exception as error:  # noqa: BLE001 - reported to the test with the logs
        result.update(ok=False, error=f"{type(error).__name__}: {error}", trace=traceback.format_exc(),
                      logs=f.log_tail(), texts=f.gcs.texts[-30:] if f.gcs else [])
    finally:
        if rc is not None:
            rc.close()
    result["stats"] = f.close()
    result["track_tail"] = f.track[-5:]
    return result


def _connect(url: str, f: Flight) -> Gcs:
    deadline = time.monotonic() + 20
    while True:
        try:
            return Gcs(url)
        except OSError:
            if time.monotonic() > deadline:
                raise
            time.sleep(0.3)


def asking(ok, ask, every: float = 1.0):
    """A condition for a wait: ok(), asking again with ask() at most every `every` s until it holds."""
    next_try = 0.0

    def condition() -> bool:
        nonlocal next_try
        if not ok() and time.monotonic() > next_try:
            ask()
            next_try = time.monotonic() + every
        return ok()

    return condition


def _arm(f: Flight, g: Gcs, sim_timeout: float) -> None:
    f.wait("armed", asking(g.armed, lambda: g.command(mavutil.mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 1)), sim_timeout)


def _takeoff_guided(f: Flight, g: Gcs, altitude: float) -> None:
    # A mode asked for before start-up settles is replaced (shared/sitl/README.md): ask until it holds,
    # and arm only once the EKF uses GPS (GUIDED refuses to arm before).
    next_try = 0.0

    def guided() -> bool:
        nonlocal next_try
        hb = g.heartbeat()
        if hb.custom_mode != AP_GUIDED and time.monotonic() > next_try:
            g.set_mode(AP_GUIDED)
            next_try = time.monotonic() + 1.0
        return hb.custom_mode == AP_GUIDED and f.t > 5.0

    f.wait("GUIDED", guided, 60)
    _arm(f, g, 90)
    g.command(mavutil.mavlink.MAV_CMD_NAV_TAKEOFF, 0, 0, 0, 0, 0, 0, altitude)
    f.wait(f"at {altitude:g} m", lambda: f.north_east_up()[2] > altitude - 0.3, 30)


def _guided(f: Flight, g: Gcs) -> dict:
    out: dict = {}
    _takeoff_guided(f, g, 5.0)
    out["armed_at"] = next(t for t, what in f.events if what == "armed")
    out["hold_error"] = f.hold(3.0, lambda: abs(f.north_east_up()[2] - 5.0))
    g.command(mavutil.mavlink.MAV_CMD_CONDITION_YAW, 90.0, 45.0, 1, 0)  # heading east, 45 deg/s
    f.wait("facing east", lambda: abs((f.yaw_ned() - 90.0 + 180.0) % 360.0 - 180.0) < 5.0, 20)
    out["yaw_after_turn"] = f.yaw_ned()
    M = mavutil.mavlink
    g.conn.mav.set_position_target_local_ned_send(0, g.target, 1, M.MAV_FRAME_LOCAL_NED, 0b110111111000,
                                                  10.0, 0.0, -5.0, 0, 0, 0, 0, 0, 0, 0, 0)
    f.wait("10 m north", lambda: abs(f.north_east_up()[0] - 10.0) < 0.5 and abs(f.north_east_up()[2] - 5.0) < 0.5, 40)
    g.set_mode(AP_LAND)
    f.wait("landed", f.on_ground, 40)
    out["landing_point"] = f.north_east_up()
    out["auto_disarm"] = _disarm_after_landing(f, g)
    out["max_up"] = max(p[3] for p in f.track)
    return out


def _disarm_after_landing(f: Flight, g: Gcs) -> bool:
    """Wait for the autopilot's land detector to disarm; after 15 s of simulated time, disarm by
    command (in gusty wind ArduCopter's detector can keep waiting). The command is the forced
    disarm (param2 21196, the MAVLink spec's magic number), as a pilot would send it: a detector
    that still thinks the vehicle flies refuses a plain one. True if it disarmed by itself."""
    try:
        f.wait("disarmed", lambda: not g.armed(), 15)
        return True
    except FlightError:
        g.command(mavutil.mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 0, 21196)
        f.wait("disarmed by command", lambda: not g.armed(), 10)
        return False


def _stabilize(f: Flight, g: Gcs, rc) -> dict:
    """RC over UDP 5501 (8 channels of PWM, little-endian uint16): throttle up, hover, down."""
    import struct

    out: dict = {}
    sticks = {"throttle": 1000}
    stop = threading.Event()

    def send_rc() -> None:
        while not stop.is_set():
            chans = [1500, 1500, sticks["throttle"], 1500, 1800, 1000, 1000, 1000]  # ch5 1800: FLTMODE6 STABILIZE
            rc.sendto(struct.pack("<8H", *chans), ("127.0.0.1", 5501))
            time.sleep(0.02)

    sender = threading.Thread(target=send_rc, daemon=True)
    sender.start()
    try:
        f.wait("STABILIZE", lambda: g.heartbeat().custom_mode == AP_STABILIZE and f.t > 5.0, 60)
        _arm(f, g, 90)
        out["armed_at"] = f.t
        sticks["throttle"] = 1700
        f.wait("climbing on the stick", lambda: f.north_east_up()[2] > 3.0, 20)
        sticks["throttle"] = 1500  # mid stick: STABILIZE has no altitude hold, so roughly hover / sink slowly
        out["tilt_during_climb_deg"] = f.hold(2.0, lambda: math.degrees(math.acos(
            max(-1.0, min(1.0, math.cos(f.truth()["phi"]) * math.cos(f.truth()["theta"]))))))
        out["max_up"] = max(p[3] for p in f.track)
        sticks["throttle"] = 1250
        f.wait("down again", f.on_ground, 40)
        sticks["throttle"] = 1000
        g.command(mavutil.mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 0)
        f.wait("disarmed", lambda: not g.armed(), 20)
        out["landing_point"] = f.north_east_up()
    finally:
        stop.set()
        sender.join(timeout=2)
    return out


def private_tmp_script(keep: list[Path]) -> str:
    """Shell commands, for a new mount namespace, that put a tmpfs of its own on /tmp (PX4's
    /tmp/px4_lock-N and /tmp/px4-sock-N go there, apart from other flights') while every path of
    `keep` under /tmp (a checkout, a virtual environment) stays where it was: bind-mounted back
    from the old /tmp, held open as fd 9 across the mount."""
    binds = []
    for path in sorted({Path(p).resolve() for p in keep}):
        if path.is_relative_to("/tmp") and path != Path("/tmp"):
            rel = shlex.quote(path.relative_to("/tmp").as_posix())
            binds.append(f"mkdir -p /tmp/{rel} && mount --no-canonicalize --bind /proc/self/fd/9/{rel} /tmp/{rel}")
    return " && ".join(["exec 9</tmp", "mount -t tmpfs tmpfs /tmp", *binds, "exec 9<&-"])


def visible_paths() -> list[Path]:
    """What a flight reads after /tmp is replaced: this checkout, the Python environment, the SITL binaries."""
    return [Path(__file__).resolve().parents[2], Path(sys.prefix), Path(sys.base_prefix), SHARED,
            *(Path(p) for p in os.environ.get("PYTHONPATH", "").split(os.pathsep) if p)]


def isolate(args) -> None:
    """Inside `unshare -n -m`: loopback up, and a /tmp of our own (see private_tmp_script), with
    the FMU copied into it."""
    fmu = Path(args.fmu).read_bytes()
    subprocess.run(["ip", "link", "set", "lo", "up"], check=True)
    subprocess.run(["bash", "-c", private_tmp_script(visible_paths())], check=True)
    args.fmu = "/tmp/quad.fmu"
    Path(args.fmu).write_bytes(fmu)


def hover(args) -> dict:
    """Take off and hover `--hover` s: simulated seconds per wall second and the plant's CPU share there."""
    f = Flight(args, args.autopilot)
    result: dict = {"events": f.events}
    try:
        f.thread.start()
        if args.autopilot == "px4":
            f.proc = start_px4(PX4_DIR, 0, f.tmp)
            g = f.gcs = Gcs("udpin:127.0.0.1:14550")
            f.wait("heartbeat", lambda: g.heartbeat() is not None, 30)
            _arm(f, g, 60)
            g.command(mavutil.mavlink.MAV_CMD_NAV_TAKEOFF, math.nan, 0, 0, math.nan, math.nan, math.nan, math.nan)
            f.wait("airborne", lambda: f.north_east_up()[2] > 2.3, 30)
        else:
            defaults = default_ardupilot_defaults(ARDUCOPTER, f.vehicle.frame)
            f.proc = start_ardupilot(ARDUCOPTER, 0, f.tmp, defaults, speedup=100 if args.speed == 0 else args.speed)
            g = f.gcs = _connect("tcp:127.0.0.1:5760", f)
            f.wait("heartbeat", lambda: g.heartbeat() is not None, 30)
            _takeoff_guided(f, g, 5.0)
        t0, wall0, cpu0 = f.t, time.monotonic(), f.plant.cpu_time()
        busy0 = f.vehicle.busy
        result["hover_error"] = f.hold(args.hover, lambda: abs(f.north_east_up()[2] - (2.5 if args.autopilot == "px4"
                                                                                      else 5.0)))
        wall = time.monotonic() - wall0
        result.update(sim=f.t - t0, wall=wall, real_time_factor=(f.t - t0) / wall,
                      plant_cpu_share=(f.plant.cpu_time() - cpu0) / wall,
                      plant_busy_share=(f.vehicle.busy - busy0) / wall, ok=True)
    except Exception as error:  # noqa: BLE001 - reported with the logs
        result.update(ok=False, error=f"{type(error).__name__}: {error}", trace=traceback.format_exc(),
                      logs=f.log_tail())
    result["stats"] = f.close()
    return result


def _cpu_seconds(pid: int) -> float:
    """User + system CPU time of a process (Linux /proc), whatever its threads."""
    fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")


def _until(what: str, condition, wall_timeout: float, procs) -> None:
    deadline = time.monotonic() + wall_timeout
    while not condition():
        if time.monotonic() > deadline:
            raise FlightError(f"{what}: not within {wall_timeout} s")
        for proc in procs:
            if proc.poll() is not None:
                raise FlightError(f"{what}: {proc.args[0]} exited with {proc.returncode}")
        time.sleep(0.02)


def hover_process(args) -> dict:
    """As `hover`, but with the plant as users run it: `mavbridge --autopilot ...` in its own process.
    Simulated time is the autopilot's (time_boot_ms of its telemetry); the plant's CPU is its process's."""
    tmp = Path(tempfile.mkdtemp(prefix="hover_"))
    result: dict = {}
    procs: list[subprocess.Popen] = []
    g = None
    try:
        plant = subprocess.Popen([sys.executable, "-m", "mavbridge", "--autopilot", args.autopilot, "--fmu", args.fmu,
                                  "--speed", str(args.speed), "-q", *getattr(args, "plant_arg", [])],
                                 stdout=open(tmp / "plant.log", "w"), stderr=subprocess.STDOUT)  # noqa: SIM115
        procs.append(plant)
        height = 2.5 if args.autopilot == "px4" else 5.0
        if args.autopilot == "px4":
            procs.append(start_px4(PX4_DIR, 0, tmp))
            g = Gcs("udpin:127.0.0.1:14550")
        else:
            defaults = default_ardupilot_defaults(ARDUCOPTER, 1)
            procs.append(start_ardupilot(ARDUCOPTER, 0, tmp, defaults, speedup=100 if args.speed == 0 else args.speed))
            time.sleep(0.5)
            g = Gcs("tcp:127.0.0.1:5760")
        _until("heartbeat", lambda: g.heartbeat() is not None, 60, procs)
        if args.autopilot == "ardupilot":  # its telemetry streams start when a ground station asks for them
            g.conn.mav.request_data_stream_send(g.target, 1, mavutil.mavlink.MAV_DATA_STREAM_ALL, 10, 1)
        next_try = 0.0

        def asked(ok, ask) -> bool:
            nonlocal next_try
            if not ok() and time.monotonic() > next_try:
                ask()
                next_try = time.monotonic() + 1.0
            return ok()

        if args.autopilot == "ardupilot":  # a mode asked for before start-up settles (~5 s) is replaced
            _until("settled", lambda: "GLOBAL_POSITION_INT" in g.latest
                   and g.latest["GLOBAL_POSITION_INT"].time_boot_ms > 6000, 120, procs)
            _until("GUIDED", lambda: asked(lambda: g.heartbeat().custom_mode == AP_GUIDED,
                                           lambda: g.set_mode(AP_GUIDED)), 120, procs)
        _until("armed", lambda: asked(g.armed, lambda: g.command(mavutil.mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 1)),
               180, procs)
        if args.autopilot == "px4":  # param 7 is an altitude above sea level there: NaN takes 2.5 m above home
            g.command(mavutil.mavlink.MAV_CMD_NAV_TAKEOFF, *([math.nan] * 7))
        else:
            g.command(mavutil.mavlink.MAV_CMD_NAV_TAKEOFF, 0, 0, 0, 0, 0, 0, height)

        def altitude() -> float:
            m = g.latest.get("GLOBAL_POSITION_INT")
            return m.relative_alt / 1000.0 if m else 0.0

        _until("airborne", lambda: altitude() > height - 0.3, 120, procs)

        def clock() -> float:
            return g.latest["GLOBAL_POSITION_INT"].time_boot_ms / 1000.0

        time.sleep(1.0)  # past the climb
        before_measuring = getattr(args, "before_measuring", None)
        if before_measuring is not None:  # e.g. until a browser watching the flight has its page open
            before_measuring()
        t0, wall0, cpu0 = clock(), time.monotonic(), _cpu_seconds(plant.pid)
        errors = [0.0]

        def hovered() -> bool:
            errors.append(abs(altitude() - height))
            return clock() - t0 >= args.hover

        _until("hovered", hovered, 600, procs)
        worst = max(errors)
        wall = time.monotonic() - wall0
        result.update(sim=clock() - t0, wall=wall, window=(wall0, wall0 + wall), real_time_factor=(clock() - t0) / wall,
                      plant_cpu_share=(_cpu_seconds(plant.pid) - cpu0) / wall, hover_error=worst, ok=True)
    except Exception as error:  # noqa: BLE001 - reported with the logs
        logs = "\n".join(p.read_text(errors="replace")[-2000:] for p in sorted(tmp.rglob("*.log")))
        result.update(ok=False, error=f"{type(error).__name__}: {error}", trace=traceback.format_exc(), logs=logs,
                      texts=g.texts[-20:] if g else [], acks=g.acks[-10:] if g else [],
                      mode=g.heartbeat().custom_mode if g and g.heartbeat() else None)
    finally:
        if g is not None:
            g.close()
        for proc in procs:
            stop_process(proc)
        shutil.rmtree(tmp, ignore_errors=True)
    return result


SCENARIOS = {"px4-mission": px4_mission, "ardupilot": ardupilot_flight, "hover": hover, "hover-process": hover_process}


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser()
    p.add_argument("scenario", choices=sorted(SCENARIOS))
    p.add_argument("--fmu", required=True)
    p.add_argument("--vehicle")
    p.add_argument("--frame", type=int)
    p.add_argument("--speed", type=float, default=0.0)
    p.add_argument("--noise", action=argparse.BooleanOptionalAction, help="default: the autopilot's")
    p.add_argument("--mavproxy", action="store_true")
    p.add_argument("--stall", action="store_true")
    p.add_argument("--stabilize", action="store_true")
    p.add_argument("--logs", action="store_true", help="keep the autopilot's log in the result")
    p.add_argument("--param", action="append", default=[], metavar="NAME=VALUE", help="an FMU start value")
    p.add_argument("--wind", type=parse_wind, help="N,E,D m/s (mavbridge --wind)")
    p.add_argument("--turbulence", type=parse_turbulence, help="SIGMA[,SIGMA_Z] m/s (mavbridge --turbulence)")
    p.add_argument("--autopilot", choices=("px4", "ardupilot"), default="px4", help="hover: which autopilot")
    p.add_argument("--hover", type=float, default=60.0, help="hover: seconds of simulation time")
    p.add_argument("--plant-arg", action="append", default=[], help="hover-process: one more mavbridge option")
    args = p.parse_args(argv)
    if os.environ.get("QUADFMU_NETNS") == "1":
        isolate(args)
    result = SCENARIOS[args.scenario](args)
    print("RESULT " + json.dumps(result, default=str), flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
