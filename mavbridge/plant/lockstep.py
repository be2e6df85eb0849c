"""Plant mode: quad.fmu as the simulator of a PX4 or ArduPilot SITL, stepped in lockstep.

Simulation time is the only clock. One loop serves every vehicle: it waits on their sockets,
and each vehicle steps when its autopilot allows (PX4: the answer to the last sensor message has
come; ArduPilot: a new servo frame has come). `speed` paces simulation time to the wall clock
(1 = real time, 0 = as fast as the autopilot allows). An autopilot that stops answering is waited
for (logged every few seconds, counted, never stepped past); one that disconnects or restarts
starts a new flight from home when it comes back.
"""

from __future__ import annotations

import logging
import math
import os
import select
import shutil
import threading
import time
from dataclasses import dataclass, field
from pathlib import Path

from quadfmu.core.sensors import earth_field
from quadfmu.vehicles import preset

from ..clock import Pacer
from ..hosting import FmuHost, StepFailed
from ..tap import Tap
from .ardupilot import MIN_RATE, ArduPilotLink, motor_commands, state_json
from .profiles import ARDUPILOT_HOME, PROFILES, PX4, Profile
from .px4 import ARMED_FLAG, GPS_RATE, MAG_BARO_RATE, Px4Link, hil_gps, hil_sensor, hil_state_quaternion

log = logging.getLogger("mavbridge")

# Read after each step besides what the autopilot's protocol needs (Profile.outputs): the true
# position and attitude, which the plant's users (flight checks, logs) watch.
TRUTH_OUTPUTS = ("x", "y", "z", "phi", "theta", "psi")
STALL_REPORT = 2.0  # s of wall time between "still waiting" messages
BOOT_PACE = 1.0  # PX4's boot (before its first answer) runs at real time whatever the speed
# A step may be taken this much wall time before its deadline: sleeping and waking for each
# 0.8 ms frame costs more CPU than the frame itself, and absolute deadlines keep the average
# rate exact anyway (a ground station sees at most this much jitter).
PACE_SLACK = 0.010  # s
# At --speed 0 the loop polls its sockets this long before it blocks. Blocking costs more than
# the wait: on the 2-core VM here a sleep and wake-up takes about 40 us of kernel time, and the
# step after it runs on cold caches (a quad.fmu step: 95-110 us polled, 140-170 us after a
# wake-up). The autopilot's answer mostly comes within it: PX4 3.9x -> 4.1-6.6x, ArduCopter
# 1.6-1.8x -> 2.4-3.2x real time with quad.fmu on an idle machine (benchmarks/autopilots.py).
# Paced runs (--speed > 0) never poll: there the plant's share of a core matters more.
POLL_BEFORE_BLOCKING = 0.002  # s


@dataclass
class PlantOptions:
    autopilot: str = "px4"
    fmu: Path | None = None
    vehicle: str | None = None  # preset name; None: the autopilot's default
    frame: int | None = None  # 1 plus, 2 X; None: the preset's
    instances: int = 1
    first_instance: int = 0
    speed: float = 1.0
    rate: float | None = None  # Hz; None: the profile's (PX4 250, ArduPilot from its frame_rate)
    home: tuple | None = None  # (lat, lon, alt); None: the autopilot's default home
    sensor_noise: bool | None = None  # None: the autopilot's default (PX4 noisy, ArduPilot ideal)
    seed: int = 0
    duration: float | None = None  # s of simulation time per vehicle, then stop
    port: int | None = None  # the first instance's port; None: the autopilot's (4560 + N, 9002 + 10 N)
    parameters: dict = field(default_factory=dict)  # further FMU start values


def earth_field_at(home: tuple) -> dict:
    """FMU start values of the earth field at home, from the World Magnetic Model (this year)."""
    year = time.gmtime().tm_year + time.gmtime().tm_yday / 366.0
    north, east, down = earth_field(home[0], home[1], home[2], year)
    return {"mag_north": north, "mag_east": east, "mag_down": down}


