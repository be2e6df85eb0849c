"""The generator traces the core: what the core computes is what the C computes, shared
subexpressions once, and a change to a core formula shows up in the C without touching
quadfmu/native (the hook for drag, wind, motor lag and whatever comes next)."""

from __future__ import annotations

import math
import re
import subprocess

import pytest

from quadfmu.core import backend, dynamics_el
from quadfmu.native import model
from quadfmu.native.tracer import Graph, TracingError, tracing


def function_text(name: str) -> str:
    traced = next(f for f in model.traced_functions() if f.name == name)
    return traced.generate()[0]


def vacuum_variant(text: str) -> str:
    """The first variant of a function that has air variants: no drag, no ground effect."""
    return text.split("\n}\n")[0]


def test_common_subexpressions_are_computed_once():
    rhs, rk4 = vacuum_variant(function_text("quad_rhs_el")), vacuum_variant(function_text("quad_rk4_el"))
    # one rhs: sin and cos of phi, theta, psi once each; RK4: four stages, each its own angles
    assert len(re.findall(r"\bsin\(", rhs)) == 3 and len(re.findall(r"\bcos\(", rhs)) == 3
    assert len(re.findall(r"\bsin\(", rk4)) == 12
    # parameter-only subexpressions (Iyy - Izz, thrust / m ...) shared across the four stages
    assert rk4.count("p->Iyy - p->Izz") == 1
    # four rhs evaluations plus the stage updates (12 states x (3 stages x 2 + 6 final) + 2
    # step fractions) would be the count without sharing; the parameter-only nodes are shared
    n_rhs = len(re.findall(r"const (?:double|int) t\d+", rhs))
    n_rk4 = len(re.findall(r"const (?:double|int) t\d+", rk4))
    assert 3 * n_rhs < n_rk4 < 4 * n_rhs + 12 * 12 + 2


def test_constants_round_trip_exactly():
    dopri = function_text("quad_dopri_el")
    assert repr(19372 / 6561) in dopri and repr(-25360 / 2187) in dopri  # the tableau, as Python holds it


def test_python_control_flow_on_a_traced_value_is_refused_with_a_reason():
    g = Graph()
    x = g.var("x")
    with pytest.raises(TracingError, match="xm.where"):
        if x > 0.0:
            pass
    with pytest.raises(TracingError, match="needs a float"):
        math.sin(x)


def test_tracing_leaves_the_scalar_namespace_as_it_was():
    before = dict(vars(backend.SCALAR))
    with pytest.raises(RuntimeError), tracing():
        assert backend.SCALAR.sin(0.5) == math.sin(0.5)  # floats still work while tracing
        raise RuntimeError
    assert vars(backend.SCALAR) == before


@pytest.fixture
def changed_core(monkeypatch):
    """For a test that changes the core: model.generate() keeps its trace for the process (the
    core cannot change under a process but here), so it is traced again inside and after it."""
    model._generated.cache_clear()
    yield monkeypatch
    monkeypatch.undo()
    model._generated.cache_clear()


def test_a_new_core_term_reaches_the_c(changed_core):
    """A drag force added to the Euler-Lagrange rhs appears in every C
    function built on that rhs: the rhs, the four integrators."""
    original = dynamics_el.make_rhs

    def with_drag(p, xm=backend.SCALAR):
        rhs = original(p, xm)

        def dragged(s, wrench):
            d = list(rhs(s, wrench))
            d[3] = d[3] - 0.0123456789 * s[3] / p.m
            return tuple(d)

        return dragged

    changed_core.setattr(dynamics_el, "make_rhs", with_drag)
    for name in ("quad_rhs_el", "quad_euler_el", "quad_semi_implicit_el", "quad_rk4_el", "quad_dopri_el"):
        assert "0.0123456789" in function_text(name), name
    assert "0.0123456789" not in function_text("quad_rhs_quat")


def _struct_members(struct: str, text: str | None = None) -> set[str]:
    from pathlib import Path

    text = text or (Path(model.__file__).parent / "c" / "vehicle.h").read_text()
    body = re.search(r"typedef struct \{([^{}]*)\} " + struct + ";", text).group(1)
    body = re.sub(r"/\*.*?\*/", "", body, flags=re.S)
    # each declaration: a type, then names separated by commas (maybe with [sizes])
    return {re.sub(r"\[.*", "", part).split()[-1] for decl in body.split(";") if decl.strip()
            for part in decl.split(",")}


