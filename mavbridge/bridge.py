"""The bridge: vehicles (FMU host + autopilot + links + codec), one paced loop, a tlog, signals.

Each vehicle steps quad.fmu at `step` against a monotonic clock; between steps the loop waits on
the links' sockets until the next deadline and hands what arrives (a bounded amount per wake)
to the vehicle's autopilot. Instance i (0-based) has system id sysid + i and its own ports:
every --out port + i; the default links follow PX4 SITL (ground stations 14550, sent from local
port 18570 + i; offboard APIs 14540 + i, sent from 14580 + i).
"""

from __future__ import annotations

import hashlib
import logging
import math
import resource
import select
import shutil
import signal
import threading
import time
from dataclasses import dataclass, field
from pathlib import Path

from fmpy import extract

from quadfmu.core.codes import Formulation

from .autopilot.core import Autopilot, AutopilotConfig
from .autopilot.station import RECEIVE_BUDGET, Station
from .clock import Pacer
from .geo import PX4_SITL_HOME, Home
from .hosting import FmuHost, StepFailed, default_fmu_path, fmu_label
from .tap import Tap
from .wire.codec import RxCounters
from .wire.dialect import mavlink as M
from .wire.link import Endpoint, Link, parse_endpoint
from .wire.tlog import Tlog

log = logging.getLogger("mavbridge")

# (connection, local port of instance 0, shift the remote port per instance)
DEFAULT_LINKS = (("udpout:127.0.0.1:14550", 18570, False), ("udpout:127.0.0.1:14540", 14580, True))
MAX_STEP_FAILURES = 3  # consecutive failed FMU steps before the vehicle is held where it failed
STATS_INTERVAL = 0.5  # s wall, link statistics and load refresh


@dataclass
class BridgeOptions:
    fmu: Path | None = None
    outs: list[str] | None = None  # None: DEFAULT_LINKS
    sysid: int = 1
    instances: int = 1
    first_instance: int = 0  # port offset of the first instance (several processes, one each)
    speed: float = 1.0
    step: float = 0.004
    home: Home = PX4_SITL_HOME
    tlog: Path | None = None
    signing_key: bytes | None = None
    duration: float | None = None  # s of simulation time, then stop
    initial_yaw: float = 0.0  # rad, NED (0 = facing north)
    rates: dict | None = None  # telemetry rates in Hz (None: telemetry.DEFAULT_RATES)
    parameters: dict = field(default_factory=dict)  # FMU start values
    # The quaternion formulation flies any attitude; the paper's Euler-Lagrange fails at 90 deg
    # of pitch (a flip, a tumble after a collision). `parameters` may override it.
    formulation: Formulation = Formulation.QUATERNION

    def links_for(self, instance: int) -> list[tuple[Endpoint, int | None]]:
        """The endpoints (and preferred local ports) of instance `instance` (0-based, absolute)."""
        if self.outs is None:
            out = []
            for text, local, shift in DEFAULT_LINKS:
                ep = parse_endpoint(text)
                out.append((ep.shifted(instance) if shift else ep, local + instance))
            return out
        return [(parse_endpoint(text).shifted(instance), None) for text in self.outs]


def vehicle_uid(sysid: int, instance: int, size: int = 8) -> bytes:
    return hashlib.blake2b(f"quadfmu-mavbridge/{instance}/{sysid}".encode(), digest_size=size).digest()


