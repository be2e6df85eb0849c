"""Types docs/autopilots.md's MAVProxy recipe for one autopilot into real MAVProxy, flying real SITL on quad.fmu.

    unshare -n -m python mavproxy_recipe.py px4|ardupilot --fmu quad.fmu

Inside a private network and mount namespace (as sitl_flight.py runs): the page's own
`mavbridge --autopilot ... --launch path/to/...` line, as typed (the autopilot's folder for the
placeholder), starts the plant and the autopilot in a fresh folder holding quad.fmu, MAVProxy
connects as the page says, and each line of the page's recipe is typed at its prompt as a user
would, retried while the autopilot is still starting (the page says to). MAVProxy relays to a
pymavlink observer that reads the height and the arming state. The last line printed is `RESULT {json}`.
"""

from __future__ import annotations

import argparse
import contextlib
import json
import os
import queue
import shutil
import signal
import subprocess
import sys
import tempfile
import threading
import time
import traceback
from pathlib import Path

from pymavlink import mavutil
from sitl_flight import ARDUCOPTER, MAVPROXY, PX4_DIR, private_tmp_script, visible_paths

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
from page_commands import commands, typed, words

from mavbridge.plant.launch import stop_process

PAGE = Path(__file__).resolve().parents[2] / "docs" / "autopilots.md"
MASTER = {"px4": "udpin:127.0.0.1:14550", "ardupilot": "tcp:127.0.0.1:5760"}
AP_GUIDED = 4
READY = {"px4": "parameters", "ardupilot": "EKF3 IMU0 is using GPS"}


def recipe(autopilot: str, page: Path = PAGE) -> list[str]:
    """The commands of the page's `<!-- AUTOPILOT mavproxy recipe ... -->` block, comments dropped."""
    return commands(page, f"{autopilot} mavproxy")


def launch_line(autopilot: str, page: Path = PAGE) -> str:
    """The page's first `mavbridge --autopilot AUTOPILOT --launch ...` line, comment and all."""
    return next(c for c in commands(page) if words(c).startswith(f"mavbridge --autopilot {autopilot} --launch"))


class Session:
    def __init__(self, autopilot: str, home: Path) -> None:
        env = dict(os.environ, HOME=str(home))
        env.pop("DISPLAY", None)
        self.proc = subprocess.Popen([sys.executable, str(MAVPROXY), f"--master={MASTER[autopilot]}",
                                      "--out=udpout:127.0.0.1:14551"], stdin=subprocess.PIPE,
                                     stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True, bufsize=1,
                                     env=env, cwd=str(home), start_new_session=True)
        self.lines: queue.Queue = queue.Queue()
        self.printed: list[str] = []
        threading.Thread(target=self._read, daemon=True).start()
        self.watch = mavutil.mavlink_connection("udpin:127.0.0.1:14551")
        self.height = 0.0
        self.armed = False
        self.custom_mode = None

    def _read(self) -> None:
        for line in self.proc.stdout:
            self.lines.put(line.rstrip())

    def pump(self, seconds: float) -> None:
        end = time.monotonic() + seconds
        while True:
            while not self.lines.empty():
                self.printed.append(self.lines.get())
            m = self.watch.recv_match(type=["GLOBAL_POSITION_INT", "HEARTBEAT"], blocking=True, timeout=0.05)
            if m is not None and m.get_type() == "GLOBAL_POSITION_INT":
                self.height = m.relative_alt / 1000.0
            elif m is not None and m.get_srcComponent() == 1 and m.type != mavutil.mavlink.MAV_TYPE_GCS:
                self.armed = bool(m.base_mode & mavutil.mavlink.MAV_MODE_FLAG_SAFETY_ARMED)
                self.custom_mode = m.custom_mode
            if time.monotonic() >= end:
                return

    def type(self, command: str) -> None:
        self.printed.append(f">> {command}")
        self.proc.stdin.write(command + "\n")
        self.proc.stdin.flush()

    def until(self, what: str, condition, timeout: float, retry: str | None = None, every: float = 5.0) -> None:
        deadline, next_try = time.monotonic() + timeout, time.monotonic() + every
        while not condition():
            if time.monotonic() > deadline:
                raise TimeoutError(f"{what}: not within {timeout:g} s (height {self.height:.2f} m, "
                                   f"armed {self.armed})")
            if retry is not None and time.monotonic() > next_try:
                self.type(retry)
                next_try = time.monotonic() + every
            self.pump(0.2)

    def said(self, text: str) -> bool:
        return any(text in line for line in self.printed)

    def close(self) -> None:
        try:
            self.proc.stdin.close()  # EOF: MAVProxy shuts down
            self.proc.wait(timeout=8)
        except (subprocess.TimeoutExpired, OSError):
            pass
        with contextlib.suppress(ProcessLookupError):  # and the processes it started with it
            os.killpg(self.proc.pid, signal.SIGKILL)
        self.proc.wait(timeout=5)
        self.watch.close()


