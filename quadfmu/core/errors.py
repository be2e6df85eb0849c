"""Typed errors of the physics core.

The core raises these; adapters turn them into their own currency (the FMU into fmi2Error or
fmi2Discard with a logged reason, the bridge into a NACK, the CLI into a message).
"""

from __future__ import annotations


class QuadError(Exception):
    """Base class of every error the physics core raises on purpose."""


class ParameterError(QuadError, ValueError):
    """A model parameter is out of its valid range."""

    def __init__(self, name: str, value: object, reason: str) -> None:
        self.name = name
        self.value = value
        self.reason = reason
        super().__init__(f"parameter {name}={value!r}: {reason}")


class InputError(QuadError, ValueError):
    """An input or setpoint is not a finite number, or outside its range."""

    def __init__(self, name: str, value: object, reason: str = "must be a finite number") -> None:
        self.name = name
        self.value = value
        self.reason = reason
        super().__init__(f"input {name}={value!r}: {reason}")


class SingularityError(QuadError, ArithmeticError):
    """The ZYX Euler-angle formulation reached gimbal lock (|cos theta| too small)."""


class DivergenceError(QuadError, ArithmeticError):
    """The state became non-finite or left the physically plausible range."""
