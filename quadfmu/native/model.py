"""What of the core becomes C: the traced functions, and the tables the hand-written C reads.

Each `Traced` entry names a core function (or a composition the Vehicle performs, such as an
integrator kernel applied to a right-hand side) and the C signature it gets. The formulas are
never restated here: every entry calls the core, on symbolic values. The integrator kernels
(Euler, RK4, the Dormand-Prince try) are the very unrolled kernels the core runs, called with
the traced rhs, so one C function holds a whole RK4 step with the stages' common
subexpressions shared.

The tables (variables with value references and start values, the Params and Inputs structs,
every range rule of params.py, sensors.py and vehicle.py, the enums of codes.py, the limits and
every message the core and the co-simulation rules of core/cosim.py give) are generated from
quadfmu/fmu/variables.py and the core, so the C never restates a number or a word the Python
defines.
"""

from __future__ import annotations

import functools
import json
import math
import types
from collections.abc import Callable
from dataclasses import dataclass, fields
from types import SimpleNamespace

import pymap3d

from ..core import aero, cosim, dynamics_el, dynamics_quat, frames, integrators, motors, params, turbulence, vehicle
from ..core.attitude_pid import attitude_control
from ..core.codes import Formulation, Frame, Integrator, Mode
from ..core.ground import rest_on_ground_el, rest_on_ground_quaternion
from ..core.limits import FINITE, OPS, Rule, printf_template
from ..core.params import Params
from ..core.position_hold import position_setpoints
from ..core.rotors import clamp_rotor_speeds
from ..core.sensors import SENSOR_RULES, SensorConfig, SensorModel
from ..core.states import el_to_quaternion_state, quaternion_to_el_state
from ..core.vehicle import Inputs
from ..fmu.variables import INITIAL_NAMES, QUAD_VARIABLES
from .emit_c import Argument, c_function, c_prototype, literal
from .tracer import Graph, SelectorBranch, TracingError, maximum, minimum, tracing

FORMULATIONS = {"el": dynamics_el, "quat": dynamics_quat}  # C suffix -> core module
WRENCH = Argument("wrench", 4)
# What the rhs takes (aero.py): the wrench, the air's velocity (ENU) and the sum of the rotor
# speeds; a variant without drag or ground effect reads the wrench only.
RHS_INPUT = Argument("u", 8)
# The sensors' state the outputs read (SensorModel): biases, this step's white noise, the GPS fix.
SENSOR_STATE = (("accel_bias", 3), ("gyro_bias", 3), ("imu_noise", 6), ("baro_noise", 1), ("mag_noise", 3),
                ("gps", 6))
N_SENSOR_STATE = sum(n for _, n in SENSOR_STATE)

WGS84 = pymap3d.Ellipsoid.from_name("wgs84")  # what sensors.gps_position converts on


def param_fields() -> tuple:
    """The fields of QuadParams: Params, then SensorConfig (fixed parameters of the sensors)."""
    return (*fields(Params), *fields(SensorConfig))


def _rhs_input(p, u):
    return u if aero.air_enabled(p) else u[:4]


def selectors() -> dict[str, tuple]:
    """Fixed Integer and Boolean parameters that formulas may branch on in Python (`if frame ==
    X:`), with every value they can take: the Integers params.py enumerates (FORMULATIONS for
    formulation, FRAMES for frame, ...) and the Booleans. A traced function that branches on one
    is traced once per value, and a C dispatcher picks the variant at run time."""
    found = {}
    for f in fields(Params):
        table = getattr(params, f.name.upper() + "S", None)
        if isinstance(table, dict):
            found[f.name] = tuple(sorted(table))
        elif f.type in ("bool", bool):
            found[f.name] = (False, True)
    return found


