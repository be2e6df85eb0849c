"""The physics core alone: the paper's step response (sec. 5.2, Fig. 5), recorded every 10 ms.

    python examples/core_simulate.py
"""

from quadfmu.core import InitialConditions, Inputs, Params
from quadfmu.core.codes import Mode
from quadfmu.core.simulate import simulate

params = Params()  # the paper's quadcopter, RK4 at h = 1 ms, Euler-Lagrange equations
start = InitialConditions(euler=(-0.8, -0.28, 0.0), euler_rates=(-0.6, -2.4, 3.0))  # rad, rad/s
record = simulate(params, start, Inputs(mode=Mode.ATTITUDE), stop_time=8.0, output_interval=0.01)

for t in (0.0, 1.0, 2.0, 4.0, 8.0):
    i = round(t / 0.01)
    print(f"t = {t:3.1f} s  phi = {record['phi'][i]:+.4f}  theta = {record['theta'][i]:+.4f}  "
          f"psi = {record['psi'][i]:+.4f} rad  z = {record['z'][i]:+.4f} m")
