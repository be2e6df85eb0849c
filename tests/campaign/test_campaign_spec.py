"""Campaign files, plans, metrics and instance numbers: no autopilot needed (the fast subset)."""

from __future__ import annotations

import json
import math
import socket
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from mavbridge.campaign import instances, metrics
from mavbridge.campaign.plan import LAND, PlanError, read_plan
from mavbridge.campaign.spec import CampaignError, fmu_values, load_campaign

EXAMPLES = Path(__file__).resolve().parents[2] / "mavbridge" / "campaign" / "examples"
ITEMS = """
[mission]
home = [47.397742, 8.545594, 488.0]
items = [
  { command = 22, params = [0, 0, 0, nan, 0, 0, 5] },
  { command = 16, params = [0, 0, 0, nan, 47.39783, 8.545594, 5] },
  { command = 21, params = [0, 0, 0, nan, 47.39783, 8.545594, 0] },
]
"""


def _campaign(tmp_path: Path, body: str, head: str = 'autopilot = "px4"\nbinary = "px4"') -> Path:
    path = tmp_path / "c.toml"
    path.write_text(f"[campaign]\n{head}\n{body}")
    return path


def test_the_example_campaign_expands_into_two_winds_by_two_seeds_with_a_weak_motor_on_the_second_seed():
    c = load_campaign(EXAMPLES / "px4_wind.toml")
    runs = c.expand()
    assert [(r["conditions"]["wind_speed"], r["conditions"]["seed"], r["conditions"]["efficiency1"]) for r in runs] == [
        (0.0, 1, 1.0), (0.0, 2, 0.8), (4.0, 1, 1.0), (4.0, 2, 0.8)]
    assert len({r["run_id"] for r in runs}) == 4
    assert [r["run_id"] for r in runs] == [r["run_id"] for r in load_campaign(EXAMPLES / "px4_wind.toml").expand()]
    # From the west at 4 m/s: the air moves east (FMU ENU: wind_x = east), the seed drives noise and gusts.
    values = runs[3]["flight"]["fmu_values"]
    assert values["wind_x"] == pytest.approx(4.0) and values["wind_y"] == pytest.approx(0.0, abs=1e-12)
    assert values["seed"] == values["turbulence_seed"] == 2 and values["efficiency1"] == 0.8
    assert values["turbulence_intensity"] == 0.5


def test_ranges_random_draws_and_repeats_are_reproducible_and_independent_of_the_other_runs(tmp_path):
    body = ITEMS + """
[vary]
mass_scale = { range = [0.9, 1.1], steps = 3 }
wind_speed = { distribution = "uniform", low = 0.0, high = 10.0 }
"param.MPC_XY_CRUISE" = { values = [5] }
"""
    c = load_campaign(_campaign(tmp_path, body, 'autopilot = "px4"\nbinary = "px4"\nruns = 2\nseed = 7'))
    runs = c.expand()
    assert len(runs) == 6
    assert [r["conditions"]["mass_scale"] for r in runs] == pytest.approx([0.9, 0.9, 1.0, 1.0, 1.1, 1.1])
    winds = [r["conditions"]["wind_speed"] for r in runs]
    assert len(set(winds)) == 6 and all(0 <= w <= 10 for w in winds)
    assert winds == [r["conditions"]["wind_speed"] for r in c.expand()]
    assert runs[0]["flight"]["autopilot_params"] == {"MPC_XY_CRUISE": 5}
    assert runs[0]["flight"]["fmu_values"]["m"] == pytest.approx(0.9 * 1.535)  # PX4's default vehicle: the iris
    c.seed = 8
    assert [r["conditions"]["wind_speed"] for r in c.expand()] != winds


@pytest.mark.parametrize(("body", "message"), [
    (ITEMS + "[vary]\nwind = { values = [1] }", "unknown factor 'wind'"),
    (ITEMS + "[vary]\nseed = { values = [] }", "non-empty list"),
    (ITEMS + "[vary]\nseed = { values = [1, 2] }\nefficiency1 = { values = [1.0], with = \"seed\" }", "one to one"),
    (ITEMS + "[vary]\nwind_speed = { distribution = \"gamma\" }", "distribution 'gamma'"),
    (ITEMS + "[pass]\nlanding_eror = 1.0", "unknown metric"),
    (ITEMS + "[pass]\nlanding_error = -1.0", "must be a number > 0"),
    ("[mission]\nplan = \"missing.plan\"", "missing.plan"),
    ("[mission]\nhome = [47.0, 8.0, 488.0]\nitems = [{ command = 16, params = [0, 0, 0, 0, 47.0, 8.0, 5] }]",
     "first item must be a takeoff"),
    ("[mission]\nhome = [47.0, 8.0, 488.0]\nitems = [{ command = 22, params = [0, 0, 0, 0, 0, 0, 5] }]",
     "neither lands nor returns"),
    ("[mission]\nhome = [47.0, 8.0, 488.0]\nitems = [{ command = 99, params = [0, 0, 0, 0, 0, 0, 5] }]",
     "command 99 is not supported"),
    ("[mission]\nhome = [147.0, 8.0, 488.0]\nitems = []", "is not a position"),
])
def test_a_bad_campaign_file_is_refused_with_the_bad_value_named(tmp_path, body, message):
    with pytest.raises(CampaignError, match=message):
        load_campaign(_campaign(tmp_path, body))


