"""Every command docs/view.md shows, read from the page by page_commands and run as typed (the one
naming path/to/px4 is tests/test_docs_commands.py's): each serving one prints its address and
serves its scene until SIGINT, then exits 0."""

from __future__ import annotations

import csv
import json
import os
import re
import shlex
import signal
import subprocess
import sys
import time
import urllib.request
from pathlib import Path

import pytest
from page_commands import commands

REPO = Path(__file__).resolve().parents[2]
PAGE = REPO / "docs" / "view.md"
BIN = Path(sys.executable).parent


def _commands() -> list[str]:
    return [c for c in commands(PAGE) if "path/to/" not in c]


def _serve(command: str, cwd: Path, env: dict) -> dict:
    log = cwd / f"{command.split()[0]}.log"
    with log.open("w") as out:
        proc = subprocess.Popen(["bash", "-c", f"exec {command}"], cwd=cwd, env=env, stdout=out,
                                stderr=subprocess.STDOUT)
        try:
            deadline = time.monotonic() + 120
            while not (found := re.search(r"view: (http://\S+)", log.read_text())):
                assert proc.poll() is None and time.monotonic() < deadline, log.read_text()
                time.sleep(0.1)
            with urllib.request.urlopen(found.group(1) + "scene.json", timeout=10) as r:
                scene = json.loads(r.read())
        finally:
            proc.send_signal(signal.SIGINT)  # Ctrl-C
            code = proc.wait(timeout=30)
    assert code == 0, log.read_text()
    return scene


@pytest.mark.slow
def test_every_command_of_the_view_page_runs_as_typed(quad_fmu, tmp_path):
    with (tmp_path / "trajectories.csv").open("w", newline="") as f:  # a campaign's file, two runs
        csv.writer(f).writerows([["run_id", "time", "x", "y", "z", "phi", "theta", "psi"],
                                 *([run, t, 0, 0, t, 0, 0, 0] for run in (6, 7) for t in (0.0, 1.0))])
    env = dict(os.environ, PYTHONUNBUFFERED="1", QUADFMU_FMU=str(quad_fmu))  # no first-use build of the native FMU
    env["PATH"] = os.pathsep.join([str(BIN), env.get("PATH", "")])
    ran = []
    for command in _commands():
        words = shlex.split(command, comments=True)
        if "--view" in words or words[:2] == ["quadfmu", "view"]:
            scene = _serve(command, tmp_path, env)
            expected = 2 if "--instances" in words else 1
            assert len(scene["vehicles"]) == expected, (command, scene)
            assert scene["mode"] == ("live" if words[0] == "mavbridge" else "replay"), command
        else:
            subprocess.run(["bash", "-c", command], cwd=tmp_path, env=env, check=True, timeout=300, capture_output=True)
        ran.append(command)
    assert len(ran) >= 8, ran
    assert (tmp_path / "flight.csv").is_file() and (tmp_path / "takeoff.csv").is_file()
