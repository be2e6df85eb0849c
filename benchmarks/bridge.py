"""Benchmark of `mavbridge`: pacing accuracy, step jitter, CPU share at real time, top speed.

    python benchmarks/bridge.py [--fmu quad.fmu] [--seconds 30] [--fast-seconds 60]

1. --speed 1 for `--seconds` of simulation: the real-time factor (simulated / wall time of the
   loop, target 1.000 +- 0.5 %), the same factor as a ground station sees it (ATTITUDE time
   stamps against arrival times), step lateness p50/p99/max behind its deadline, and the CPU
   time of the bridge process as a share of one core (target <= 20 %).
2. --speed 0 (as fast as possible) with all telemetry on and consumed: the real-time factor.
A ground station on the default telemetry stream drains every message in both runs.
"""

from __future__ import annotations

import argparse
import json
import os
import socket
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

from pymavlink.dialects.v20 import development as M

REPO = Path(__file__).resolve().parents[1]


class Listener(threading.Thread):
    """A ground station that drains the bridge's telemetry and notes ATTITUDE stamps and arrivals."""

    def __init__(self) -> None:
        super().__init__(daemon=True)
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 1 << 22)
        self.sock.bind(("127.0.0.1", 0))
        self.sock.settimeout(0.2)
        self.port = self.sock.getsockname()[1]
        self.parser = M.MAVLink(None)
        self.parser.robust_parsing = True
        self.attitude: list[tuple[float, int]] = []  # (arrival, time_boot_ms)
        self.messages = 0
        self.stop = threading.Event()

    def run(self) -> None:
        while not self.stop.is_set():
            try:
                data, _ = self.sock.recvfrom(65535)
            except TimeoutError:
                continue
            now = time.monotonic()
            for m in self.parser.parse_buffer(data) or []:
                self.messages += 1
                if m.get_type() == "ATTITUDE":
                    self.attitude.append((now, m.time_boot_ms))

    def observed_rtf(self, skip: float = 1.0) -> float:
        pts = [(t, ms) for t, ms in self.attitude if t >= self.attitude[0][0] + skip]
        if len(pts) < 2:
            return float("nan")
        (t0, s0), (t1, s1) = pts[0], pts[-1]
        return (s1 - s0) / 1000.0 / (t1 - t0)


def run(fmu: str, speed: float, duration: float) -> tuple[dict, Listener]:
    listener = Listener()
    listener.start()
    with tempfile.TemporaryDirectory() as tmp:
        stats_path = Path(tmp) / "stats.json"
        cmd = [sys.executable, "-m", "mavbridge", "--fmu", fmu, "--out", f"udpout:127.0.0.1:{listener.port}",
               "--speed", str(speed), "--duration", str(duration), "--stats-json", str(stats_path), "-q"]
        wall_limit = (duration / speed if speed > 0 else duration) * 3 + 30
        subprocess.run(cmd, check=True, timeout=wall_limit, cwd=REPO, env=dict(os.environ))
        stats = json.loads(stats_path.read_text())
    time.sleep(0.3)
    listener.stop.set()
    listener.join(2)
    return stats, listener


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--fmu", help="quad.fmu (default: build one in a temporary folder)")
    ap.add_argument("--seconds", type=float, default=30.0, help="simulated seconds at --speed 1")
    ap.add_argument("--fast-seconds", type=float, default=60.0, help="simulated seconds at --speed 0")
    ap.add_argument("--json", type=Path, help="also write the figures here")
    args = ap.parse_args(argv)
    tmp = None
    fmu = args.fmu
    if fmu is None:
        from quadfmu.fmu.build import build_quad

        tmp = tempfile.TemporaryDirectory()
        fmu = str(build_quad(Path(tmp.name) / "quad.fmu"))

    rt, rt_listener = run(fmu, 1.0, args.seconds)
    fast, fast_listener = run(fmu, 0.0, args.fast_seconds)
    figures = {
        "real_time": {
            "simulated_s": rt["sim_time"], "wall_s": rt["wall_time"],
            "real_time_factor": rt["real_time_factor"],
            "real_time_factor_seen_by_gcs": rt_listener.observed_rtf(),
            "step_lateness_p50_ms": rt["lateness_p50_ms"], "step_lateness_p99_ms": rt["lateness_p99_ms"],
            "step_lateness_max_ms": rt["lateness_max_ms"], "resyncs": rt["resyncs"],
            "cpu_share_of_one_core": rt["cpu_share"], "messages_received_by_gcs": rt_listener.messages,
        },
        "as_fast_as_possible": {
            "simulated_s": fast["sim_time"], "wall_s": fast["wall_time"],
            "real_time_factor": fast["real_time_factor"], "cpu_share_of_one_core": fast["cpu_share"],
            "messages_received_by_gcs": fast_listener.messages,
        },
    }
    r, f = figures["real_time"], figures["as_fast_as_possible"]
    print(f"mavbridge benchmark (step 0.004 s, one vehicle, default telemetry, python {sys.version.split()[0]})")
    print(f"  --speed 1, {r['simulated_s']:.0f} s simulated in {r['wall_s']:.3f} s wall")
    print(f"    real-time factor           {r['real_time_factor']:.5f}   (target 1.000 +- 0.005)")
    print(f"    as the ground station sees {r['real_time_factor_seen_by_gcs']:.5f}")
    print(f"    step lateness p50 / p99    {r['step_lateness_p50_ms']:.3f} / {r['step_lateness_p99_ms']:.3f} ms"
          f"   (max {r['step_lateness_max_ms']:.2f} ms, {r['resyncs']} re-anchors)")
    print(f"    CPU, share of one core     {100 * r['cpu_share_of_one_core']:.1f} %   (target <= 20 %)")
    print(f"  --speed 0, {f['simulated_s']:.0f} s simulated in {f['wall_s']:.2f} s wall")
    print(f"    real-time factor           {f['real_time_factor']:.2f}   (telemetry on: "
          f"{f['messages_received_by_gcs']} messages received)")
    if args.json:
        args.json.write_text(json.dumps(figures, indent=1))
    if tmp is not None:
        tmp.cleanup()
    return 0


if __name__ == "__main__":
    sys.exit(main())
