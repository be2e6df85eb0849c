"""Benchmark of plant mode: real PX4 and ArduCopter SITL flying quad.fmu.

    python benchmarks/autopilots.py [--fmu quad.fmu] [--hover 60] [--paced 20]

For each autopilot, in a private network and mount namespace (needs root for `unshare`):
1. --speed 0: take off, then hover `--hover` s of simulation time; simulated seconds per wall
   second during the hover (goals: PX4 at 250 Hz >= 5x, ArduCopter at 1200 Hz >= 3x).
2. --speed 1: the same hover for `--paced` s; the plant's CPU time as a share of one core
   (goal <= 25 %).
3. The floor under both: the CPU one side of a blocking UDP ping-pong between two processes spends
   per round trip (what each lockstep frame costs the plant before any physics), blocking in
   select as the plant does at --speed 1, and polling as it does at --speed 0.
The plant runs as users run it, `mavbridge --autopilot ...` in its own process; simulated time is
read from the autopilot's telemetry (time_boot_ms), the plant's CPU from /proc. The flights are
tests/plant/sitl_flight.py's `hover-process` scenario; the binaries are shared/sitl's.
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import select
import socket
import subprocess
import sys
import tempfile
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
FLIGHT = REPO / "tests" / "plant" / "sitl_flight.py"
GOALS = {"px4": 5.0, "ardupilot": 3.0}


def namespaced(args: list[str], what: str, timeout: float = 600) -> dict:
    """`python ARGS` in a private network and mount namespace: the result of its last `RESULT {json}`
    line, which must say ok (else RuntimeError naming `what`, with the logs)."""
    env = dict(os.environ, QUADFMU_NETNS="1", PYTHONPATH=str(REPO))
    proc = subprocess.run(["unshare", "-n", "-m", sys.executable, *args], capture_output=True, text=True, env=env,
                          timeout=timeout)
    lines = [x for x in proc.stdout.splitlines() if x.startswith("RESULT ")]
    if not lines:
        raise RuntimeError(f"{what}: no result\n{proc.stdout[-2000:]}\n{proc.stderr[-2000:]}")
    result = json.loads(lines[-1][7:])
    if not result["ok"]:
        raise RuntimeError(f"{what}: {result['error']}\n{result.get('logs', '')[-2000:]}")
    return result


def hover(fmu: Path, autopilot: str, speed: float, seconds: float) -> dict:
    return namespaced([str(FLIGHT), "hover-process", "--autopilot", autopilot, "--fmu", str(fmu), "--speed", str(speed),
                       "--hover", str(seconds)], autopilot)


CLIENT = """
import socket, sys
port, n = int(sys.argv[1]), int(sys.argv[2])
c = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
c.settimeout(5)
for _ in range(n):
    c.sendto(bytes(40), ("127.0.0.1", port))
    c.recvfrom(4096)
"""


def round_trip_cost(poll: bool, n: int = 20000) -> tuple[float, float]:
    """(round trips per second, this side's CPU us per round trip) of a UDP ping-pong with a
    client process; this side answers each datagram with a 300-byte one, as the plant does."""
    server = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    server.bind(("127.0.0.1", 0))
    server.setblocking(False)
    client = subprocess.Popen([sys.executable, "-c", CLIENT, str(server.getsockname()[1]), str(n)])
    usage, start, answered = resource.getrusage(resource.RUSAGE_SELF), time.monotonic(), 0
    try:
        while answered < n and time.monotonic() - start < 60:
            if not poll:
                select.select([server], [], [], 1.0)
            try:
                _, address = server.recvfrom(2048)
            except BlockingIOError:
                continue
            server.sendto(bytes(300), address)
            answered += 1
    finally:
        client.wait(timeout=60)
        server.close()
    wall, after = time.monotonic() - start, resource.getrusage(resource.RUSAGE_SELF)
    cpu = after.ru_utime - usage.ru_utime + after.ru_stime - usage.ru_stime
    return answered / wall, 1e6 * cpu / max(answered, 1)


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--fmu", type=Path, help="quad.fmu (default: built from this tree)")
    p.add_argument("--hover", type=float, default=60.0, help="s of hover at --speed 0")
    p.add_argument("--paced", type=float, default=20.0, help="s of hover at --speed 1")
    p.add_argument("--json", type=Path, help="also write the figures here")
    args = p.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        fmu = args.fmu
        if fmu is None:
            sys.path.insert(0, str(REPO))
            from quadfmu.fmu.build import build_quad

            fmu = build_quad(Path(tmp) / "quad.fmu")
        figures = {}
        for autopilot in ("px4", "ardupilot"):
            fast = hover(fmu, autopilot, 0.0, args.hover)
            paced = hover(fmu, autopilot, 1.0, args.paced)
            figures[autopilot] = {
                "rate_hz": 250 if autopilot == "px4" else 1200,
                "real_time_factor_speed0": fast["real_time_factor"], "goal": GOALS[autopilot],
                "plant_cpu_per_sim_second": fast["plant_cpu_share"] / fast["real_time_factor"],
                "plant_cpu_share_speed1": paced["plant_cpu_share"],
                "real_time_factor_speed1": paced["real_time_factor"],
                "hover_error_m": max(fast["hover_error"], paced["hover_error"]),
            }
    print(f"load average before: {os.getloadavg()[0]:.1f} (2 cores: above 2, other work shares the machine)")
    print(f"{'autopilot':<10} {'physics':>8} {'speed 0: sim s / wall s':>24} {'goal':>6} "
          f"{'speed 1: plant CPU':>19} {'rtf':>6} {'hover err':>10}")
    for name, f in figures.items():
        print(f"{name:<10} {f['rate_hz']:>6} Hz {f['real_time_factor_speed0']:>23.2f}x {f['goal']:>5.0f}x "
              f"{100 * f['plant_cpu_share_speed1']:>18.1f}% {f['real_time_factor_speed1']:>6.3f} "
              f"{f['hover_error_m']:>9.2f}m")
    print("plant CPU per simulated second at speed 0: "
          + ", ".join(f"{n} {1e3 * f['plant_cpu_per_sim_second']:.0f} ms" for n, f in figures.items()))
    for poll in (False, True):
        rate, cpu = round_trip_cost(poll)
        figures[f"udp_round_trip_{'polling' if poll else 'blocking'}"] = {"per_second": rate, "cpu_us": cpu}
        print(f"UDP ping-pong with another process, {'polling' if poll else 'blocking in select'}: "
              f"{rate:,.0f} round trips/s, {cpu:.0f} us of this side's CPU each")
    if args.json:
        args.json.write_text(json.dumps(figures, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
