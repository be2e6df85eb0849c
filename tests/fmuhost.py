"""A small FMI 2.0 Co-Simulation host over fmpy.fmi2.FMU2Slave, and the physics core run alike.

Logging: fmpy's native logger proxy forwards every FMU message to ONE process-wide function
pointer, the last one handed to `addLoggerProxy`. A ctypes callback that has been garbage
collected while still registered there crashes the process at the next message. So this
module owns two callbacks that live as long as the process (a recorder and fmpy's printer),
re-points the proxy at the recorder before each use, and `restore_default_logger()` points it
back at fmpy's printer (tests/conftest.py does that at the end of the session).

Independent of quadfmu.host on purpose: the FMU tests drive the FMU through plain fmpy calls, so
a bug in the product's hosting code cannot hide (or fake) a bug in the FMU.
"""

from __future__ import annotations

import math
import shutil
from collections.abc import Iterator
from contextlib import contextmanager
from ctypes import byref
from dataclasses import dataclass
from pathlib import Path

import fmpy
import numpy as np
import pytest
from fmpy import calloc, extract, free, read_model_description
from fmpy.fmi1 import FMICallException, printLogMessage
from fmpy.fmi2 import (
    FMU2Slave,
    fmi2CallbackAllocateMemoryTYPE,
    fmi2CallbackFreeMemoryTYPE,
    fmi2CallbackFunctions,
    fmi2CallbackLoggerTYPE,
)
from fmpy.logging import addLoggerProxy

from quadfmu.core import InitialConditions, Inputs, Params, Vehicle

FMI_DISCARD = 2
FMI_ERROR = 3
# Parameters of a fixture that gives quad.fmu, then quad_native.fmu (slow: it needs the C compiled).
BOTH_FMUS = ["quad", pytest.param("quad_native", marks=pytest.mark.slow)]


@dataclass(frozen=True)
class Message:
    instance: str
    status: int
    category: str
    text: str


MESSAGES: list[Message] = []


def shipped_pythonfmu_binary() -> bytes:
    """pythonfmu's Linux binary as it ships, before the builder's repairs."""
    import pythonfmu

    binaries = Path(pythonfmu.__file__).parent / "resources" / "binaries"
    return (binaries / "linux64" / "libpythonfmu-export.so").read_bytes()


def _record(env, instance_name, status, category, message) -> None:
    MESSAGES.append(Message((instance_name or b"").decode(), status, (category or b"").decode(),
                            (message or b"").decode(errors="replace")))


_RECORDER = fmi2CallbackLoggerTYPE(_record)
_PRINTER = fmi2CallbackLoggerTYPE(printLogMessage)
_ALLOCATE = fmi2CallbackAllocateMemoryTYPE(calloc)
_FREE = fmi2CallbackFreeMemoryTYPE(free)
_KEEP: list = []  # every callbacks struct ever handed to an FMU stays alive


def _callbacks(logger) -> fmi2CallbackFunctions:
    cb = fmi2CallbackFunctions()
    cb.logger = logger
    cb.allocateMemory = _ALLOCATE
    cb.freeMemory = _FREE
    addLoggerProxy(byref(cb))  # the proxy's global now points at `logger`; cb.logger is the proxy
    _KEEP.append(cb)
    return cb


def capture_logs() -> fmi2CallbackFunctions:
    """Route FMU messages into MESSAGES (also for FMUs instantiated earlier)."""
    return _callbacks(_RECORDER)


def restore_default_logger() -> None:
    """Route FMU messages to fmpy's printer again, as a fresh process would."""
    _callbacks(_PRINTER)


def simulate(path, **kwargs):
    """fmpy.simulate_fmu with debug logging into MESSAGES, safe for later fmpy calls."""
    kwargs.setdefault("debug_logging", True)
    try:
        return fmpy.simulate_fmu(str(path), logger=_record, **kwargs)
    finally:
        capture_logs()  # fmpy's own callback for `_record` dies with this call


# --- a host -----------------------------------------------------------------------------------
PARAMETER_NAMES = tuple(Params.__dataclass_fields__)
INITIAL_NAMES = ("x0", "y0", "z0", "vx0", "vy0", "vz0", "phi0", "theta0", "psi0", "dphi0", "dtheta0", "dpsi0")


@contextmanager
def extracted(fmu) -> Iterator[str]:
    """An FMU extracted once, for instances to share (as libraries loaded from one folder)."""
    path = extract(str(fmu))
    try:
        yield path
    finally:
        shutil.rmtree(path, ignore_errors=True)