class BridgeVehicle:
    """One simulated quadrotor on its own links: an FMU host and a MAVLink station."""

    def __init__(self, instance: int, sysid: int, fmu_path, options: BridgeOptions, unzip_dir: str | None,
                 tlog: Tlog | None) -> None:
        self.instance = instance
        self.sysid = sysid
        self.host = FmuHost(fmu_path, options.step, instance_name=f"quad_sys{sysid}", initial_yaw=options.initial_yaw,
                            start_values={"formulation": options.formulation, **options.parameters},
                            unzip_dir=unzip_dir)
        self.held = False  # the FMU failed for good: the vehicle stays where it failed until a reboot
        try:
            config = AutopilotConfig(sysid=sysid, home=options.home, rates=options.rates,
                                     uid=int.from_bytes(vehicle_uid(sysid, instance), "little"),
                                     uid2=vehicle_uid(sysid, instance, 18))
            self.state = self.host.outputs()
            self.autopilot = Autopilot(config, self.host.parameters(), self.state)
            self.station = Station(self.autopilot, options.links_for(instance), options.signing_key,
                                   link_id=instance % 256, tlog=tlog)
        except BaseException:
            self.host.close()
            raise
        self.links = self.station.links
        self.taps: list[Tap] = []

    def add_tap(self, tap: Tap) -> None:
        """Copies of this vehicle's state for `tap` (plus armed, mode and the position target), taken
        in the loop's thread after a step; names must be FMU outputs."""
        self.taps.append(tap)

    def _feed_taps(self) -> None:
        now, t, ap = time.monotonic(), self.host.time, self.autopilot
        for tap in self.taps:
            if tap.due(t, now):
                target = ap.guidance.target
                values = {n: self.state[n] for n in tap.names}
                values.update(armed=ap.armed, mode=ap.mode.name,
                              target=None if target is None else (target.x, target.y, target.z))
                tap.take(t, now, values)

    def receive(self, link: Link, now_link: float, budget: int = RECEIVE_BUDGET) -> None:
        self.station.receive(link, self.host.time, now_link, budget)

    def rx_counters(self) -> RxCounters:
        return self.station.rx_counters()

    def flush(self) -> None:
        self.station.flush()

    # --- stepping ---------------------------------------------------------------------------
    def tick(self, now_link: float) -> None:
        ap = self.autopilot
        command = ap.update(self.state, self.host.time, now_link)
        if command.parameters:
            ap.parameters_applied(self.host.apply_parameters(command.parameters))
        self.host.apply_inputs(command.inputs)
        if self.held:
            self.host.hold()
        else:
            try:
                self.host.step()
            except StepFailed as error:
                log.error("vehicle %d: FMU step at t = %.3f s failed: %s", self.sysid, self.host.time, error)
                ap.fmu_fault(str(error))
                if self.host.failures >= MAX_STEP_FAILURES:
                    log.error("vehicle %d: held where it failed (x, y, z = %.2f, %.2f, %.2f m); a reboot "
                              "(MAV_CMD_PREFLIGHT_REBOOT_SHUTDOWN) starts it again at home", self.sysid,
                              self.state["x"], self.state["y"], self.state["z"])
                    self.held = True
            else:
                self.state = self.host.outputs()
                if self.taps:
                    self._feed_taps()
        if ap.reboot_requested:
            self.host.reset()
            self.held = False
            self.state = self.host.outputs()
            ap.fmu_reset()
            for tap in self.taps:
                tap.restart()
        self.flush()

    def close(self) -> None:
        self.station.close()
        self.links = []
        self.host.close()