def symbolic_params(graph: Graph, concrete: dict | None = None, cls: type = Params):
    """A Params (or SensorConfig) whose fields are the C expressions `p->name`, except the
    `concrete` selector values (validation skipped: there are no values)."""
    concrete = concrete or {}
    p = object.__new__(cls)
    for f in fields(cls):
        value = concrete[f.name] if f.name in concrete else graph.var(f"p->{f.name}")
        object.__setattr__(p, f.name, value)
    return p


@dataclass(frozen=True)
class Traced:
    """One generated C function: `body(p, *argument symbols)` returns the results (nested
    tuples are flattened in order)."""

    name: str
    doc: str
    arguments: tuple[Argument, ...]
    results: tuple[Argument, ...]
    body: Callable

    def generate(self) -> tuple[str, int]:
        """The C text (variants and their dispatcher where the body branches on a selector or a
        parameter-only condition) and the number of operations. Variants that come out the same
        (drag on because of one coefficient or another) are written once."""
        variants = self._variants({})
        if len(variants) == 1:
            return variants[0][1], variants[0][2]
        texts, bodies, names, total = [], {}, [], 0
        for i, (concrete, text, n) in enumerate(variants):
            name = self.name + "".join(f"__{k}{int(v)}" for k, v in concrete.items() if isinstance(k, str))
            if any(not isinstance(k, str) for k in concrete):
                name += f"__v{i}"
            body = text.replace(f"void {self.name}(", "void @(", 1)
            if body in bodies:
                names.append((concrete, bodies[body]))
                continue
            bodies[body] = name
            texts.append(body.replace("void @(", f"static void {name}(", 1))
            names.append((concrete, name))
            total += n
        return "\n".join([*texts, self._dispatcher(names)]), total

    def _variants(self, concrete: dict) -> list[tuple[dict, str, int]]:
        try:
            return [(concrete, *self._trace(concrete))]
        except SelectorBranch as branch:
            if branch.condition is not None:
                key = ("?", branch.condition)
                return [v for value in (False, True) for v in self._variants({**concrete, key: value})]
            name = next(n for n in branch.names if n not in concrete)
            return [v for value in selectors()[name] for v in self._variants({**concrete, name: value})]

    def _trace(self, concrete: dict) -> tuple[str, int]:
        fixed = {k: v for k, v in concrete.items() if isinstance(k, str)}
        graph = Graph({f"p->{n}": n for n in selectors() if n not in fixed})
        graph.conditions = {k[1]: v for k, v in concrete.items() if not isinstance(k, str)}
        with tracing():
            p = symbolic_params(graph, fixed)
            args = [a.symbols(graph) for a in self.arguments]
            args = [s[0] if a.size == 1 else s for a, s in zip(self.arguments, args)]
            values = self.body(p, *args)
        doc = self.doc + "".join(f", {k} = {v}" for k, v in concrete.items() if isinstance(k, str))
        return c_function(self.name, doc, list(self.arguments), list(self.results), _flatten(values), graph)

    def _dispatcher(self, variants: list[tuple[dict, str]]) -> str:
        names = ", ".join(["p", *(a.name for a in self.arguments), *(r.name for r in self.results)])
        lines = [f"/* {self.doc}: the variant for the selector values and conditions in *p */",
                 self.prototype()[:-1], "{"]
        for concrete, name in variants[:-1]:
            tests = [f"p->{k} == {int(v)}" if isinstance(k, str) else f"{'' if v else '!'}{k[1]}"
                     for k, v in concrete.items()]
            lines.append(f"    if ({' && '.join(tests)}) {{ {name}({names}); return; }}")
        lines += [f"    {variants[-1][1]}({names});", "}"]
        return "\n".join(lines) + "\n"

    def prototype(self) -> str:
        return c_prototype(self.name, list(self.arguments), list(self.results))


def _flatten(values) -> list:
    if isinstance(values, (tuple, list)):
        return [leaf for v in values for leaf in _flatten(v)]
    return [values]


