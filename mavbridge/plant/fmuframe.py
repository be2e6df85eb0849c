"""The FMU calls of one lockstep frame, made straight to the FMU's C functions.

A frame sets four motor inputs, takes one step and reads the outputs its autopilot's protocol
needs. fmpy's FMU2Slave builds new ctypes arrays for every getReal and setReal and wraps every
call in Python checks; with a native FMU that costs several times the step itself. Here the
arrays are allocated once and fmi2SetReal / fmi2DoStep / fmi2GetReal are called directly, with
the same rules as the host's step (a refused step raises StepFailed with the FMU's reason and
time does not advance).
"""

from __future__ import annotations

import ctypes
import struct

from fmpy.logging import addLoggerProxy

from quadfmu.host import process_logger

from ..hosting import FmuHost, StepFailed

FMI_WARNING = 1  # fmi2Status above this: the call failed
SET_REFUSED, STEP_FAILED, GET_FAILED = ("fmi2SetReal refused the motor commands", "doStep failed",
                                        "fmi2GetReal failed")


class FrameFmu:
    """Preallocated calls for `inputs` (set) and `outputs` (read) of one FmuHost's instance."""

    def __init__(self, host: FmuHost, inputs: list[str], outputs: list[str]) -> None:
        self.host = host
        functions = host.slave._functions
        self._set_real = functions["fmi2SetReal"]
        self._get_real = functions["fmi2GetReal"]
        self._do_step = functions["fmi2DoStep"]
        self.names = tuple(outputs)
        self._in_refs = _refs(host, inputs)
        self._in_values = (ctypes.c_double * len(inputs))()
        self._out_refs = _refs(host, outputs)
        self._out_values = (ctypes.c_double * len(outputs))()
        self._unpack = struct.Struct(f"{len(outputs)}d").unpack_from
        # The process's one FMI logger: pointed at again before each step (as the host does), as
        # another fmpy user in this process may have pointed fmpy's native proxy elsewhere.
        self._logger = ctypes.byref(process_logger().callbacks)

    def set_inputs(self, values: list[float]) -> None:
        self._in_values[:] = values
        if self._set_real(self.host.slave.component, self._in_refs, len(values), self._in_values) > FMI_WARNING:
            raise self.failure(SET_REFUSED)

    def step(self) -> None:
        """One communication step of the host (its time and step count advance)."""
        host = self.host
        addLoggerProxy(self._logger)
        if self._do_step(host.slave.component, host.time, host.step_size, 1) > FMI_WARNING:
            raise self.step_refused()
        self.stepped_to(host.n + 1)

    def stepped_to(self, n: int) -> None:
        """The host's account after its step n succeeded (here, or through these functions elsewhere)."""
        host = self.host
        host.failures = 0
        host.n = n
        host.time = host.origin + n * host.step_size

    def step_refused(self) -> StepFailed:
        """The host's account of a refused doStep, and its error."""
        self.host.failures += 1
        return self.failure(STEP_FAILED)

    def failure(self, what: str) -> StepFailed:
        """The error of a failed call: the FMU's logged reason, else `what`."""
        return StepFailed(self.host.last_error() or what)

    def read(self) -> tuple[float, ...]:
        """The outputs, in the order given."""
        if self._get_real(self.host.slave.component, self._out_refs, len(self.names), self._out_values) > FMI_WARNING:
            raise self.failure(GET_FAILED)
        return self._unpack(self._out_values)


def _refs(host: FmuHost, names: list[str]):
    refs = [host.vars[n].valueReference for n in names]
    return (ctypes.c_uint * len(refs))(*refs)
