"""Benchmark of campaigns: real PX4 and ArduCopter SITL missions on quad_native.fmu, on Dask.

    QUADFMU_SITL=/path/to/sitl python benchmarks/campaign.py [--autopilot px4 ardupilot]

For each autopilot, the example plan (take off to 5 m, 15 m north, land) in still air, flown
1. by hand, twice, one after the other: `mavbridge --autopilot X --launch SITL --speed 0` and a
   pymavlink ground station that uploads the mission, arms, starts it and waits for the disarm;
2. as a campaign of the same two runs, one at a time (`mavbridge campaign --workers 1`);
3. as a campaign of the same two runs, two in parallel (`--workers 2`).
Throughput is simulated seconds (boot to disarm, summed over the runs) per wall second of the
whole command, start-up included. Goals: two in parallel >= 1.6x one at a time; a campaign's wall
time per run <= 1.1x by hand. The two runs of each campaign have the same conditions (seed,
noise, gusts): how far apart they land says how repeatable a run is with that autopilot.
The machine's load average is printed beside the figures: other work moves all of them.
"""

from __future__ import annotations

import argparse
import math
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

from mavbridge.campaign.flight import start_mission  # noqa: E402
from mavbridge.campaign.gcs import Gcs  # noqa: E402
from mavbridge.campaign.instances import acquire  # noqa: E402
from mavbridge.campaign.plan import read_plan  # noqa: E402
from mavbridge.campaign.runner import choose_fmu  # noqa: E402
from mavbridge.campaign.store import Store  # noqa: E402

SITL = Path(os.environ.get("QUADFMU_SITL", REPO.parent / "shared" / "sitl"))
PLAN = REPO / "mavbridge" / "campaign" / "examples" / "short_hop.plan"
BINARIES = {"px4": SITL / "px4", "ardupilot": SITL / "ardupilot" / "arducopter"}
BIN = Path(sys.executable).parent