def test_a_bad_autopilot_is_refused_and_the_command_exits_2_naming_it(tmp_path):
    path = _campaign(tmp_path, ITEMS, 'autopilot = "betaflight"\nbinary = "x"')
    with pytest.raises(CampaignError, match="'betaflight'"):
        load_campaign(path)
    proc = subprocess.run([sys.executable, "-m", "mavbridge", "campaign", str(path)], capture_output=True, text=True,
                          timeout=60)
    assert proc.returncode == 2 and "'betaflight'" in proc.stderr


def test_the_example_plan_reads_as_takeoff_waypoint_land_15_m_north(tmp_path):
    m = read_plan(EXAMPLES / "short_hop.plan")
    assert m.home == (47.397742, 8.545594, 488.0)
    assert [i.command for i in m.items] == [22, 16, LAND]
    north, east = m.landing_point()
    assert north == pytest.approx(15.0, abs=0.05) and east == pytest.approx(0.0, abs=1e-6)
    assert m.path()[1] == (0.0, 0.0, 5.0)
    plan = json.loads((EXAMPLES / "short_hop.plan").read_text())
    plan["mission"]["items"][1] = {"type": "ComplexItem", "complexItemType": "survey"}
    (tmp_path / "survey.plan").write_text(json.dumps(plan))
    with pytest.raises(PlanError, match="'ComplexItem' items"):
        read_plan(tmp_path / "survey.plan")
    (tmp_path / "broken.plan").write_text("{")
    with pytest.raises(PlanError, match="is not JSON"):
        read_plan(tmp_path / "broken.plan")


def test_metrics_measure_distances_from_the_plan_and_from_the_truth():
    path = [(0.0, 0.0, 0.0), (0.0, 0.0, 5.0), (10.0, 0.0, 5.0), (10.0, 0.0, 0.0)]
    t = np.linspace(0, 10, 101)
    truth = {"time": t, "x": 0.5 * np.sin(t), "y": t, "z": np.where((t > 1) & (t < 9), 5.0, 0.0),
             "vz": np.zeros_like(t)}
    airborne = (t > 1) & (t < 9)
    assert metrics.cross_track_error(truth, path) == pytest.approx(np.abs(0.5 * np.sin(t[airborne])).max())
    assert metrics.landing_error(truth, (10.0, 0.0)) == pytest.approx(abs(0.5 * np.sin(10.0)))
    assert metrics.touchdown(truth) == pytest.approx(9.0)
    estimate = np.column_stack([t, t + 0.3, 0.5 * np.sin(t), -truth["z"], t * 0, t * 0, t * 0])
    assert metrics.estimator_error(truth, estimate) == pytest.approx(0.3)
    assert math.isnan(metrics.estimator_error(truth, estimate[:0]))
    passed, reasons = metrics.judge({"landing_error": 2.0, "failsafe": True, "disarmed_on_ground": True,
                                     "mission_time": math.nan},
                                    {"landing_error": 1.0, "failsafe": False, "disarmed_on_ground": True,
                                     "mission_time": 60})
    assert not passed and reasons == ["landing_error 2 > 1 m", "failsafe is True", "mission_time not measured"]


def test_weak_motor_scale_factors_and_fmu_values_reach_the_fmu_start_values():
    v = fmu_values({"mass_scale": 1.1, "inertia_scale": 2.0, "motor_constant_scale": 0.9, "efficiency3": 0.5,
                    "fmu.rotor_drag": 1e-4}, "paper")
    assert v["m"] == pytest.approx(1.1 * 0.468) and v["Izz"] == pytest.approx(2 * 8.801e-3)
    assert v["k"] == pytest.approx(0.9 * 2.98e-6) and v["efficiency3"] == 0.5 and v["rotor_drag"] == 1e-4
    assert "wind_x" not in v  # no wind, no turbulence: the FMU's still air, no drag added


def test_instance_numbers_are_held_machine_wide_and_skip_numbers_whose_ports_are_taken(tmp_path, monkeypatch):
    monkeypatch.setenv("MAVBRIDGE_INSTANCE_LOCKS", str(tmp_path))
    first = instances.acquire("ardupilot", timeout=5, first=40, last=45)
    try:
        # Another process (a second campaign) cannot take the same number while this one holds it.
        code = ("from mavbridge.campaign import instances; "
                "i = instances.acquire('ardupilot', timeout=5, first=40, last=45); print(i.number)")
        other = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60)
        assert other.returncode == 0, other.stderr
        assert int(other.stdout) != first.number
        # A port of the next number in use by anybody (here: ArduPilot's RC input port): that number is skipped.
        with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as busy:
            busy.bind(("", 5501 + 10 * (first.number + 1)))
            second = instances.acquire("ardupilot", timeout=5, first=first.number, last=45)
            assert second.number == first.number + 2
            second.release()
    finally:
        first.release()
    again = instances.acquire("ardupilot", timeout=5, first=40, last=45)
    assert again.number == first.number  # released: free again
    again.release()
    with pytest.raises(TimeoutError, match="no free px4 instance number in 40..40"):
        with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as busy:
            busy.bind(("", 4600))
            instances.acquire("px4", timeout=0.5, first=40, last=40)