class PlantVehicle:
    """One quad.fmu instance in mode 3 and its autopilot link."""

    def __init__(self, profile: Profile, instance: int, fmu_path: Path, options: PlantOptions,
                 unzip_dir: str | None) -> None:
        self.profile = profile
        self.instance = instance
        self.options = options
        self.vehicle = options.vehicle or profile.default_vehicle
        values = preset(self.vehicle)
        self.frame = options.frame or int(values.get("frame", profile.default_frame))
        home = options.home or (ARDUPILOT_HOME if profile is not PX4 else (47.397742, 8.545594, 488.0))
        self.rate = options.rate or profile.rate
        self.step_size = 1.0 / self.rate
        values.update(profile.fmu_values(self.frame))
        values.update({"home_lat": home[0], "home_lon": home[1], "home_alt": home[2], **earth_field_at(home),
                       "sensor_noise": profile.sensor_noise if options.sensor_noise is None else options.sensor_noise,
                       "seed": options.seed + instance,
                       "formulation": 2,  # quaternion: no attitude an autopilot can fly into is singular
                       "h": self.step_size})  # one integration step per physics step, as Gazebo runs PX4's iris
        values.update(options.parameters)
        self.motor_map = profile.motor_map[self.frame]
        self.host = FmuHost(fmu_path, self.step_size, instance_name=f"plant{instance}", start_values=values,
                            unzip_dir=unzip_dir)
        self._motor_refs = [self.host.vars[f"motor{i}"].valueReference for i in range(1, 5)]
        self._names = list(dict.fromkeys(profile.outputs + TRUTH_OUTPUTS))
        self._refs = [self.host.vars[n].valueReference for n in self._names]
        self.outputs = self.read_outputs()
        self.motors = [0.0, 0.0, 0.0, 0.0]  # the autopilot's latest command, FMU rotor order
        self._applied = [0.0, 0.0, 0.0, 0.0]  # what the FMU's motor inputs hold
        self.armed = False
        self.steps = 0
        self.stalls = 0  # times the autopilot kept the plant waiting for over STALL_REPORT
        self.restarts = 0
        self.step_failures = 0
        self.busy = 0.0  # wall seconds spent stepping and encoding
        self._wait_since: float | None = None
        self.finished = False
        self.pacer = Pacer(self.step_size, options.speed)
        self.taps: list[tuple[Tap, list[int]]] = []

    def add_tap(self, tap: Tap) -> None:
        """Copies of this vehicle's state for `tap`, taken in the loop's thread after a step."""
        self.taps.append((tap, [self.host.vars[n].valueReference for n in tap.names]))

    def _feed_taps(self) -> None:
        now, t = time.monotonic(), self.time
        for tap, refs in self.taps:
            if tap.due(t, now):
                values = dict(zip(tap.names, self.host.get_reals(refs)))
                values["armed"] = self.armed
                values["motors"] = tuple(self.motors)
                tap.take(t, now, values)

    def due(self, now: float) -> float | None:
        """None if the next step may be taken now, else the wall time it is due (pacing)."""
        p = self.pacer
        if p.speed == 0:
            return None
        deadline = p.deadline()
        # Woken at the deadline itself, the loop then runs up to PACE_SLACK ahead: steps come in
        # bursts of PACE_SLACK / step and the loop sleeps once a burst, not once a step.
        return None if now >= deadline - PACE_SLACK else deadline

    @property
    def time(self) -> float:
        return self.host.time

    def read_outputs(self) -> dict:
        """The FMU outputs the protocols and the flight checks use (one getReal, not all ~80 outputs)."""
        return dict(zip(self._names, self.host.get_reals(self._refs)))

    def port(self) -> int:
        if self.options.port is None:
            return self.profile.port(self.instance)
        return self.options.port + self.profile.port_step * (self.instance - self.options.first_instance)

    def describe(self) -> str:
        names = {1: "plus", 2: "X"}
        return (f"instance {self.instance}: {self.profile.name} plant for vehicle '{self.vehicle}' "
                f"({names[self.frame]} frame), {self.rate:g} Hz physics")

    def step(self, motors: list[float]) -> None:
        """Apply motor commands (FMU rotor order) and advance one physics step."""
        t0 = time.perf_counter()
        self.motors = motors
        if motors != self._applied:  # the FMU keeps its inputs: set them only when they change
            self.host.set_reals(self._motor_refs, motors)
            self._applied = motors
        try:
            self.host.step()
        except StepFailed as error:
            self.step_failures += 1
            log.error("instance %d: FMU step at t = %.3f s failed: %s", self.instance, self.time, error)
            raise
        self.outputs = self.read_outputs()
        self.steps += 1
        if self.taps:
            self._feed_taps()
        if self.options.duration is not None and self.time >= self.options.duration - 1e-9:
            self.finished = True
        self.busy += time.perf_counter() - t0

    def new_flight(self, why: str) -> None:
        log.warning("instance %d: %s: new flight from home at t = 0", self.instance, why)
        self.restarts += 1
        self.host.restart()
        self.outputs = self.read_outputs()
        self.motors = [0.0, 0.0, 0.0, 0.0]
        self._applied = [0.0, 0.0, 0.0, 0.0]
        for tap, _ in self.taps:
            tap.restart()

    def waiting(self, now: float) -> None:
        """Called while the autopilot owes an answer: reports a stall now and then."""
        if self._wait_since is None:
            self._wait_since = now
        elif now - self._wait_since > STALL_REPORT:
            self.stalls += 1
            log.warning("instance %d: waiting for %s at t = %.3f s (lockstep; nothing is stepped meanwhile)",
                        self.instance, self.profile.name, self.time)
            self._wait_since = now

    def answered(self) -> None:
        self._wait_since = None

    def close(self) -> None:
        self.host.close()


