"""A table-driven pythonfmu slave that never lets an exception reach pythonfmu's C wrapper.

pythonfmu 0.7.0 turns any Python exception into fmi2Fatal and then keeps using objects it has
released (the process may crash later). What each entry point can return through its C wrapper
(pythonfmu-export, fmi_functions.cpp / PySlaveInstance.cpp of 0.7.0):
  fmi2DoStep         fmi2OK, or fmi2Discard when do_step returns False; an exception: fmi2Fatal
  every other call   fmi2OK; an exception: fmi2Fatal (there is no path to fmi2Error or fmi2Warning)
except fmi2DeSerializeFMUstate in the Linux binary the builder repairs (deserialize_error.py): it
answers fmi2Error when the instance's _fmu_state_from_bytes returns None, after logging why.
So where FMI 2.0 asks for fmi2Error this adapter does the nearest thing the wrapper allows: it
refuses the request (a setter keeps the old value, a state is not restored, a step does not
advance), logs the reason with status fmi2Error (category logStatusError), returns fmi2OK from
calls other than doStep, and makes doStep answer fmi2Discard. docs/robustness.md lists the gaps.
Model classes declare VARIABLES (see variables.py) and implement a few hooks.
"""

from __future__ import annotations

import functools
import json
import math
import sys
import traceback
from collections.abc import Callable

from pythonfmu import Fmi2Causality, Fmi2Slave, Fmi2Variability
from pythonfmu.enums import Fmi2Status
from pythonfmu.variables import Boolean, Integer, Real, String

from ..core import cosim

_TYPES = {"Real": Real, "Integer": Integer, "Boolean": Boolean, "String": String}
# What an output without a start value reads as until the model computes it (None would raise
# in the getters' type conversion, an error logged with its traceback at every read).
_FALLBACK = {"Real": math.nan, "Integer": 0, "Boolean": False, "String": ""}


# Life of an instance (FMI 2.0 Co-Simulation state machine, the part a slave can see).
INSTANTIATED, INITIALISING, STEPPING, TERMINATED = "instantiated", "initialising", "stepping", "terminated"
STATE_FORMAT = 2  # of _get_fmu_state's dict; a state without it is refused
_STATE_TYPES = {  # is this JSON value one of that type?
    "Real": lambda v: isinstance(v, (int, float)) and not isinstance(v, bool),
    "Integer": lambda v: isinstance(v, int) and not isinstance(v, bool),
    "Boolean": lambda v: isinstance(v, (bool, int)),
    "String": lambda v: isinstance(v, str),
}

_HELD_NAMESPACES: list[dict] = []


def hold_namespace(namespace: dict) -> None:
    """Keep one more reference to an entry-point script's globals (see build.entry_point_script):
    pythonfmu 0.7.0 releases one it does not own at every instantiation."""
    _HELD_NAMESPACES.append(namespace)


def _drop_repeated_path(folder: str | None) -> None:
    """pythonfmu inserts the resources folder at the front of sys.path at every instantiation;
    keep its first occurrence only, so sys.path (and every later import's search) stays short."""
    repeats = [i for i, entry in enumerate(sys.path) if entry == folder][1:]
    for i in reversed(repeats):
        del sys.path[i]


def vr_text(vr: object, names: list[str]) -> str:
    """A value reference for a message: with the variable's name when it has one."""
    return f"{vr} ({names[vr]})" if isinstance(vr, int) and 0 <= vr < len(names) else repr(vr)


def guarded(fallback: object) -> Callable[[Callable], Callable]:
    """Catch every exception of an FMI entry point, log it as an error, return `fallback`
    (or `fallback(*args)` when it is callable: a getter answers with one value per reference)."""

    def wrap(method):
        @functools.wraps(method)
        def call(self, *args):
            try:
                return method(self, *args)
            except Exception as error:  # noqa: BLE001 - nothing may reach the C wrapper
                self.log_error(f"{method.__name__}: {error}", detail=traceback.format_exc())
                return fallback(*args) if callable(fallback) else fallback

        return call

    return wrap


