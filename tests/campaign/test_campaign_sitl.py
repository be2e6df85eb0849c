"""Campaigns of real PX4 and ArduCopter SITL flights on quad_native.fmu: no root, no namespaces;
instance numbers from the machine-wide allocator, so these run beside any other flight.

One PX4 campaign runs on a real `dask scheduler` with two `dask worker` processes, one of which
is killed in the middle of a flight; one ArduCopter campaign is interrupted and resumed; one PX4
run has its autopilot killed. Each run is judged on the FMU's true state.
"""

from __future__ import annotations

import base64
import fcntl
import json
import os
import re
import shlex
import shutil
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

import pyarrow.parquet as pq
import pytest
from page_commands import commands, words
from procs import alive, command, descendants

from mavbridge.campaign import instances
from mavbridge.campaign.report import FIGURES
from mavbridge.campaign.spec import load_campaign

REPO = Path(__file__).resolve().parents[2]
SITL = Path(os.environ.get("QUADFMU_SITL", REPO.parent / "shared" / "sitl"))
EXAMPLES = REPO / "mavbridge" / "campaign" / "examples"
BIN = Path(sys.executable).parent

# .ci/run sets QUADFMU_REQUIRE_SITL=1: there a missing binary fails these instead of skipping them.
pytestmark = [pytest.mark.slow, pytest.mark.sitl, pytest.mark.skipif(
    os.environ.get("QUADFMU_REQUIRE_SITL") != "1" and not (SITL / "px4" / "bin" / "px4").exists(),
    reason=f"needs the SITL binaries in {SITL}")]


def _env() -> dict:
    return dict(os.environ, QUADFMU_SITL=str(SITL), PYTHONUNBUFFERED="1")


def _examples(folder: Path) -> Path:
    """The shipped example campaigns and their plan, copied where a user would have them."""
    for name in ("px4_wind.toml", "ardupilot_wind.toml", "short_hop.plan"):
        shutil.copy(EXAMPLES / name, folder)
    return folder


def _mavbridge(*args: str) -> list[str]:
    return [str(BIN / "mavbridge"), *args]


def _wait(what: str, condition, timeout: float, left=None):
    """condition()'s first true value within timeout s; else fails, with left() if given (what remains)."""
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        value = condition()
        if value:
            return value
        time.sleep(0.2)
    raise AssertionError(f"{what}: not within {timeout} s" + (f"; still there: {left()}" if left else ""))


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _left_behind(autopilot: str, n: int) -> bool:
    """Ports of instance n still taken though no run holds its number (a run of another campaign
    on this machine may hold it by now: then it is that run's)."""
    fd = os.open(instances.lock_folder() / f"{n}.lock", os.O_RDWR | os.O_CREAT, 0o600)
    try:
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError:
            return False
        return not instances.instance_free(autopilot, n)
    finally:
        os.close(fd)


def _rows(out: Path) -> list[dict]:
    return sorted(pq.read_table(out / "results.parquet").to_pylist(), key=lambda r: r["index"])


def _check_report(out: Path, runs: int) -> None:
    text = (out / "report.html").read_text()
    assert f"{runs} runs of" in text
    for name in FIGURES:
        match = re.search(rf'<img id="{name}" alt="{name}" src="data:image/png;base64,([^"]+)"', text)
        assert match, f"figure {name} missing from the report"
        png = base64.b64decode(match.group(1))
        assert png[:8] == b"\x89PNG\r\n\x1a\n" and len(png) > 5000, name
    assert "src=\"http" not in text and "<script src" not in text  # self-contained


def _check_judged(rows: list[dict], runs: int) -> None:
    assert len(rows) == runs
    for r in rows:
        assert r["error"] == "", (r["run_id"], r["error"], r["log_tail"])
        # Flown to the end and judged on the true state: landed near the plan's point, disarmed on the ground.
        assert r["passed"], (r["run_id"], r["reasons"])
        assert r["landing_error"] < 1.5 and r["cross_track_error"] < 3.0 and r["disarmed_on_ground"]
        assert 10 < r["mission_time"] < 90 and 0 < r["estimator_error"] < 3.0
        assert r["autopilot_version"] not in ("", "unknown") and r["fmu"].startswith("quad_native")