def test_the_hand_written_c_mirrors_the_cores_state_and_inputs():
    """vehicle.c's snapshot holds what Vehicle.snapshot() holds: when the core gains a state (a
    motor lag), this names what vehicle.h lacks. QuadInputs is generated from Inputs."""
    from dataclasses import fields

    from quadfmu.core import Inputs, Vehicle

    snapshot = set(Vehicle().snapshot())
    members = _struct_members("QuadSnapshot") | {"held"}  # held = has_held, held_speeds, held_saturated
    assert snapshot <= members, f"QuadSnapshot in vehicle.h lacks {sorted(snapshot - members)}"
    inputs = {f.name for f in fields(Inputs)}
    c_inputs = _struct_members("QuadInputs", model.generate()["quad_model.h"])
    assert inputs == c_inputs, f"QuadInputs in quad_model.h differs from Inputs: {sorted(inputs ^ c_inputs)}"


def test_a_branch_on_a_fixed_selector_becomes_variants_and_a_dispatcher(changed_core, tmp_path):
    """A formula with `if p.<selector>:` (the X frame's `if frame == X:` is one) is traced once
    per value, and a C dispatcher picks the variant; the sources still compile."""
    from quadfmu.core import vehicle
    from quadfmu.native.build import CFLAGS, compiler, write_sources

    original = vehicle.applied_wrench

    def branching(p, speeds, efficiency):
        thrust, tx, ty, tz = original(p, speeds, efficiency)
        if p.ground_contact:  # a Boolean selector: Python control flow on it
            return thrust, tx, ty, -tz
        return thrust, tx, ty, tz

    changed_core.setattr(vehicle, "applied_wrench", branching)
    text = function_text("quad_rotor_wrench")
    assert "static void quad_rotor_wrench__frame1__ground_contact0(" in text
    assert "static void quad_rotor_wrench__frame2__ground_contact1(" in text
    assert ("if (p->frame == 1 && p->ground_contact == 0) { quad_rotor_wrench__frame1__ground_contact0(p, omega, "
            "efficiency, wrench); return; }") in text
    sources = tmp_path / "sources"
    write_sources(sources)
    assert "quad_rotor_wrench__frame2__ground_contact1" in (sources / "quad_model.c").read_text()
    # the one file the change touches compiles, as the build compiles it (the others are as ever)
    subprocess.run([compiler(), *CFLAGS, "-c", "-I", str(sources), "-o", str(tmp_path / "quad_model.o"),
                    str(sources / "quad_model.c")], check=True)
    assert (tmp_path / "quad_model.o").stat().st_size > 10000


def test_every_message_reaches_the_c_as_a_format_that_prints_the_same_words():
    """model.MESSAGES as C format strings: printf (Python's % is C's) gives what str.format gives."""
    from quadfmu.core.limits import printf_template

    samples = {"h": 1e-12, "t": 0.30000000000000004, "last": 0.1, "stop": 0.05, "start": 1.0, "theta_deg": 89.99,
               "before_deg": 88.5, "cos": 1.2e-4, "dt": 0.01, "motor_min": 0.15, "error": "boom", "why": "no",
               "state": (0.0, float("nan")), "max_steps": 7}
    for name, template in model.MESSAGES.items():
        text, names = printf_template(template)
        # a field with a format takes the number; a bare one (%s) the text the C passes: Python's repr
        values = [samples[n] if spec or isinstance(samples[n], str) else repr(samples[n])
                  for n, spec in zip(names, _specs(template))]
        assert text % tuple(values) == template.format(**{n: samples[n] for n in names}), name
    assert '#define QUAD_STEP_CAP_REASON "needs more than 1000000 internal steps of h = %g s' in \
        model.generate()["quad_model.h"]


def _specs(template: str) -> list[str]:
    return [m.group(1) or "" for m in re.finditer(r"\{\w+(?::([^}]*))?\}", template)]


def test_the_c_names_the_codes_of_core_codes_not_numbers():
    from pathlib import Path

    from quadfmu.core.codes import Frame, Integrator, Mode

    header = model.generate()["quad_model.h"]
    for enum, prefix in ((Mode, "QUAD_MODE"), (Integrator, "QUAD_INTEGRATOR"), (Frame, "QUAD_FRAME")):
        for member in enum:
            assert f"{prefix}_{member.name} = {int(member)}" in header
    c = "".join((Path(model.__file__).parent / "c" / name).read_text() for name in ("vehicle.c", "fmi2_quad.c"))
    assert not re.findall(r"(?:mode|integrator|formulation|frame) [!=]= \d", c)
    assert not re.findall(r"case \d:", c)