class TableSlave(Fmi2Slave):
    """Registers VARIABLES in table order (value reference = position) and guards the FMI API."""

    VARIABLES: tuple = ()
    MODEL_NAME = "model"

    def __init__(self, **kwargs) -> None:
        super().__init__(**kwargs)
        _drop_repeated_path(kwargs.get("resources"))
        self.modelName = self.MODEL_NAME
        self.values = {v.name: _FALLBACK[v.type] if v.start is None else v.start for v in self.VARIABLES}
        self.table = {v.name: v for v in self.VARIABLES}
        self.names = [v.name for v in self.VARIABLES]
        self.refs_by_type = {t: {i for i, v in enumerate(self.VARIABLES) if v.type == t} for t in _TYPES}
        self.initialised = False
        self.phase = INSTANTIATED
        self.start_time = 0.0
        self.time = 0.0  # where the next communication step must start
        self.stop_time: float | None = None
        self.experiment_fault = ""  # why fmi2SetupExperiment was refused
        # The repaired binary decodes a serialized state through the instance, the shipped one
        # through the class's static method of the same name (see _decode_fmu_state).
        self._fmu_state_from_bytes = self._decode_fmu_state
        for v in self.VARIABLES:
            kind = _TYPES[v.type]
            var = kind(
                v.name,
                causality=getattr(Fmi2Causality, v.causality),
                variability=getattr(Fmi2Variability, v.variability),
                description=v.description,
                getter=functools.partial(self.read, v.name),
                setter=functools.partial(self.write, v.name),
            )
            self.register_variable(var, nested=False)

    # --- hooks for model classes --------------------------------------------------------
    def read(self, name: str):
        """Value of a variable; outputs are computed here, when asked for."""
        return self.values[name]

    def write(self, name: str, value) -> None:
        """Store a value set by the host."""
        self.values[name] = value

    def model_state(self) -> object:
        """JSON-able internal state beyond the variable values."""
        return None

    def restore_model_state(self, state: object) -> None:
        """Inverse of model_state."""

    # --- logging ------------------------------------------------------------------------
    def log_error(self, message: str, detail: str = "") -> None:
        self.log(message, Fmi2Status.error, "logStatusError")
        if detail:
            self.log(detail, Fmi2Status.error, "logAll")

    def log_warning(self, message: str) -> None:
        self.log(message, Fmi2Status.warning, "logStatusWarning")

    # --- guarded FMI entry points -------------------------------------------------------
    # Reads go straight to read() by value reference (= table position): pythonfmu's generic
    # path costs a getter closure and a type check per variable, and hosts read every output
    # after every step.
    def _read_typed(self, vrs, type_name: str, convert):
        names = self.names
        if not self.refs_by_type[type_name].issuperset(vrs):
            bad = next(vr for vr in vrs if vr not in self.refs_by_type[type_name])
            raise TypeError(f"value reference {vr_text(bad, names)} is not of type {type_name}")
        read = self.read
        return [convert(read(names[vr])) for vr in vrs]

    @guarded(lambda vrs: [math.nan] * len(vrs))
    def get_real(self, vrs):
        return self._read_typed(vrs, "Real", float)

    @guarded(lambda vrs: [0] * len(vrs))
    def get_integer(self, vrs):
        return self._read_typed(vrs, "Integer", int)

    @guarded(lambda vrs: [False] * len(vrs))
    def get_boolean(self, vrs):
        return self._read_typed(vrs, "Boolean", bool)

    @guarded(lambda vrs: [""] * len(vrs))
    def get_string(self, vrs):
        return self._read_typed(vrs, "String", str)

    def refusal(self, var) -> str:
        """Why the host may not set `var` now ("" if it may)."""
        if var.causality not in ("parameter", "input"):
            return f"{var.causality}s cannot be set"
        if var.variability in ("fixed", "constant") and self.phase in (STEPPING, TERMINATED):
            return "fixed after initialisation (set it before fmi2ExitInitializationMode)"
        return ""

    def _write_typed(self, vrs, values, type_name: str, convert) -> None:
        # Value by value: a refused one is logged and keeps its value, the others are set.
        names = self.names
        for vr, value in zip(vrs, values):
            if vr not in self.refs_by_type[type_name]:
                self.log_error(f"fmi2Set{type_name}: value reference {vr_text(vr, names)} is not of type {type_name}")
                continue
            var = self.VARIABLES[vr]
            why = self.refusal(var)
            if why:
                self.log_error(f"fmi2Set{type_name} {var.name} = {value!r} refused: {why}; "
                               f"it keeps {self.values[var.name]!r}")
                continue
            self.write(var.name, convert(value))

    @guarded(None)
    def set_real(self, vrs, values):
        self._write_typed(vrs, values, "Real", float)

    @guarded(None)
    def set_integer(self, vrs, values):
        self._write_typed(vrs, values, "Integer", int)

    @guarded(None)
    def set_boolean(self, vrs, values):
        self._write_typed(vrs, values, "Boolean", bool)

    @guarded(None)
    def set_string(self, vrs, values):
        self._write_typed(vrs, values, "String", str)

    @guarded(None)
    def setup_experiment(self, start_time, stop_time=None, tolerance=None):
        if self.phase != INSTANTIATED:
            self.log_error("fmi2SetupExperiment refused: only allowed before fmi2EnterInitializationMode")
            return
        start = float(start_time or 0.0)
        stop = None if stop_time is None else float(stop_time)
        self.experiment_fault = cosim.experiment_refusal(start, stop)
        if self.experiment_fault:
            self.log_error(f"fmi2SetupExperiment refused: {self.experiment_fault}")
            return
        self.start_time, self.stop_time = start, stop

    @guarded(None)
    def enter_initialization_mode(self):
        if self.phase != INSTANTIATED:
            self.log_error("fmi2EnterInitializationMode refused: the instance is already initialised")
            return
        self.phase = INITIALISING

    @guarded(None)
    def exit_initialization_mode(self):
        if self.phase != INITIALISING:
            self.log_error("fmi2ExitInitializationMode refused: not in initialisation mode")
            return
        self.initialise()
        self.initialised = True
        self.phase = STEPPING
        self.time = self.start_time

    @guarded(False)
    def do_step(self, current_time, step_size):
        why = self.step_refusal(current_time, step_size)
        if why:
            self.log_error(cosim.STEP_REFUSED.format(t=current_time, dt=step_size, why=why))
            return False
        ok = self.step(current_time, step_size)
        if ok:
            self.time = current_time + step_size
        return ok

    def step_refusal(self, t: float, dt: float) -> str:
        """Why a doStep from `t` by `dt` breaks FMI's rules here ("" if it does not)."""
        if self.phase == TERMINATED:
            return cosim.TERMINATED
        if self.phase != STEPPING:
            return cosim.NOT_INITIALISED
        return self.experiment_fault or cosim.step_refusal(self.time, t, dt, self.stop_time)

    @guarded(None)
    def terminate(self):
        if self.phase == TERMINATED:
            return
        self.phase = TERMINATED
        self.close()

    def initialise(self) -> None:
        """Called once when the host leaves initialisation mode."""

    def step(self, current_time: float, step_size: float) -> bool:
        """Advance; return False (fmi2Discard) after logging why it could not."""
        return True

    def close(self) -> None:
        """Release resources at fmi2Terminate."""

    # --- FMU state: variable values plus the model's own state, all JSON-able -----------
    @guarded(None)
    def _get_fmu_state(self):
        return {"format": STATE_FORMAT, "values": dict(self.values), "initialised": self.initialised,
                "phase": self.phase, "time": self.time, "start_time": self.start_time, "stop_time": self.stop_time,
                "model": self.model_state()}

    @guarded(None)
    def _set_fmu_state(self, state):
        """Restore a state, all or nothing: a malformed one is refused and this instance keeps its own."""
        why = self._state_problem(state)
        if why:
            self.log_error(f"fmi2SetFMUstate refused: {why}; the instance keeps its state")
            return
        before = self._get_fmu_state()
        try:
            self._restore(state)
        except Exception as error:  # noqa: BLE001 - malformed inside: put everything back
            self._restore(before)
            self.log_error(f"fmi2SetFMUstate refused: the state is malformed ({type(error).__name__}: {error}); "
                           "the instance keeps its state", detail=traceback.format_exc())

    def _state_problem(self, state) -> str:
        if isinstance(state, dict) and "invalid" in state and len(state) == 1:
            return f"the bytes are not a state of this FMU ({state['invalid']})"
        if not isinstance(state, dict) or state.get("format") != STATE_FORMAT:
            return "not a state of this FMU"
        values = state.get("values")
        if not isinstance(values, dict) or set(values) != set(self.values):
            return "its variables are not this FMU's"
        for name, value in values.items():
            if not _STATE_TYPES[self.table[name].type](value):
                return f"{name} = {value!r} is not a {self.table[name].type}"
        if state.get("phase") not in (INSTANTIATED, INITIALISING, STEPPING, TERMINATED):
            return f"unknown phase {state.get('phase')!r}"
        return ""

    def _restore(self, state: dict) -> None:
        self.values = dict(state["values"])
        self.initialised = bool(state["initialised"])
        self.phase = state["phase"]
        self.time = float(state["time"])
        self.start_time = float(state["start_time"])
        self.stop_time = None if state["stop_time"] is None else float(state["stop_time"])
        self.restore_model_state(state["model"])

    @staticmethod
    def _fmu_state_to_bytes(state) -> bytes:
        return json.dumps(state).encode("utf-8")

    @guarded(None)
    def _decode_fmu_state(self, data: bytes):
        """fmi2DeSerializeFMUstate through a binary the builder repaired: bytes that are not a state
        of this FMU (garbage, cut short, another FMU's) give None, which it answers with fmi2Error,
        the reason logged. What fmi2SetFMUstate would still refuse is a malformed inside (checked
        there, all or nothing)."""
        state = TableSlave._fmu_state_from_bytes(data)
        why = self._state_problem(state)
        if why:
            self.log_error(f"fmi2DeSerializeFMUstate refused: {why}")
            return None
        return state

    @staticmethod
    def _fmu_state_from_bytes(data: bytes):
        """Never raises (pythonfmu would answer fmi2Fatal): garbage becomes a state that
        fmi2SetFMUstate refuses with the reason logged. What an unrepaired binary calls (the
        shipped win64 one); the instances' _decode_fmu_state shadows it."""
        try:
            state = json.loads(bytes(data).decode("utf-8"))
        except Exception as error:  # noqa: BLE001 - any garbage
            return {"invalid": f"{type(error).__name__}: {str(error)[:200]}"}
        return state if isinstance(state, dict) else {"invalid": f"a JSON {type(state).__name__}, not a state"}
