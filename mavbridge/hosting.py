"""Hosts quad.fmu (or quad_native.fmu) with fmpy's FMU2Slave: start values, inputs, parameter changes, steps, outputs.

A thin mavbridge layer over quadfmu.host (which owns the FMI logger and the instances' life):
the FMU is extracted once; its instance starts with ground contact on (landed, rotors stopped)
and facing north. Tunable parameter changes are validated with quadfmu.core.params before they
reach the FMU, so a rejected PARAM_SET never upsets it. A failed step raises StepFailed with
the reason the FMU logged (its log is on; messages are kept per instance name).
"""

from __future__ import annotations

import logging
import math
import os
import shutil
from dataclasses import fields
from pathlib import Path

from fmpy import extract, read_model_description

from quadfmu.core.errors import QuadError
from quadfmu.core.params import Params
from quadfmu.host import error_reason, free_instance, instantiate, process_logger

from .contract import FMU_INPUTS, FmuParameter, ParamResult

_PARAMS_FIELDS = {f.name for f in fields(Params)}

class StepFailed(RuntimeError):
    """doStep did not complete; the message is what the FMU logged."""


# --- finding the FMU ---------------------------------------------------------------------------
def fmu_label(fmu_path: Path | str, unzip_dir: str) -> str:
    """`MODEL.fmu: PATH` for a log line: the FMU named by its model identifier (quad, quad_native),
    as a cached file's own name carries a build tag."""
    return f"{read_model_description(unzip_dir).coSimulation.modelIdentifier}.fmu: {fmu_path}"


def default_fmu_path() -> Path:
    """The FMU to fly when none is named, said in one log line: $QUADFMU_FMU if set, else
    quad_native.fmu from the user cache where this machine can build it, else quad.fmu
    (quadfmu.registry), built on first use."""
    log = logging.getLogger("mavbridge")
    env = os.environ.get("QUADFMU_FMU")
    if env:
        log.info("flying %s ($QUADFMU_FMU)", env)
        return Path(env)
    from quadfmu.registry import default_vehicle_fmu

    path, which = default_vehicle_fmu(log.info)
    log.info("%s", which)
    return path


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
        self.slave = instantiate(self.unzip_dir, self.md, self.instance_name)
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
        slave, self.slave = self.slave, None
        free_instance(slave)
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
            process_logger().arm()  # another fmpy user in this process may have re-pointed it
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
        """The FMU's reason for the last failure (its first error message since the last call)."""
        return error_reason(process_logger().take(self.instance_name))