def fly(autopilot: str, commands: list[str], session: Session) -> dict:
    """Type each command, waiting for what it does; returns the heights reached."""
    target, climbed = 2.5, 0.0
    ready = READY[autopilot]  # what the page says to wait for before typing
    session.until(f"MAVProxy printed {ready!r}", lambda: session.said(ready), 600)
    for command in commands:
        words = command.split()
        session.type(command)
        if words[:2] == ["param", "set"]:
            if words[2] in ("MIS_TAKEOFF_ALT",):
                target = float(words[3])
            session.pump(2.0)
        elif command == "arm throttle":
            session.until("armed", lambda: session.armed, 300, retry=command, every=8.0)
        elif command == "mode guided":
            session.until("GUIDED", lambda: session.custom_mode == AP_GUIDED, 300, retry=command, every=5.0)
        elif words[0] == "takeoff" or command == "long DO_SET_MODE 1 4 2":
            if words[0] == "takeoff":
                target = float(words[1])
            session.until("climbed", lambda goal=target: session.height > goal - 0.5, 240)
            session.pump(5.0)  # and holds
            climbed = session.height
        elif command in ("long DO_SET_MODE 1 4 6", "mode land"):
            session.until("landed and disarmed", lambda: session.height < 0.5 and not session.armed, 300)
        else:
            raise ValueError(f"the recipe has a line this test does not know how to wait for: {command!r}")
    return {"target": target, "climbed": climbed, "final_height": session.height, "armed": session.armed}


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser()
    p.add_argument("autopilot", choices=sorted(MASTER))
    p.add_argument("--fmu", required=True)
    args = p.parse_args(argv)
    fmu = Path(args.fmu).read_bytes()
    subprocess.run(["ip", "link", "set", "lo", "up"], check=True)
    subprocess.run(["bash", "-c", private_tmp_script(visible_paths())], check=True)
    work = Path(tempfile.mkdtemp(prefix=f"mavproxy_{args.autopilot}_"))
    (work / "quad.fmu").write_bytes(fmu)
    commands = recipe(args.autopilot)
    result: dict = {"commands": commands}
    session = plant = None
    try:
        line = typed(launch_line(args.autopilot), {"px4": str(PX4_DIR), "arducopter": str(ARDUCOPTER)})
        result["launch"] = line
        env = dict(os.environ, QUADFMU_FMU=str(work / "quad.fmu"),  # the FMU under test, not the cached build
                   PATH=os.pathsep.join([str(Path(sys.executable).parent), os.environ.get("PATH", "")]))
        plant = subprocess.Popen(["bash", "-c", f"exec {line}"], cwd=work, env=env,
                                 stdout=open(work / "plant.log", "w"), stderr=subprocess.STDOUT)  # noqa: SIM115
        session = Session(args.autopilot, work)
        result.update(fly(args.autopilot, commands, session), ok=True)
    except Exception as error:  # noqa: BLE001 - reported with MAVProxy's output
        result.update(ok=False, error=f"{type(error).__name__}: {error}", trace=traceback.format_exc())
    finally:
        if session is not None:
            result["mavproxy"] = session.printed[-60:]
            session.close()
        if plant is not None:
            stop_process(plant)
            result["plant_log"] = (work / "plant.log").read_text(errors="replace")[-2000:]
        shutil.rmtree(work, ignore_errors=True)
    print("RESULT " + json.dumps(result, default=str), flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