def test_px4_campaign_on_a_real_dask_cluster_survives_a_worker_killed_mid_flight(tmp_path):
    port = _free_port()
    env = _env()
    logs = tmp_path / "logs"
    logs.mkdir()
    procs = [subprocess.Popen([str(BIN / "dask"), "scheduler", "--host", "127.0.0.1", "--port", str(port),
                               "--dashboard-address", ":0"], env=env,
                              stdout=open(logs / "scheduler.log", "w"),  # noqa: SIM115 - the child owns it
                              stderr=subprocess.STDOUT, start_new_session=True)]
    try:
        for i in range(2):  # no nanny: a killed worker stays dead, its runs go to the other one
            procs.append(subprocess.Popen([str(BIN / "dask"), "worker", f"tcp://127.0.0.1:{port}", "--nthreads", "1",
                                           "--no-nanny", "--name", f"w{i}", "--no-dashboard"], env=env,
                                          stdout=open(logs / f"worker{i}.log", "w"),  # noqa: SIM115
                                          stderr=subprocess.STDOUT,
                                          start_new_session=True))
        out = _examples(tmp_path) / "px4_wind_results"
        campaign = subprocess.Popen(_mavbridge("campaign", "px4_wind.toml", "--scheduler", f"tcp://127.0.0.1:{port}"),
                                    env=env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True, cwd=tmp_path)
        victim = procs[1]
        # Its flight is under way once the worker has an autopilot among its descendants (the flight's child).
        _wait("a flight on worker 0", lambda: any("bin/px4 -d -i " in command(p) for p in descendants(victim.pid)),
              180)
        time.sleep(1.0)  # into its flight; a short mission on a fast machine is over within a few seconds
        flying = descendants(victim.pid)
        assert len(flying) >= 2, flying
        victim.kill()
        victim.wait(timeout=10)
        # The flight process and its autopilot die with the worker (no orphans, no ports held).
        # SIGKILL is immediate; a loaded machine's teardown is not
        _wait("the killed worker's flight gone", lambda: not alive(flying), 30, left=lambda: alive(flying))
        output, _ = campaign.communicate(timeout=900)  # generous: a loaded machine slows every run
        assert campaign.returncode == 0, output
        rows = _rows(out)
        _check_judged(rows, 4)
        assert {r["efficiency1"] for r in rows} == {1.0, 0.8} and {r["wind_speed"] for r in rows} == {0.0, 4.0}
        _check_report(out, 4)
        truth = pq.read_table(out / "trajectories.parquet")
        assert {"run_id", "time", "x", "y", "z", "phi", "theta", "psi", "omega1_out", "omega4_out"} <= set(
            truth.column_names)
        assert set(truth.column("run_id").to_pylist()) == {r["run_id"] for r in rows}
        assert pq.read_table(out / "estimates.parquet").num_rows > 100
        for n in {r["instance"] for r in rows}:
            assert not _left_behind("px4", n), f"instance {n}'s ports still taken"
    finally:
        for p in procs:
            if p.poll() is None:
                p.send_signal(signal.SIGTERM)
        for p in procs:
            try:
                p.wait(timeout=15)
            except subprocess.TimeoutExpired:
                p.kill()


def test_an_interrupted_ardupilot_campaign_keeps_its_finished_runs_and_resumes_the_rest(tmp_path):
    """docs/campaigns.md's `--resume` line, as typed, after the same command without it was interrupted."""
    (resume,) = [c for c in commands(REPO / "docs" / "campaigns.md") if words(c).endswith("--resume")]
    out = _examples(tmp_path) / "ardupilot"
    without_resume = _mavbridge(*shlex.split(words(resume))[1:-1])
    first = subprocess.Popen(without_resume, env=_env(), stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
                             start_new_session=True, cwd=tmp_path)
    runs = out / "runs"
    _wait("a finished run", lambda: runs.is_dir() and list(runs.glob("*.json")), 600)
    flying = descendants(first.pid)  # once it has exited, what it leaves is no longer below it
    first.send_signal(signal.SIGINT)
    output, _ = first.communicate(timeout=120)
    assert first.returncode == 130, output
    assert "run again with --resume" in output
    kept = {p.stem: p.stat().st_mtime_ns for p in runs.glob("*.json")}
    assert 1 <= len(kept) <= 3
    assert flying
    _wait("the interrupted campaign's processes gone", lambda: not alive(flying), 30,  # exiting takes a moment
          left=lambda: alive(flying))
    refused = subprocess.run(without_resume, env=_env(), capture_output=True, text=True, timeout=120, cwd=tmp_path)
    assert refused.returncode == 2 and "--resume" in refused.stderr
    env = dict(_env(), PATH=os.pathsep.join([str(BIN), os.environ.get("PATH", "")]))
    second = subprocess.run(["bash", "-c", resume], env=env, capture_output=True, text=True, timeout=900,
                            cwd=tmp_path)
    assert second.returncode == 0, second.stdout + second.stderr
    assert f"({len(kept)} already done)" in second.stderr
    assert {p.stem: p.stat().st_mtime_ns for p in runs.glob("*.json") if p.stem in kept} == kept  # not flown again
    rows = _rows(out)
    _check_judged(rows, 4)
    assert {r["efficiency1"] for r in rows} == {1.0, 0.8}
    _check_report(out, 4)


