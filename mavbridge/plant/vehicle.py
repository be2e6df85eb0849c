"""One plant vehicle: a quad.fmu instance in motor mode, its pacing, its taps and its frame costs.

The autopilot-specific halves (px4.Px4Plant, ardupilot.ArduPilotPlant) add the link and the
handshake; the loop that serves them all is lockstep.Plant.
"""

from __future__ import annotations

import logging
import math
import time
from dataclasses import dataclass, field
from pathlib import Path

from quadfmu.core.codes import Formulation, Frame
from quadfmu.core.sensors import earth_field
from quadfmu.vehicles import preset

from ..clock import Pacer
from ..hosting import FmuHost, StepFailed
from ..tap import Tap
from .fmuframe import FrameFmu
from .profiles import ARDUPILOT_HOME, PX4_HOME, Profile

log = logging.getLogger("mavbridge")

# Read after each step besides what the autopilot's protocol needs (Profile.outputs): the true
# position and attitude, which the plant's users (flight checks, logs) watch.
TRUTH_OUTPUTS = ("x", "y", "z", "phi", "theta", "psi")
MOTOR_INPUTS = ("motor1", "motor2", "motor3", "motor4")
STALL_REPORT = 2.0  # s of wall time between "still waiting" messages
# A step may be taken this much wall time before its deadline: sleeping and waking for each
# 0.8 ms frame costs more CPU than the frame itself, and absolute deadlines keep the average
# rate exact anyway (a ground station sees at most this much jitter).
PACE_SLACK = 0.010  # s
# At --speed 0 the loop polls its sockets this long before it blocks. Blocking costs more than
# the wait: on a 2-core VM a sleep and wake-up takes tens of microseconds of kernel time, and
# the step after it runs on cold caches, while the autopilot's answer mostly comes within it.
# Paced runs (--speed > 0) never poll: there the plant's share of a core matters more.
POLL_BEFORE_BLOCKING = 0.002  # s
MAX_BLOCK = 0.2  # s the loop blocks at most (a stop, a pause is seen within it)

# Where a frame's time goes (FrameTimes): the plant's side of one lockstep exchange.
PHASES = ("receive", "decode", "fmu_set", "fmu_step", "fmu_get", "convert", "encode", "send")
RECEIVE, DECODE, FMU_SET, FMU_STEP, FMU_GET, CONVERT, ENCODE, SEND = range(len(PHASES))


@dataclass
class PlantOptions:
    autopilot: str = "px4"
    fmu: Path | None = None
    vehicle: str | None = None  # preset name; None: the autopilot's default
    frame: int | None = None  # Frame.PLUS or Frame.X; None: the preset's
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
    frame_loop: str = "auto"  # ArduPilot: "compiled" (frameloop.py), "python", or "auto" (compiled if it builds)


class FrameTimes:
    """Wall seconds spent in each of PHASES, summed over frames: lap(phase) charges the time since
    the last lap (or start) to `phase`. Two clock reads a phase; nothing is allocated."""

    __slots__ = ("seconds", "_mark")

    def __init__(self) -> None:
        self.seconds = [0.0] * len(PHASES)
        self._mark = time.perf_counter()

    def start(self) -> None:
        self._mark = time.perf_counter()

    def lap(self, phase: int) -> None:
        now = time.perf_counter()
        self.seconds[phase] += now - self._mark
        self._mark = now

    @property
    def total(self) -> float:
        return sum(self.seconds)

    def per_frame(self, frames: int) -> dict[str, float]:
        """Microseconds per frame in each phase."""
        return {name: 1e6 * s / frames if frames else math.nan for name, s in zip(PHASES, self.seconds)}


def earth_field_at(home: tuple) -> dict:
    """FMU start values of the earth field at home, from the World Magnetic Model (this year)."""
    year = time.gmtime().tm_year + time.gmtime().tm_yday / 366.0
    north, east, down = earth_field(home[0], home[1], home[2], year)
    return {"mag_north": north, "mag_east": east, "mag_down": down}


