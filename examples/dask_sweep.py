"""A small sweep on a local Dask cluster: the step response for five attitude gains kp.

Needs the sweep extra (pip install "quadfmu[sweep]"). python examples/dask_sweep.py
"""

from quadfmu.scenarios import default_fmu, load_scenario
from quadfmu.scenarios.design import design
from quadfmu.scenarios.sweep import run_sweep

if __name__ == "__main__":  # Dask starts worker processes: they must not run this again
    scenario = load_scenario("step_response").with_stop_time(5.0)
    runs = design(scenario, ["kp=4:12:5"])
    result = run_sweep(scenario, runs, engine="fmu", fmu=default_fmu(), workers=2, progress=False)
    for row in result.rows:
        print(f"kp = {row['kp']:5.2f}: {row['status']}, settled after {row['settling_time']:.2f} s, "
              f"max tilt {row['max_tilt']:.3f} rad, check {'passed' if row['passed'] else 'failed'}")
    print(f"{len(result.rows)} runs on {result.workers} workers in {result.wall_time:.1f} s")