@contextmanager
def instance(fmu, unzipdir: str, name: str) -> Iterator[Quad]:
    """A fresh instance, freed afterwards."""
    q = Quad(fmu, name=name, unzipdir=unzipdir)
    try:
        yield q
    finally:
        q.free()


class Quad:
    """One instance of quad.fmu, driven step by step."""

    def __init__(self, fmu: Path | str, name: str = "quad", unzipdir: str | None = None) -> None:
        self.fmu = str(fmu)
        self.md = read_model_description(self.fmu)
        self.owns_dir = unzipdir is None
        self.unzipdir = unzipdir or extract(self.fmu)
        self.vars = {v.name: v for v in self.md.modelVariables}
        self.outputs = [v.name for v in self.md.modelVariables if v.causality == "output"]
        self.name = name
        self.slave = FMU2Slave(guid=self.md.guid, unzipDirectory=self.unzipdir,
                               modelIdentifier=self.md.coSimulation.modelIdentifier, instanceName=name)
        self.callbacks = capture_logs()
        self.slave.instantiate(loggingOn=True, callbacks=self.callbacks)
        self.t = 0.0
        self.start_time = 0.0
        self.n = 0

    # values
    def set(self, **values) -> None:
        for name, value in values.items():
            v = self.vars[name]
            vr = [v.valueReference]
            if v.type == "Real":
                self.slave.setReal(vr, [float(value)])
            elif v.type == "Integer":
                self.slave.setInteger(vr, [int(value)])
            elif v.type == "Boolean":
                self.slave.setBoolean(vr, [bool(value)])
            else:
                self.slave.setString(vr, [str(value)])

    def get(self, *names):
        """Values of `names`, one FMI call per type."""
        groups: dict[str, list[str]] = {}
        for name in names:
            groups.setdefault(self.vars[name].type, []).append(name)
        values = {}
        for type_, group in groups.items():
            vrs = [self.vars[n].valueReference for n in group]
            if type_ == "Real":
                got = self.slave.getReal(vrs)
            elif type_ == "Integer":
                got = self.slave.getInteger(vrs)
            elif type_ == "Boolean":
                got = [bool(b) for b in self.slave.getBoolean(vrs)]
            else:
                got = self.slave.getString(vrs)
            values.update(zip(group, got))
        return [values[n] for n in names]

    def read_outputs(self) -> dict:
        return dict(zip(self.outputs, self.get(*self.outputs)))

    # lifecycle
    def start(self, start_time: float = 0.0, **values) -> Quad:
        """setupExperiment, initialisation mode with `values`, exitInitializationMode."""
        self.t = self.start_time = start_time  # also when exitInitializationMode refuses the setup
        self.n = 0
        self.slave.setupExperiment(startTime=start_time)
        self.slave.enterInitializationMode()
        self.set(**values)
        self.slave.exitInitializationMode()
        return self

    def step(self, dt: float) -> None:
        """One doStep of dt; communication points are start + n dt, as fmpy's simulate_fmu makes them."""
        nxt = self.start_time + (self.n + 1) * dt
        self.slave.doStep(currentCommunicationPoint=self.t, communicationStepSize=nxt - self.t)
        self.t, self.n = nxt, self.n + 1

    def run(self, stop: float, dt: float, names=None, schedule=()) -> dict:
        """Step to `stop` recording `names` (default: all outputs) at start and after every step.

        schedule: (time, {name: value}) pairs, each applied before the first step starting at or
        after `time`.
        """
        names = list(names or self.outputs)
        pending = sorted(schedule, key=lambda e: e[0])
        rows = [[self.t, *self.get(*names)]]
        steps = int(round((stop - self.t) / dt))
        self.n = int(round((self.t - self.start_time) / dt))
        for _ in range(steps):
            while pending and pending[0][0] <= self.t + 1e-12:
                self.set(**pending.pop(0)[1])
            self.step(dt)
            rows.append([self.t, *self.get(*names)])
        return _columns(["time", *names], rows)

    def reset(self) -> None:
        self.slave.reset()

    def messages(self) -> list[Message]:
        return [m for m in MESSAGES if m.instance == self.name]

    @property
    def native(self) -> bool:
        """quad_native.fmu (C) rather than quad.fmu (Python in pythonfmu)."""
        return self.md.coSimulation.modelIdentifier == "quad_native"

    @property
    def refused(self) -> int:
        """The status of a call the FMU refuses (a doStep against the call rules, a setup it cannot
        build, a setter it does not honour): fmi2Error from quad_native.fmu; pythonfmu lets quad.fmu
        answer only fmi2Discard from doStep and fmi2OK elsewhere, the refusal logged as an error."""
        return FMI_ERROR if self.native else FMI_DISCARD

    def errors_since(self, mark: int) -> list[str]:
        """The reasons this instance logged (status fmi2Error, category logStatusError) after MESSAGES[mark]."""
        return [m.text for m in MESSAGES[mark:] if m.instance == self.name and m.status == FMI_ERROR
                and m.category == "logStatusError"]

    def free(self) -> None:
        try:
            self.slave.terminate()
        except FMICallException:
            pass
        self.slave.freeInstance()
        if self.owns_dir:
            shutil.rmtree(self.unzipdir, ignore_errors=True)