class Px4Plant(PlantVehicle):
    """PX4: sensors every step, GPS at 10 Hz, mag and baro at 50 Hz, ground truth when asked."""

    def __init__(self, *args, **kw) -> None:
        super().__init__(*args, **kw)
        self.link = Px4Link(self.port())
        self.lockstep = False  # PX4 has answered once: from now on, wait for its answers
        self.owed: int | None = None  # time_usec of the sensor message PX4 still has to answer
        self.pacer = Pacer(self.step_size, BOOT_PACE)
        self.answers = 0
        self._gt_next = 0.0
        noise = self.host.param_values
        self._eph, self._epv = max(noise["gps_noise_h"], 0.3), max(noise["gps_noise_v"], 0.5)

    def filenos(self) -> list[int]:
        return self.link.filenos()

    def service(self, ready: set, now: float) -> float:
        """Do what can be done now; returns the wall time by which it wants to be called again."""
        link = self.link
        if link.conn is None:
            if link.server.fileno() in ready and link.accept():
                log.info("instance %d: PX4 connected on TCP port %d", self.instance, link.port)
                if self.steps:
                    self.new_flight("PX4 connected again")
                self.steps, self.lockstep, self.owed = 0, False, None
                self.pacer = Pacer(self.step_size, BOOT_PACE)
                self._send_sensors()
            return now + 0.5
        for m in link.receive() if link.conn.fileno() in ready else []:
            if m.get_type() == "HIL_ACTUATOR_CONTROLS":
                self._actuators(m)
        if link.conn is None:
            return now + 0.5
        if self.owed is not None and self.lockstep:
            self.waiting(now)
            return now + 0.5
        if self.finished:
            return now + 0.5
        wait = self.due(now)
        if wait is not None:
            return wait
        self.step(self.motors)
        self.pacer.stepped(now)
        self._send_sensors()
        return now if not self.lockstep else now + 0.5

    def _actuators(self, m) -> None:
        if m.time_usec == self.owed:
            self.owed = None
        elif self.lockstep:
            return  # an answer to an earlier message: PX4 answers each exactly once, in order
        # else: PX4's first answers, to sensor messages sent while it booted: lockstep from now on
        self.armed = bool(m.mode & ARMED_FLAG)
        motors = [0.0, 0.0, 0.0, 0.0]
        for output, rotor in enumerate(self.motor_map):
            v = m.controls[output]
            motors[rotor - 1] = min(1.0, max(0.0, v)) if math.isfinite(v) else 0.0
        self.motors = motors
        if not self.lockstep:  # booted: from now on at the chosen speed
            self.lockstep = True
            self.pacer = Pacer(self.step_size, self.options.speed)
        self.answers += 1
        self.answered()

    def _send_sensors(self) -> None:
        out, t = self.outputs, self.time
        usec = int(round(t * 1e6))
        n = self.steps
        every = max(1, int(round(self.rate / MAG_BARO_RATE)))
        messages = [hil_sensor(out, usec, n % every == 0)]
        if n % max(1, int(round(self.rate / GPS_RATE))) == 0:
            messages.append(hil_gps(out, usec, self._eph, self._epv))
        interval = self.link.ground_truth_interval
        if interval is not None and t >= self._gt_next - 1e-9:
            messages.append(hil_state_quaternion(out, usec))
            self._gt_next = t + interval
        if self.link.send(*messages):
            self.owed = usec

    def counters(self) -> dict:
        return {"answers": self.answers, "connections": self.link.connections, "disconnects": self.link.disconnects,
                "garbage": self.link.garbage}

    def close(self) -> None:
        self.link.close()
        super().close()


