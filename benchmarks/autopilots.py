"""Benchmark of plant mode: real PX4 and ArduCopter SITL on their own physics, on quad.fmu and on
quad_native.fmu, side by side in one run.

    python benchmarks/autopilots.py [--seconds 20] [--only px4|ardupilot] [--json FILE]

For each autopilot, each in a private network and mount namespace (needs root for `unshare`):
1. its own physics (PX4: SIH, airframe 10040 with PX4_SIM_SPEED_FACTOR; ArduCopter: `--model quad
   --speedup 100`), then the plant, `mavbridge --autopilot ... --speed 0`, with quad.fmu and with
   quad_native.fmu; each idle (disarmed on the ground) and in a hover, for `--seconds` of
   simulation time. Figure: simulated seconds per wall second from the autopilot's own
   telemetry (time_boot_ms), and its ratio to the own-physics figure of the same flight.
2. with the plant at --speed 1, idle: the plant's CPU time as a share of one core.
   ArduCopter's plant flies on its compiled frame loop (the default) and, as "quad-py" and
   "native-py", on its Python one.
3. where each frame's wall time goes in the plant (from its statistics, read at the start and the
   end of the measured window): receive, decode, FMU set / step / get, sensor conversion, encode,
   send, waiting for the autopilot, and the rest of the loop.
The load average is printed beside the figures: on a shared machine they move with it.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import select
import signal
import socket
import struct
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
# The SITL binaries: $QUADFMU_SITL, else shared/sitl beside the checkout (or beside its parent).
SITL = Path(os.environ.get("QUADFMU_SITL") or next(
    (d for d in (REPO.parent / "shared" / "sitl", REPO.parents[1] / "shared" / "sitl") if d.is_dir()),
    REPO.parent / "shared" / "sitl"))
# "-py": ArduCopter's plant on its Python frame loop (--frame-loop python), the reference the
# compiled loop is measured against; PX4's plant has only that one.
PHYSICS = ("own", "quad", "native", "quad-py", "native-py")
# What the plant should reach (simulated seconds per wall second at --speed 0, and the plant's
# share of a core at --speed 1).
GOALS = {("px4", "native"): 15.0, ("px4", "quad"): 10.0, ("ardupilot", "native"): 12.0, ("ardupilot", "quad"): 6.0}
CPU_GOAL = 0.10
SIH_AIRFRAME, SIH_SPEED = 10040, 50
HEIGHT = {"px4": 2.5, "ardupilot": 5.0}
RATE = {"px4": 250.0, "ardupilot": 1200.0}  # physics steps per simulated second
AP_GUIDED = 4
SO_TIMESTAMPNS = 35  # Linux: the kernel's receive time of each datagram, as ancillary data
PHASES = ("receive", "decode", "fmu_set", "fmu_step", "fmu_get", "convert", "encode", "send", "wait", "loop")


# --- one case, inside its namespace ------------------------------------------------------------
class Telemetry:
    """The autopilot's ground-station link (pymavlink) with a reader thread: the latest of each message.

    Each autopilot clock reading is paired with the wall time its datagram arrived (the kernel's
    receive time on UDP), not the time the reader got to it: PX4 on its own physics at ~30x sends
    telemetry faster than pymavlink parses it, so the reader falls behind and the socket drops
    datagrams, and reading times would measure the reader."""

    def __init__(self, url: str) -> None:
        from pymavlink import mavutil

        self.mavutil = mavutil
        self.conn = mavutil.mavlink_connection(url, source_system=255, source_component=190, dialect="common")
        self.latest: dict = {}
        self.clocks: dict[int, tuple[int, float]] = {}  # system id -> (latest time_boot_ms, its arrival)
        self.udp = url.startswith("udp")
        if self.udp:
            self.conn.port.setsockopt(socket.SOL_SOCKET, SO_TIMESTAMPNS, 1)
        self._stop = threading.Event()
        self.thread = threading.Thread(target=self._read, daemon=True)
        self.thread.start()

    def _datagrams(self):
        """(messages, arrival wall time) of what came in within 0.2 s."""
        if not self.udp:
            m = self.conn.recv_match(blocking=True, timeout=0.2)
            return ([m] if m is not None else []), time.time()
        sock = self.conn.port
        if not select.select([sock], [], [], 0.2)[0]:
            return [], time.time()
        data, ancillary, _, address = sock.recvmsg(65535, 64)
        conn = self.conn  # as pymavlink's own reader: commands go to whoever sends, in its MAVLink version
        conn.clients.add(address)
        conn.clients_last_alive[address] = time.time()
        if conn.first_byte:
            conn.auto_mavlink_version(data)
        arrived = next((struct.unpack("qq", d[:16]) for level, kind, d in ancillary
                        if level == socket.SOL_SOCKET and kind == SO_TIMESTAMPNS), None)
        return (self.conn.mav.parse_buffer(data) or []), (arrived[0] + 1e-9 * arrived[1] if arrived else time.time())

    def _read(self) -> None:
        while not self._stop.is_set():
            try:
                messages, arrived = self._datagrams()
            except OSError:
                time.sleep(0.1)
                continue
            for m in messages:
                if m.get_type() == "BAD_DATA":
                    continue
                self.latest[m.get_type()] = m
                if m.get_type() == "HEARTBEAT" and m.get_srcComponent() == 1:
                    self.latest["AUTOPILOT_HEARTBEAT"] = m
                if hasattr(m, "time_boot_ms") and m.time_boot_ms > self.clocks.get(m.get_srcSystem(), (0, 0.0))[0]:
                    self.clocks[m.get_srcSystem()] = (m.time_boot_ms, arrived)

    def clock(self, system: int = 1) -> float:
        """An autopilot's time since boot (s), from its latest message that carries one."""
        return self.stamped(system)[0]

    def stamped(self, system: int = 1) -> tuple[float, float]:
        """(time since boot, the wall time that reading arrived) of an autopilot."""
        ms, arrived = self.clocks.get(system, (0, 0.0))
        return ms / 1000.0, arrived

    def altitude(self) -> float:
        m = self.latest.get("GLOBAL_POSITION_INT")
        return m.relative_alt / 1000.0 if m else 0.0

    def armed(self) -> bool:
        hb = self.latest.get("AUTOPILOT_HEARTBEAT")
        return bool(hb and hb.base_mode & 128)

    def command(self, command: int, *params: float) -> None:
        params = (list(params) + [0.0] * 7)[:7]
        self.conn.mav.command_long_send(1, 1, command, 0, *params)

    def close(self) -> None:
        self._stop.set()
        self.thread.join(timeout=2)
        self.conn.close()


