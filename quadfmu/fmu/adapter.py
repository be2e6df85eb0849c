"""A table-driven pythonfmu slave that never lets an exception reach pythonfmu's C wrapper.

pythonfmu 0.7.0 turns any Python exception into fmi2Fatal and then keeps using objects it has
released (the process may crash later), and only `do_step` returning False yields fmi2Discard.
So every FMI entry point here catches, logs the reason through the FMI logger and returns a
status a host can handle: fmi2Discard from doStep, fmi2OK (with the reason logged) elsewhere.
Model classes declare VARIABLES (see variables.py) and implement a few hooks.
"""

from __future__ import annotations

import functools
import math
import sys
import traceback
from collections.abc import Callable

from pythonfmu import Fmi2Causality, Fmi2Slave, Fmi2Variability
from pythonfmu.enums import Fmi2Status
from pythonfmu.variables import Boolean, Integer, Real, String

_TYPES = {"Real": Real, "Integer": Integer, "Boolean": Boolean, "String": String}
# What an output without a start value reads as until the model computes it (None would raise
# in the getters' type conversion, an error logged with its traceback at every read).
_FALLBACK = {"Real": math.nan, "Integer": 0, "Boolean": False, "String": ""}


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

    @guarded(None)
    def set_real(self, vrs, values):
        return super().set_real(vrs, values)

    @guarded(None)
    def set_integer(self, vrs, values):
        return super().set_integer(vrs, values)

    @guarded(None)
    def set_boolean(self, vrs, values):
        return super().set_boolean(vrs, values)

    @guarded(None)
    def set_string(self, vrs, values):
        return super().set_string(vrs, values)

    @guarded(None)
    def setup_experiment(self, start_time, stop_time, tolerance):
        self.start_time = float(start_time or 0.0)

    @guarded(None)
    def exit_initialization_mode(self):
        self.initialise()
        self.initialised = True

    @guarded(False)
    def do_step(self, current_time, step_size):
        return self.step(current_time, step_size)

    @guarded(None)
    def terminate(self):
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
        return {"values": dict(self.values), "initialised": self.initialised, "model": self.model_state()}

    @guarded(None)
    def _set_fmu_state(self, state):
        self.values = dict(state["values"])
        self.initialised = state["initialised"]
        self.restore_model_state(state["model"])
