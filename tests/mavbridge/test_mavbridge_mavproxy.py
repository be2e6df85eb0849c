"""MAVProxy, headless with commands on stdin, flies the bridge: detects, lists parameters, arms."""

from __future__ import annotations

import os
import queue
import shutil
import subprocess
import sys
import threading
import time
from pathlib import Path

import pytest
from mavbridge_gcs import N_PARAMS, free_port

MAVPROXY = Path(sys.executable).parent / "mavproxy.py"
pytestmark = [pytest.mark.skipif(not MAVPROXY.exists() and not shutil.which("mavproxy.py"), reason="no MAVProxy"),
              pytest.mark.slow]


class MavProxy:
    def __init__(self, port: int, home: Path) -> None:
        env = dict(os.environ, HOME=str(home))
        env.pop("DISPLAY", None)
        exe = str(MAVPROXY) if MAVPROXY.exists() else shutil.which("mavproxy.py")
        self.proc = subprocess.Popen(
            [sys.executable, exe, f"--master=udpin:127.0.0.1:{port}", "--no-state", "--cmd=set param_ftp 0"],
            stdin=subprocess.PIPE, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True, bufsize=1,
            env=env, cwd=str(home))
        self.lines: queue.Queue = queue.Queue()
        self.seen: list[str] = []
        threading.Thread(target=self._read, daemon=True).start()

    def _read(self) -> None:
        for line in self.proc.stdout:
            self.lines.put(line.rstrip())

    def expect(self, text: str, timeout: float) -> str:
        for line in self.seen:
            if text in line:
                self.seen.remove(line)
                return line
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            try:
                line = self.lines.get(timeout=max(deadline - time.monotonic(), 0.01))
            except queue.Empty:
                break
            if text in line:
                return line
            self.seen.append(line)
        raise AssertionError(f"MAVProxy never printed {text!r}; it printed:\n" + "\n".join(self.seen[-40:]))

    def send(self, command: str) -> None:
        self.proc.stdin.write(command + "\n")
        self.proc.stdin.flush()

    def close(self) -> None:
        try:
            self.proc.stdin.close()  # EOF: interactive MAVProxy shuts down
            self.proc.wait(timeout=8)
        except (subprocess.TimeoutExpired, OSError):
            self.proc.kill()
            self.proc.wait(timeout=5)


def test_mavproxy_detects_lists_parameters_and_arms(start_bridge, tmp_path):
    port = free_port()
    mp = MavProxy(port, tmp_path)
    try:
        start_bridge(port, speed=2.0)
        mp.expect("Detected vehicle 1:1", timeout=30)
        line = mp.expect("parameters", timeout=20)
        assert f"Received {N_PARAMS} parameters" in line
        mp.send("param show QUAD_KP")
        assert mp.expect("QUAD_KP", timeout=5).split()[-1] == "8.0"
        mp.send("arm throttle")
        mp.expect("COMPONENT_ARM_DISARM: ACCEPTED", timeout=10)
        mp.expect("ARMED", timeout=5)
    finally:
        mp.close()
