"""Headless Chromium (Debian's package, driven by Playwright) for the view's tests and scripts.

Playwright's own browser downloads are never used: the system's chromium is launched by path.
SwiftShader renders WebGL on the CPU, so the page draws with no GPU and no display.
"""

from __future__ import annotations

import io
import os
import shutil
import time
from pathlib import Path

import numpy as np

CHROMIUM = Path(os.environ.get("QUADFMU_CHROMIUM", "/usr/bin/chromium"))
ARGS = ["--headless", "--no-sandbox", "--use-gl=swiftshader", "--enable-unsafe-swiftshader",
        "--disable-background-networking", "--disable-component-update", "--disable-sync", "--no-first-run"]
VIEWPORT = {"width": 1000, "height": 620}
HUD_WIDTH = 330  # px on the right that the HUD covers
COLOUR_TOLERANCE = 40  # per channel, 0..255: anti-aliased edges blend the body into the ground


def missing() -> str | None:
    """Why the browser tests cannot run here, or None."""
    try:
        import playwright.sync_api  # noqa: F401
    except ImportError:
        return "playwright is not installed (pip install -e '.[test]')"
    if not (CHROMIUM.is_file() or shutil.which(str(CHROMIUM))):
        return f"no Chromium at {CHROMIUM} (apt-get install chromium; or set QUADFMU_CHROMIUM)"
    return None


def launch(playwright):
    return playwright.chromium.launch(executable_path=str(CHROMIUM), args=ARGS)


class Page:
    """A page of the view, with every console error and uncaught exception it reports."""

    def __init__(self, browser, url: str, timeout: float = 30.0) -> None:
        self.page = browser.new_page(viewport=VIEWPORT)
        self.errors: list[str] = []
        self.page.on("console", lambda m: self.errors.append(m.text) if m.type == "error" else None)
        self.page.on("pageerror", lambda e: self.errors.append(f"uncaught: {e}"))
        self.page.on("requestfailed", lambda r: self.errors.append(f"request failed: {r.url}"))
        self.requests: list[str] = []
        self.page.on("request", lambda r: self.requests.append(r.url))
        self.page.goto(url)
        self.page.wait_for_function("window.quadview && window.quadview.ready && window.quadview.frames > 0",
                                    timeout=timeout * 1000)

    def hook(self, expression: str):
        """Evaluate `expression` on the page's debug hook, window.quadview (docs/view.md)."""
        return self.page.evaluate(f"(() => {{ const q = window.quadview; return {expression}; }})()")

    def wait(self, expression: str, timeout: float) -> None:
        """Until the hook expression is true; at most `timeout` s."""
        deadline = time.monotonic() + timeout
        while not self.hook(expression):
            if time.monotonic() > deadline:
                raise AssertionError(f"not within {timeout} s: {expression} (hook state {self.hook('q.state(0)')})")
            time.sleep(0.05)

    def hud(self) -> dict[str, str]:
        return {k: self.page.inner_text(f"#hud-{k}") for k in ("time", "rtf", "height", "attitude", "mode")}

    def frames_after(self, count: int, timeout: float = 10.0) -> None:
        """Until the page has drawn a frame after `count` (so a screenshot shows the latest state)."""
        self.wait(f"q.frames > {count}", timeout)

    def screenshot(self) -> bytes:
        return self.page.screenshot()


def colour_of(hex_colour: str) -> np.ndarray:
    return np.array([int(hex_colour[i:i + 2], 16) for i in (1, 3, 5)], dtype=float)


def pixels_of(png: bytes, hex_colour: str) -> tuple[float, float, int]:
    """(x, y, count): the centroid and number of pixels of `hex_colour` in the scene (HUD excluded)."""
    from PIL import Image

    image = np.asarray(Image.open(io.BytesIO(png)).convert("RGB"), dtype=float)[:, :-HUD_WIDTH]
    near = np.all(np.abs(image - colour_of(hex_colour)) <= COLOUR_TOLERANCE, axis=2)
    ys, xs = np.nonzero(near)
    if len(xs) == 0:
        return float("nan"), float("nan"), 0
    return float(xs.mean()), float(ys.mean()), int(len(xs))


def changed_share(a: bytes, b: bytes) -> float:
    """The share of scene pixels (HUD excluded) that differ between two screenshots."""
    from PIL import Image

    first, second = (np.asarray(Image.open(io.BytesIO(p)).convert("RGB"), dtype=int)[:, :-HUD_WIDTH] for p in (a, b))
    return float(np.mean(np.any(np.abs(first - second) > 8, axis=2)))
