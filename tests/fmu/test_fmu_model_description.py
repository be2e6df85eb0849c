"""quad.fmu's modelDescription.xml: valid for fmpy, complete, stable, and true to its contract (docs/fmu.md)."""

from __future__ import annotations

import dataclasses
import subprocess
import sys
import zipfile
from pathlib import Path
from xml.etree import ElementTree as ET

import pytest
from fmpy.validation import validate_fmu

from quadfmu.fmu.build import build_fmu, build_quad, quad_spec

FMPY = str(Path(sys.executable).with_name("fmpy"))

# The FMU's public variables: name -> (type, causality, unit, default); unit "1" is the
# dimensionless unit of a Real, None for Integer/Boolean.
_P, _I, _O = "parameter", "input", "output"
CONTRACT: dict[str, tuple] = {
    "m": ("Real", _P, "kg", 0.468), "g": ("Real", _P, "m/s2", 9.81), "l": ("Real", _P, "m", 0.225),
    "k": ("Real", _P, "N.s2", 2.98e-6), "b": ("Real", _P, "N.m.s2", 1.14e-7),
    "Ixx": ("Real", _P, "kg.m2", 4.856e-3), "Iyy": ("Real", _P, "kg.m2", 4.856e-3),
    "Izz": ("Real", _P, "kg.m2", 8.801e-3), "omega_max": ("Real", _P, "rad/s", 1000.0),
    "kp": ("Real", _P, "1/s2", 8.0), "ki": ("Real", _P, "1/s3", 5.5), "kd": ("Real", _P, "1/s", 4.0),
    **{n: ("Real", _P, "m", 0.0) for n in ("x0", "y0", "z0")},
    **{n: ("Real", _P, "m/s", 0.0) for n in ("vx0", "vy0", "vz0")},
    **{n: ("Real", _P, "rad", 0.0) for n in ("phi0", "theta0", "psi0")},
    **{n: ("Real", _P, "rad/s", 0.0) for n in ("dphi0", "dtheta0", "dpsi0")},
    "control_start_time": ("Real", _P, "s", 0.0),
    "formulation": ("Integer", _P, None, 1), "integrator": ("Integer", _P, None, 3),
    "h": ("Real", _P, "s", 0.001), "rtol": ("Real", _P, "1", 1e-6), "ground_contact": ("Boolean", _P, None, False),
    "mode": ("Integer", _I, None, 1),
    **{f"omega{i}": ("Real", _I, "rad/s", 0.0) for i in range(1, 5)},
    **{n: ("Real", _I, "rad", 0.0) for n in ("phi_ref", "theta_ref", "psi_ref")},
    "thrust_ref": ("Real", _I, "N", 0.0),
    **{n: ("Real", _I, "m", 0.0) for n in ("x_ref", "y_ref", "z_ref")},
    **{f"efficiency{i}": ("Real", _I, "1", 1.0) for i in range(1, 5)},
    **{n: ("Real", _O, "m", None) for n in ("x", "y", "z")},
    **{n: ("Real", _O, "m/s", None) for n in ("vx", "vy", "vz")},
    **{n: ("Real", _O, "rad", None) for n in ("phi", "theta", "psi")},
    **{n: ("Real", _O, "rad/s", None) for n in ("dphi", "dtheta", "dpsi", "p", "q", "r")},
    **{n: ("Real", _O, "1", None) for n in ("qw", "qx", "qy", "qz")},
    **{f"omega{i}_out": ("Real", _O, "rad/s", None) for i in range(1, 5)},
    "thrust": ("Real", _O, "N", None),
    **{n: ("Real", _O, "N.m", None) for n in ("tau_x", "tau_y", "tau_z")},
    **{f"rotor{i}_{a}": ("Real", _O, "m", None) for i in range(1, 5) for a in "xyz"},
    "energy": ("Real", _O, "J", None),
    "saturated": ("Boolean", _O, None, None), "landed": ("Boolean", _O, None, None),
    # plant mode: frame, motors, sensors for external autopilots
    "frame": ("Integer", _P, None, 1), "motor_tau_up": ("Real", _P, "s", 0.0), "motor_tau_down": ("Real", _P, "s", 0.0),
    "sensor_noise": ("Boolean", _P, None, False), "seed": ("Integer", _P, None, 0),
    **{f"motor{i}": ("Real", _I, "1", 0.0) for i in range(1, 5)},
    **{n: ("Real", _O, "m/s2", None) for n in ("acc_x", "acc_y", "acc_z")},
    **{n: ("Real", _O, "rad/s", None) for n in ("gyro_x", "gyro_y", "gyro_z")},
    **{n: ("Real", _O, "T", None) for n in ("mag_x", "mag_y", "mag_z")},
    "baro_pressure": ("Real", _O, "Pa", None), "baro_temperature": ("Real", _O, "K", None),
    "gps_lat": ("Real", _O, "deg", None), "gps_lon": ("Real", _O, "deg", None), "gps_alt": ("Real", _O, "m", None),
    **{n: ("Real", _O, "m/s", None) for n in ("gps_vn", "gps_ve", "gps_vd")},
    # air: every effect off at its default
    "rotor_drag": ("Real", _P, "kg", 0.0),
    **{f"drag_area_{a}": ("Real", _P, "m2", 0.0) for a in "xyz"},
    "air_density": ("Real", _P, "kg/m3", 1.225),
    "turbulence_intensity": ("Real", _P, "m/s", 0.0), "turbulence_intensity_z": ("Real", _P, "m/s", 0.0),
    "turbulence_length": ("Real", _P, "m", 68.0), "turbulence_length_z": ("Real", _P, "m", 10.0),
    "turbulence_airspeed": ("Real", _P, "m/s", 5.0), "turbulence_seed": ("Integer", _P, None, 0),
    "rotor_radius": ("Real", _P, "m", 0.0), "rotor_height": ("Real", _P, "m", 0.1),
    **{f"wind_{a}": ("Real", _I, "m/s", 0.0) for a in "xyz"},
    **{f"gust_{a}": ("Real", _O, "m/s", None) for a in "xyz"},
    **{f"drag_{a}": ("Real", _O, "N", None) for a in "xyz"},
    "ground_effect_gain": ("Real", _O, "1", None),
}
FIXED = {"formulation", "integrator", "h", "rtol", "ground_contact", "frame", "sensor_noise", "seed",
         "turbulence_seed"}