def _with_tracing_builtins(fn):
    """The same code with `max`/`min` resolving to the tracer's (the Dormand-Prince kernel's
    error norm uses the builtins on what are floats in the core)."""
    namespace = {**fn.__globals__, "max": maximum, "min": minimum}
    return types.FunctionType(fn.__code__, namespace, fn.__name__, fn.__defaults__, fn.__closure__)


def _formulation_functions(suffix: str, module) -> list[Traced]:
    n = len(module.STATE_NAMES)
    y, h, out = Argument("y", n), Argument("h"), Argument("y_out", n)

    def rhs(p):
        return module.make_rhs(p)

    dopri = _with_tracing_builtins(integrators.dopri_kernel(n))
    ground = rest_on_ground_el if module is dynamics_el else rest_on_ground_quaternion
    u = RHS_INPUT
    funcs = [
        Traced(f"quad_rhs_{suffix}", f"{module.__name__}.make_rhs: d state / dt", (y, u), (Argument("dy", n),),
               lambda p, y, u: rhs(p)(y, _rhs_input(p, u))),
        Traced(f"quad_euler_{suffix}", "integrators.euler_kernel over the rhs", (y, u, h), (out,),
               lambda p, y, u, h: integrators.euler_kernel(n)(rhs(p), y, _rhs_input(p, u), h)),
        Traced(f"quad_semi_implicit_{suffix}", "integrators.semi_implicit_euler_step over the rhs", (y, u, h),
               (out,), lambda p, y, u, h: integrators.semi_implicit_euler_step(
                   rhs(p), y, _rhs_input(p, u), h, module.VELOCITY_SLOTS, module.POSITION_SLOTS)),
        Traced(f"quad_rk4_{suffix}", "integrators.rk4_kernel over the rhs", (y, u, h), (out,),
               lambda p, y, u, h: integrators.rk4_kernel(n)(rhs(p), y, _rhs_input(p, u), h)),
        Traced(f"quad_dopri_{suffix}", "integrators.dopri_kernel: one Dormand-Prince try",
               (y, u, h, Argument("k1", n), Argument("rtol"), Argument("atol")),
               (Argument("y_new", n), Argument("k7", n), Argument("scale")),
               lambda p, y, u, h, k1, rtol, atol: dopri(rhs(p), y, _rhs_input(p, u), h, k1, rtol, atol)),
        Traced(f"quad_ground_{suffix}", f"ground.{ground.__name__}", (y,), (out, Argument("landed")),
               lambda p, y: ground(y)),
        Traced(f"quad_outputs_{suffix}", "Vehicle.outputs, in OUTPUT_VRS order",
               (y, WRENCH, Argument("omega_applied", 4), Argument("saturated"), Argument("landed"),
                Argument("sensor", N_SENSOR_STATE), Argument("air", 6)),
               (Argument("out", len(OUTPUT_NAMES)),),
               lambda p, y, u, w, s, landed, sensor, air: _outputs(p, module is dynamics_quat, y, u, w, s, landed,
                                                                   sensor, air)),
    ]
    if module is dynamics_quat:
        funcs.append(Traced("quad_normalise_quat", "dynamics_quat.normalise", (y,), (out,),
                            lambda p, y: dynamics_quat.normalise(y)))
    return funcs


OUTPUT_NAMES = tuple(v.name for v in QUAD_VARIABLES if v.causality == "output")


