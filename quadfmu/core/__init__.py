"""quadfmu's physics core: plain functions over numbers and arrays, no FMI, no I/O.

Everything inside uses relative imports only, so the builder can ship this package inside the
FMU under a private name that never collides with an installed quadfmu.
"""

from .errors import DivergenceError, InputError, ParameterError, QuadError, SingularityError
from .params import Params
from .vehicle import InitialConditions, Inputs, Vehicle

__all__ = [
    "DivergenceError", "InitialConditions", "InputError", "ParameterError", "Params", "QuadError",
    "SingularityError", "Vehicle", "Inputs",
]
