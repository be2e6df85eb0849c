"""A real PX4 SITL flight with `mavbridge --autopilot px4 --launch ... --view`, seen in headless Chromium.

Run inside a private network and mount namespace, as tests/view/test_view_sitl.py does:

    QUADFMU_NETNS=1 unshare -n -m python sitl_view.py --fmu quad.fmu [--shot docs/view_px4.png]

The plant runs as users run it (`mavbridge` in its own process, which starts PX4); a pymavlink
ground station arms and takes off; the page is looked at on the ground and in the air. The last
line printed is `RESULT {json}` with both screenshots (base64), the vehicle's pixels, the hook's
positions, the HUD and the browser's console errors. --shot also writes the airborne view, seen
by the following camera, to a PNG (the screenshot in docs/view.md).
"""

from __future__ import annotations

import argparse
import base64
import json
import math
import os
import re
import subprocess
import sys
import tempfile
import time
import traceback
from pathlib import Path

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE.parent / "plant"))
from browser import Page, launch, pixels_of  # noqa: E402
from pymavlink import mavutil  # noqa: E402
from sitl_flight import PX4_DIR, Gcs, _until, asking, isolate  # noqa: E402

CAMERA = "follow=0&camera=-3,-5,1.6&target=0,0,1.3"  # sees the ground and 2.5 m up
SHOT_CAMERA = "camera=-1.1,-1.7,3.2&target=0,0,2.4"  # follows, a little above and behind


def look(page: Page) -> dict:
    before = page.hook("q.drawn(0)")
    png = page.screenshot()
    after = page.hook("q.drawn(0)")
    x, y, count = pixels_of(png, page.hook("q.colour(0)"))
    return {"png": base64.b64encode(png).decode(), "pixels": {"x": x, "y": y, "count": count},
            "drawn": [{k: d[k] for k in ("x", "y")} for d in (before, after)], "hud": page.hud(),
            "z": after["state"]["z"] if after and after.get("state") else None}


def flight(args) -> dict:
    from playwright.sync_api import sync_playwright

    tmp = Path(tempfile.mkdtemp(prefix="view_px4_"))
    log = tmp / "mavbridge.log"
    plant = subprocess.Popen([sys.executable, "-m", "mavbridge", "--autopilot", "px4", "--fmu", args.fmu, "--launch",
                              str(PX4_DIR), "--workdir", str(tmp), "--speed", str(args.speed), "--view",
                              "--view-port", "0"], stdout=open(log, "w"), stderr=subprocess.STDOUT)  # noqa: SIM115
    result: dict = {}
    g = None
    try:
        _until("the view's address", lambda: re.search(r"view: (http://\S+)", log.read_text()), 60, [plant])
        url = re.search(r"view: (http://\S+)", log.read_text()).group(1)
        g = Gcs("udpin:127.0.0.1:14550")
        with sync_playwright() as playwright:
            browser = launch(playwright)
            page = Page(browser, url + "?" + CAMERA, timeout=60)
            page.wait("q.messages > 0 && q.state(0) !== null", 60)
            result["ground"] = look(page)
            _until("armed", asking(g.armed, lambda: g.command(mavutil.mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 1)), 120,
                   [plant])
            g.command(mavutil.mavlink.MAV_CMD_NAV_TAKEOFF, *([math.nan] * 7))  # to PX4's 2.5 m
            page.wait("q.state(0).z > 2.0", 90)
            result["air"] = look(page)
            if args.shot:
                page.page.close()  # one page at a time: software WebGL shares the CPU with the flight
                close = Page(browser, url + "?" + SHOT_CAMERA, timeout=60)
                close.wait("q.messages > 10", 30)
                time.sleep(2.0)  # a trail and 2 s of the plots
                Path(args.shot).write_bytes(close.screenshot())
            result.update(errors=page.errors + (close.errors if args.shot else []), requests=page.requests, url=url,
                          ok=True)
            browser.close()
    except Exception as error:  # noqa: BLE001 - reported with the log
        result.update(ok=False, error=f"{type(error).__name__}: {error}", trace=traceback.format_exc(),
                      log=log.read_text(errors="replace")[-4000:])
    finally:
        if g is not None:
            g.close()
        plant.terminate()
        try:
            plant.wait(timeout=20)
        except subprocess.TimeoutExpired:
            plant.kill()
    return result


def main() -> int:
    p = argparse.ArgumentParser()
    p.add_argument("--fmu", required=True)
    p.add_argument("--speed", type=float, default=2.0)
    p.add_argument("--shot", type=Path, help="also write the airborne view, following the vehicle, here")
    args = p.parse_args()
    if args.shot:
        args.shot = args.shot.resolve()
    if os.environ.get("QUADFMU_NETNS") == "1":
        isolate(args)
    print("RESULT " + json.dumps(flight(args)), flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