class PlantVehicle:
    """One quad.fmu instance in motor mode and its autopilot link (set up by the subclass)."""

    def __init__(self, profile: Profile, instance: int, fmu_path: Path, options: PlantOptions,
                 unzip_dir: str | None) -> None:
        self.profile = profile
        self.instance = instance
        self.options = options
        self.vehicle = options.vehicle or profile.default_vehicle
        values = preset(self.vehicle)
        self.frame = Frame(options.frame or int(values.get("frame", profile.default_frame)))
        home = options.home or (ARDUPILOT_HOME if profile.name == "ardupilot" else PX4_HOME)
        self.rate = options.rate or profile.rate
        self.step_size = 1.0 / self.rate
        values.update(profile.fmu_values(self.frame))
        values.update({"home_lat": home[0], "home_lon": home[1], "home_alt": home[2], **earth_field_at(home),
                       "sensor_noise": profile.sensor_noise if options.sensor_noise is None else options.sensor_noise,
                       "seed": options.seed + instance,
                       # no attitude an autopilot can fly into is singular
                       "formulation": int(Formulation.QUATERNION),
                       "h": self.step_size})  # one integration step per physics step, as Gazebo runs PX4's iris
        values.update(options.parameters)
        self.motor_map = profile.motor_map[self.frame]
        self.host = FmuHost(fmu_path, self.step_size, instance_name=f"plant{instance}", start_values=values,
                            unzip_dir=unzip_dir)
        # The protocol's outputs come first (the encoders index them by position), then the truth.
        self.names = tuple(dict.fromkeys(profile.outputs + TRUTH_OUTPUTS))
        self.fmu = FrameFmu(self.host, list(MOTOR_INPUTS), list(self.names))
        self.values = self.fmu.read()  # the outputs after the last step, in `names` order
        self.motors = [0.0, 0.0, 0.0, 0.0]  # the autopilot's latest command, FMU rotor order
        self._applied = [0.0, 0.0, 0.0, 0.0]  # what the FMU's motor inputs hold
        self.armed = False
        self.steps = 0  # in this flight
        self.frames = 0  # in all flights
        self.stalls = 0  # times the autopilot kept the plant waiting for over STALL_REPORT
        self.restarts = 0
        self.step_failures = 0
        self.times = FrameTimes()
        self.waited = 0.0  # wall s spent waiting for the autopilot inside a compiled loop (not in `busy`)
        self._wait_since: float | None = None
        self.finished = False
        # The flight ends with the step that reaches this simulation time (a little early: step
        # times are sums of floats).
        self.end_time = math.inf if options.duration is None else options.duration - 1e-9
        self.pacer = Pacer(self.step_size, options.speed)
        self.taps: list[tuple[Tap, list[int]]] = []

    @property
    def outputs(self) -> dict:
        """The outputs after the last step by name (the protocol's and the truth)."""
        return dict(zip(self.names, self.values))

    def read_outputs(self) -> dict:
        self.values = self.fmu.read()
        return self.outputs

    @property
    def busy(self) -> float:
        """Wall seconds this vehicle's frames took (everything but waiting for the autopilot)."""
        return self.times.total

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

    def port(self) -> int:
        if self.options.port is None:
            return self.profile.port(self.instance)
        return self.options.port + self.profile.port_step * (self.instance - self.options.first_instance)

    def describe(self) -> str:
        return (f"instance {self.instance}: {self.profile.name} plant for vehicle '{self.vehicle}' "
                f"({'X' if self.frame == Frame.X else 'plus'} frame), {self.rate:g} Hz physics")

    def step(self, motors: list[float]) -> None:
        """Apply motor commands (FMU rotor order) and advance one physics step."""
        times = self.times
        self.motors = motors
        if motors != self._applied:  # the FMU keeps its inputs: set them only when they change
            self.fmu.set_inputs(motors)
            self._applied = motors
        times.lap(FMU_SET)
        try:
            self.fmu.step()
        except StepFailed as error:
            self.step_failed(error)
            raise
        times.lap(FMU_STEP)
        self.values = self.fmu.read()
        self.stepped(1)
        times.lap(FMU_GET)

    def stepped(self, steps: int) -> None:
        """After `steps` steps (here or in a compiled loop): count them, feed the taps, end the flight."""
        self.steps += steps
        self.frames += steps
        if self.taps:
            self._feed_taps()
        if self.time >= self.end_time:
            self.finished = True

    def step_failed(self, error: StepFailed) -> None:
        self.step_failures += 1
        log.error("instance %d: FMU step at t = %.3f s failed: %s", self.instance, self.time, error)

    def new_flight(self, why: str) -> None:
        log.warning("instance %d: %s: new flight from home at t = 0", self.instance, why)
        self.restarts += 1
        self.host.restart()
        self.values = self.fmu.read()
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

    def frame_costs(self) -> dict[str, float]:
        """Microseconds per step in each phase of a frame."""
        return self.times.per_frame(self.frames)

    def close(self) -> None:
        self.host.close()
