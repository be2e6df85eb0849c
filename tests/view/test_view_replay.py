"""Result files as replays: a scenario run, a mavbridge record, a campaign's trajectories; bad ones
refused with one line naming what is wrong (exit code 2)."""

from __future__ import annotations

import csv

import pytest
from mavbridge_gcs import free_port

from mavbridge.bridge import Bridge, BridgeOptions
from mavbridge.cli import main as mavbridge
from mavbridge.tap import Tap
from quadfmu.cli import main as quadfmu
from quadfmu.view.replay import ReplayError, load_replay


@pytest.fixture(scope="module")
def step_response(quad_fmu, tmp_path_factory):
    from quadfmu.scenarios.runner import run_scenario, write_result

    result = run_scenario("step_response", fmu=quad_fmu).result
    return result, write_result(result, tmp_path_factory.mktemp("replay") / "step_response.csv")


def _write(path, header, rows):
    with path.open("w", newline="") as f:
        csv.writer(f).writerows([header, *rows])
    return path


def test_a_scenario_run_replays_sample_for_sample(step_response):
    result, path = step_response
    replay = load_replay(path)
    assert len(replay["vehicles"]) == 1 and (replay["start"], replay["end"]) == (0.0, 8.0)
    vehicle = replay["vehicles"][0]
    assert vehicle["z"] == pytest.approx(list(result["z"])) and vehicle["phi"][0] == pytest.approx(-0.8)
    assert vehicle["omega3_out"] == pytest.approx(list(result["omega3_out"]))


def test_a_campaign_trajectory_replays_the_run_asked_for(tmp_path):
    header = ["run_id", "time", "x", "y", "z", "phi", "theta", "psi"]
    path = _write(tmp_path / "trajectories.csv", header,
                  [[run, t, run * 1.0, 0, t, 0, 0, 0] for run in (3, 7) for t in (0.0, 0.5, 1.0)])
    replay = load_replay(path, run="7")
    assert replay["run"] == "7" and replay["vehicles"][0]["x"] == [7.0, 7.0, 7.0]
    with pytest.raises(ReplayError, match=r"holds 2 runs \(3, 7\): choose one with --run ID"):
        load_replay(path)
    with pytest.raises(ReplayError, match=r"no run_id '5' \(it has 3, 7\)"):
        load_replay(path, run="5")
    assert load_replay(_write(tmp_path / "one.csv", header, [[3, 0.0, 0, 0, 0, 0, 0, 0]]))["run"] is None


def test_a_campaign_trajectory_in_parquet_replays_too(tmp_path):
    pa = pytest.importorskip("pyarrow")
    import pyarrow.parquet as pq

    columns = {"run_id": [1, 1, 2], "time": [0.0, 1.0, 0.0], **{n: [0.0, 2.0, 5.0] for n in ("x", "y", "z")},
               **{n: [0.0] * 3 for n in ("phi", "theta", "psi")}}
    pq.write_table(pa.table(columns), tmp_path / "t.parquet")
    assert load_replay(tmp_path / "t.parquet", run="1")["vehicles"][0]["z"] == [0.0, 2.0]


@pytest.mark.parametrize(("content", "message"), [
    ("", "empty file"),
    ("time,x,y\n0,0,0\n", "no column z, phi, theta, psi"),
    ("time,x,y,z,phi,theta,psi\n0,0,0,zero,0,0,0\n", "not a number"),
    ("time,x,y,z,phi,theta,psi\n", "no samples"),
])
def test_a_file_that_is_no_replay_is_refused_naming_the_problem(tmp_path, capsys, content, message):
    path = tmp_path / "bad.csv"
    path.write_text(content)
    assert quadfmu(["view", str(path)]) == 2
    assert message in capsys.readouterr().err


def test_view_refuses_a_missing_file_an_unknown_vehicle_and_a_run_without_runs(step_response, tmp_path, capsys):
    assert quadfmu(["view", str(tmp_path / "nothing.csv")]) == 2
    assert "nothing.csv: no such file" in capsys.readouterr().err
    assert quadfmu(["view", str(step_response[1]), "--vehicle", "brick"]) == 2
    assert "no vehicle preset 'brick'" in capsys.readouterr().err
    assert quadfmu(["view", str(step_response[1]), "--run", "2"]) == 2
    assert "has no run_id column: --run '2' selects nothing" in capsys.readouterr().err
    with pytest.raises(SystemExit) as exit_:
        quadfmu(["view", str(step_response[1]), "--view-port", "70000"])
    assert exit_.value.code == 2 and "must be in 0..65535" in capsys.readouterr().err


def test_a_mavbridge_record_replays_each_vehicle(quad_fmu, tmp_path):
    record = tmp_path / "flight.csv"
    code = mavbridge(["--fmu", str(quad_fmu), "--speed", "0", "--duration", "1", "--instances", "2", "-q",
                      "--out", f"udpout:127.0.0.1:{free_port()}", "--record", str(record)])
    assert code == 0
    replay = load_replay(record)
    assert [v["label"] for v in replay["vehicles"]] == ["0", "1"]
    times = replay["vehicles"][1]["time"]
    assert times[:3] == pytest.approx([0.004, 0.024, 0.044]) and times[-1] == pytest.approx(0.984)
    assert replay["vehicles"][0]["armed"] == [0.0] * len(times)


def test_a_view_port_that_is_taken_is_refused_before_the_flight(quad_fmu, capsys):
    import socket

    with socket.socket() as taken:
        taken.bind(("127.0.0.1", 0))
        taken.listen()
        code = mavbridge(["--fmu", str(quad_fmu), "--speed", "0", "--duration", "1", "-q", "--out",
                          f"udpout:127.0.0.1:{free_port()}", "--view", "--view-port", str(taken.getsockname()[1])])
    assert code == 2 and "--view/--record" in capsys.readouterr().err


def test_the_built_in_autopilots_tap_hands_over_mode_arming_and_target(quad_fmu):
    bridge = Bridge(BridgeOptions(fmu=quad_fmu, outs=[f"udpout:127.0.0.1:{free_port()}"], speed=0, duration=0.2))
    copies = []
    bridge.vehicles[0].add_tap(Tap(lambda t, values: copies.append((t, values)), names=("z", "psi"), sim_interval=0.1))
    bridge.run(install_signals=False)
    assert [t for t, _ in copies] == pytest.approx([0.004, 0.104])
    assert set(copies[0][1]) == {"z", "psi", "armed", "mode", "target"}
    assert copies[0][1]["armed"] is False and copies[0][1]["mode"] == "POSITION"