def _outputs(p, quaternion, state, wrench, omega, saturated, landed, sensor, air):
    """Vehicle.outputs on a stand-in Vehicle whose state is the arguments (the sensors' through
    SensorModel.readings, the air's through aero.air_outputs)."""
    graph = state[0].graph
    sensors = object.__new__(SensorModel)
    sensors.config = symbolic_params(graph, cls=SensorConfig)
    k = 0
    for name, size in SENSOR_STATE:
        setattr(sensors, name, sensor[k] if size == 1 else tuple(sensor[k:k + size]))
        k += size
    fake = SimpleNamespace(params=p, quaternion=quaternion, state=tuple(state), wrench=tuple(wrench),
                           omega_applied=tuple(omega), saturated=saturated, landed=landed != 0.0,
                           sensors=sensors, sensor_config=sensors.config, wind=tuple(air[0:3]), gust=tuple(air[3:6]),
                           _air=aero.air_enabled(p), _rhs=rhs_of(p, quaternion))
    fake._rhs_input = lambda w: vehicle.Vehicle._rhs_input(fake, w)
    fake.acceleration = lambda: vehicle.Vehicle.acceleration(fake)
    out = vehicle.Vehicle.outputs(fake)
    if set(out) != set(OUTPUT_NAMES):
        raise TracingError(f"Vehicle.outputs and the FMU's outputs differ: {sorted(set(out) ^ set(OUTPUT_NAMES))}")
    return [out[name] for name in OUTPUT_NAMES]


def rhs_of(p, quaternion):
    return (dynamics_quat if quaternion else dynamics_el).make_rhs(p)


def traced_functions() -> list[Traced]:
    """Every C function generated from the core."""
    el, quat = Argument("el", 12), Argument("q", 13)
    speeds, sat = Argument("speeds", 4), Argument("saturated")
    funcs = [f for suffix, module in FORMULATIONS.items() for f in _formulation_functions(suffix, module)]
    funcs += [
        Traced("quad_el_to_quat", "states.el_to_quaternion_state", (el,), (Argument("q_out", 13),),
               lambda p, s: el_to_quaternion_state(s)),
        Traced("quad_quat_to_el", "states.quaternion_to_el_state", (quat,), (Argument("el_out", 12),),
               lambda p, s: quaternion_to_el_state(s)),
        Traced("quad_clamp_rotor_speeds", "rotors.clamp_rotor_speeds to [0, omega_max]", (Argument("omega", 4),),
               (speeds, sat), lambda p, w: clamp_rotor_speeds(*w, p.omega_max)),
        Traced("quad_rotor_wrench", "vehicle.applied_wrench (rotors.rotor_wrench): (T, tau) from speeds, efficiencies",
               (Argument("omega", 4), Argument("efficiency", 4)), (WRENCH,),
               lambda p, w, e: vehicle.applied_wrench(p, w, e)),
        Traced("quad_attitude_control", "attitude_pid.attitude_control: one controller sample",
               (Argument("eta", 3), Argument("eta_dot", 3), Argument("eta_ref", 3), Argument("thrust_ref"),
                Argument("integral", 3), Argument("h")),
               (speeds, sat, Argument("integral_out", 3), Argument("wrench_command", 4)),
               lambda p, eta, deta, ref, thrust, integral, h: attitude_control(eta, deta, ref, thrust, integral, p, h)),
        Traced("quad_motor_speeds", "vehicle.open_loop_speeds in mode 3 (motors.rotor_speed_for_command)",
               (Argument("motors", 4),), (speeds, sat),
               lambda p, c: vehicle.open_loop_speeds(p, SimpleNamespace(mode=Mode.MOTORS, motors=c))),
        Traced("quad_lagged_speeds", "motors.lagged_speeds: first-order motor lag over h",
               (Argument("omega", 4), Argument("command", 4), Argument("h")), (speeds,),
               lambda p, w, c, h: motors.lagged_speeds(w, c, h, p.motor_tau_up, p.motor_tau_down)),
        Traced("quad_turbulence_coefficients", "turbulence.coefficients: the Dryden filters' exact step", (),
               (Argument("c", 12),), lambda p: turbulence.coefficients(p)),
        Traced("quad_turbulence_stationary", "turbulence.stationary_state", (Argument("noise", 5),),
               (Argument("z", 5),), lambda p, noise: turbulence.stationary_state(noise)),
        Traced("quad_turbulence_step", "turbulence.filter_step", (Argument("z", 5), Argument("noise", 5),
                                                                  Argument("c", 12)),
               (Argument("z_out", 5),), lambda p, z, noise, c: turbulence.filter_step(z, noise, c)),
        Traced("quad_gust", "turbulence.gust (Turbulence.gust_at)", (Argument("z", 5), Argument("wind_x"),
                                                                      Argument("wind_y")),
               (Argument("gust", 3),), lambda p, z, wx, wy: turbulence.gust(
                   z, p.turbulence_intensity, p.turbulence_intensity_z, wx, wy)),
        Traced("quad_position_setpoints", "position_hold.position_setpoints: (phi_ref, theta_ref, thrust)",
               (Argument("position", 3), Argument("velocity", 3), Argument("attitude", 3),
                Argument("position_ref", 3)), (Argument("setpoints", 3),),
               lambda p, x, v, a, ref: position_setpoints(x, v, a, ref, p)),
    ]
    return funcs


