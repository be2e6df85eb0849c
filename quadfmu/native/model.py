"""What of the core becomes C: the traced functions, and the tables the hand-written C reads.

Each `Traced` entry names a core function (or a composition the Vehicle performs, such as an
integrator kernel applied to a right-hand side) and the C signature it gets. The formulas are
never restated here: every entry calls the core, on symbolic values. The integrator kernels
(Euler, RK4, the Dormand-Prince try) are the very unrolled kernels the core runs, called with
the traced rhs, so one C function holds a whole RK4 step with the stages' common
subexpressions shared.

The tables (variables with value references and start values, the Params struct, parameter
range lists, divergence limits) are generated from quadfmu/fmu/variables.py, core/params.py
and core/vehicle.py, so the C never restates a number the Python defines.
"""

from __future__ import annotations

import inspect
import math
import types
from collections.abc import Callable
from dataclasses import dataclass, fields
from types import SimpleNamespace

from ..core import dynamics_el, dynamics_quat, integrators, params, vehicle
from ..core.attitude_pid import attitude_control
from ..core.ground import rest_on_ground_el, rest_on_ground_quaternion
from ..core.params import Params
from ..core.position_hold import position_setpoints
from ..core.rotors import clamp_rotor_speeds
from ..core.states import el_to_quaternion_state, quaternion_to_el_state
from ..fmu.variables import INITIAL_NAMES, QUAD_VARIABLES
from .emit_c import Argument, c_function, c_prototype, literal
from .tracer import Graph, SelectorBranch, TracingError, maximum, minimum, tracing

FORMULATIONS = {"el": dynamics_el, "quat": dynamics_quat}  # C suffix -> core module
WRENCH = Argument("wrench", 4)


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


def symbolic_params(graph: Graph, concrete: dict | None = None) -> Params:
    """A Params whose fields are the C expressions `p->name`, except the `concrete` selector
    values (validation skipped: there are no values)."""
    concrete = concrete or {}
    p = object.__new__(Params)
    for f in fields(Params):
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
        """The C text (variants and their dispatcher where the body branches on a selector) and
        the number of operations."""
        variants = self._variants({})
        if len(variants) == 1:
            return variants[0][1], variants[0][2]
        texts = [text for _, text, _ in variants] + [self._dispatcher([c for c, _, _ in variants])]
        return "\n".join(texts), sum(n for _, _, n in variants)

    def _variants(self, concrete: dict) -> list[tuple[dict, str, int]]:
        try:
            return [(concrete, *self._trace(concrete))]
        except SelectorBranch as branch:
            name = next(n for n in branch.names if n not in concrete)
            return [v for value in selectors()[name] for v in self._variants({**concrete, name: value})]

    def _variant_name(self, concrete: dict) -> str:
        return self.name + "".join(f"__{k}{int(v)}" for k, v in concrete.items())

    def _trace(self, concrete: dict) -> tuple[str, int]:
        graph = Graph({f"p->{n}": n for n in selectors() if n not in concrete})
        with tracing():
            p = symbolic_params(graph, concrete)
            args = [a.symbols(graph) for a in self.arguments]
            args = [s[0] if a.size == 1 else s for a, s in zip(self.arguments, args)]
            values = self.body(p, *args)
        name = self._variant_name(concrete)
        doc = self.doc + "".join(f", {k} = {v}" for k, v in concrete.items())
        return c_function(name, doc, list(self.arguments), list(self.results), _flatten(values), graph,
                          static=bool(concrete))

    def _dispatcher(self, variants: list[dict]) -> str:
        names = ", ".join(["p", *(a.name for a in self.arguments), *(r.name for r in self.results)])
        lines = [f"/* {self.doc}: the variant for the selector values in *p */", self.prototype()[:-1], "{"]
        for concrete in variants[:-1]:
            test = " && ".join(f"p->{k} == {int(v)}" for k, v in concrete.items())
            lines.append(f"    if ({test}) {{ {self._variant_name(concrete)}({names}); return; }}")
        lines += [f"    {self._variant_name(variants[-1])}({names});", "}"]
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
    funcs = [
        Traced(f"quad_rhs_{suffix}", f"{module.__name__}.make_rhs: d state / dt", (y, WRENCH), (Argument("dy", n),),
               lambda p, y, u: rhs(p)(y, u)),
        Traced(f"quad_euler_{suffix}", "integrators.euler_kernel over the rhs", (y, WRENCH, h), (out,),
               lambda p, y, u, h: integrators.euler_kernel(n)(rhs(p), y, u, h)),
        Traced(f"quad_semi_implicit_{suffix}", "integrators.semi_implicit_euler_step over the rhs", (y, WRENCH, h),
               (out,), lambda p, y, u, h: integrators.semi_implicit_euler_step(
                   rhs(p), y, u, h, module.VELOCITY_SLOTS, module.POSITION_SLOTS)),
        Traced(f"quad_rk4_{suffix}", "integrators.rk4_kernel over the rhs", (y, WRENCH, h), (out,),
               lambda p, y, u, h: integrators.rk4_kernel(n)(rhs(p), y, u, h)),
        Traced(f"quad_dopri_{suffix}", "integrators.dopri_kernel: one Dormand-Prince try",
               (y, WRENCH, h, Argument("k1", n), Argument("rtol"), Argument("atol")),
               (Argument("y_new", n), Argument("k7", n), Argument("scale")),
               lambda p, y, u, h, k1, rtol, atol: dopri(rhs(p), y, u, h, k1, rtol, atol)),
        Traced(f"quad_ground_{suffix}", f"ground.{ground.__name__}", (y,), (out, Argument("landed")),
               lambda p, y: ground(y)),
        Traced(f"quad_outputs_{suffix}", "Vehicle.outputs, in OUTPUT_VRS order",
               (y, WRENCH, Argument("omega_applied", 4), Argument("saturated"), Argument("landed")),
               (Argument("out", len(OUTPUT_NAMES)),),
               lambda p, y, u, w, s, landed: _outputs(p, module is dynamics_quat, y, u, w, s, landed)),
    ]
    if module is dynamics_quat:
        funcs.append(Traced("quad_normalise_quat", "dynamics_quat.normalise", (y,), (out,),
                            lambda p, y: dynamics_quat.normalise(y)))
    return funcs