TUNABLE = {"m", "g", "l", "k", "b", "Ixx", "Iyy", "Izz", "omega_max", "kp", "ki", "kd", "control_start_time",
           "rotor_drag", "drag_area_x", "turbulence_intensity", "rotor_radius"}
# SI decomposition (kg, m, s, rad exponents) of every unit the contract names.
SI = {
    "1": {}, "kg": {"kg": 1}, "m": {"m": 1}, "s": {"s": 1}, "rad": {"rad": 1}, "m/s": {"m": 1, "s": -1},
    "m/s2": {"m": 1, "s": -2}, "rad/s": {"rad": 1, "s": -1}, "N": {"kg": 1, "m": 1, "s": -2},
    "N.m": {"kg": 1, "m": 2, "s": -2}, "J": {"kg": 1, "m": 2, "s": -2}, "N.s2": {"kg": 1, "m": 1},
    "N.m.s2": {"kg": 1, "m": 2}, "kg.m2": {"kg": 1, "m": 2}, "1/s": {"s": -1}, "1/s2": {"s": -2},
    "1/s3": {"s": -3}, "T": {"kg": 1, "s": -2, "A": -1}, "Pa": {"kg": 1, "m": -1, "s": -2}, "K": {"K": 1},
    "deg": {"rad": 1},
    "m2": {"m": 2}, "kg/m3": {"kg": 1, "m": -3},
}


def _xml(fmu: Path) -> ET.Element:
    with zipfile.ZipFile(fmu) as z:
        return ET.fromstring(z.read("modelDescription.xml"))


@pytest.fixture(scope="module")
def md(quad_fmu) -> ET.Element:
    return _xml(quad_fmu)


def _variables(md: ET.Element) -> list[ET.Element]:
    return md.find("ModelVariables").findall("ScalarVariable")


def test_fmpy_validate_fmu_reports_nothing(quad_fmu):
    assert validate_fmu(str(quad_fmu)) == []