# --- tables ---------------------------------------------------------------------------------
def _c_ident(name: str) -> str:
    return name.replace(".", "_")


def _param_ctype(f) -> str:
    return "double" if f.type in ("float", float) else "int"


# Every message of the core and the co-simulation rules the C gives: C macro -> str.format template
# (printf_template: `{t:.6g}` is `%.6g`, a bare `{x}` is `%s`, Python's repr of x).
MESSAGES = {
    "QUAD_FINITE_REASON": FINITE,
    "QUAD_INERTIA_REASON": params.INERTIA_REASON, "QUAD_MOTOR_RANGE_REASON": params.MOTOR_RANGE_REASON,
    "QUAD_GROUND_EFFECT_REASON": params.GROUND_EFFECT_REASON,
    "QUAD_INITIAL_REASON": vehicle.INITIAL_REASON, "QUAD_FIXED_REASON": vehicle.FIXED_REASON,
    "QUAD_STEP_SIZE_REASON": vehicle.STEP_SIZE_REASON, "QUAD_STEP_CAP_REASON": vehicle.STEP_CAP_REASON,
    "QUAD_NOT_FINITE": vehicle.NOT_FINITE, "QUAD_BEYOND_BOUNDS": vehicle.BEYOND_BOUNDS,
    "QUAD_RATE_BEYOND": vehicle.RATE_BEYOND, "QUAD_NEAR_POLE_MESSAGE": vehicle.NEAR_POLE_MESSAGE,
    "QUAD_CROSSED_POLE": frames.CROSSED_POLE, "QUAD_AT_POLE": frames.AT_POLE,
    "QUAD_RK45_TOO_MANY": integrators.RK45_TOO_MANY.format(max_steps=integrators.RK45_MAX_STEPS),
    "QUAD_RK45_UNDERFLOW": integrators.RK45_UNDERFLOW,
    "QUAD_START_NOT_FINITE": cosim.START_NOT_FINITE, "QUAD_STOP_BEFORE_START": cosim.STOP_BEFORE_START,
    "QUAD_NOT_CONTINUING": cosim.NOT_CONTINUING, "QUAD_AFTER_STOP": cosim.AFTER_STOP,
    "QUAD_NOT_INITIALISED": cosim.NOT_INITIALISED, "QUAD_TERMINATED": cosim.TERMINATED,
    "QUAD_SETUP_FAULT": cosim.SETUP_FAULT, "QUAD_PARAMETER_CHANGE": cosim.PARAMETER_CHANGE,
    "QUAD_STEP_FAILED": cosim.STEP_FAILED, "QUAD_STEP_REFUSED": cosim.STEP_REFUSED,
}
CODES = {"QuadMode": (Mode, "QUAD_MODE"), "QuadFormulation": (Formulation, "QUAD_FORMULATION"),
         "QuadFrame": (Frame, "QUAD_FRAME"), "QuadIntegrator": (Integrator, "QUAD_INTEGRATOR")}