def test_a_killed_autopilot_is_a_failed_run_with_its_log_and_the_campaign_goes_on(tmp_path):
    toml = tmp_path / "killed.toml"
    shutil.copy(EXAMPLES / "short_hop.plan", tmp_path)
    toml.write_text(f"""[campaign]
name = "killed"
autopilot = "px4"
binary = "{SITL / 'px4'}"
run_timeout = 200
[mission]
plan = "short_hop.plan"
[vary]
seed = {{ values = [5, 6] }}
""")
    run_ids = [r["run_id"] for r in load_campaign(toml).expand()]
    out = tmp_path / "out"
    work = tmp_path / "work"
    work.mkdir()
    env = dict(_env(), TMPDIR=str(work))  # the runs' working folders, where the test finds the autopilot's pid
    campaign = subprocess.Popen(_mavbridge("campaign", str(toml), "--out", str(out), "--workers", "1",
                                           "--no-progress"), env=env, stdout=subprocess.PIPE,
                                stderr=subprocess.STDOUT, text=True)
    pid_file = _wait("the first run's autopilot",
                     lambda: next(iter(work.glob(f"campaign_{run_ids[0]}_*/autopilot.pid")), None), 120)
    # Killed once it has said something (its log is part of the failed run's record), not after a
    # fixed sleep: on a fast machine the whole short mission takes a few seconds.
    log = pid_file.with_name("autopilot.log")
    _wait("the first run's autopilot to log",
          lambda: log.is_file() and "px4" in log.read_text(errors="replace").lower(), 120)
    os.kill(int(pid_file.read_text()), signal.SIGKILL)
    output, _ = campaign.communicate(timeout=600)
    assert campaign.returncode == 1, output  # one run failed
    killed, flown = _rows(out)
    assert not killed["passed"] and "the autopilot exited with -9" in killed["error"], killed
    assert "px4" in killed["log_tail"].lower() and "autopilot.log" in killed["log_tail"]
    assert flown["passed"], flown["reasons"]
    assert f"{killed['run_id']}: failed" in output
    runs = json.loads((out / "runs" / f"{killed['run_id']}.json").read_text())
    assert runs["error"] == killed["error"]
    assert not _left_behind("px4", killed["instance"])
    assert not list(work.glob("campaign_*"))  # working folders removed
    # One run id flown again: the same conditions; it lands where it landed before, give or take
    # what the autopilots' own threads make of the lockstep (docs/campaigns.md, repeatability).
    again = subprocess.run(_mavbridge("campaign", str(toml), "--only", flown["run_id"], "--out",
                                      str(tmp_path / "again"), "--no-progress"),
                           env=_env(), capture_output=True, text=True, timeout=600)
    assert again.returncode == 0, again.stdout + again.stderr
    (repeat,) = _rows(tmp_path / "again")
    assert repeat["run_id"] == flown["run_id"] and repeat["seed"] == flown["seed"] == 6
    first, second = (pq.read_table(folder / "trajectories.parquet").to_pylist()[-1]
                     for folder in (out, tmp_path / "again"))
    assert abs(first["x"] - second["x"]) < 0.5 and abs(first["y"] - second["y"]) < 0.5, (first, second)
