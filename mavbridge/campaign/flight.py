"""One run: an autopilot process, the plant in a thread, and the ground-station client, on one
instance number; then the metrics from the FMU's true state.

It runs as a process of its own (`python -m mavbridge.campaign.flight RUN.json WORKDIR`, started
by the runner), so a run that hangs or crashes is killed as a whole (its process group) and the
worker goes on. This process dies with its runner (PR_SET_PDEATHSIG), and its process group with
it (guard_group). It writes WORKDIR/result.json and WORKDIR/trajectory.npz.
"""

from __future__ import annotations

import ctypes
import fcntl
import hashlib
import json
import math
import os
import shutil
import signal
import subprocess
import sys
import threading
import time
import traceback
from pathlib import Path

import numpy as np

from ..plant.launch import (
    PX4_AIRFRAME,
    ardupilot_command,
    default_ardupilot_defaults,
    prepare_px4,
    px4_command,
    read_param_file,
)
from ..plant.lockstep import Plant, PlantOptions
from ..tap import Tap
from . import metrics
from .gcs import PX4_RATES, Gcs, GcsError
from .plan import Mission

TRAJECTORY = ("x", "y", "z", "vx", "vy", "vz", "phi", "theta", "psi",
              "omega1_out", "omega2_out", "omega3_out", "omega4_out")
ESTIMATE = ("time", "north", "east", "down", "vn", "ve", "vd")
SAMPLE = 0.05  # s of simulation time between truth samples
PX4_MISSION_MODE = 4 << 16 | 4 << 24  # AUTO.MISSION (main mode << 16 | sub mode << 24)
AP_AUTO, AP_GUIDED = 3, 4
AP_SETTLE = 8.0  # s of simulation time: ArduPilot's start-up sets its mode twice before this
LANDED_WAIT = 20.0  # s of simulation time at rest on the ground, still armed, before it counts as "never disarmed"
PARAMS = Path(__file__).resolve().parents[1] / "plant" / "params"
PR_SET_PDEATHSIG = 1


class RunFailed(RuntimeError):
    pass


def signal_on_parent_death(signum: int) -> None:
    """The kernel sends this process `signum` when its parent dies, however it dies."""
    ctypes.CDLL(None, use_errno=True).prctl(PR_SET_PDEATHSIG, signum)


def die_with_parent() -> None:
    """In a child before exec: SIGKILL when the parent dies, however it dies."""
    signal_on_parent_death(signal.SIGKILL)


def guard_group() -> None:
    """Fork a watchdog that SIGKILLs this process group once this process has died, however it died.

    PR_SET_PDEATHSIG reaches only a direct child, and is not inherited: when a killed worker takes
    this process with it, PX4 dies too, but the start-up shell PX4 forks (etc/init.d-posix/rcS) can
    outlive it. The group (this process leads it: the runner starts it in a session of its own)
    holds all of them."""
    if os.getpgid(0) != os.getpid():
        return  # not a group of its own (run by hand in a shell's job): nothing to guard
    parent = os.getpid()
    signal.pthread_sigmask(signal.SIG_BLOCK, {signal.SIGUSR1})
    if os.fork():
        signal.pthread_sigmask(signal.SIG_UNBLOCK, {signal.SIGUSR1})
        return
    try:
        signal_on_parent_death(signal.SIGUSR1)
        if os.getppid() == parent:  # else the parent died before prctl: act now
            signal.sigwait({signal.SIGUSR1})
        os.killpg(0, signal.SIGKILL)
    finally:
        os._exit(0)


def px4_folder(source: Path, cache: Path) -> Path:
    """A prepared copy of a PX4 SITL folder, made once per machine and source (runs share it;
    each has its own working directory)."""
    stamp = (source / "bin" / "px4").stat()
    key = hashlib.sha1(f"{source.resolve()}:{stamp.st_size}:{stamp.st_mtime_ns}".encode()).hexdigest()[:12]
    target = cache / f"px4-sitl-{key}"
    cache.mkdir(parents=True, exist_ok=True)
    with open(cache / f"px4-sitl-{key}.lock", "w") as lock:
        fcntl.flock(lock, fcntl.LOCK_EX)
        if not (target / "px4" / "bin" / "px4").exists():
            partial = cache / f".px4-sitl-{key}.{os.getpid()}"
            shutil.rmtree(partial, ignore_errors=True)
            partial.mkdir()
            prepare_px4(source, partial)
            shutil.rmtree(target, ignore_errors=True)  # an earlier copy cut short
            partial.replace(target)
    return target / "px4" / "bin" / "px4"