def _columns(names, rows) -> dict:
    data = np.array(rows, dtype=float)
    return {name: data[:, i] for i, name in enumerate(names)}


# --- the physics core driven the way the slave drives it ----------------------------------------
DEFAULTS = {
    "mode": 1, **{f"omega{i}": 0.0 for i in range(1, 5)}, "phi_ref": 0.0, "theta_ref": 0.0, "psi_ref": 0.0,
    "thrust_ref": 0.0, "x_ref": 0.0, "y_ref": 0.0, "z_ref": 0.0, **{f"efficiency{i}": 1.0 for i in range(1, 5)},
    "wind_x": 0.0, "wind_y": 0.0, "wind_z": 0.0,
}


def core_inputs(values: dict) -> Inputs:
    g = {**DEFAULTS, **values}
    return Inputs(mode=int(g["mode"]), omega=tuple(float(g[f"omega{i}"]) for i in range(1, 5)),
                  eta_ref=(float(g["phi_ref"]), float(g["theta_ref"]), float(g["psi_ref"])),
                  thrust_ref=float(g["thrust_ref"]),
                  position_ref=(float(g["x_ref"]), float(g["y_ref"]), float(g["z_ref"])),
                  efficiency=tuple(float(g[f"efficiency{i}"]) for i in range(1, 5)),
                  wind=(float(g["wind_x"]), float(g["wind_y"]), float(g["wind_z"])))


def core_vehicle(start: dict, start_time: float = 0.0) -> Vehicle:
    params = Params(**{k: v for k, v in start.items() if k in PARAMETER_NAMES})
    v = [float(start.get(n, 0.0)) for n in INITIAL_NAMES]
    initial = InitialConditions(tuple(v[0:3]), tuple(v[3:6]), tuple(v[6:9]), tuple(v[9:12]))
    return Vehicle(params, initial, float(start.get("control_start_time", 0.0)), start_time)


def core_run(start: dict, stop: float, dt: float, names, schedule=(), start_time: float = 0.0) -> dict:
    """Vehicle.advance with the same step sizes as Quad.run, same start values and schedule.

    Scheduled inputs change the inputs; scheduled parameters go through Vehicle.set_params.
    """
    vehicle = core_vehicle(start, start_time)
    values = {k: v for k, v in start.items() if k in DEFAULTS}
    pending = sorted(schedule, key=lambda e: e[0])
    names = list(names)

    def row(t):
        out = vehicle.outputs()
        return [t, *(float(out[n]) for n in names)]

    t = start_time
    rows = [row(t)]
    for n in range(int(round((stop - start_time) / dt))):
        while pending and pending[0][0] <= t + 1e-12:
            change = pending.pop(0)[1]
            values.update({k: v for k, v in change.items() if k in DEFAULTS})
            params = {k: v for k, v in change.items() if k in PARAMETER_NAMES}
            if params:
                vehicle.set_params(vehicle.params.with_values(**params))
            if "control_start_time" in change:
                vehicle.control_start_time = float(change["control_start_time"])
        nxt = start_time + (n + 1) * dt
        vehicle.advance(core_inputs(values), nxt - t)
        t = nxt
        rows.append(row(t))
    return _columns(["time", *names], rows)


def max_deviation(a: dict, b: dict, names, rows_a=slice(None), rows_b=slice(None)) -> float:
    """Largest |a - b| relative to max(1, |b|) over `names` (NaN counts as infinite)."""
    worst = 0.0
    for n in names:
        x, y = np.asarray(a[n])[rows_a], np.asarray(b[n])[rows_b]
        d = np.abs(x - y) / np.maximum(1.0, np.abs(y))
        worst = max(worst, math.inf if np.isnan(d).any() else float(d.max()))
    return worst


def hover_omega(params: Params | None = None, extra_newton: float = 0.0) -> float:
    """Rotor speed at which each rotor carries (m g + extra) / 4."""
    p = params or Params()
    return math.sqrt((p.m * p.g + extra_newton) / (4.0 * p.k))