RULE_TABLES = {"QUAD_PARAM_RULES": params.PARAM_RULES, "QUAD_SENSOR_RULES": SENSOR_RULES,
               "QUAD_INPUT_RULES": vehicle.INPUT_RULES}
MAX_BOUNDS = 4  # values of a one_of rule the C table holds


def message_macros() -> list[str]:
    lines = []
    for name, template in MESSAGES.items():
        text, fields_ = printf_template(template)
        lines.append(f"#define {name} {json.dumps(text)}" + (f" /* {', '.join(fields_)} */" if fields_ else ""))
    return lines


def code_enums() -> list[str]:
    """The integer codes of core/codes.py as C enums: QUAD_MODE_POSITION = 2 and so on."""
    return [f"typedef enum {{ {', '.join(f'{prefix}_{m.name} = {int(m)}' for m in enum)} }} {c_name};"
            for c_name, (enum, prefix) in CODES.items()]


def inputs_struct() -> list[str]:
    """QuadInputs: the fields of core.vehicle.Inputs, a double per FMU variable (mode an int)."""
    lines = ["typedef struct {"]
    for f in fields(Inputs):
        names = vehicle.INPUT_VARIABLES[f.name]
        ctype = "int" if f.name == "mode" else "double"
        lines.append(f"    {ctype} {f.name}{f'[{len(names)}]' if f.type == 'tuple' else ''};")
    return [*lines, "} QuadInputs;"]


def header(funcs: list[Traced]) -> str:
    """quad_model.h: value references, the Params and Inputs structs, codes, rules, limits,
    messages, generated prototypes."""
    lines = ["/* Generated by quadfmu.native (from quadfmu/core and quadfmu/fmu/variables.py): do not edit. */",
             "#ifndef QUAD_MODEL_H", "#define QUAD_MODEL_H", "",
             f"#define QUAD_N_VARIABLES {len(QUAD_VARIABLES)}",
             f"#define QUAD_N_OUTPUTS {len(OUTPUT_NAMES)}", ""]
    lines += [f"#define VR_{_c_ident(v.name)} {i}" for i, v in enumerate(QUAD_VARIABLES)]
    lines += ["", "typedef struct {"]
    lines += [f"    {_param_ctype(f)} {f.name};" for f in param_fields()]
    lines += ["} QuadParams;", "", *inputs_struct(), "", *code_enums(), "",
              "typedef enum { QUAD_REAL, QUAD_INTEGER, QUAD_BOOLEAN, QUAD_STRING } QuadType;",
              "typedef enum { QUAD_PARAMETER, QUAD_INPUT, QUAD_OUTPUT } QuadCausality;",
              "typedef struct { const char *name; QuadType type; QuadCausality causality; int fixed; double start; }"
              " QuadVariable;",
              "/* core/limits.py's Rule: the variable `vr` must pass `op` against bound[0] (one_of: any of the",
              " * n_bound values; integer_in: [bound[0], bound[1])), else it is refused with `reason`. */",
              "typedef enum { " + ", ".join(f"QUAD_RULE_{_rule_op(op)}" for op in OPS) + " } QuadRuleOp;",
              f"typedef struct {{ int vr; QuadRuleOp op; int n_bound; double bound[{MAX_BOUNDS}]; "
              "const char *reason; }"
              " QuadRule;", "",
              "extern const QuadVariable QUAD_VARIABLES[QUAD_N_VARIABLES];",
              "extern const int QUAD_OUTPUT_VRS[QUAD_N_OUTPUTS];",
              "extern const int QUAD_INITIAL_VRS[12];",
              *(f"extern const QuadRule {name}[]; extern const int QUAD_N_{name[5:]};" for name in RULE_TABLES),
              "extern const int QUAD_FIXED_VRS[]; extern const int QUAD_N_FIXED;",
              "void quad_keep_sensor_config(const QuadParams *from, QuadParams *to);",
              "void quad_params_from_values(const double *values, QuadParams *p);",
              "void quad_values_from_params(const QuadParams *p, double *values);",
              "void quad_inputs_from_values(const double *values, QuadInputs *in);",
              "void quad_values_from_inputs(const QuadInputs *in, double *values);", "",
              f"#define QUAD_PI {literal(math.pi)}",
              f"#define QUAD_SINGULARITY_COS {literal(params.SINGULARITY_COS)}",
              f"#define QUAD_NEAR_POLE {literal(vehicle.NEAR_POLE)}",
              f"#define QUAD_MAX_POSITION {literal(vehicle.MAX_POSITION)}",
              f"#define QUAD_MAX_SPEED {literal(vehicle.MAX_SPEED)}",
              f"#define QUAD_MAX_RATE {literal(vehicle.MAX_RATE)}",
              f"#define QUAD_MAX_SUBSTEPS {literal(float(vehicle.MAX_SUBSTEPS))}",
              f"#define QUAD_INERTIA_TOLERANCE {literal(params.INERTIA_TOLERANCE)}",
              f"#define QUAD_COSIM_SLACK {literal(cosim.SLACK)}",
              f"#define QUAD_RK45_MAX_STEPS {integrators.RK45_MAX_STEPS}",
              f"#define QUAD_N_SENSOR_STATE {N_SENSOR_STATE}",
              f"#define QUAD_TURBULENCE_BLOCK {turbulence.BLOCK}",
              f"#define QUAD_TURBULENCE_NOISE_PER_STEP {turbulence.NOISE_PER_STEP}",
              f"#define QUAD_WGS84_A {literal(WGS84.semimajor_axis)}",
              f"#define QUAD_WGS84_B {literal(WGS84.semiminor_axis)}", "", *message_macros(), ""]
    lines += [f.prototype() for f in funcs]
    lines += ["", "#endif", ""]
    return "\n".join(lines)


