"""PX4 and ArduCopter SITL fly quad.fmu: the missions of plant mode, judged on the FMU's true state.

Each flight runs in its own network and mount namespace (tests/plant/conftest.py), so runs and
other tests never meet on the autopilots' fixed ports.
"""

from __future__ import annotations

import os
import shutil
import subprocess
from pathlib import Path

import pytest

SITL = Path(os.environ.get("QUADFMU_SITL", Path(__file__).resolve().parents[2].parent / "shared" / "sitl"))


def _namespaces_work() -> bool:
    if shutil.which("unshare") is None:
        return False
    probe = subprocess.run(["unshare", "-n", "-m", "true"], capture_output=True, timeout=10)
    return probe.returncode == 0


# .ci/run sets QUADFMU_REQUIRE_SITL=1: there a missing binary fails the flights instead of skipping them.
needs_sitl = pytest.mark.skipif(os.environ.get("QUADFMU_REQUIRE_SITL") != "1" and (
                                    not (SITL / "px4" / "bin" / "px4").exists() or not _namespaces_work()),
                                reason=f"needs the SITL binaries in {SITL} and `unshare -n -m` (root)")


pytestmark = [needs_sitl, pytest.mark.slow, pytest.mark.sitl]

# 5 m/s from the west (the air moves east) with moderate turbulence (MIL-F-8785C: sigma about 1.5 m/s
# near the ground for a 15 m/s wind at 6 m), drag on: the missions still fly in wind.
WIND = ("--wind", "0,5,0", "--turbulence", "1.5")


def _angle_error(a: float, b: float) -> float:
    return abs((a - b + 180.0) % 360.0 - 180.0)


def _clean(stats: dict) -> dict:
    v = stats["vehicles"][0]
    assert v["step_failures"] == 0 and v["restarts"] == 0 and v["garbage"] == 0, v
    return v


def _mission_landed_10m_north_facing_east(r: dict) -> None:
    north, east, up = r["landing_point"]
    assert abs(north - 10.0) < 1.0 and abs(east) < 1.0 and up == 0.0, r["landing_point"]
    # The mission's waypoint asks for heading east: the rotors' spin directions yaw the right way.
    assert _angle_error(r["yaw_at_landing"], 90.0) < 10.0, r["yaw_at_landing"]
    assert r["max_up"] < 3.5


def test_px4_flies_the_iris_through_a_mission_in_wind_and_lockstep_waits_for_either_side(fly):
    r = fly("px4-mission", "--stall", *WIND)
    assert r["armed_at"] < 30.0
    assert r["hold_error"] < 0.3  # held 2.5 m +- 0.3 m for 10 s, true altitude
    _mission_landed_10m_north_facing_east(r)
    # Disarmed: the flight waited for the HEARTBEAT's armed bit to clear (STATUSTEXTs over UDP may drop).
    assert r["events"][-1][1] == "disarmed"
    stall = r["stall"]
    # PX4 stopped for 3 s: once it had stopped, the plant stepped not once, and said it waited.
    assert stall["sim_during"] == stall["sim_before"], stall
    assert stall["stall_reports"] >= 1
    # The plant paused for 2 s: PX4's own clock stopped with it (no telemetry stamped after the pause) ...
    assert all(ms <= stall["paused_at"] * 1000 + 50 for ms in stall["attitude_ms_while_paused"]), stall
    # ... and ran on afterwards.
    assert stall["attitude_before_pause"] > 0 and stall["attitude_ms_after"]
    assert min(stall["attitude_ms_after"]) > stall["paused_at"] * 1000
    v = _clean(r["stats"])
    assert v["vehicle"] == "iris" and v["frame"] == 2


def test_px4_flies_the_papers_quad_with_the_shipped_parameters_through_mavproxy(fly):
    r = fly("px4-mission", "--vehicle", "paper", "--mavproxy", "--speed", "2")
    assert r["hold_error"] < 0.3
    _mission_landed_10m_north_facing_east(r)
    v = _clean(r["stats"])
    assert v["vehicle"] == "paper" and v["frame"] == 1


def _guided_flight(r: dict) -> None:
    assert r["armed_at"] < 90.0
    assert r["hold_error"] < 0.5  # 5 m, true altitude, 3 s after reaching it
    assert _angle_error(r["yaw_after_turn"], 90.0) < 5.0  # CONDITION_YAW to east: spin directions right
    north, east, up = r["landing_point"]
    assert abs(north - 10.0) < 1.0 and abs(east) < 1.0 and up == 0.0
    assert 4.5 < r["max_up"] < 6.0
    assert r["events"][-1][1].startswith("disarmed")
    assert r["landing_point"][2] == 0.0


def test_arducopter_flies_the_x_frame_in_guided_through_mavproxy(fly):
    r = fly("ardupilot", "--frame", "2", "--mavproxy")
    _guided_flight(r)
    assert r["auto_disarm"]
    v = _clean(r["stats"])
    assert v["frame"] == 2 and v["resends"] == 0


def test_arducopter_flies_the_papers_plus_frame_in_guided_with_stock_copter_parm_in_wind(fly):
    r = fly("ardupilot", *WIND)
    _guided_flight(r)  # in gusts ArduCopter's land detector may keep waiting: disarmed by command then
    v = _clean(r["stats"])
    assert v["vehicle"] == "paper" and v["frame"] == 1


def test_arducopter_flies_stabilize_on_rc_sticks_over_udp_5501(fly):
    r = fly("ardupilot", "--stabilize")
    assert r["armed_at"] < 60.0
    assert r["max_up"] > 3.0  # the throttle stick lifted it
    assert r["tilt_during_climb_deg"] < 5.0  # centred sticks: STABILIZE keeps it level
    assert r["landing_point"][2] == 0.0
    _clean(r["stats"])