def _cpu_seconds(pid: int) -> float:
    fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")


def _children_cpu(pid: int, start: dict, wall: float) -> float:
    """CPU share of a process's children since `start` (pid -> CPU s; a child first seen counts from 0)."""
    total = 0.0
    for child in _children(pid):
        try:
            total += (_cpu_seconds(child) - start.get(child, 0.0)) / wall
        except FileNotFoundError:
            pass
    return total


def _children(pid: int) -> list[int]:
    return [int(c) for c in Path(f"/proc/{pid}/task/{pid}/children").read_text().split()]


def _until(what: str, condition, timeout: float, procs, every=None, period: float = 1.0) -> None:
    deadline, next_try = time.monotonic() + timeout, 0.0
    while not condition():
        if time.monotonic() > deadline:
            raise RuntimeError(f"{what}: not within {timeout} s")
        for proc in procs:
            if proc.poll() is not None:
                raise RuntimeError(f"{what}: {proc.args[0]} exited with {proc.returncode}")
        if every is not None and time.monotonic() > next_try:
            every()
            next_try = time.monotonic() + period
        time.sleep(0.02)


def _plant_stats(plant: subprocess.Popen, path: Path, timeout: float = 10.0) -> dict:
    """The plant's statistics now (SIGUSR1 has it write them)."""
    before = path.stat().st_mtime_ns if path.exists() else 0
    plant.send_signal(signal.SIGUSR1)
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if path.exists() and path.stat().st_mtime_ns != before:
            return json.loads(path.read_text())
        time.sleep(0.01)
    raise RuntimeError("the plant wrote no statistics")