OUTPUT_NAMES = tuple(v.name for v in QUAD_VARIABLES if v.causality == "output")


def _outputs(p, quaternion, state, wrench, omega, saturated, landed):
    fake = SimpleNamespace(params=p, quaternion=quaternion, state=tuple(state), wrench=tuple(wrench),
                           omega_applied=tuple(omega), saturated=saturated, landed=landed)
    out = vehicle.Vehicle.outputs(fake)
    if set(out) != set(OUTPUT_NAMES):
        raise TracingError(f"Vehicle.outputs and the FMU's outputs differ: {sorted(set(out) ^ set(OUTPUT_NAMES))}")
    return [out[name] for name in OUTPUT_NAMES]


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
        Traced("quad_rotor_wrench", "Vehicle._wrench (rotors.rotor_wrench): (T, tau) from speeds and efficiencies",
               (Argument("omega", 4), Argument("efficiency", 4)), (WRENCH,),
               lambda p, w, e: vehicle.Vehicle._wrench(SimpleNamespace(params=p), *w, SimpleNamespace(efficiency=e))),
        Traced("quad_attitude_control", "attitude_pid.attitude_control: one controller sample",
               (Argument("eta", 3), Argument("eta_dot", 3), Argument("eta_ref", 3), Argument("thrust_ref"),
                Argument("integral", 3), Argument("h")),
               (speeds, sat, Argument("integral_out", 3), Argument("wrench_command", 4)),
               lambda p, eta, deta, ref, thrust, integral, h: attitude_control(eta, deta, ref, thrust, integral, p, h)),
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


