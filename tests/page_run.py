"""Runs commands of a documentation page as a user types them, one after another in one folder.

    unshare -n -m python page_run.py DIR PLACES.json COMMAND...

Inside a private network and mount namespace (the commands bind fixed ports, 14550 and 8786,
and PX4 keeps lock files in /tmp): loopback up, a /tmp of its own that keeps DIR, this checkout,
the Python environment and the SITL binaries visible. Each COMMAND (a page's line, placeholders
and all) goes through page_commands.typed() and then to bash, in DIR, unchanged:

- a command that ends by itself must exit 0 and write the files it names (non-empty);
- a long-running one (see check()) is started and checked for what it promises, then stopped
  with SIGINT (a console such as MAVProxy: end of input, Ctrl-D) and must exit cleanly (0, or
  130 for "interrupted") within STOP_TIMEOUT, with no traceback; those the page leaves running
  (`&`, or KEPT: "in another terminal") stop after the page's last command, last started first;
- `export NAME=VALUE` holds for the lines after it, as in the user's shell.

The last line printed is `RESULT {json}`: per command its outcome, and `ok`.
"""

from __future__ import annotations

import json
import os
import re
import shlex
import signal
import socket
import subprocess
import sys
import time
import traceback
import urllib.request
from pathlib import Path

from page_commands import typed, words

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE / "plant"))
from sitl_flight import SHARED, private_tmp_script, visible_paths  # noqa: E402

STOP_TIMEOUT = 30.0
START_TIMEOUT = 180.0
WRITES = re.compile(r"(?:--output-file|--output|--plot|--record|-o)\s+(\S+)")
# What a command writes where its options do not say (the page's text does).
WRITES_BY_DEFAULT = {"quadfmu build": ["quad.fmu"], "quadfmu build --all": ["quad.fmu", "mavlink_gateway.fmu"],
                     "mkdocs build --strict": ["site/index.html"]}


def written(command: str) -> list[str]:
    """The files a command that ended says it wrote: its output options, a campaign's report in
    its results folder (--out DIR, default NAME_results), a figures folder, the defaults above;
    for each part of an `a && b` line."""
    names = []
    for part in words(command).split("&&"):
        w = shlex.split(part)
        w[0] = Path(w[0]).name  # .venv/bin/mkdocs is mkdocs
        names += WRITES.findall(part)
        if w[:2] == ["mavbridge", "campaign"]:
            out = w[w.index("--out") + 1] if "--out" in w else f"{Path(w[2]).stem}_results"
            names.append(f"{out}/report.html")
        if "--dir" in w:
            names.append(f"{w[w.index('--dir') + 1]}/step_response.png")
        names += WRITES_BY_DEFAULT.get(" ".join(w), [])
    return names


def _heartbeat(url: str, since: float, proc: subprocess.Popen) -> str:
    from pymavlink import mavutil

    while True:
        try:
            conn = mavutil.mavlink_connection(url, source_system=255)
            break
        except ConnectionRefusedError:  # tcp: nothing listens yet (ArduPilot opens its port a moment after start)
            if proc.poll() is not None or time.monotonic() - since > START_TIMEOUT:
                raise
            time.sleep(0.5)
    try:
        while time.monotonic() - since < START_TIMEOUT:
            if proc.poll() is not None:
                raise AssertionError(f"exited {proc.returncode} before a HEARTBEAT on {url}")
            m = conn.recv_match(type="HEARTBEAT", blocking=True, timeout=0.5)
            if m is not None and m.get_srcComponent() == 1:
                return f"HEARTBEAT of system {m.get_srcSystem()} on {url}"
        raise AssertionError(f"no HEARTBEAT on {url} within {START_TIMEOUT:g} s")
    finally:
        conn.close()


