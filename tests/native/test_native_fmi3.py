"""quad_native_fmi3.fmu, the FMI 3.0 build: the FMI 2.0 build's variables, units and start values,
valid, simulated by fmpy, bit for bit the FMI 2.0 build's results over the scenario matrix, its
state saved, restored and serialized; what FMI 3.0 offers and quad_native has not (event mode,
early return, other types) is refused with a logged reason."""

from __future__ import annotations

import numpy as np
import pytest
from fmpy import extract, read_model_description
from fmpy.fmi1 import FMICallException
from fmpy.fmi3 import FMU3Slave
from fmpy.validation import validate_fmu
from test_native_vs_quad import MATRIX, matrix_case, run_sampled, sampled

from quadfmu.cli import main
from quadfmu.native.build import build_native

FMI3_TYPES = {"Real": "Float64", "Integer": "Int32", "Boolean": "Boolean"}
FMI_ERROR = 3


@pytest.fixture(scope="module")
def fmi3_fmu(native_fmu, tmp_path_factory):  # native_fmu: skips without a C compiler; its binary is reused
    return build_native(tmp_path_factory.mktemp("fmi3") / "quad_native_fmi3.fmu", 3)


@pytest.fixture(scope="module")
def fmi3_dir(fmi3_fmu):
    return extract(str(fmi3_fmu))


class Quad3:
    """One FMI 3.0 instance of quad_native, driven step by step, its messages recorded."""

    def __init__(self, fmu, unzipdir: str, **instantiate) -> None:
        self.md = read_model_description(str(fmu))
        self.vars = {v.name: v for v in self.md.modelVariables}
        self.outputs = [v.name for v in self.md.modelVariables if v.causality == "output"]
        self.messages: list[tuple[int, str]] = []
        self.slave = FMU3Slave(guid=self.md.guid, unzipDirectory=unzipdir, modelIdentifier="quad_native",
                               instanceName="fmi3")
        self.slave.instantiate(loggingOn=True, logMessage=self._log, **instantiate)
        self.t, self.n = 0.0, 0

    def _log(self, env, status, category, message) -> None:
        self.messages.append((status, message.decode()))

    def set(self, **values) -> None:
        for name, value in values.items():
            v = self.vars[name]
            setter = {"Float64": self.slave.setFloat64, "Int32": self.slave.setInt32,
                      "Boolean": self.slave.setBoolean}[v.type]
            setter([v.valueReference], [value if v.type != "Int32" else int(value)])

    def get(self, *names) -> list:
        getters = {"Float64": self.slave.getFloat64, "Int32": self.slave.getInt32, "Boolean": self.slave.getBoolean}
        return [getters[self.vars[n].type]([self.vars[n].valueReference])[0] for n in names]

    def start(self, **values) -> Quad3:
        self.slave.enterInitializationMode(startTime=0.0)
        self.set(**values)
        self.slave.exitInitializationMode()
        return self

    def step(self, dt: float) -> tuple:
        nxt = (self.n + 1) * dt
        result = self.slave.doStep(self.t, nxt - self.t)
        self.t, self.n = nxt, self.n + 1
        return result

    def free(self) -> None:
        self.slave.terminate()
        self.slave.freeInstance()


def test_valid_with_the_fmi2_builds_variables_units_and_starts(fmi3_fmu, native_fmu):
    assert validate_fmu(str(fmi3_fmu)) == []
    three, two = read_model_description(str(fmi3_fmu)), read_model_description(str(native_fmu))
    assert three.fmiVersion == "3.0" and three.guid == two.guid  # the instantiationToken: the same library
    fields = ("name", "valueReference", "causality", "variability", "initial", "unit", "start", "description")
    expected = [tuple(getattr(v, f) for f in fields) + (FMI3_TYPES[v.type],) for v in two.modelVariables]
    got = [tuple(getattr(v, f) for f in fields) + (v.type,) for v in three.modelVariables if v.name != "time"]
    assert got == expected
    time = next(v for v in three.modelVariables if v.name == "time")
    assert (time.causality, time.valueReference) == ("independent", len(two.modelVariables))
    assert {t for *_, t in got} == {"Float64", "Int32", "Boolean"}
    assert [(u.name, repr(u.baseUnit)) for u in three.unitDefinitions] == \
           [(u.name, repr(u.baseUnit)) for u in two.unitDefinitions]
    assert [u.variable.name for u in three.outputs] == [u.variable.name for u in two.outputs]
    cs = three.coSimulation
    assert cs.canGetAndSetFMUstate and cs.canSerializeFMUstate and not cs.needsExecutionTool  # fmpy's spelling
    assert not cs.hasEventMode and not cs.canReturnEarlyAfterIntermediateUpdate


def run_sampled3(fmu, unzipdir: str, start: dict, dt: float, stop: float, every: int) -> dict:
    """run_sampled (tests/native/test_native_vs_quad.py) through the FMI 3.0 API, checking every step."""
    quad = Quad3(fmu, unzipdir).start(**start)

    def no_event_and_at_its_end(reached) -> None:
        assert reached == (False, False, False, pytest.approx(quad.t))

    try:
        return sampled(quad, dt, stop, every, no_event_and_at_its_end)
    finally:
        quad.free()


