"""Benchmark: does a browser watching the flight slow it? The speed-0 real-time factor of real PX4
and ArduCopter SITL hovering on quad.fmu, with `--view` and the page open in headless Chromium,
against the same flight without `--view`.

    python benchmarks/view.py [--fmu quad.fmu] [--hover 120] [--repeat 2] [--browser-nice 0] [--no-browser]
                              [--autopilots px4,ardupilot]

Each flight is tests/plant/sitl_flight.py's `hover-process` (the plant as users run it,
`mavbridge --autopilot ...` in its own process; simulated time from the autopilot's telemetry),
in a private network and mount namespace (needs root for `unshare`). Each round flies three times,
in a rotating order: without --view; with --view and no page open (the taps and the server alone);
with the page open in Chromium (Debian's, by Playwright, SwiftShader), following the vehicle. The
hover is timed once the page has loaded and is receiving.
The goal: within 5 %. Chromium draws WebGL on the CPU here, on the cores the autopilot and the
plant use: --browser-nice lowers its priority; --no-browser leaves out the flights with the page.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
sys.path[:0] = [str(REPO / "tests" / "plant"), str(REPO / "tests" / "view")]

VIEW_PORT = 8765  # inside the namespace nothing else listens
GOAL = 0.05


def watch(url: str, stop: threading.Event, seen: dict, nice: int) -> None:
    """Keep the page open until `stop`; sample what it has received and drawn, twice a second,
    as (monotonic time, messages, frames) in seen["samples"]."""
    from browser import Page, launch
    from playwright.sync_api import sync_playwright

    if nice:
        os.nice(nice)  # this thread only (Linux); the browser it starts inherits it
    seen["samples"] = []
    try:
        with sync_playwright() as playwright:
            browser = launch(playwright)
            deadline = time.monotonic() + 120
            while True:  # the plant opens its server when it starts
                try:
                    page = Page(browser, url, timeout=30)
                    break
                except Exception:  # not listening yet (Playwright raises its own Error)
                    if time.monotonic() > deadline or stop.is_set():
                        raise
                    time.sleep(0.5)
            while not stop.wait(0.5):
                counts = page.hook("[q.messages, q.frames]")
                seen["samples"].append((time.monotonic(), *counts))
            seen["errors"] = page.errors
            browser.close()
    except Exception as error:  # noqa: BLE001 - reported with the figures
        seen["error"] = f"{type(error).__name__}: {error}"


def page_open(seen: dict, stop: threading.Event, timeout: float = 180.0) -> None:
    """Until the page has received messages from the flight (its server is up, the page loaded)."""
    deadline = time.monotonic() + timeout
    while not (seen.get("samples") and seen["samples"][-1][1] > 0):
        if seen.get("error") or time.monotonic() > deadline:
            stop.set()
            raise RuntimeError(f"the page did not open: {seen.get('error') or f'not within {timeout:g} s'}")
        time.sleep(0.2)


def during(samples: list, window: tuple[float, float]) -> dict:
    """What the page received and drew within the measured window (the samples inside it)."""
    inside = [s for s in samples if window[0] <= s[0] <= window[1]]
    if len(inside) < 2:
        return {"messages": 0, "frames": 0, "fps": 0.0}
    (t0, m0, f0), (t1, m1, f1) = inside[0], inside[-1]
    return {"messages": m1 - m0, "frames": f1 - f0, "fps": (f1 - f0) / (t1 - t0)}


def inside(args) -> dict:
    from sitl_flight import hover_process, isolate

    isolate(args)
    seen: dict = {}
    stop = threading.Event()
    thread = None
    args.plant_arg = ["--view", "--view-port", str(VIEW_PORT)] if args.view else []
    if args.view and not args.no_browser:
        thread = threading.Thread(target=watch, args=(f"http://127.0.0.1:{VIEW_PORT}/", stop, seen, args.browser_nice),
                                  daemon=True)
        thread.start()
        args.before_measuring = lambda: page_open(seen, stop)  # the hover is timed with the page open
    result = hover_process(args)
    stop.set()
    if thread is not None:
        thread.join(timeout=30)
    if result.get("ok") and thread is not None:
        result["browser"] = {**during(seen.get("samples", []), result["window"]), "errors": seen.get("errors"),
                             "error": seen.get("error")}
    else:
        result["browser"] = {"error": seen.get("error")}
    return result


def namespaced(args: list[str], what: str, timeout: float = 900) -> dict:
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


def flight(fmu: Path, autopilot: str, view: bool, hover: float, nice: int, browser: bool = True) -> dict:
    result = namespaced([__file__, "--inside", "--autopilot", autopilot, "--fmu", str(fmu), "--hover", str(hover),
                         "--browser-nice", str(nice), *(["--view"] if view else []),
                         *([] if browser else ["--no-browser"])], autopilot, timeout=900)
    if view and browser and (result["browser"].get("error") or not result["browser"].get("messages")):
        raise RuntimeError(f"{autopilot}: the page did not follow the flight: {result['browser']}")
    return result


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--fmu", type=Path, help="quad.fmu (default: built from this tree)")
    p.add_argument("--hover", type=float, default=120.0, help="s of hover at --speed 0 (simulation time)")
    p.add_argument("--browser-nice", type=int, default=0, help="nice value for Chromium (0: as any program)")
    p.add_argument("--no-browser", action="store_true",
                   help="--view with no page open: the server and its taps alone, without a browser's CPU")
    p.add_argument("--autopilots", default="px4,ardupilot", help="which autopilots (comma-separated)")
    p.add_argument("--repeat", type=int, default=3, help="pairs of flights per autopilot, alternating the order")
    p.add_argument("--json", type=Path, help="also write the figures here")
    p.add_argument("--inside", action="store_true", help=argparse.SUPPRESS)
    p.add_argument("--autopilot", default="px4", help=argparse.SUPPRESS)
    p.add_argument("--view", action="store_true", help=argparse.SUPPRESS)
    args = p.parse_args()
    if args.inside:
        args.speed, args.fmu = 0.0, str(args.fmu)
        print("RESULT " + json.dumps(inside(args)), flush=True)
        return 0
    sides = ("plain", "view", "page")  # without --view; --view and no page; --view with the page open
    if args.no_browser:
        sides = ("plain", "view")
    figures = {}
    with tempfile.TemporaryDirectory() as tmp:
        fmu = args.fmu
        if fmu is None:
            from quadfmu.fmu.build import build_quad

            fmu = build_quad(Path(tmp) / "quad.fmu")
        for autopilot in args.autopilots.split(","):
            rounds = []
            for i in range(args.repeat):  # the order rotates: a load that drifts during a round favours no side
                round_ = {}
                for side in sides[i % len(sides):] + sides[:i % len(sides)]:
                    load = os.getloadavg()[0]
                    result = flight(fmu, autopilot, side != "plain", args.hover, args.browser_nice, side == "page")
                    round_[side] = {"real_time_factor": result["real_time_factor"],
                                    "plant_cpu_share": result["plant_cpu_share"],
                                    "load_before": load, "load_after": os.getloadavg()[0],
                                    "browser": result["browser"]}
                for side in sides[1:]:
                    round_[f"ratio_{side}"] = round_[side]["real_time_factor"] / round_["plain"]["real_time_factor"]
                rounds.append(round_)
            figures[autopilot] = rounds
    print(f"load average 1 min now {os.getloadavg()[0]:.1f} (2 cores; above 2, other work competes for them and the "
          f"figures scatter); Chromium's nice value {args.browser_nice}; goal: ratio >= {1 - GOAL:.2f}")
    print(f"{'autopilot':<10} {'without --view':>15} {'--view, no page':>16} {'ratio':>6} {'page open':>10} "
          f"{'ratio':>6} {'load (min..max)':>16} {'page while timed: messages, frames/s':>37}")
    for name, rounds in figures.items():
        for r in rounds:
            loads = sorted(x for side in sides for x in (r[side]["load_before"], r[side]["load_after"]))
            page = r.get("page")
            print(f"{name:<10} {r['plain']['real_time_factor']:>14.2f}x {r['view']['real_time_factor']:>15.2f}x "
                  f"{r['ratio_view']:>6.3f} "
                  + (f"{page['real_time_factor']:>9.2f}x {r['ratio_page']:>6.3f} " if page else f"{'-':>10} {'-':>6} ")
                  + f"{loads[0]:>7.1f}..{loads[-1]:<7.1f}"
                  + (f" {page['browser'].get('messages', 0):>26}, {page['browser'].get('fps', 0.0):.1f}"
                     if page else ""))
        for side in sides[1:]:
            ratios = sorted(r[f"ratio_{side}"] for r in rounds)
            print(f"{name}: median ratio {'with --view and no page' if side == 'view' else 'with the page open'} "
                  f"{ratios[len(ratios) // 2]:.3f} over {len(ratios)} round(s)")
    if args.json:
        args.json.write_text(json.dumps(figures, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