def _frame_costs(first: dict, last: dict) -> dict:
    """Microseconds per frame in each phase between two statistics of the plant."""
    n0, n1 = sum(v["frames"] for v in first["vehicles"]), sum(v["frames"] for v in last["vehicles"])
    if n1 <= n0:
        return {}
    return {k: (last["frame_us"][k] * n1 - first["frame_us"][k] * n0) / (n1 - n0) for k in PHASES}


def run_case(case: dict) -> dict:
    """One flight: start what the case names, fly it, measure the window."""
    from mavbridge.plant.launch import default_ardupilot_defaults, start_ardupilot, start_px4, stop_process
    from mavbridge.plant.profiles import PLUS

    autopilot, physics, speed = case["autopilot"], case["physics"], case["speed"]
    instances = case.get("instances", 1)
    tmp = Path(tempfile.mkdtemp(prefix="bench_", dir="/tmp"))
    procs: list[subprocess.Popen] = []
    plant = None
    stats_path = tmp / "stats.json"
    link = None
    try:
        if physics != "own":
            env = dict(os.environ, PYTHONPATH=case.get("plant_tree") or str(REPO))
            loop = ["--frame-loop", "python" if physics.endswith("-py") else "compiled"] if autopilot == "ardupilot" \
                else []
            plant = subprocess.Popen([sys.executable, "-m", "mavbridge", "--autopilot", autopilot, "--fmu",
                                      case["fmu"], "--speed", str(speed), "-q", "--stats-json", str(stats_path),
                                      "--instances", str(instances), *loop],
                                     stdout=open(tmp / "plant.log", "w"), stderr=subprocess.STDOUT, env=env)  # noqa: SIM115
            procs.append(plant)
        if autopilot == "px4":
            if physics == "own":
                procs.append(start_px4(SITL / "px4", 0, tmp, airframe=SIH_AIRFRAME,
                                       env={"PX4_SIM_SPEED_FACTOR": str(SIH_SPEED)}))
            else:
                for k in range(instances):  # each sends its telemetry to 14550, as system k + 1
                    procs.append(start_px4(SITL / "px4", k, tmp))
            link = Telemetry("udpin:127.0.0.1:14550")
        else:
            binary = SITL / "ardupilot" / "arducopter"
            defaults = default_ardupilot_defaults(binary, PLUS)
            speedup = 100.0 if speed == 0 else speed
            procs.append(start_ardupilot(binary, 0, tmp, defaults, speedup, model="quad" if physics == "own"
                                         else "JSON:127.0.0.1"))
            time.sleep(0.5)
            link = Telemetry("tcp:127.0.0.1:5760")
        mav = link.mavutil.mavlink
        _until("heartbeat", lambda: "AUTOPILOT_HEARTBEAT" in link.latest, 120, procs)
        if autopilot == "ardupilot":  # its telemetry streams start when a ground station asks for them
            link.conn.mav.request_data_stream_send(1, 1, mav.MAV_DATA_STREAM_ALL, 10, 1)
        if case["flight"] == "hover":
            if autopilot == "ardupilot":  # a mode asked for before start-up settles (~5 s) is replaced
                _until("settled", lambda: link.clock() > 6.0, 120, procs)
                _until("GUIDED", lambda: link.latest["AUTOPILOT_HEARTBEAT"].custom_mode == AP_GUIDED, 120, procs,
                       every=lambda: link.conn.mav.set_mode_send(1, 1, AP_GUIDED))
            if autopilot == "px4":
                # Arm and take off in one go: at SIH's speed PX4's disarm-without-takeoff timeout
                # (10 s simulated) passes in a fraction of a wall second.
                def arm_or_take_off() -> None:
                    if link.armed():  # param 7 is an altitude above sea level: NaN takes 2.5 m above home
                        link.command(mav.MAV_CMD_NAV_TAKEOFF, *([math.nan] * 7))
                    else:
                        link.command(mav.MAV_CMD_COMPONENT_ARM_DISARM, 1)
                _until("airborne", lambda: link.altitude() > HEIGHT[autopilot] - 0.3, 240, procs,
                       every=arm_or_take_off, period=0.1)
            else:
                _until("armed", link.armed, 240, procs,
                       every=lambda: link.command(mav.MAV_CMD_COMPONENT_ARM_DISARM, 1))
                link.command(mav.MAV_CMD_NAV_TAKEOFF, 0, 0, 0, 0, 0, 0, HEIGHT[autopilot])
                _until("airborne", lambda: link.altitude() > HEIGHT[autopilot] - 0.3, 180, procs)
            time.sleep(0.5)
        else:
            _until("booted", lambda: all(link.clock(k + 1) > 8.0 for k in range(instances)), 120, procs)
        load = os.getloadavg()[0]
        # (a plant from another checkout may not write its statistics on SIGUSR1)
        first = _plant_stats(plant, stats_path) if plant and instances == 1 and not case.get("plant_tree") else None
        t0, wall0 = [link.stamped(k + 1) for k in range(instances)], time.monotonic()
        cpu0 = {p.pid: _cpu_seconds(p.pid) for p in procs}
        if plant:
            cpu0.update({c: _cpu_seconds(c) for c in _children(plant.pid)})
        worst = 0.0
        while min(link.clock(k + 1) - t0[k][0] for k in range(instances)) < case["seconds"]:
            if time.monotonic() - wall0 > 600:
                raise RuntimeError("the window did not end within 600 s")
            if case["flight"] == "hover":
                worst = max(worst, abs(link.altitude() - HEIGHT[autopilot]))
            time.sleep(0.02)
        wall = time.monotonic() - wall0
        ends = [link.stamped(k + 1) for k in range(instances)]
        sims = [end[0] - start[0] for start, end in zip(t0, ends)]
        rates = [(end[0] - start[0]) / (end[1] - start[1]) for start, end in zip(t0, ends)]
        cpu = {p.pid: (_cpu_seconds(p.pid) - cpu0[p.pid]) / wall for p in procs}
        # A plant of several vehicles: its children's CPU (one process each) counts as the plant's.
        plant_cpu = (cpu[plant.pid] + _children_cpu(plant.pid, cpu0, wall)) if plant else None
        result = {**case, "ok": True, "sim": min(sims), "wall": wall, "real_time_factor": min(rates),
                  "throughput": sum(rates), "load": load, "hover_error": worst,
                  "autopilot_cpu": cpu[procs[-1].pid], "plant_cpu": plant_cpu}
        if first:
            last = _plant_stats(plant, stats_path)
            result["frame_us"] = _frame_costs(first, last)
            frames = sum(v["frames"] for v in last["vehicles"]) - sum(v["frames"] for v in first["vehicles"])
            result["plant_cpu_us_per_frame"] = 1e6 * plant_cpu * wall / frames if frames else None
        return result
    except Exception as error:  # noqa: BLE001 - reported with the logs
        logs = "\n".join(p.read_text(errors="replace")[-1500:] for p in sorted(tmp.rglob("*.log")))
        return {**case, "ok": False, "error": f"{type(error).__name__}: {error}", "logs": logs}
    finally:
        if link is not None:
            link.close()
        for p in reversed(procs):
            stop_process(p, timeout=3.0)