def by_hand(autopilot: str, fmu: Path) -> tuple[float, float]:
    """One mission by hand: (simulated s boot to disarm, wall s)."""
    mission = read_plan(PLAN)
    wall0 = time.monotonic()
    with acquire(autopilot) as instance, tempfile.TemporaryDirectory(prefix="campaign_bench_") as tmp:
        n = instance.number
        plant = subprocess.Popen([str(BIN / "mavbridge"), "--autopilot", autopilot,
                                  "--launch", str(BINARIES[autopilot]), "--speed", "0", "--fmu", str(fmu),
                                  "--first-instance", str(n), "--workdir", tmp,
                                  "--home", ",".join(str(v) for v in mission.home), "-q"],
                                 stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        clock = {"t": 0.0}
        g = None
        try:
            url = f"udpout:127.0.0.1:{18570 + n}" if autopilot == "px4" else f"tcp:127.0.0.1:{5760 + 10 * n}"
            deadline = time.monotonic() + 60
            while g is None:
                try:
                    g = Gcs(url, lambda: clock["t"], target=n + 1 if autopilot == "px4" else 1)
                except OSError:
                    if time.monotonic() > deadline:
                        raise
                    time.sleep(0.3)

            def now() -> float:
                m = g.latest.get("GLOBAL_POSITION_INT") or g.latest.get("ATTITUDE")
                clock["t"] = m.time_boot_ms / 1000.0 if m else 0.0
                return clock["t"]

            def height() -> float:
                m = g.latest.get("GLOBAL_POSITION_INT")
                return m.relative_alt / 1000.0 if m else 0.0

            def wait(what: str, condition, sim_timeout: float) -> None:
                start, wall = now(), time.monotonic()
                while not condition():
                    if now() - start > sim_timeout or time.monotonic() - wall > 300 or plant.poll() is not None:
                        raise RuntimeError(f"by hand, {autopilot}: {what}: not reached")
                    time.sleep(0.01)

            wait("heartbeat", lambda: g.heartbeat() is not None, 60)
            if autopilot == "ardupilot":
                g.conn.mav.request_data_stream_send(g.target, 1, 0, 10, 1)
                wait("start-up settled", lambda: now() > 8.0, 60)
            g.upload(mission, home_first=autopilot == "ardupilot")
            start_mission(autopilot, g, now, height, wait)
            wait("airborne", lambda: height() > 1.0, 60)
            wait("disarmed", lambda: not g.armed(), 120)
            return now(), time.monotonic() - wall0
        finally:
            if g is not None:
                g.close()
            plant.terminate()
            plant.wait(timeout=30)


def campaign(autopilot: str, workers: int, out: Path) -> tuple[float, float, list[dict]]:
    """The two-run campaign: (simulated s summed, wall s of the command, rows)."""
    toml = out.parent / f"{autopilot}_{workers}.toml"
    toml.write_text(f"""[campaign]
name = "bench_{autopilot}_{workers}"
autopilot = "{autopilot}"
binary = "{BINARIES[autopilot]}"
runs = 2
[mission]
plan = "{PLAN}"
[vary]
seed = {{ values = [3] }}
""")
    wall0 = time.monotonic()
    proc = subprocess.run([str(BIN / "mavbridge"), "campaign", str(toml), "--workers", str(workers), "--out", str(out),
                           "--no-progress"], capture_output=True, text=True, timeout=1200)
    wall = time.monotonic() - wall0
    rows = Store(out).rows()
    if proc.returncode != 0 or len(rows) != 2:
        raise RuntimeError(f"campaign {autopilot} x{workers} failed:\n{proc.stdout[-2000:]}\n{proc.stderr[-3000:]}")
    return sum(r["sim_time"] for r in rows), wall, rows


def repeat_spread(out: Path, rows: list[dict]) -> tuple[float, float]:
    """(distance between the two landing points, largest distance between the two true tracks at equal times)."""
    store = Store(out)
    (a, _), (b, _) = (store.arrays(r["run_id"]) for r in rows)
    landing = math.hypot(a[-1, 1] - b[-1, 1], a[-1, 2] - b[-1, 2])
    n = min(len(a), len(b))
    track = float(np.sqrt(((a[:n, 1:4] - b[:n, 1:4]) ** 2).sum(axis=1)).max())
    return landing, track


def main() -> int:
    p = argparse.ArgumentParser()
    p.add_argument("--autopilot", nargs="+", default=["px4", "ardupilot"], choices=["px4", "ardupilot"])
    args = p.parse_args()
    fmu = choose_fmu("native")
    print(f"FMU {fmu.name}; {os.cpu_count()} cores; load average at the start {os.getloadavg()[0]:.1f}")
    for autopilot in args.autopilot:
        with tempfile.TemporaryDirectory(prefix="campaign_bench_") as tmp:
            tmp = Path(tmp)
            hand = [by_hand(autopilot, fmu) for _ in range(2)]
            hand_sim, hand_wall = sum(h[0] for h in hand), sum(h[1] for h in hand)
            load_hand = os.getloadavg()[0]
            one = campaign(autopilot, 1, tmp / "one")
            load_one = os.getloadavg()[0]
            two = campaign(autopilot, 2, tmp / "two")
            load_two = os.getloadavg()[0]
            print(f"\n{autopilot}: two runs of the example plan, boot to disarm")
            print(f"  {'':26s} {'sim s':>7s} {'wall s':>7s} {'sim/wall':>8s}  load")
            for name, (sim, wall), load in (("by hand, one after other", (hand_sim, hand_wall), load_hand),
                                            ("campaign, --workers 1", one[:2], load_one),
                                            ("campaign, --workers 2", two[:2], load_two)):
                print(f"  {name:26s} {sim:7.1f} {wall:7.1f} {sim / wall:8.2f}  {load:.1f}")
            print(f"  two in parallel / one at a time: {(two[0] / two[1]) / (one[0] / one[1]):.2f}x (goal >= 1.6)")
            print(f"  campaign wall per simulated s / by hand: {(one[1] / one[0]) / (hand_wall / hand_sim):.2f}x "
                  f"(goal <= 1.10)")
            tasks = sum(r["wall_time"] for r in one[2])
            print(f"  the same for the runs alone (the tasks' wall time, without the cluster's start and the "
                  f"report): {(tasks / one[0]) / (hand_wall / hand_sim):.2f}x")
            for name, (out, rows) in (("one at a time", (tmp / "one", one[2])), ("in parallel", (tmp / "two", two[2]))):
                landing, track = repeat_spread(out, rows)
                print(f"  repeat of one run ({name}): landing points {landing * 100:.1f} cm apart, tracks at most "
                      f"{track * 100:.1f} cm apart")
    return 0


if __name__ == "__main__":
    sys.exit(main())