@pytest.mark.slow
def test_fmpy_validate_command_reports_no_problems(quad_fmu):
    proc = subprocess.run([FMPY, "validate", str(quad_fmu)], capture_output=True, text=True, timeout=60)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    assert "No problems found" in proc.stdout, proc.stdout


def test_every_real_has_a_defined_unit_with_the_right_si_dimension(md):
    defined = {}
    for unit in md.find("UnitDefinitions").findall("Unit"):
        base = unit.find("BaseUnit")
        defined[unit.get("name")] = {} if base is None else {k: int(v) for k, v in base.attrib.items()
                                                             if k != "factor"}
    reals = [sv for sv in _variables(md) if sv.find("Real") is not None]
    assert len(reals) > 80
    for sv in reals:
        unit = sv.find("Real").get("unit")
        assert unit, f"{sv.get('name')} has no unit"
        assert unit in defined, f"{sv.get('name')}: unit {unit} not in UnitDefinitions"
    for name, exponents in defined.items():
        if name in SI:
            assert exponents == SI[name], f"unit {name}: BaseUnit {exponents}, expected {SI[name]}"


def test_every_variable_has_a_description(md):
    assert md.get("description")
    for sv in _variables(md):
        assert (sv.get("description") or "").strip(), f"{sv.get('name')} has no description"


def test_outputs_and_initial_unknowns_list_exactly_the_outputs(md):
    outputs = {i for i, sv in enumerate(_variables(md), start=1) if sv.get("causality") == "output"}
    structure = md.find("ModelStructure")
    listed = [int(u.get("index")) for u in structure.find("Outputs").findall("Unknown")]
    initial = [int(u.get("index")) for u in structure.find("InitialUnknowns").findall("Unknown")]
    assert len(outputs) == sum(1 for v in CONTRACT.values() if v[1] == _O)
    assert sorted(listed) == sorted(outputs) and len(listed) == len(set(listed))
    assert sorted(initial) == sorted(outputs) and len(initial) == len(set(initial))


def test_default_experiment_is_present(md):
    experiment = md.find("DefaultExperiment")
    assert experiment is not None
    start, stop, step = (float(experiment.get(a)) for a in ("startTime", "stopTime", "stepSize"))
    assert start == 0.0 and stop > start and 0.0 < step <= stop - start


def test_interface_md_names_causalities_units_and_defaults(md):
    found = {sv.get("name"): sv for sv in _variables(md)}
    missing = sorted(set(CONTRACT) - set(found))
    assert not missing, f"public variables missing from the FMU: {missing}"
    for name, (type_, causality, unit, default) in CONTRACT.items():
        sv = found[name]
        element = sv.find(type_)
        assert element is not None, f"{name}: expected type {type_}"
        assert sv.get("causality") == causality, f"{name}: causality {sv.get('causality')}"
        assert element.get("unit") == unit, f"{name}: unit {element.get('unit')}, expected {unit}"
        if default is None:
            assert element.get("start") is None, f"{name}: a calculated output has no start value"
        elif type_ == "Boolean":
            assert element.get("start") == ("true" if default else "false"), name
        elif type_ == "Integer":
            assert int(element.get("start")) == default, name
        else:
            assert float(element.get("start")) == pytest.approx(default, rel=1e-15), name
        if name in FIXED:
            assert sv.get("variability") == "fixed", f"{name} must be fixed"
        if name in TUNABLE:
            assert sv.get("variability") == "tunable", f"{name} must be tunable"


def test_value_references_are_unique(md):
    refs = [int(sv.get("valueReference")) for sv in _variables(md)]
    assert len(refs) == len(set(refs))


@pytest.mark.slow
def test_guid_is_stable_across_builds_of_the_same_tree_and_changes_with_it(tmp_path):
    a = build_quad(tmp_path / "a" / "quad.fmu")
    b = build_quad(tmp_path / "b" / "quad.fmu")
    guid_a, guid_b = _xml(a).get("guid"), _xml(b).get("guid")
    assert guid_a == guid_b, "two builds of one tree must carry one GUID"
    spec = dataclasses.replace(quad_spec(), default_experiment={"startTime": "0", "stopTime": "5", "stepSize": "0.01"})
    c = build_fmu(spec, tmp_path / "c" / "quad.fmu")
    assert _xml(c).get("guid") != guid_a, "a different FMU must get a different GUID"
