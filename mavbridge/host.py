"""Hosts quad.fmu with fmpy's FMU2Slave: start values, inputs, parameter changes, steps, outputs.

The FMU is extracted once; its instance starts with ground contact on (landed, rotors stopped)
and facing north. Tunable parameter changes are validated with quadfmu.core.params before they
reach the FMU, so a rejected PARAM_SET never upsets it. A failed step raises StepFailed with
the reason the FMU logged (its log is on; messages are kept per instance).
"""

from __future__ import annotations

import math
import os
import shutil
from collections import deque
from ctypes import byref
from dataclasses import fields
from pathlib import Path

from fmpy import extract, read_model_description
from fmpy.fmi2 import (
    FMU2Slave,
    fmi2CallbackAllocateMemoryTYPE,
    fmi2CallbackFreeMemoryTYPE,
    fmi2CallbackFunctions,
    fmi2CallbackLoggerTYPE,
)

from quadfmu.core.errors import QuadError
from quadfmu.core.params import Params

from .params import FmuParameter, ParamResult
from .setpoints import FMU_INPUTS

_PARAMS_FIELDS = {f.name for f in fields(Params)}
MAX_LOG = 64


class StepFailed(RuntimeError):
    """doStep did not complete; the message is what the FMU logged."""


# --- one set of FMI callbacks for the whole process --------------------------------------------
# fmpy's native logger proxy keeps a single global pointer to the Python logger, so every
# instance shares this one (kept alive for the life of the process) and messages are routed by
# instance name.
_LOGS: dict[str, deque] = {}


def _logger(env, instance_name, status, category, message) -> None:
    try:
        name = instance_name.decode(errors="replace") if instance_name else ""
        text = message.decode(errors="replace") if message else ""
        _LOGS.setdefault(name, deque(maxlen=MAX_LOG)).append((int(status), text))
    except Exception:  # noqa: BLE001 - never raise into C
        pass


_THUNK = fmi2CallbackLoggerTYPE(_logger)


def _make_callbacks():
    from fmpy import calloc, free

    cb = fmi2CallbackFunctions()
    cb.allocateMemory = fmi2CallbackAllocateMemoryTYPE(calloc)
    cb.freeMemory = fmi2CallbackFreeMemoryTYPE(free)
    return cb


def _point_proxy(cb) -> None:
    """Point fmpy's process-wide logger proxy at _logger (again: another fmpy user in this
    process may have pointed it elsewhere since, and the reasons of failed steps would be lost)."""
    cb.logger = _THUNK
    try:
        from fmpy.logging import addLoggerProxy

        addLoggerProxy(byref(cb))
    except Exception:  # noqa: BLE001 - without the proxy messages are merely unformatted
        pass


_CALLBACKS = None


def _callbacks():
    global _CALLBACKS
    if _CALLBACKS is None:
        _CALLBACKS = _make_callbacks()
    _point_proxy(_CALLBACKS)
    return _CALLBACKS