class Flight:
    def __init__(self, spec: dict, instance: int, fmu: Path, workdir: Path) -> None:
        self.spec = spec
        self.instance = instance
        self.workdir = workdir
        self.mission = Mission.from_dict(spec["mission"])
        self.autopilot = spec["autopilot"]
        self.samples: list[tuple] = []
        self.plant = Plant(PlantOptions(autopilot=self.autopilot, fmu=fmu, vehicle=spec["vehicle"], frame=spec["frame"],
                                        first_instance=instance, speed=spec["speed"], home=tuple(self.mission.home),
                                        seed=spec["seed"], parameters=dict(spec["fmu_values"])))
        self.vehicle = self.plant.vehicles[0]
        self.vehicle.add_tap(Tap(self._sample, names=TRAJECTORY, sim_interval=SAMPLE))
        self.thread = threading.Thread(target=self.plant.run, daemon=True, name="plant")
        self.proc: subprocess.Popen | None = None
        self.gcs: Gcs | None = None
        self.events: list[tuple[float, str]] = []
        self.result: dict = {"instance": instance, "fmu": fmu.name, "events": self.events}

    def _sample(self, t: float, values: dict) -> None:
        self.samples.append((t, *(values[n] for n in TRAJECTORY), values["armed"]))

    @property
    def t(self) -> float:
        return self.vehicle.time

    def note(self, what: str) -> None:
        self.events.append((round(self.t, 3), what))

    def start_autopilot(self) -> None:
        spec, n = self.spec, self.instance
        log = open(self.workdir / "autopilot.log", "w")  # noqa: SIM115 - the child owns it
        try:
            if self.autopilot == "px4":
                from quadfmu.fmu.cache import cache_dir

                px4 = px4_folder(Path(spec["binary"]), cache_dir())
                params = read_param_file(PARAMS / "px4_paper.params") if self.vehicle.vehicle == "paper" else {}
                params.update(spec["autopilot_params"])
                env = dict(os.environ, PX4_SYS_AUTOSTART=str(PX4_AIRFRAME),
                           **{f"PX4_PARAM_{k}": str(v) for k, v in params.items()})
                command, cwd = px4_command(px4, n, self.workdir), self.workdir
            else:
                binary = Path(spec["binary"])
                if not os.access(binary, os.X_OK):
                    raise RunFailed(f"ArduCopter binary {str(binary)!r} is not executable")
                defaults = default_ardupilot_defaults(binary, self.vehicle.frame)
                if spec["autopilot_params"]:
                    extra = self.workdir / "campaign.parm"
                    extra.write_text("".join(f"{k} {v}\n" for k, v in spec["autopilot_params"].items()))
                    defaults.append(extra)
                command = ardupilot_command(binary, n, defaults, 100.0, tuple(self.mission.home))
                cwd, env = self.workdir, None
            self.proc = subprocess.Popen(command, cwd=str(cwd), env=env, stdout=log, stderr=subprocess.STDOUT,
                                         stdin=subprocess.DEVNULL, preexec_fn=die_with_parent)
        finally:
            log.close()
        (self.workdir / "autopilot.pid").write_text(f"{self.proc.pid}\n")
        self.note(f"{self.autopilot} started (pid {self.proc.pid}, instance {n})")

    def wait(self, what: str, condition, sim_timeout: float, wall_timeout: float = 300.0) -> None:
        start, wall = self.t, time.monotonic()
        while not condition():
            if self.t - start > sim_timeout or time.monotonic() - wall > wall_timeout:
                g = self.gcs
                mode = f"{g.mode():#x}" if g and g.mode() is not None else "none"
                raise RunFailed(f"{what}: not within {sim_timeout:g} s of simulated time (t = {self.t:.1f} s, "
                                f"mode {mode}, armed {g.armed() if g else False})")
            if self.proc is not None and self.proc.poll() is not None:
                raise RunFailed(f"{what}: the autopilot exited with {self.proc.returncode}")
            if not self.thread.is_alive():
                raise RunFailed(f"{what}: the plant stopped")
            time.sleep(0.01)
        self.note(what)

    def connect(self) -> Gcs:
        n = self.instance
        url = f"udpout:127.0.0.1:{18570 + n}" if self.autopilot == "px4" else f"tcp:127.0.0.1:{5760 + 10 * n}"
        deadline = time.monotonic() + 30
        while True:
            try:
                return Gcs(url, lambda: self.vehicle.time, target=n + 1 if self.autopilot == "px4" else 1)
            except OSError:
                if time.monotonic() > deadline or (self.proc and self.proc.poll() is not None):
                    raise
                time.sleep(0.3)

    def fly(self) -> None:
        self.thread.start()
        self.start_autopilot()
        g = self.gcs = self.connect()
        self.wait("heartbeat", lambda: g.heartbeat() is not None, 60)
        if self.autopilot == "ardupilot":  # its streams start when a ground station asks: the position only
            g.conn.mav.request_data_stream_send(g.target, 1, 6, 10, 1)  # MAV_DATA_STREAM_POSITION at 10 Hz
        else:
            g.set_rates(PX4_RATES)
        self.result["autopilot_version"] = g.version()
        if self.autopilot == "ardupilot":  # its mission storage refuses uploads early in start-up (NO_SPACE)
            self.wait("start-up settled", lambda: self.t > AP_SETTLE, 60)
        g.upload(self.mission, home_first=self.autopilot == "ardupilot")
        self.note("mission uploaded")
        self.result["armed_at"] = start_mission(self.autopilot, g, lambda: self.t, lambda: self.vehicle.outputs["z"],
                                                self.wait)
        self.result["mission_start"] = self.t
        self._watch(g)

    def _watch(self, g: Gcs) -> None:
        timeout = self.spec["sim_timeout"]
        start = self.t
        rest_since = None
        airborne = False
        while True:
            o = self.vehicle.outputs
            airborne = airborne or o["z"] > 0.5
            on_ground = o["z"] == 0.0 and o["vz"] == 0.0
            if airborne and not g.armed():
                self.note("disarmed")
                end = self.t
                self.wait("at rest", lambda end=end: self.t > end + 0.5, 5)
                self.result["mission_end"] = end
                return
            if airborne and on_ground:
                rest_since = self.t if rest_since is None else rest_since
                if self.t - rest_since > LANDED_WAIT:
                    self.note("landed but still armed")
                    self.result["mission_end"] = self.t
                    return
            else:
                rest_since = None
            if self.t - start > timeout:
                raise RunFailed(f"mission not over within sim_timeout {timeout:g} s of simulated time "
                                f"(t = {self.t:.1f} s, up {o['z']:.1f} m, mode {g.mode():#x})")
            if self.proc.poll() is not None:
                raise RunFailed(f"in flight: the autopilot exited with {self.proc.returncode}")
            if not self.thread.is_alive():
                raise RunFailed("in flight: the plant stopped")
            time.sleep(0.02)

    def close(self) -> None:
        if self.gcs is not None:
            self.gcs.close()
        if self.proc is not None and self.proc.poll() is None:
            self.proc.kill()  # the run is over and judged on the plant's side: nothing of the autopilot's to keep
            self.proc.wait(timeout=10)
        self.plant.stop()
        self.thread.join(timeout=10)
        self.result["plant"] = self.plant.stats()
        self.plant.close()

    def arrays(self) -> tuple[np.ndarray, np.ndarray]:
        truth = np.array(self.samples, dtype=float).reshape(-1, len(TRAJECTORY) + 2)
        estimate = np.array(self.gcs.estimate if self.gcs else [], dtype=float).reshape(-1, len(ESTIMATE))
        return truth, estimate

    def judge_metrics(self, truth_rows: np.ndarray, estimate: np.ndarray) -> dict:
        truth = {"time": truth_rows[:, 0], **{n: truth_rows[:, i + 1] for i, n in enumerate(TRAJECTORY)}}
        g = self.gcs
        texts = g.texts if g else []
        failsafes = [text for _, _, text in texts if "failsafe" in text.lower()]
        start, end = self.result.get("mission_start"), self.result.get("mission_end")
        last = self.vehicle.outputs
        return {
            "landing_error": metrics.landing_error(truth, self.mission.landing_point()),
            "cross_track_error": metrics.cross_track_error(truth, self.mission.path()),
            "mission_time": (end - start) if start is not None and end is not None else math.nan,
            # to touchdown: on the ground, disarmed, an estimate may drift with nothing to correct it
            "estimator_error": metrics.estimator_error(truth, estimate, since=self.result.get("armed_at", 0.0),
                                                       until=_finite_or(metrics.touchdown(truth), math.inf)),
            "failsafe": bool(failsafes),
            "disarmed_on_ground": bool(g is not None and not g.armed() and last["z"] == 0.0 and last["vz"] == 0.0
                                       and self.result.get("mission_end") is not None),
        }