def inside(case_json: str) -> int:
    """In the namespace: loopback up, a /tmp of our own (PX4 keeps lock files there), the case."""
    subprocess.run(["ip", "link", "set", "lo", "up"], check=True)
    subprocess.run(["mount", "-t", "tmpfs", "tmpfs", "/tmp"], check=True)
    print("RESULT " + json.dumps(run_case(json.loads(case_json))), flush=True)
    return 0


def case(**kw) -> dict:
    cmd = ["unshare", "-n", "-m", sys.executable, str(Path(__file__).resolve()), "--case", json.dumps(kw)]
    env = dict(os.environ, PYTHONPATH=str(REPO), QUADFMU_SITL=str(SITL))
    try:
        proc = subprocess.run(cmd, capture_output=True, text=True, env=env, timeout=900)
    except subprocess.TimeoutExpired:
        return {**kw, "ok": False, "error": "timed out"}
    lines = [x for x in proc.stdout.splitlines() if x.startswith("RESULT ")]
    if not lines:
        return {**kw, "ok": False, "error": f"no result\n{proc.stdout[-1500:]}\n{proc.stderr[-1500:]}"}
    return json.loads(lines[-1][len("RESULT "):])


# --- the whole benchmark --------------------------------------------------------------------------
def _fmus(args, tmp: Path) -> dict:
    sys.path.insert(0, str(REPO))
    from quadfmu.fmu.build import build_quad

    fmus = {"quad": args.fmu or build_quad(tmp / "quad.fmu")}
    if args.native_fmu:
        fmus["native"] = args.native_fmu
    else:
        from quadfmu.native.build import build_native

        fmus["native"] = build_native(tmp / "quad_native.fmu")
    return {k: str(Path(v).resolve()) for k, v in fmus.items()}


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--seconds", type=float, default=20.0, help="s of simulation time measured per flight")
    p.add_argument("--paced", type=float, default=10.0, help="s of simulation time measured at --speed 1")
    p.add_argument("--only", choices=("px4", "ardupilot"), help="one autopilot")
    p.add_argument("--physics", nargs="+", choices=PHYSICS, default=list(PHYSICS))
    p.add_argument("--flights", nargs="+", choices=("idle", "hover"), default=["idle", "hover"])
    p.add_argument("--instances", type=int, default=2,
                   help="also PX4 x N on quad_native.fmu, idle, one plant process per vehicle (1: not)")
    p.add_argument("--fmu", type=Path, help="quad.fmu (default: built from this tree)")
    p.add_argument("--native-fmu", type=Path, help="quad_native.fmu (default: built from this tree)")
    p.add_argument("--plant-tree", type=Path, help="run the plant from this checkout instead (to compare a change)")
    p.add_argument("--json", type=Path, help="also write the figures here")
    p.add_argument("--from-json", type=Path, help="print the report of an earlier run's --json file, run nothing")
    p.add_argument("--case", help=argparse.SUPPRESS)
    args = p.parse_args()
    if args.case:
        return inside(args.case)
    if args.from_json:
        saved = json.loads(args.from_json.read_text())
        report(saved["results"], saved["load_before"], saved.get("load_after"))
        return 0
    missing = [str(f) for f in (SITL / "px4" / "bin" / "px4", SITL / "ardupilot" / "arducopter") if not f.exists()]
    if missing or subprocess.run(["unshare", "-n", "-m", "true"], capture_output=True).returncode != 0:
        print(f"needs the SITL binaries ({', '.join(missing) or 'found'}; set QUADFMU_SITL) and root for "
              "`unshare -n -m`", file=sys.stderr)
        return 1
    autopilots = [args.only] if args.only else ["px4", "ardupilot"]
    load_before = os.getloadavg()
    # Outside /tmp: each case mounts a /tmp of its own.
    with tempfile.TemporaryDirectory(dir="/var/tmp") as tmp:
        fmus = _fmus(args, Path(tmp))
        tree = str(args.plant_tree.resolve()) if args.plant_tree else None
        results = []
        for autopilot in autopilots:
            physics_here = [x for x in args.physics if autopilot == "ardupilot" or not x.endswith("-py")]
            for flight in args.flights:
                for physics in physics_here:
                    results.append(case(autopilot=autopilot, physics=physics, flight=flight, speed=0,
                                        seconds=args.seconds, fmu=fmus.get(physics.removesuffix("-py")),
                                        plant_tree=tree))
                    _progress(results[-1])
            if autopilot == "px4" and "native" in args.physics and args.instances > 1:
                results.append(case(autopilot=autopilot, physics="native", flight="idle", speed=0,
                                    seconds=args.seconds, fmu=fmus["native"], plant_tree=tree,
                                    instances=args.instances))
                _progress(results[-1])
            for physics in (x for x in physics_here if x != "own"):
                results.append(case(autopilot=autopilot, physics=physics, flight="idle", speed=1,
                                    seconds=args.paced, fmu=fmus[physics.removesuffix("-py")], plant_tree=tree))
                _progress(results[-1])
    report(results, load_before)
    if args.json:
        args.json.write_text(json.dumps({"load_before": load_before, "load_after": os.getloadavg(),
                                         "cores": os.cpu_count(), "results": results}, indent=1))
    return 0 if any(r["ok"] for r in results) else 1  # a failed flight is reported in its row


