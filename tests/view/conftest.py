"""The view's tests: its server and replay files here, and the page itself in headless Chromium.

The browser tests skip with one reason when Chromium or Playwright is missing, unless
QUADFMU_REQUIRE_BROWSER=1 (as in .ci/run), where a missing browser is a failure.
"""

from __future__ import annotations

import os
import re
import subprocess
import time
from pathlib import Path

import pytest
from browser import launch, missing

REPO = Path(__file__).resolve().parents[2]


@pytest.fixture(scope="session")
def browser_here() -> None:
    """Skips (or with QUADFMU_REQUIRE_BROWSER=1 fails) when Chromium or Playwright is missing."""
    why = missing()
    if why:
        if os.environ.get("QUADFMU_REQUIRE_BROWSER") == "1":
            pytest.fail(f"QUADFMU_REQUIRE_BROWSER=1 but {why}")
        pytest.skip(why)


@pytest.fixture(scope="session")
def browser(browser_here):
    """Headless Chromium (Playwright's Browser), for the session."""
    from playwright.sync_api import sync_playwright

    with sync_playwright() as playwright:
        chromium = launch(playwright)
        yield chromium
        chromium.close()


class Served:
    """A command that serves the view in a subprocess; `url` is the address it printed."""

    def __init__(self, args: list[str], log: Path, timeout: float = 60.0) -> None:
        self.log_path = log
        self._log = open(log, "w")  # noqa: SIM115 - closed in stop()
        env = dict(os.environ, PYTHONUNBUFFERED="1")
        self.proc = subprocess.Popen(args, stdout=self._log, stderr=subprocess.STDOUT, env=env,
                                     cwd=str(REPO))
        deadline = time.monotonic() + timeout
        self.url = None
        while self.url is None:
            found = re.search(r"view: (http://\S+)", log.read_text())
            if found:
                self.url = found.group(1)
            elif self.proc.poll() is not None or time.monotonic() > deadline:
                self.stop()
                raise AssertionError(f"no view address from {args} (exit {self.proc.returncode}):\n{log.read_text()}")
            else:
                time.sleep(0.05)

    def output(self) -> str:
        self._log.flush()
        return self.log_path.read_text()

    def stop(self) -> int | None:
        if self.proc.poll() is None:
            self.proc.terminate()
            try:
                self.proc.wait(timeout=10)
            except subprocess.TimeoutExpired:
                self.proc.kill()
                self.proc.wait(timeout=5)
        self._log.close()
        return self.proc.returncode


@pytest.fixture
def serve(tmp_path):
    """serve(*command) -> Served: a command printing `view: URL`, stopped after the test."""
    started: list[Served] = []

    def start(*args: str, timeout: float = 60.0) -> Served:
        s = Served(list(args), tmp_path / f"served{len(started)}.log", timeout)
        started.append(s)
        return s

    yield start
    for s in started:
        s.stop()
