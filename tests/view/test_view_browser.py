"""The page in a real browser: headless Chromium loads it while a real flight runs, and a replay.

Each test reads what a person sees: screenshots at two times (the vehicle's body colour found in
the pixels, and compared with where the page's debug hook says it drew the vehicle), the HUD's
text, and the browser console, which must stay free of errors.
"""

from __future__ import annotations

import math
import sys
import threading
from pathlib import Path

import pytest
from browser import Page, changed_share, pixels_of
from mavbridge_gcs import GroundStation, free_port
from pymavlink.dialects.v20 import development as M

pytestmark = pytest.mark.slow
NEAR = 30  # px: the body's centroid in the pixels vs the hook's projection of the vehicle's position


def _seen(page: Page) -> tuple[bytes, dict, list[dict], dict]:
    """(screenshot, the vehicle's pixels, where the hook says it drew the vehicle just before and
    just after the screenshot, the HUD)."""
    before = page.hook("q.drawn(0)")
    png = page.screenshot()
    after = page.hook("q.drawn(0)")
    x, y, count = pixels_of(png, page.hook("q.colour(0)"))
    return png, {"x": x, "y": y, "count": count}, [before, after], page.hud()


def _drawn_where_the_hook_says(pixels: dict, drawn: list[dict]) -> None:
    """The body colour's centroid lies near the hook's position of the vehicle (between the frames
    drawn just before and just after the screenshot: a live vehicle moves meanwhile)."""
    assert pixels["count"] > 20, f"the vehicle's body colour is not on the screen: {pixels}"
    (x0, y0), (x1, y1) = ((d["x"], d["y"]) for d in drawn)
    length = math.hypot(x1 - x0, y1 - y0)
    share = 0.0 if length == 0 else min(1.0, max(0.0, ((pixels["x"] - x0) * (x1 - x0) + (pixels["y"] - y0) * (y1 - y0))
                                                  / length**2))
    nearest = (x0 + share * (x1 - x0), y0 + share * (y1 - y0))
    assert math.hypot(pixels["x"] - nearest[0], pixels["y"] - nearest[1]) < NEAR, (pixels, drawn)


def test_a_live_flight_of_the_built_in_autopilot_moves_the_vehicle_and_the_hud(browser, serve, quad_fmu):
    port = free_port()
    gcs = GroundStation(port, heartbeat=True)
    done = threading.Event()

    def keep_the_link() -> None:  # heartbeats, or the bridge's link-loss failsafe lands the vehicle
        while not done.is_set():
            gcs.pump(0.05)
            gcs.trim()

    pumping = threading.Thread(target=keep_the_link, daemon=True)
    try:
        bridge = serve(sys.executable, "-m", "mavbridge", "--fmu", str(quad_fmu), "--out", f"udpout:127.0.0.1:{port}",
                       "--speed", "2", "--duration", "120", "--view", "--view-port", "0")
        assert bridge.url.startswith("http://127.0.0.1:")
        page = Page(browser, bridge.url + "?follow=0&camera=-3,-5,1.5&target=0,0,1.5")
        page.wait("q.messages > 0 && q.state(0) !== null", 20)
        first, pixels1, screen1, hud1 = _seen(page)  # on the ground, disarmed
        gcs.connect(timeout=60)
        assert gcs.arm(timeout=20).result == M.MAV_RESULT_ACCEPTED  # bounds for a machine busy with other work
        assert gcs.takeoff(3.0, timeout=20).result == M.MAV_RESULT_ACCEPTED
        pumping.start()
        page.wait("q.state(0).z > 2.5", 60)
        second, pixels2, screen2, hud2 = _seen(page)
    finally:
        done.set()
        if pumping.is_alive():
            pumping.join(timeout=5)
        gcs.close()
    _drawn_where_the_hook_says(pixels1, screen1)
    _drawn_where_the_hook_says(pixels2, screen2)
    assert pixels2["y"] < pixels1["y"] - 20, f"the vehicle did not climb on the screen: {pixels1} -> {pixels2}"
    assert changed_share(first, second) > 0.001
    assert hud1["time"] != hud2["time"], (hud1, hud2)
    assert float(hud1["height"].split()[0]) == pytest.approx(0.0, abs=0.01)
    assert float(hud2["height"].split()[0]) > 2.5
    assert hud1["mode"] == "POSITION, disarmed" and hud2["mode"].endswith(", armed"), (hud1, hud2)
    assert "real time" in hud2["rtf"], hud2
    assert page.errors == []
    assert all(url.startswith(bridge.url) or url.startswith("data:") for url in page.requests), page.requests


def test_the_replay_slider_moves_the_vehicle(browser, serve, quad_fmu, tmp_path):
    from quadfmu.scenarios.runner import run_scenario, write_result

    csv = write_result(run_scenario("takeoff", fmu=quad_fmu).result, tmp_path / "takeoff.csv")
    viewer = serve(str(Path(sys.executable).parent / "quadfmu"), "view", str(csv), "--view-port", "0")
    page = Page(browser, viewer.url + "?follow=0&play=0&camera=-3,-5,2&target=0,0,2")
    slider = page.page.locator("#slider")
    shots = []
    for value in ("0", "200"):  # t = 0 s (on the ground) and t = 2 s (4.3 m up)
        slider.fill(value)
        shots.append(_seen(page))
    (first, pixels1, screen1, hud1), (second, pixels2, screen2, hud2) = shots
    _drawn_where_the_hook_says(pixels1, screen1)
    _drawn_where_the_hook_says(pixels2, screen2)
    assert pixels2["y"] < pixels1["y"] - 20, f"the slider did not lift the vehicle: {pixels1} -> {pixels2}"
    assert hud1["time"] == "0.00 s" and hud2["time"] == "2.00 s", (hud1, hud2)
    assert float(hud2["height"].split()[0]) == pytest.approx(4.0 / 0.936, abs=0.1)  # z = t^2 / (2 m), 1 N net
    assert page.errors == []