def _printed(pattern: str, log: Path, since: float, proc: subprocess.Popen) -> re.Match:
    while not (found := re.search(pattern, log.read_text(errors="replace"))):
        if proc.poll() is not None:
            raise AssertionError(f"exited {proc.returncode} before printing {pattern!r}")
        if time.monotonic() - since > START_TIMEOUT:
            raise AssertionError(f"did not print {pattern!r} within {START_TIMEOUT:g} s")
        time.sleep(0.2)
    return found


def _view(log: Path, since: float, proc: subprocess.Popen) -> str:
    url = _printed(r"view: (http://\S+)", log, since, proc).group(1)
    with urllib.request.urlopen(url + "scene.json", timeout=10) as r:
        scene = json.loads(r.read())
    return f"{url} serves {len(scene['vehicles'])} vehicle(s), {scene['mode']}"


def _listening(port: int, since: float, proc: subprocess.Popen) -> str:
    while True:
        try:
            socket.create_connection(("127.0.0.1", port), timeout=1).close()
            return f"listening on {port}"
        except OSError:
            if proc.poll() is not None or time.monotonic() - since > START_TIMEOUT:
                raise AssertionError(f"nothing listening on {port}") from None
            time.sleep(0.2)


GCS_LINK = {"builtin": "udpin:127.0.0.1:14550", "px4": "udpin:127.0.0.1:14550", "ardupilot": "tcp:127.0.0.1:5760"}


def check(command: str, log: Path, since: float, proc: subprocess.Popen) -> str | None:
    """What a long-running command promises, checked; None for a command that ends by itself."""
    w = words(command).removesuffix("&").split()
    if "--view" in w or w[:2] == ["quadfmu", "view"]:
        return _view(log, since, proc)
    if w[0] == "mavbridge" and "--duration" not in w and w[1:2] != ["campaign"]:
        autopilot = w[w.index("--autopilot") + 1] if "--autopilot" in w else "builtin"
        if autopilot != "builtin" and "--launch" not in w:  # the plant alone: it waits for its autopilot
            return _printed(r"instance 0: \w+ plant for vehicle .*", log, since, proc).group(0)
        return _heartbeat(GCS_LINK[autopilot], since, proc)
    if w[0].endswith("/px4") or w[0].startswith("PX4_SYS_AUTOSTART="):
        return _heartbeat(GCS_LINK["px4"], since, proc)
    if w[0] == "arducopter":
        return _heartbeat(GCS_LINK["ardupilot"], since, proc)
    if w[:2] == ["quadfmu", "cosim"] and "--real-time" in w:
        return _heartbeat(GCS_LINK["builtin"], since, proc)
    if w[0] == "mavproxy.py":
        return _printed(r"Detected vehicle \d+:\d+|online system \d+", log, since, proc).group(0)
    if w[:2] == ["dask", "scheduler"]:
        return _listening(int(w[w.index("--port") + 1]), since, proc)
    if w[:2] == ["dask", "worker"]:
        return _printed(r"Registered to:\s*\S+", log, since, proc).group(0)
    return None


KEPT = ("quadfmu cosim ground_station --real-time", "dask scheduler", "dask worker")


def stop(proc: subprocess.Popen, log: Path, command: str) -> str:
    """SIGINT (Ctrl-C); a console (MAVProxy) gets what ends it at a terminal, Ctrl-D (end of input)."""
    console = command.startswith("mavproxy.py")
    if proc.poll() is None:
        if console:
            proc.stdin.close()
        elif command.startswith("dask "):
            # Its nanny closes its worker process itself; a SIGINT to both at once (a terminal's Ctrl-C
            # to the group) races the two, and the worker then logs a closed-connection traceback.
            os.kill(proc.pid, signal.SIGINT)
        else:
            os.killpg(proc.pid, signal.SIGINT)
        try:
            proc.wait(timeout=STOP_TIMEOUT)
        except subprocess.TimeoutExpired:
            os.killpg(proc.pid, signal.SIGKILL)
            proc.wait(timeout=10)
            raise AssertionError(f"still running {STOP_TIMEOUT:g} s after SIGINT") from None
    printed = log.read_text(errors="replace")
    clean = (1,) if console else (0, 130)  # MAVProxy ends every session with exit 1, once its modules are unloaded
    if command.startswith("arducopter"):  # ArduPilot's SITL has no handler: Ctrl-C ends it by the signal
        clean = (-signal.SIGINT,)
    if proc.returncode not in clean or "Traceback" in printed or console and "Unloading module" not in printed:
        raise AssertionError(f"stopped with exit {proc.returncode}:\n{printed[-3000:]}")
    return f"stopped cleanly (exit {proc.returncode})"