class Bridge:
    def __init__(self, options: BridgeOptions) -> None:
        self.options = options
        self.fmu_path = Path(options.fmu) if options.fmu else default_fmu_path()
        self._unzip = extract(str(self.fmu_path))
        self.tlog: Tlog | None = None
        self.vehicles: list[BridgeVehicle] = []
        self._stop = threading.Event()
        self.running = threading.Event()
        try:
            self.tlog = Tlog(options.tlog) if options.tlog else None
            for j in range(options.instances):
                instance = options.first_instance + j
                self.vehicles.append(BridgeVehicle(instance, options.sysid + j, self.fmu_path, options, self._unzip,
                                             self.tlog))
        except BaseException:
            self.close()
            raise
        self.pacer = Pacer(options.step, options.speed)
        self.wall_start = self.wall_end = None
        self.cpu_start = self.cpu_end = None
        self.busy = 0.0
        self._closed = False

    # --- control ------------------------------------------------------------------------------
    def stop(self) -> None:
        self._stop.set()

    @property
    def sim_time(self) -> float:
        return self.vehicles[0].host.time if self.vehicles else 0.0

    def describe(self) -> list[str]:
        lines = [f"{fmu_label(self.fmu_path, self._unzip)}; step {self.options.step:g} s, "
                 f"speed {self.options.speed:g}"]
        for v in self.vehicles:
            links = ", ".join(f"{lk.name} (local {lk.local[0]}:{lk.local[1]})" if hasattr(lk, "local") else lk.name
                              for lk in v.links)
            lines.append(f"vehicle sysid {v.sysid}: {links}")
        return lines

    def run(self, install_signals: bool = True) -> None:
        """Run until stop(), SIGINT/SIGTERM or the duration; then shut down cleanly."""
        previous = {}
        if install_signals and threading.current_thread() is threading.main_thread():
            for sig in (signal.SIGINT, signal.SIGTERM):
                previous[sig] = signal.signal(sig, lambda *_: self.stop())
        try:
            self._loop()
        finally:
            try:
                self.close()  # before the old handlers return, so a second Ctrl-C cannot cut the tlog short
            finally:
                for sig, handler in previous.items():
                    # None: the old handler was not installed from Python; signal.signal refuses None
                    signal.signal(sig, signal.SIG_DFL if handler is None else handler)

    # --- the loop -----------------------------------------------------------------------------
    def _fds(self):
        fds, polled = {}, []
        for v in self.vehicles:
            for link in v.links:
                numbers = link.filenos()
                if not numbers:
                    polled.append((v, link))
                for fd in numbers:
                    fds[fd] = (v, link)
        return fds, polled

    def _poll(self, timeout: float) -> None:
        fds, polled = self._fds()
        if polled:
            timeout = min(timeout, 0.001)
        try:
            ready, _, _ = select.select(list(fds), [], [], max(timeout, 0.0))
        except (InterruptedError, ValueError, OSError):
            ready = []
        if not ready and not polled:
            return
        t0 = time.monotonic()
        seen = set()
        for fd in ready:
            v, link = fds[fd]
            if id(link) not in seen:
                seen.add(id(link))
                v.receive(link, t0)
        for v, link in polled:
            v.receive(link, t0)
        self.busy += time.monotonic() - t0

    def _loop(self) -> None:
        pacer = self.pacer
        duration = self.options.duration
        self.wall_start = time.monotonic()
        self.cpu_start = time.process_time()
        pacer.restart()
        self.running.set()
        next_stats = 0.0
        window_busy, window_start = 0.0, self.wall_start
        while not self._stop.is_set():
            now = time.monotonic()
            if not pacer.due(now):
                self._poll(pacer.deadline() - now)
                continue
            for v in self.vehicles:
                v.tick(now)
            pacer.stepped(now)
            if pacer.speed == 0:
                self._poll(0.0)
            end = time.monotonic()
            self.busy += end - now
            if duration is not None and self.sim_time >= duration - 1e-9:
                while not self._stop.is_set() and not pacer.due(time.monotonic()):  # the last step's interval
                    self._poll(pacer.deadline() - time.monotonic())
                break
            if end >= next_stats:
                next_stats = end + STATS_INTERVAL
                load = (self.busy - window_busy) / max(end - window_start, 1e-9)
                window_busy, window_start = self.busy, end
                for v in self.vehicles:
                    stats = v.rx_counters().as_dict()
                    v.autopilot.link_stats = stats
                    v.autopilot.load = min(load, 1.0)
                if self.tlog is not None:
                    self.tlog.tick()
        self.wall_end = time.monotonic()
        self.cpu_end = time.process_time()
        for v in self.vehicles:
            v.autopilot.notify(M.MAV_SEVERITY_NOTICE, "mavbridge shutting down")
            v.flush()

    # --- results ------------------------------------------------------------------------------
    def stats(self) -> dict:
        wall_end = self.wall_end or time.monotonic()
        cpu_end = self.cpu_end or time.process_time()
        wall = wall_end - (self.wall_start or wall_end)
        p50, p99, pmax = self.pacer.lateness_percentiles(50, 99, 100)
        usage = resource.getrusage(resource.RUSAGE_SELF)
        return {
            "sim_time": self.sim_time,
            "wall_time": wall,
            "steps": self.pacer.n,
            "real_time_factor": self.sim_time / wall if wall > 0 else math.nan,
            "lateness_p50_ms": p50 * 1e3,
            "lateness_p99_ms": p99 * 1e3,
            "lateness_max_ms": pmax * 1e3,
            "resyncs": self.pacer.resyncs,
            "cpu_time": cpu_end - (self.cpu_start or cpu_end),
            "cpu_share": (cpu_end - (self.cpu_start or cpu_end)) / wall if wall > 0 else math.nan,
            "busy_share": self.busy / wall if wall > 0 else math.nan,
            "max_rss_kb": usage.ru_maxrss,
            "vehicles": [{"sysid": v.sysid, "rx": v.rx_counters().as_dict(), **v.autopilot.counters,
                          "commands_acted": v.autopilot.commands.acted} for v in self.vehicles],
        }

    def close(self) -> None:
        if getattr(self, "_closed", False):
            return
        self._closed = True
        for v in self.vehicles:
            v.close()
        if self.tlog is not None:
            self.tlog.close()
        shutil.rmtree(self._unzip, ignore_errors=True)
