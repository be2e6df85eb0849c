"""Plant mode: quad.fmu as the simulator of a PX4 or ArduPilot SITL, stepped in lockstep.

Simulation time is the only clock. One loop serves every vehicle: it waits on their sockets,
and each vehicle steps when its autopilot allows (PX4: the answer to the last sensor message has
come; ArduPilot: a new servo frame has come). `speed` paces simulation time to the wall clock
(1 = real time, 0 = as fast as the autopilot allows). An autopilot that stops answering is waited
for (logged every few seconds, counted, never stepped past); one that disconnects or restarts
starts a new flight from home when it comes back. Each autopilot's handshake is its own module
(px4, ardupilot); a vehicle's FMU, pacing and taps are vehicle.PlantVehicle.
"""

from __future__ import annotations

import math
import os
import select
import shutil
import threading
import time
from pathlib import Path

from .ardupilot import ArduPilotPlant
from .profiles import PROFILES, PX4
from .px4 import Px4Plant
from .vehicle import MAX_BLOCK, PHASES, POLL_BEFORE_BLOCKING, PlantOptions, PlantVehicle

__all__ = ["POLL_BEFORE_BLOCKING", "Plant", "PlantOptions", "PlantVehicle", "Waiter", "wait_readable"]


class Waiter:
    """Waits for any of a set of descriptors to become readable (poll(2), registered once)."""

    def __init__(self, fds=()) -> None:
        self._poll = select.poll()
        self.fds: frozenset[int] = frozenset()
        self.watch(fds)

    def watch(self, fds) -> None:
        fds = frozenset(fds)
        for fd in self.fds - fds:
            self._poll.unregister(fd)
        for fd in fds - self.fds:
            self._poll.register(fd, select.POLLIN)
        self.fds = fds

    def wait(self, timeout: float, poll: float = 0.0) -> list[int]:
        """The descriptors readable within `timeout` s. For the first `poll` s it polls, yielding
        the CPU between polls (to an autopilot that shares this core), before it blocks."""
        if poll > 0.0 and timeout > 0.0:
            start = time.monotonic()
            end = start + min(poll, timeout)
            while True:
                ready = self._poll.poll(0)
                if ready:
                    return [fd for fd, _ in ready]
                now = time.monotonic()
                if now >= end:
                    break
                os.sched_yield()
            timeout = max(0.0, timeout - (now - start))
        return [fd for fd, _ in self._poll.poll(math.ceil(timeout * 1000.0))]


def wait_readable(fds: list[int], timeout: float, poll: float = 0.0) -> list[int]:
    """The descriptors of `fds` readable within `timeout` s (see Waiter.wait)."""
    return Waiter(fds).wait(timeout, poll)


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
        self.wait_seconds = 0.0  # wall time the loop spent waiting for its sockets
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
        from ..hosting import fmu_label

        return [f"{fmu_label(self.fmu_path, self._unzip)}; speed {self.options.speed:g}",
                *(v.describe() for v in self.vehicles)]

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
        vehicles = self.vehicles
        wakes = [0.0] * len(vehicles)  # when each vehicle wants to be served again, readable or not
        waiter = Waiter()
        nothing: frozenset[int] = frozenset()
        clock = time.perf_counter
        try:
            while not self._stop.is_set():
                if all(v.finished for v in vehicles):
                    break
                if self._paused.is_set():
                    time.sleep(0.01)
                    continue
                now = time.monotonic()
                for i, v in enumerate(vehicles):
                    if wakes[i] <= now:
                        wakes[i] = v.service(nothing, now)
                fds = vehicles[0].fds if len(vehicles) == 1 else frozenset().union(*(v.fds for v in vehicles))
                if fds is not waiter.fds:
                    waiter.watch(fds)
                    waiter.fds = fds
                timeout = max(0.0, min(min(wakes) - time.monotonic(), MAX_BLOCK))
                began = clock()
                try:
                    ready = waiter.wait(timeout, poll)
                except (InterruptedError, ValueError, OSError):
                    ready = []
                self.wait_seconds += clock() - began
                if ready:
                    now = time.monotonic()
                    for i, v in enumerate(vehicles):
                        if not v.fds.isdisjoint(ready):
                            wakes[i] = v.service(ready, now)
        finally:
            self.wall_end, self.cpu_end = time.monotonic(), self.cpu_time()

    def stats(self) -> dict:
        end = self.wall_end or time.monotonic()
        wall = end - (self.wall_start or end)
        cpu = (self.cpu_end if self.cpu_end is not None else self.cpu_time()) - (self.cpu_start or 0.0)
        sim = min((v.time for v in self.vehicles), default=0.0)
        frames = sum(v.frames for v in self.vehicles)
        busy = sum(v.busy for v in self.vehicles)
        waited = self.wait_seconds + sum(v.waited for v in self.vehicles)  # the compiled loops wait inside
        return {
            "autopilot": self.profile.name, "sim_time": sim, "wall_time": wall,
            "real_time_factor": sim / wall if wall > 0 else math.nan,
            "cpu_share": cpu / wall if wall > 0 else math.nan,
            # Microseconds of wall time per step, all vehicles together: in the frames' phases,
            # waiting for the autopilots, and the rest of the loop (scheduling, taps, the GIL).
            "frame_us": {
                **{k: sum(v.times.seconds[i] for v in self.vehicles) * 1e6 / frames if frames else math.nan
                   for i, k in enumerate(PHASES)},
                "wait": 1e6 * waited / frames if frames else math.nan,
                "loop": 1e6 * max(0.0, wall - busy - waited) / frames if frames else math.nan,
            },
            "vehicles": [{"instance": v.instance, "vehicle": v.vehicle, "frame": int(v.frame), "sim_time": v.time,
                          "steps": v.steps, "frames": v.frames, "stalls": v.stalls, "restarts": v.restarts,
                          "step_failures": v.step_failures, "busy_share": v.busy / wall if wall > 0 else math.nan,
                          "frame_us": v.frame_costs(), **v.counters()} for v in self.vehicles],
        }

    def close(self) -> None:
        for v in self.vehicles:
            v.close()
        self.vehicles = []
        shutil.rmtree(self._unzip, ignore_errors=True)