@pytest.mark.parametrize("mode,formulation,integrator,dt", MATRIX)
def test_matrix_bit_for_bit_the_fmi2_build(fmi3_fmu, fmi3_dir, native_fmu, mode, formulation, integrator, dt):
    start, every = matrix_case(mode, formulation, integrator, dt), max(1, round(0.01 / dt))
    two = run_sampled(native_fmu, start, dt, 1.0, every)
    three = run_sampled3(fmi3_fmu, fmi3_dir, start, dt, 1.0, every)
    assert two.keys() == three.keys() and len(two["time"]) > 15
    for name in two:
        assert np.array_equal(two[name], three[name], equal_nan=True), name
    assert np.ptp(three["phi"]) + np.ptp(three["psi"]) > 0.01  # it moved


def test_fmpy_simulates_it_like_the_fmi2_build(fmi3_fmu, native_fmu):
    import fmpy

    start = {"phi0": 0.3, "mode": 2, "x_ref": 1.0, "integrator": 4, "h": 0.01, "rtol": 1e-8}
    three, two = (fmpy.simulate_fmu(str(f), stop_time=3.0, output_interval=0.01, start_values=start)
                  for f in (fmi3_fmu, native_fmu))
    assert three.dtype.names == two.dtype.names
    for name in two.dtype.names:
        assert np.array_equal(three[name], two[name]), name
    assert three["x"][-1] > 0.5


def run_on(quad: Quad3, steps: int) -> list:
    rows = []
    for _ in range(steps):
        quad.step(0.01)
        rows.append(quad.get("x", "phi", "psi", "saturated"))
    return rows


def test_state_saved_restored_and_serialized_bit_exactly(fmi3_fmu, fmi3_dir):
    quad = Quad3(fmi3_fmu, fmi3_dir).start(phi0=0.4, mode=2, x_ref=1.0)
    try:
        for _ in range(50):
            quad.step(0.01)
        state = quad.slave.getFMUState()
        blob = quad.slave.serializeFMUState(state)
        clock = quad.t, quad.n
        first = run_on(quad, 50)
        quad.slave.setFMUState(state)
        quad.t, quad.n = clock
        assert run_on(quad, 50) == first
        restored = quad.slave.deserializeFMUState(blob)
        quad.slave.setFMUState(restored)
        quad.t, quad.n = clock
        assert run_on(quad, 50) == first
        quad.slave.freeFMUState(restored)
        quad.slave.freeFMUState(state)
        assert first[-1] != first[0]
        with pytest.raises(FMICallException) as refused:
            quad.slave.deserializeFMUState(bytes(range(256)) * 4)
        assert refused.value.status == FMI_ERROR
        assert quad.messages[-1][0] == FMI_ERROR and "DeSerializeFMUstate" in quad.messages[-1][1]
    finally:
        quad.free()


def test_event_mode_and_what_quad_native_lacks_are_refused_with_a_reason(fmi3_fmu, fmi3_dir):
    with pytest.raises(Exception, match="Failed to instantiate"):
        Quad3(fmi3_fmu, fmi3_dir, eventModeUsed=True)
    quad = Quad3(fmi3_fmu, fmi3_dir, earlyReturnAllowed=True).start(phi0=0.2)
    try:
        # early return is allowed by the importer, never taken: every step ends where it was asked to
        assert quad.step(0.25) == (False, False, False, 0.25)
        assert quad.get("time") == [0.25]
        for call in (quad.slave.enterEventMode, quad.slave.enterStepMode,
                     lambda: quad.slave.getFloat32([quad.vars["x"].valueReference]),
                     lambda: quad.slave.setFloat64([quad.vars["time"].valueReference], [1.0]),
                     lambda: quad.slave.setFloat64([quad.vars["x"].valueReference], [1.0]),
                     lambda: quad.slave.setInt32([quad.vars["x"].valueReference], [1])):
            before = len(quad.messages)
            with pytest.raises(FMICallException) as refused:
                call()
            assert refused.value.status == FMI_ERROR
            assert len(quad.messages) == before + 1 and quad.messages[-1][0] == FMI_ERROR, quad.messages[before:]
        texts = [text for _, text in quad.messages]
        assert any("no event mode" in t for t in texts) and any("Float32" in t for t in texts)
        assert any("independent variable" in t for t in texts) and any("is an output" in t for t in texts)
        assert any("is of type Real" in t for t in texts)
        assert quad.step(0.25)[3] == 0.5  # still stepping after the refusals
    finally:
        quad.free()


def test_cli_builds_it_and_refuses_fmi3_for_the_python_fmus(tmp_path, capsys):
    assert main(["build", "--native", "--fmi-version", "3", "--host-only", "-o", str(tmp_path)]) == 0
    assert (tmp_path / "quad_native_fmi3.fmu").is_file()
    assert read_model_description(str(tmp_path / "quad_native_fmi3.fmu")).fmiVersion == "3.0"
    assert main(["build", "--fmi-version", "3", "-o", str(tmp_path)]) == 2
    assert "only quad_native (--native) is built for FMI 3.0" in capsys.readouterr().err