def _progress(r: dict) -> None:
    what = f"{r['autopilot']} {r['physics']} {r['flight']} speed {r['speed']:g}"
    if r["ok"]:
        print(f"  {what}: {r['real_time_factor']:.2f}x (load {r['load']:.1f})", file=sys.stderr, flush=True)
    else:
        print(f"  {what}: FAILED {r['error']}\n{r.get('logs', '')[-1500:]}", file=sys.stderr, flush=True)


def report(results: list[dict], load_before: tuple, load_after: tuple | None = None) -> None:
    load_after = load_after or os.getloadavg()
    print(f"machine: {os.cpu_count()} cores; load average {load_before[0]:.1f} before, "
          f"{load_after[0]:.1f} after (above the core count, other work shares the machine)")
    fast = {(r["autopilot"], r["physics"], r["flight"]): r for r in results
            if r["speed"] == 0 and r.get("instances", 1) == 1}
    print(f"\n{'autopilot':<10} {'flight':<6} {'physics':<9} {'sim s/wall s':>12} {'of own':>7} {'goal':>6} "
          f"{'plant CPU':>9} {'us/step':>8} {'autopilot CPU':>13} {'load':>5}")
    for (autopilot, physics, flight), r in fast.items():
        if not r["ok"]:
            print(f"{autopilot:<10} {flight:<6} {physics:<9} FAILED: {r['error'].splitlines()[0]}")
            continue
        own = fast.get((autopilot, "own", flight))
        ratio = r["real_time_factor"] / own["real_time_factor"] if own and own["ok"] and physics != "own" else None
        goal = GOALS.get((autopilot, physics))
        ratio_text = f"{ratio:.2f}" if ratio else ""
        goal_text = f"{goal:g}x" if goal else ""
        cpu_text = "" if r["plant_cpu"] is None else f"{100 * r['plant_cpu']:.0f} %"
        # The plant's CPU per physics step: the figure the machine's load moves least.
        steps = r["real_time_factor"] * RATE[autopilot]  # per wall second
        per_step = "" if r["plant_cpu"] is None else f"{1e6 * r['plant_cpu'] / steps:.0f}"
        print(f"{autopilot:<10} {flight:<6} {physics:<9} {r['real_time_factor']:>11.2f}x {ratio_text:>7} "
              f"{goal_text:>6} {cpu_text:>9} {per_step:>8} {100 * r['autopilot_cpu']:>11.0f} % {r['load']:>5.1f}")
    for r in results:
        if r.get("instances", 1) > 1:
            one = fast.get((r["autopilot"], r["physics"], r["flight"]))
            if r["ok"] and one and one["ok"]:
                print(f"\n{r['instances']} x {r['autopilot']} on {r['physics']}, idle, one plant process each: "
                      f"{r['throughput']:.2f} simulated s per wall s together ({r['real_time_factor']:.2f}x the "
                      f"slowest), {r['throughput'] / one['real_time_factor']:.2f} x one vehicle's")
            else:
                print(f"\n{r['instances']} x {r['autopilot']}: FAILED {r.get('error', '')}")
    print(f"\nat --speed 1 (idle): the plant's share of one core (goal <= {100 * CPU_GOAL:.0f} %)")
    for r in results:
        if r["speed"] == 1:
            text = f"{100 * r['plant_cpu']:.1f} %, {r['real_time_factor']:.3f}x real time" if r["ok"] else "FAILED"
            print(f"  {r['autopilot']:<10} {r['physics']:<9} {text}")
    print("\nwhere a frame's wall time goes in the plant, us per frame at --speed 0 (and the plant's CPU time "
          "per frame: on a loaded machine the difference is time the plant waited for a core)")
    print(f"{'autopilot':<10} {'flight':<6} {'physics':<9} " + " ".join(f"{k:>8}" for k in PHASES)
          + f" {'total':>8} {'CPU':>8}")
    for (autopilot, physics, flight), r in fast.items():
        costs = r.get("frame_us") if r["ok"] else None
        if costs:
            cpu = r.get("plant_cpu_us_per_frame")
            print(f"{autopilot:<10} {flight:<6} {physics:<9} " + " ".join(f"{costs[k]:>8.1f}" for k in PHASES)
                  + f" {sum(costs.values()):>8.1f} {'' if cpu is None else f'{cpu:.1f}':>8}")


if __name__ == "__main__":
    sys.exit(main())