# --- finding quad.fmu ------------------------------------------------------------------------
def default_fmu_path() -> Path:
    """$QUADFMU_FMU, else a build of the installed quadfmu cached by its build tag, else ./quad.fmu."""
    env = os.environ.get("QUADFMU_FMU")
    if env:
        return Path(env)
    try:
        from quadfmu.fmu.build import build_quad, build_tag, quad_spec

        cache = Path(os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache") / "quadfmu"
        path = cache / f"quad-{build_tag(quad_spec())}.fmu"
        if not path.exists():
            cache.mkdir(parents=True, exist_ok=True)
            part = cache / f"quad-{os.getpid()}.building.fmu"
            build_quad(part)
            os.replace(part, path)
        return path
    except Exception:  # noqa: BLE001 - no builder here (pythonfmu missing...): look for a built one
        for candidate in (Path.cwd() / "quad.fmu", Path(__file__).resolve().parent.parent / "quad.fmu"):
            if candidate.exists():
                return candidate
        raise FileNotFoundError("no quad.fmu: pass --fmu PATH (build one with `python build_fmu.py`)") from None


class FmuHost:
    """One quad.fmu instance, stepped at a fixed communication step."""

    def __init__(self, fmu_path, step_size: float, instance_name: str = "quad", initial_yaw: float = 0.0,
                 start_values: dict | None = None, unzip_dir: str | None = None) -> None:
        self.path = Path(fmu_path)
        self.md = read_model_description(str(self.path))
        self._own_unzip = unzip_dir is None
        self.unzip_dir = unzip_dir or extract(str(self.path))
        self.step_size = float(step_size)
        self.instance_name = instance_name
        self.vars = {v.name: v for v in self.md.modelVariables}
        self.start_values = {"ground_contact": True, "psi0": 0.5 * math.pi - initial_yaw}  # yaw: NED, 0 = north
        self.start_values.update(start_values or {})
        self._real_inputs = [n for n in FMU_INPUTS if n != "mode"]
        self._vr_inputs = [self.vars[n].valueReference for n in self._real_inputs]
        self._vr_mode = self.vars["mode"].valueReference
        outs = [v for v in self.md.modelVariables if v.causality == "output"]
        self._out_real = [v.name for v in outs if v.type == "Real"]
        self._out_bool = [v.name for v in outs if v.type == "Boolean"]
        self._out_int = [v.name for v in outs if v.type == "Integer"]
        self._vr_out_real = [self.vars[n].valueReference for n in self._out_real]
        self._vr_out_bool = [self.vars[n].valueReference for n in self._out_bool]
        self._vr_out_int = [self.vars[n].valueReference for n in self._out_int]
        self.param_vars = [v for v in self.md.modelVariables if v.causality == "parameter"]
        self.n = 0  # steps taken since `origin`
        self.origin = 0.0
        self.time = 0.0
        self.failures = 0  # consecutive failed steps
        self.slave = None
        self._last_inputs: dict = {}
        self._instantiate()

    # --- lifecycle ---------------------------------------------------------------------------
    def _instantiate(self) -> None:
        _LOGS.pop(self.instance_name, None)
        slave = FMU2Slave(guid=self.md.guid, unzipDirectory=self.unzip_dir,
                          modelIdentifier=self.md.coSimulation.modelIdentifier, instanceName=self.instance_name)
        slave.instantiate(callbacks=_callbacks(), loggingOn=True)
        self.slave = slave
        self._initialise()

    def _initialise(self) -> None:
        s = self.slave
        s.setupExperiment(startTime=self.time)
        s.enterInitializationMode()
        for name, value in self.start_values.items():
            self._set(name, value)
        s.exitInitializationMode()
        self.origin, self.n = self.time, 0
        self.failures = 0
        self._last_inputs = {}
        self.param_values = self._read_parameters()

    def reset(self) -> None:
        """fmi2Reset (a fresh instance) and initialise again at the current time: back at home.

        Tuned parameters keep their values (they win over start values), as the parameter
        service, which a reset does not touch, still reports them."""
        tunable = {v.name: self.param_values[v.name] for v in self.param_vars if v.variability == "tunable"}
        self.slave.reset()
        saved, self.start_values = self.start_values, {**self.start_values, **tunable}
        try:
            self._initialise()
        finally:
            self.start_values = saved

    def close(self) -> None:
        if self.slave is not None:
            try:
                self.slave.terminate()
            except Exception:  # noqa: BLE001 - closing anyway
                pass
            try:
                self.slave.freeInstance()
            except Exception:  # noqa: BLE001
                pass
            self.slave = None
        if self._own_unzip:
            shutil.rmtree(self.unzip_dir, ignore_errors=True)

    # --- variables ---------------------------------------------------------------------------
    def _set(self, name: str, value) -> None:
        v = self.vars[name]
        vr = [v.valueReference]
        if v.type == "Real":
            self.slave.setReal(vr, [float(value)])
        elif v.type == "Integer":
            self.slave.setInteger(vr, [int(value)])
        elif v.type == "Boolean":
            self.slave.setBoolean(vr, [bool(value)])
        else:
            raise TypeError(f"{name}: cannot set a {v.type}")

    def _get(self, v):
        vr = [v.valueReference]
        if v.type == "Real":
            return self.slave.getReal(vr)[0]
        if v.type == "Integer":
            return self.slave.getInteger(vr)[0]
        if v.type == "Boolean":
            return bool(self.slave.getBoolean(vr)[0])
        return self.slave.getString(vr)[0]

    def _read_parameters(self) -> dict:
        return {v.name: self._get(v) for v in self.param_vars}

    def parameters(self) -> list[FmuParameter]:
        return [FmuParameter(v.name, v.type, v.variability == "tunable", float(self.param_values[v.name]),
                             getattr(v, "unit", None), v.description or "")
                for v in self.param_vars if v.type in ("Real", "Integer", "Boolean")]

    def outputs(self) -> dict:
        s = self.slave
        out = dict(zip(self._out_real, s.getReal(self._vr_out_real)))
        if self._vr_out_bool:
            out.update(zip(self._out_bool, (bool(b) for b in s.getBoolean(self._vr_out_bool))))
        if self._vr_out_int:
            out.update(zip(self._out_int, s.getInteger(self._vr_out_int)))
        return out

    def apply_inputs(self, inputs: dict) -> None:
        """Set quad.fmu's inputs (names from setpoints.FMU_INPUTS); unchanged values are not sent again."""
        if inputs == self._last_inputs:
            return
        self.slave.setReal(self._vr_inputs, [float(inputs.get(n, 0.0)) for n in self._real_inputs])
        if inputs.get("mode") != self._last_inputs.get("mode"):
            self.slave.setInteger([self._vr_mode], [int(inputs.get("mode", 0))])
        self._last_inputs = dict(inputs)

    def get_reals(self, refs: list[int]) -> list[float]:
        """Real variables by value reference (the plant reads only what its autopilot needs)."""
        return self.slave.getReal(refs)

    def set_reals(self, refs: list[int], values: list[float]) -> None:
        """Set Real variables by value reference (the plant's motor commands, every step)."""
        self.slave.setReal(refs, values)

    def restart(self) -> None:
        """Back to home at time 0: a new flight (an external autopilot restarted)."""
        self.time = 0.0
        self.reset()

    def validate_parameter(self, name: str, value: float) -> str:
        """Why `name = value` cannot be applied to the running FMU, or "" if it can."""
        v = self.vars.get(name)
        if v is None or v.causality != "parameter":
            return f"no parameter {name}"
        if v.variability != "tunable":
            return "fixed after initialisation"
        if v.type != "Real":
            return f"a {v.type} parameter"
        if not math.isfinite(value):
            return f"{value} is not finite"
        if name in _PARAMS_FIELDS:
            current = {n: self.param_values[n] for n in _PARAMS_FIELDS if n in self.param_values}
            try:
                Params(**current).with_values(**{name: float(value)})
            except (QuadError, TypeError, ValueError) as error:
                return getattr(error, "reason", None) or str(error)
        return ""

    def apply_parameters(self, changes) -> list[ParamResult]:
        results = []
        for name, value in changes:
            reason = self.validate_parameter(name, value)
            if not reason:
                self._set(name, float(value))
                self.param_values[name] = float(value)
            results.append(ParamResult(name, not reason, float(self.param_values.get(name, math.nan)), reason))
        return results

    # --- stepping ----------------------------------------------------------------------------
    def step(self) -> None:
        """One communication step; raises StepFailed (time does not advance) if the FMU refuses."""
        try:
            self.slave.doStep(currentCommunicationPoint=self.time, communicationStepSize=self.step_size)
        except Exception as error:  # noqa: BLE001 - fmpy raises FMICallException
            self.failures += 1
            raise StepFailed(self.last_error() or f"doStep failed: {error}") from None
        self.failures = 0
        self.n += 1
        self.time = self.origin + self.n * self.step_size  # no accumulated round-off

    def hold(self) -> None:
        """One communication step of time without stepping the FMU: a vehicle that failed stays
        where it failed (the FMU's state is the last good one) while the clock goes on."""
        self.n += 1
        self.time = self.origin + self.n * self.step_size

    def last_error(self) -> str:
        log = _LOGS.get(self.instance_name)
        if not log:
            return ""
        errors = [text for status, text in log if status >= 2]
        log.clear()
        return errors[0] if errors else ""