def _rule_op(op: str) -> str:
    return {">": "GT", ">=": "GE", "<": "LT", "<=": "LE"}.get(op, op.upper())


def _rule_row(rule: Rule, vr: dict[str, int]) -> str:
    bounds = rule.bound if isinstance(rule.bound, tuple) else (rule.bound,)
    if len(bounds) > MAX_BOUNDS:
        raise TracingError(f"rule on {rule.name}: {len(bounds)} values, the C table holds {MAX_BOUNDS}")
    values = ", ".join(literal(float(b)) for b in bounds)
    return f"    {{VR_{_c_ident(rule.name)}, QUAD_RULE_{_rule_op(rule.op)}, {len(bounds)}, {{{values}}}, " \
           f"{json.dumps(rule.reason)}}},"


_TYPES = {"Real": "QUAD_REAL", "Integer": "QUAD_INTEGER", "Boolean": "QUAD_BOOLEAN", "String": "QUAD_STRING"}
_CAUSALITIES = {"parameter": "QUAD_PARAMETER", "input": "QUAD_INPUT", "output": "QUAD_OUTPUT"}


def _start(v) -> str:
    if v.start is None:
        return "NAN" if v.type == "Real" else "0"
    return literal(float(v.start))


def tables() -> str:
    """The C definitions of the tables declared in quad_model.h."""
    vr = {v.name: i for i, v in enumerate(QUAD_VARIABLES)}
    strings = [v.name for v in QUAD_VARIABLES if v.type == "String"]
    if strings:
        raise TracingError(f"quad_native has no String variables; the table has {strings}")
    lines = ["const QuadVariable QUAD_VARIABLES[QUAD_N_VARIABLES] = {"]
    for v in QUAD_VARIABLES:
        lines.append(f'    {{"{v.name}", {_TYPES[v.type]}, {_CAUSALITIES[v.causality]}, '
                     f'{int(v.variability == "fixed")}, {_start(v)}}},')
    lines.append("};")
    lines.append("const int QUAD_OUTPUT_VRS[QUAD_N_OUTPUTS] = {" + ", ".join(str(vr[n]) for n in OUTPUT_NAMES) + "};")
    lines.append("const int QUAD_INITIAL_VRS[12] = {" + ", ".join(str(vr[n]) for n in INITIAL_NAMES) + "};")
    for name, rules in RULE_TABLES.items():
        missing = [r.name for r in rules if r.name not in vr]
        if missing:
            raise TracingError(f"{name}: rules on {missing}, which are no FMU variables")
        lines += [f"const QuadRule {name}[] = {{", *(_rule_row(r, vr) for r in rules), "};",
                  f"const int QUAD_N_{name[5:]} = {len(rules)};"]
    lines.append("const int QUAD_FIXED_VRS[] = {" + ", ".join(str(vr[n]) for n in vehicle.FIXED_PARAMS) + "};")
    lines.append(f"const int QUAD_N_FIXED = {len(vehicle.FIXED_PARAMS)};")
    lines += ["void quad_inputs_from_values(const double *values, QuadInputs *in)", "{"]
    lines += _input_copies("in->{field}{index} = {cast}values[VR_{name}];")
    lines += ["}", "void quad_values_from_inputs(const QuadInputs *in, double *values)", "{"]
    lines += _input_copies("values[VR_{name}] = in->{field}{index};", cast=False)
    lines.append("}")
    lines.append("void quad_params_from_values(const double *values, QuadParams *p)")
    lines.append("{")
    for f in param_fields():
        if f.name not in vr:
            raise TracingError(f"Params.{f.name} is not an FMU variable")
        cast = "" if _param_ctype(f) == "double" else "(int)"
        lines.append(f"    p->{f.name} = {cast}values[VR_{_c_ident(f.name)}];")
    lines.append("}")
    lines.append("void quad_keep_sensor_config(const QuadParams *from, QuadParams *to)")
    lines.append("{")
    lines += [f"    to->{f.name} = from->{f.name};" for f in fields(SensorConfig)]
    lines.append("}")
    lines.append("void quad_values_from_params(const QuadParams *p, double *values)")
    lines.append("{")
    lines += [f"    values[VR_{_c_ident(f.name)}] = p->{f.name};" for f in param_fields()]
    lines.append("}")
    return "\n".join(lines) + "\n"