class ArduPilotPlant(PlantVehicle):
    """ArduPilot: one JSON frame per servo frame; re-sends answered again, restarts followed."""

    def __init__(self, *args, **kw) -> None:
        super().__init__(*args, **kw)
        self.link = ArduPilotLink(self.port())
        self.last_count: int | None = None
        self.last_reply = b""
        self.pending = None  # (packet, addr) waiting for the pacing deadline
        self.resends = 0
        self.missed = 0
        self._rate_warned = False

    def filenos(self) -> list[int]:
        return self.link.filenos()

    def service(self, ready: set, now: float) -> float:
        while self.pending is None and self.link.sock.fileno() in ready:
            received = self.link.receive(1)  # one at a time: the rest waits until this frame is answered
            if not received:
                break
            self._frame(*received[0], now)
        if self.pending is not None:
            wait = self.due(now)
            if wait is not None:
                return wait
            packet, addr = self.pending
            self.pending = None
            self._answer(packet, addr, now)
        return now + 0.5

    def _frame(self, packet, addr, now: float) -> None:
        if self.last_count is not None and packet.frame_count < self.last_count:
            self.new_flight("ArduPilot restarted (frame_count went back)")
            self.last_count = None
        if self.last_count is not None and packet.frame_count == self.last_count:
            self.resends += 1  # ArduPilot did not take the reply (or is waiting): the same answer again
            self.link.send(self.last_reply, addr)
            return
        if self.last_count is not None and packet.frame_count > self.last_count + 1:
            self.missed += packet.frame_count - self.last_count - 1
        if packet.frame_rate < MIN_RATE and not self._rate_warned:
            self._rate_warned = True
            log.warning("instance %d: ArduPilot asks for %d Hz physics; below %g Hz it refuses to arm",
                        self.instance, packet.frame_rate, MIN_RATE)
        self.pending = (packet, addr)
        if self.last_count is None:
            self.pacer.restart()  # a new flight: pacing starts from this frame

    def _answer(self, packet, addr, now: float) -> None:
        self.last_count = packet.frame_count
        self.armed = any(p > 1000 for p in packet.pwm[:4])
        if not self.finished:
            self.step(motor_commands(packet.pwm, self.motor_map))
        # no_time_sync: ArduPilot must not pace itself as well; the plant's --speed is the one clock.
        self.last_reply = state_json(self.outputs, self.time, no_time_sync=True)
        self.link.send(self.last_reply, addr)
        self.pacer.stepped(now)
        self.answered()

    def counters(self) -> dict:
        return {"resends": self.resends, "missed": self.missed, "garbage": self.link.garbage}

    def close(self) -> None:
        self.link.close()
        super().close()


def wait_readable(fds: list[int], timeout: float, poll: float = 0.0) -> list[int]:
    """The descriptors readable within `timeout` s (select). For the first `poll` s it polls,
    yielding the CPU between polls (to an autopilot that shares this core), before it blocks."""
    if poll > 0.0 and timeout > 0.0:
        start = time.monotonic()
        end = start + min(poll, timeout)
        while True:
            ready, _, _ = select.select(fds, [], [], 0.0)
            if ready:
                return ready
            now = time.monotonic()
            if now >= end:
                break
            os.sched_yield()
        timeout = max(0.0, timeout - (now - start))
    ready, _, _ = select.select(fds, [], [], timeout)
    return ready