def retry_gate(clock, every_sim: float = 0.5, every_wall: float = 1.0):
    """A gate that opens once per `every_sim` s of simulated time (or `every_wall` s of wall time)."""
    state = {"sim": -math.inf, "wall": -math.inf}

    def due() -> bool:
        if clock() >= state["sim"] or time.monotonic() >= state["wall"]:
            state["sim"], state["wall"] = clock() + every_sim, time.monotonic() + every_wall
            return True
        return False
    return due


def start_mission(autopilot: str, g: Gcs, clock, height, wait) -> float:
    """Arm and start the uploaded mission; returns the simulated time it armed at. `clock()` is
    simulated time, `height()` the height above ground (m), `wait(what, condition, sim_timeout)`
    waits or raises.

    PX4: armed in Hold as soon as it agrees, then AUTO.MISSION; it disarms after 10 s on the ground
    without a takeoff, so arming is asked again until both hold. ArduPilot: modes asked for before
    its start-up settles are replaced; AUTO does not arm, GUIDED arms once the EKF uses GPS (~41 s);
    in AUTO on the ground MISSION_START begins the takeoff."""
    due = retry_gate(clock)
    armed_at = []

    def px4_started() -> bool:
        if g.armed() and g.mode() == PX4_MISSION_MODE:
            return True
        if due():
            if not g.armed():
                g.command(400, 1)  # MAV_CMD_COMPONENT_ARM_DISARM
            else:
                g.set_mode(4, 4)
        return False

    def ardupilot_started() -> bool:
        if g.armed() and g.mode() == AP_AUTO and height() > 0.2:
            return True
        if due():
            if not g.armed():
                if g.mode() != AP_GUIDED:
                    g.set_mode(AP_GUIDED)
                else:
                    g.command(400, 1)
            elif g.mode() != AP_AUTO:
                armed_at[:] = armed_at or [clock()]
                g.set_mode(AP_AUTO)
            else:
                g.command(300)  # MAV_CMD_MISSION_START
        return False

    if autopilot == "px4":
        wait("armed in mission mode", px4_started, 90)
    else:
        wait("armed in AUTO and climbing", ardupilot_started, 150)
    return armed_at[0] if armed_at else clock()