def _input_copies(pattern: str, cast: bool = True) -> list[str]:
    lines = []
    for f in fields(Inputs):
        names = vehicle.INPUT_VARIABLES[f.name]
        for i, name in enumerate(names):
            index = f"[{i}]" if f.type == "tuple" else ""
            lines.append("    " + pattern.format(field=f.name, index=index, name=_c_ident(name),
                                                 cast="(int)" if cast and f.name == "mode" else ""))
    return lines


def model_source(funcs: list[Traced]) -> tuple[str, dict[str, int]]:
    """quad_model.c: the tables and every traced function; also the node count per function."""
    parts = ["/* Generated by quadfmu.native (from quadfmu/core and quadfmu/fmu/variables.py): do not edit.",
             " * Every function below is a trace of the core function its comment names: one temporary per",
             " * operation Python performs, in Python's order (bit-identical doubles without FP contraction). */",
             "#include <math.h>", '#include "quad_model.h"', "", tables()]
    counts = {}
    for f in funcs:
        text, n = f.generate()
        parts.append(text)
        counts[f.name] = n
    return "\n".join(parts), counts


def generate() -> dict[str, str]:
    """{file name: text} of the generated sources."""
    return dict(_generated())


@functools.cache
def _generated() -> tuple[tuple[str, str], ...]:
    # Traced once a process (~4 s): the core it traces is the code this process runs, which does not
    # change under it; a build and each check of a cached FMU's tag (registry) need the same text.
    funcs = traced_functions()
    source, _ = model_source(funcs)
    return (("quad_model.h", header(funcs)), ("quad_model.c", source))

