"""The FMI cross-check entry: fmpy's vendor-repository validation accepts it, and the reference
results are what a fresh simulation of the FMU with the input file gives."""

from __future__ import annotations

import numpy as np
from fmpy.cross_check.validate_vendor_repo import validate_repo, validate_test_fmu
from fmpy.util import read_csv, read_ref_opt_file
from fmuhost import simulate

from quadfmu.core import Params
from quadfmu.fmu import crosscheck


def test_crosscheck_tree_validates_and_reproduces(quad_fmu, tmp_path):
    folder = crosscheck.write_crosscheck(tmp_path, fmu=quad_fmu, version="0.1.0")
    assert folder == tmp_path / "fmus/2.0/cs/linux64/quadfmu/0.1.0/quad"
    names = sorted(p.name for p in folder.iterdir())
    assert names == ["ReadMe.md", "quad.fmu", "quad_in.csv", "quad_ref.csv", "quad_ref.opt"]
    assert validate_test_fmu(str(folder)) == []
    assert validate_repo(str(tmp_path)) == (1, 0, [])

    opt = read_ref_opt_file(str(folder / "quad_ref.opt"))
    assert (opt["StartTime"], opt["StopTime"], opt["StepSize"]) == (0.0, 3.0, 0.01)
    inputs = read_csv(str(folder / "quad_in.csv"))
    ref = read_csv(str(folder / "quad_ref.csv"))
    assert "mode" in inputs.dtype.names and set(inputs["mode"]) == {0}

    fresh = simulate(folder / "quad.fmu", start_time=opt["StartTime"], stop_time=opt["StopTime"],
                     output_interval=opt["StepSize"], input=inputs, output=list(ref.dtype.names[1:]))
    assert len(fresh) == len(ref) == 301
    for name in ref.dtype.names:
        assert np.allclose(fresh[name], ref[name], rtol=1e-12, atol=1e-12), name

    # the experiment does what ReadMe.md says: climbs, then yaws at unchanged thrust
    p = Params()
    t = ref["time"]
    assert ref["z"][-1] > 0.5 and np.all(np.diff(ref["z"][t >= 1.0]) > 0)
    assert abs(ref["vz"][t == 1.0][0] - ref["vz"][t == 2.0][0]) < 1e-9  # hover speed: no acceleration
    assert abs(ref["psi"][t == 2.0][0]) < 1e-12 and abs(ref["psi"][-1]) > 0.01
    assert np.allclose(ref["thrust"][t > 1.0], p.m * p.g, rtol=1e-12)
    assert np.abs(ref["phi"]).max() < 1e-9 and np.abs(ref["theta"]).max() < 1e-9
    assert "Open-loop takeoff" in (folder / "ReadMe.md").read_text()