class Plant:
    """All vehicles of one autopilot kind, served by one loop."""

    def __init__(self, options: PlantOptions) -> None:
        from fmpy import extract

        from ..hosting import default_fmu_path

        if options.autopilot not in PROFILES:
            raise ValueError(f"autopilot {options.autopilot!r}: expected one of {', '.join(PROFILES)}")
        self.options = options
        self.profile = PROFILES[options.autopilot]
        self.fmu_path = Path(options.fmu) if options.fmu else default_fmu_path()
        self._unzip = extract(str(self.fmu_path))
        kind = Px4Plant if self.profile is PX4 else ArduPilotPlant
        self.vehicles: list[PlantVehicle] = []
        self._stop = threading.Event()
        self._paused = threading.Event()
        self.running = threading.Event()
        self.wall_start = self.wall_end = None
        self.cpu_start = self.cpu_end = None
        self._cpu_clock = None
        try:
            for j in range(options.instances):
                self.vehicles.append(kind(self.profile, options.first_instance + j, self.fmu_path, options,
                                          self._unzip))
        except BaseException:
            self.close()
            raise

    def stop(self) -> None:
        self._stop.set()

    def pause(self) -> None:
        """Hold the plant: nothing is stepped or sent, so a lockstepped autopilot's clock stops too."""
        self._paused.set()

    def resume(self) -> None:
        self._paused.clear()

    def describe(self) -> list[str]:
        return [f"quad.fmu: {self.fmu_path}; speed {self.options.speed:g}"] + [v.describe() for v in self.vehicles]

    def cpu_time(self) -> float:
        """CPU seconds the plant's loop has used so far (its own thread only, whoever asks)."""
        if self._cpu_clock is None:
            return 0.0
        return time.clock_gettime(self._cpu_clock)

    def run(self) -> None:
        self._cpu_clock = time.pthread_getcpuclockid(threading.get_ident())
        self.wall_start, self.cpu_start = time.monotonic(), self.cpu_time()
        self.running.set()
        poll = POLL_BEFORE_BLOCKING if self.options.speed == 0 else 0.0
        try:
            while not self._stop.is_set():
                if all(v.finished for v in self.vehicles):
                    break
                if self._paused.is_set():
                    time.sleep(0.01)
                    continue
                now = time.monotonic()
                fds = {fd: v for v in self.vehicles for fd in v.filenos()}
                wake = min(v.service(set(), now) for v in self.vehicles)
                timeout = max(0.0, min(wake - time.monotonic(), 0.2))
                try:
                    ready = wait_readable(list(fds), timeout, poll)
                except (InterruptedError, ValueError, OSError):
                    ready = []
                if ready:
                    now = time.monotonic()
                    ready_set = set(ready)
                    for v in self.vehicles:
                        if ready_set.intersection(v.filenos()):
                            v.service(ready_set, now)
        finally:
            self.wall_end, self.cpu_end = time.monotonic(), self.cpu_time()

    def stats(self) -> dict:
        end = self.wall_end or time.monotonic()
        wall = end - (self.wall_start or end)
        cpu = (self.cpu_end if self.cpu_end is not None else self.cpu_time()) - (self.cpu_start or 0.0)
        sim = min((v.time for v in self.vehicles), default=0.0)
        return {
            "autopilot": self.profile.name, "sim_time": sim, "wall_time": wall,
            "real_time_factor": sim / wall if wall > 0 else math.nan,
            "cpu_share": cpu / wall if wall > 0 else math.nan,
            "vehicles": [{"instance": v.instance, "vehicle": v.vehicle, "frame": v.frame, "sim_time": v.time,
                          "steps": v.steps, "stalls": v.stalls, "restarts": v.restarts,
                          "step_failures": v.step_failures, "busy_share": v.busy / wall if wall > 0 else math.nan,
                          **v.counters()} for v in self.vehicles],
        }

    def close(self) -> None:
        for v in self.vehicles:
            v.close()
        self.vehicles = []
        shutil.rmtree(self._unzip, ignore_errors=True)
