"""quad.fmu in a plain fmpy co-simulation loop: set inputs between steps, read outputs.

Position hold (mode 2): climb to 1 m, then at t = 3 s move 1 m east. The FMU comes from the
user cache (built on first use), or give its path: python examples/fmpy_inputs.py [quad.fmu]
"""

import shutil
import sys

from fmpy import extract, instantiate_fmu, read_model_description

from quadfmu.core.codes import Mode
from quadfmu.registry import cached_fmu

fmu = sys.argv[1] if len(sys.argv) > 1 else str(cached_fmu())
md = read_model_description(fmu)
vr = {v.name: v.valueReference for v in md.modelVariables}
unzipdir = extract(fmu)
quad = instantiate_fmu(unzipdir, md)
try:
    quad.setupExperiment(startTime=0.0)
    quad.enterInitializationMode()
    quad.setBoolean([vr["ground_contact"]], [True])
    quad.exitInitializationMode()
    quad.setInteger([vr["mode"]], [Mode.POSITION])
    quad.setReal([vr["z_ref"]], [1.0])
    t, dt = 0.0, 0.01
    while t < 6.0 - 1e-9:
        if abs(t - 3.0) < 1e-9:
            quad.setReal([vr["x_ref"]], [1.0])  # a new setpoint between two steps
        quad.doStep(currentCommunicationPoint=t, communicationStepSize=dt)
        t = round(t + dt, 9)
        if abs(t - round(t)) < 1e-9:
            x, z, phi, theta = quad.getReal([vr["x"], vr["z"], vr["phi"], vr["theta"]])
            print(f"t = {t:3.1f} s  x = {x:+.3f} m  z = {z:+.3f} m  roll = {phi:+.3f}  pitch = {theta:+.3f} rad")
    quad.terminate()
finally:
    quad.freeInstance()
    shutil.rmtree(unzipdir, ignore_errors=True)