def run_page(folder: Path, places: dict, commands: list[str]) -> dict:
    """`places`: placeholder values; "prepare", commands run first the same way (what the page
    says the user already has running); "PATH", folders the page says the user has on the PATH."""
    env = dict(os.environ, PYTHONUNBUFFERED="1")
    env["PATH"] = os.pathsep.join([str(Path(sys.executable).parent), *places.get("PATH", "").split(os.pathsep),
                                   env.get("PATH", "")])
    commands = [*places.get("prepare", []), *commands]
    env.pop("DISPLAY", None)
    outcomes, running, ok = [], [], True
    try:
        for n, command in enumerate(commands):
            line = typed(command, places)
            log = folder / f".command{n}.log"
            outcome = {"command": command, "typed": line}
            outcomes.append(outcome)
            if words(line).startswith("export "):  # the shell the user types into keeps it for the next lines
                env.update(dict(a.split("=", 1) for a in shlex.split(words(line))[1:]))
                outcome["result"] = "exported"
                continue
            since = time.monotonic()
            with log.open("w") as out:
                proc = subprocess.Popen(["bash", "-c", line.removesuffix("&").rstrip() if words(line).endswith("&")
                                         else line], cwd=folder, env=env, stdout=out, stderr=subprocess.STDOUT,
                                        stdin=subprocess.PIPE, start_new_session=True)
            try:
                promised = check(command, log, since, proc)
                if promised is None:
                    proc.communicate(timeout=900)
                    assert proc.returncode == 0, f"exit {proc.returncode}:\n{log.read_text(errors='replace')[-3000:]}"
                    wrote = written(line)
                    for name in wrote:
                        assert (folder / name).is_file() and (folder / name).stat().st_size > 0, f"no {name}"
                    outcome["result"] = f"exit 0{', wrote ' + ', '.join(wrote) if wrote else ''}"
                else:
                    outcome["result"] = promised
                    if words(line).endswith("&") or words(line).startswith(KEPT):
                        running.append((outcome, proc, log))
                    else:
                        outcome["result"] += "; " + stop(proc, log, line)
            except BaseException:
                if proc.poll() is None:
                    os.killpg(proc.pid, signal.SIGKILL)
                raise
    except Exception as error:  # noqa: BLE001 - reported per command
        ok = False
        outcomes[-1]["error"] = f"{type(error).__name__}: {error}"
        outcomes[-1]["trace"] = traceback.format_exc()
    finally:
        for outcome, proc, log in reversed(running):
            try:
                outcome["result"] += "; " + stop(proc, log, outcome["typed"])
            except AssertionError as error:
                ok = False
                outcome["error"] = str(error)
    return {"ok": ok, "outcomes": outcomes}


def main(argv: list[str]) -> int:
    folder, places, commands = Path(argv[0]), json.loads(argv[1]), argv[2:]
    if os.environ.get("QUADFMU_NETNS") == "1":
        subprocess.run(["ip", "link", "set", "lo", "up"], check=True)
        keep = [folder, *visible_paths(), SHARED, Path(os.environ.get("QUADFMU_CACHE", folder))]
        subprocess.run(["bash", "-c", private_tmp_script(keep)], check=True)
    print("RESULT " + json.dumps(run_page(folder, places, commands)), flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