def _finite_or(value: float, default: float) -> float:
    return value if math.isfinite(value) else default


def log_tail(folder: Path, lines: int = 40) -> str:
    parts = []
    for path in sorted(folder.rglob("*.log")):
        text = path.read_text(errors="replace").splitlines()[-lines:]
        parts.append(f"--- {path.name}\n" + "\n".join(text))
    return "\n".join(parts)


def run(spec: dict, instance: int, fmu: Path, workdir: Path) -> dict:
    """Fly one run; writes result.json and trajectory.npz in workdir and returns the result."""
    wall0 = time.monotonic()
    flight = None
    result: dict = {}
    try:
        flight = Flight(spec, instance, fmu, workdir)
        result = flight.result
        flight.fly()
        result["ok"], result["error"] = True, None
    except (RunFailed, GcsError, OSError, ValueError) as error:
        result.update(ok=False, error=f"{type(error).__name__}: {error}")
    except Exception as error:  # noqa: BLE001 - any failure of one run is that run's result
        result.update(ok=False, error=f"{type(error).__name__}: {error}", trace=traceback.format_exc())
    finally:
        if flight is not None:
            flight.close()
    truth, estimate = flight.arrays() if flight is not None else (np.zeros((0, len(TRAJECTORY) + 2)),
                                                                  np.zeros((0, len(ESTIMATE))))
    if flight is not None:
        result["metrics"] = flight.judge_metrics(truth, estimate)
        result["texts"] = [list(t) for t in (flight.gcs.texts[-30:] if flight.gcs else [])]
        result["modes"] = [list(m) for m in (flight.gcs.modes if flight.gcs else [])]
        result["telemetry"] = dict(flight.gcs.counts) if flight.gcs else {}
        result["sim_time"] = flight.t
    result["wall_time"] = time.monotonic() - wall0
    if not result.get("ok"):
        result["log_tail"] = log_tail(workdir)
    np.savez_compressed(workdir / "trajectory.npz", truth=truth, estimate=estimate)
    (workdir / "result.json").write_text(json.dumps(result, default=str))
    return result


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    # The plant's thread answers each lockstep frame (ArduPilot: 1200 a simulated second) and must
    # not wait the default 5 ms for the client's thread to hand over the interpreter lock.
    sys.setswitchinterval(0.0002)
    if len(argv) != 2:
        print("usage: python -m mavbridge.campaign.flight RUN.json WORKDIR", file=sys.stderr)
        return 2
    job = json.loads(Path(argv[0]).read_text())
    guard_group()
    signal.signal(signal.SIGTERM, lambda *_: (_ for _ in ()).throw(KeyboardInterrupt()))
    run(job["flight"], job["instance"], Path(job["fmu"]), Path(argv[1]))
    return 0


if __name__ == "__main__":
    sys.exit(main())
