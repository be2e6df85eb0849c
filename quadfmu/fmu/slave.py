"""The quad.fmu slave: maps the variable table (docs/fmu.md) to the physics core's Vehicle, nothing else."""

from __future__ import annotations

from dataclasses import fields

from ..core import InitialConditions, Inputs, Params, QuadError, Vehicle, cosim
from ..core.sensors import SensorConfig
from ..core.vehicle import OutputView
from .adapter import TableSlave
from .variables import INITIAL_NAMES, QUAD_VARIABLES

_PARAM_NAMES = tuple(f for f in Params.__dataclass_fields__)
_SENSOR_NAMES = tuple(f.name for f in fields(SensorConfig))
_NO_VALUE = {"Real": float("nan"), "Boolean": False, "Integer": 0}


class QuadSlave(TableSlave):
    """Quadcopter of Coleman (2022), corrected (docs/model.md), as an FMI 2.0 Co-Simulation slave."""

    VARIABLES = QUAD_VARIABLES
    MODEL_NAME = "quad"
    description = "Quadcopter: corrected Euler-Lagrange / quaternion dynamics with attitude PID"
    author = "quadfmu"

    def __init__(self, **kwargs) -> None:
        super().__init__(**kwargs)
        self.start_time = 0.0
        self.vehicle: Vehicle | None = None
        self.fault = ""  # why the instance cannot step; set at initialisation
        self.params_dirty = False
        self.cache: OutputView | None = None  # the outputs of the current state, computed as read
        self.outputs_names = {v.name for v in QUAD_VARIABLES if v.causality == "output"}

    # --- variables ----------------------------------------------------------------------
    def read(self, name):
        if name not in self.outputs_names:
            return self.values[name]
        if self.cache is None:
            try:
                vehicle = self.vehicle or self._build_vehicle()
            except QuadError:  # no valid model (the reason is logged at initialisation): no values
                return _NO_VALUE[self.table[name].type]
            self.cache = vehicle.output_view()
        return self.cache[name]

    def write(self, name, value):
        self.values[name] = value
        if self.initialised and self.table[name].causality == "parameter":
            self.params_dirty = True
        if not self.initialised:
            self.cache = None

    def _params(self) -> Params:
        return Params(**{n: self.values[n] for n in _PARAM_NAMES})

    def _build_vehicle(self, params: Params | None = None, control_start_time: float | None = None) -> Vehicle:
        v = [float(self.values[n]) for n in INITIAL_NAMES]
        initial = InitialConditions(tuple(v[0:3]), tuple(v[3:6]), tuple(v[6:9]), tuple(v[9:12]))
        if control_start_time is None:
            control_start_time = float(self.values["control_start_time"])
        sensors = SensorConfig(**{n: self.values[n] for n in _SENSOR_NAMES})
        return Vehicle(params or self._params(), initial, control_start_time, self.start_time, sensors)

    def _inputs(self) -> Inputs:
        g = self.values
        return Inputs(
            mode=g["mode"],
            omega=(g["omega1"], g["omega2"], g["omega3"], g["omega4"]),
            eta_ref=(g["phi_ref"], g["theta_ref"], g["psi_ref"]),
            thrust_ref=g["thrust_ref"],
            position_ref=(g["x_ref"], g["y_ref"], g["z_ref"]),
            efficiency=(g["efficiency1"], g["efficiency2"], g["efficiency3"], g["efficiency4"]),
            motors=(g["motor1"], g["motor2"], g["motor3"], g["motor4"]),
            wind=(g["wind_x"], g["wind_y"], g["wind_z"]),
        )

    # --- lifecycle ----------------------------------------------------------------------
    def initialise(self) -> None:
        self.cache = None
        try:
            self.vehicle = self._build_vehicle()
            self.fault = ""
        except QuadError as error:
            self.vehicle = None
            self.fault = cosim.SETUP_FAULT.format(error=error)
            self.log_error(self.fault)

    def step(self, current_time: float, step_size: float) -> bool:
        if self.vehicle is None:
            self.log_error(self.fault or "doStep before initialisation")
            return False
        if self.params_dirty:
            try:
                self.vehicle.set_params(self._params())
            except QuadError as error:
                self.log_error(cosim.PARAMETER_CHANGE.format(error=error))
                for name in _PARAM_NAMES:  # keep the parameters the model still runs with
                    self.values[name] = getattr(self.vehicle.params, name)
                self.params_dirty = False
                return False
            self.params_dirty = False
            self.vehicle.control_start_time = float(self.values["control_start_time"])
        try:
            self.vehicle.advance(self._inputs(), step_size)
        except QuadError as error:
            self.log_error(cosim.STEP_FAILED.format(t=current_time, error=error))
            return False
        finally:
            self.cache = None
        return True

    # --- FMU state ----------------------------------------------------------------------
    def model_state(self):
        return {
            "vehicle": None if self.vehicle is None else self.vehicle.snapshot(),
            "fault": self.fault, "start_time": self.start_time,
            "params": None if self.vehicle is None else {n: getattr(self.vehicle.params, n) for n in _PARAM_NAMES},
            "control_start_time": None if self.vehicle is None else self.vehicle.control_start_time,
        }

    def restore_model_state(self, state) -> None:
        self.fault = state["fault"]
        self.start_time = state["start_time"]
        self.cache = None
        self.params_dirty = False
        if state["vehicle"] is None:
            self.vehicle = None
            return
        # A new Vehicle with the state's parameters: this instance's may differ in fixed ones
        # (formulation, integrator, h), which set_params refuses, e.g. a state restored into
        # another instance. A tunable change set but not yet applied stays pending.
        params = Params(**state["params"])
        vehicle = self._build_vehicle(params, state["control_start_time"])
        shape = len(vehicle.state)
        vehicle.restore(state["vehicle"])
        if len(vehicle.state) != shape or not all(isinstance(v, float) for v in vehicle.state):
            raise ValueError(f"the vehicle state needs {shape} floats, got {state['vehicle']['state']!r:.80}")
        vehicle.outputs()  # every output computes from it
        self.vehicle = vehicle
        self.params_dirty = (any(self.values[n] != getattr(params, n) for n in _PARAM_NAMES)
                             or self.values["control_start_time"] != state["control_start_time"])