def header(funcs: list[Traced]) -> str:
    """quad_model.h: value references, the Params struct, limits, generated prototypes."""
    lines = ["/* Generated by quadfmu.native (from quadfmu/core and quadfmu/fmu/variables.py): do not edit. */",
             "#ifndef QUAD_MODEL_H", "#define QUAD_MODEL_H", "",
             f"#define QUAD_N_VARIABLES {len(QUAD_VARIABLES)}",
             f"#define QUAD_N_OUTPUTS {len(OUTPUT_NAMES)}", ""]
    lines += [f"#define VR_{_c_ident(v.name)} {i}" for i, v in enumerate(QUAD_VARIABLES)]
    lines += ["", "typedef struct {"]
    lines += [f"    {_param_ctype(f)} {f.name};" for f in fields(Params)]
    lines += ["} QuadParams;", "",
              "typedef enum { QUAD_REAL, QUAD_INTEGER, QUAD_BOOLEAN, QUAD_STRING } QuadType;",
              "typedef enum { QUAD_PARAMETER, QUAD_INPUT, QUAD_OUTPUT } QuadCausality;",
              "typedef struct { const char *name; QuadType type; QuadCausality causality; int fixed; double start; }"
              " QuadVariable;", "",
              "extern const QuadVariable QUAD_VARIABLES[QUAD_N_VARIABLES];",
              "extern const int QUAD_OUTPUT_VRS[QUAD_N_OUTPUTS];",
              "extern const int QUAD_INITIAL_VRS[12];",
              "extern const int QUAD_POSITIVE_VRS[];", "extern const int QUAD_N_POSITIVE;",
              "extern const int QUAD_NON_NEGATIVE_VRS[];", "extern const int QUAD_N_NON_NEGATIVE;",
              "extern const int QUAD_FINITE_VRS[];", "extern const int QUAD_N_FINITE;",
              "extern const int QUAD_MODES[];", "extern const int QUAD_N_MODES;",
              "void quad_params_from_values(const double *values, QuadParams *p);",
              "void quad_values_from_params(const QuadParams *p, double *values);", "",
              f"#define QUAD_PI {literal(math.pi)}",
              f"#define QUAD_SINGULARITY_COS {literal(params.SINGULARITY_COS)}",
              f"#define QUAD_MAX_POSITION {literal(vehicle.MAX_POSITION)}",
              f"#define QUAD_MAX_SPEED {literal(vehicle.MAX_SPEED)}",
              f"#define QUAD_MAX_RATE {literal(vehicle.MAX_RATE)}",
              f"#define QUAD_N_FORMULATIONS {len(params.FORMULATIONS)}",
              f"#define QUAD_N_INTEGRATORS {len(params.INTEGRATORS)}",
              f"#define QUAD_RK45_MAX_STEPS {_default(integrators.rk45_advance, 'max_steps')}", ""]
    lines += [f.prototype() for f in funcs]
    lines += ["", "#endif", ""]
    return "\n".join(lines)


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
    for c_name, names in (("POSITIVE", params._POSITIVE), ("NON_NEGATIVE", params._NON_NEGATIVE)):
        lines.append(f"const int QUAD_{c_name}_VRS[] = {{" + ", ".join(str(vr[n]) for n in names) + "};")
        lines.append(f"const int QUAD_N_{c_name} = {len(names)};")
    finite = [f.name for f in fields(Params) if f.name not in ("formulation", "integrator", "ground_contact")]
    lines.append("const int QUAD_FINITE_VRS[] = {" + ", ".join(str(vr[n]) for n in finite) + "};")
    lines.append(f"const int QUAD_N_FINITE = {len(finite)};")
    lines.append("const int QUAD_MODES[] = {" + ", ".join(str(m) for m in vehicle.MODES) + "};")
    lines.append(f"const int QUAD_N_MODES = {len(vehicle.MODES)};")
    lines.append("void quad_params_from_values(const double *values, QuadParams *p)")
    lines.append("{")
    for f in fields(Params):
        if f.name not in vr:
            raise TracingError(f"Params.{f.name} is not an FMU variable")
        cast = "" if _param_ctype(f) == "double" else "(int)"
        lines.append(f"    p->{f.name} = {cast}values[VR_{_c_ident(f.name)}];")
    lines.append("}")
    lines.append("void quad_values_from_params(const QuadParams *p, double *values)")
    lines.append("{")
    lines += [f"    values[VR_{_c_ident(f.name)}] = p->{f.name};" for f in fields(Params)]
    lines.append("}")
    return "\n".join(lines) + "\n"


def _default(fn, name: str):
    return inspect.signature(fn).parameters[name].default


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
    funcs = traced_functions()
    source, _ = model_source(funcs)
    return {"quad_model.h": header(funcs), "quad_model.c": source}

