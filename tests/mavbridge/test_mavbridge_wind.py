"""mavbridge --wind / --turbulence: parsed in NED, handed to quad.fmu in ENU, and the built-in
autopilot takes off, holds position leaning into the wind, and lands, in lockstep with the real FMU."""

from __future__ import annotations

import math

import pytest
from pymavlink.dialects.v20 import development as M
from test_mavbridge_lockstep import STEP, Recorder, Sim

from mavbridge.air import DRAG, air_start_values
from mavbridge.autopilot import modes
from mavbridge.bridge import BridgeOptions, BridgeVehicle
from mavbridge.cli import main, make_parser

NAN = math.nan


def test_wind_is_given_in_ned_and_reaches_the_fmu_in_enu():
    args = make_parser().parse_args(["--wind", "1,4,-0.5", "--turbulence", "1.5"])
    values = air_start_values(args.wind, args.turbulence)
    assert (values["wind_x"], values["wind_y"], values["wind_z"]) == (4.0, 1.0, 0.5)
    assert values["turbulence_intensity"] == 1.5 and values["turbulence_intensity_z"] == pytest.approx(0.795)
    assert values["turbulence_airspeed"] == pytest.approx(math.hypot(1.0, 4.0))
    assert all(values[k] == v for k, v in DRAG.items())
    assert air_start_values(None, None) == {}  # no option: the vacuum, as before
    sigma = make_parser().parse_args(["--turbulence", "2,0.4"]).turbulence
    assert sigma == (2.0, 0.4)


@pytest.mark.parametrize("argv, problem", [
    (["--wind", "1,2"], "must be N,E,D"), (["--wind", "1,x,0"], "'1,x,0': comma-separated numbers"),
    (["--wind", "0,nan,0"], "must be finite"), (["--wind", "0,80,0"], "within +-50"),
    (["--turbulence", "-1"], "must be in [0, 50]"), (["--turbulence", "1,2,3"], "SIGMA or SIGMA,SIGMA_Z"),
])
def test_bad_wind_options_exit_2_naming_the_value(capsys, argv, problem):
    with pytest.raises(SystemExit) as exit_:
        main(argv)
    assert exit_.value.code == 2
    err = capsys.readouterr().err
    assert problem in err and "Traceback" not in err


def _thrust_axis_east(s: dict) -> float:
    """East component of body z: B e3 (paper eq. 6), x row."""
    ph, th, ps = s["phi"], s["theta"], s["psi"]
    return math.sin(ph) * math.sin(ps) + math.sin(th) * math.cos(ph) * math.cos(ps)


class WindSim(Sim):
    """test_mavbridge_lockstep's lockstep harness, with FMU start values."""

    def __init__(self, fmu, parameters: dict):
        self.v = BridgeVehicle(0, 1, fmu, BridgeOptions(outs=[], step=STEP, parameters=parameters), None, None)
        self.rec = Recorder()
        self.v.station.links = [self.rec]
        self.gcs = M.MAVLink(None, srcSystem=255, srcComponent=190)


@pytest.mark.slow
def test_builtin_autopilot_holds_position_in_wind_and_lands(quad_fmu):
    wind = make_parser().parse_args(["--wind", "0,4,0", "--turbulence", "0.5"])
    sim = WindSim(quad_fmu, air_start_values(wind.wind, wind.turbulence))
    try:
        assert sim.v.host.param_values["rotor_drag"] == DRAG["rotor_drag"]
        assert sim.command(M.MAV_CMD_COMPONENT_ARM_DISARM, 1) == M.MAV_RESULT_ACCEPTED
        assert sim.command(M.MAV_CMD_NAV_TAKEOFF, 0, 0, 0, NAN, NAN, NAN, 5.0) == M.MAV_RESULT_ACCEPTED
        sim.run_until(lambda s: s.v.autopilot.mode is modes.POSITION, 20)
        samples = []
        sim.run(12.0, lambda s: samples.append(dict(s.s)))
        late = samples[len(samples) // 2:]
        # east wind (ENU x): the thrust axis leans west whatever the heading (the bridge faces north,
        # so it is a roll), the vehicle drifts east a bounded amount and holds its height
        assert all(_thrust_axis_east(s) < -0.1 for s in late)
        assert all(0.5 < s["x"] < 8.0 for s in late)
        assert all(abs(s["z"] - 5.0) < 1.0 for s in late)
        assert max(abs(s["gust_x"]) for s in samples) > 0.05  # the gusts blow
        assert sim.command(M.MAV_CMD_NAV_LAND, 0, 0, 0, NAN) == M.MAV_RESULT_ACCEPTED
        sim.run_until(lambda s: not s.v.autopilot.armed, 40)
        assert sim.s["landed"]
    finally:
        sim.close()
