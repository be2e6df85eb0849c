"""`quadfmu view RESULT` and `quadfmu run SCENARIO --view`: a replay in the browser.

The server prints its address and serves until Ctrl-C (or SIGTERM); it opens no browser itself.
"""

from __future__ import annotations

import argparse
import signal
import sys
import threading

from .geometry import preset_geometry, vehicle_geometry
from .replay import ReplayError, load_replay
from .server import ViewServer

USAGE_ERROR = 2


def port_number(text: str) -> int:
    """A TCP port for --view-port: 0 (any free port) to 65535."""
    try:
        port = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"view port {text!r} is not an integer") from None
    if not 0 <= port <= 65535:
        raise argparse.ArgumentTypeError(f"view port {text!r} must be in 0..65535 (0 = a free port)")
    return port


def add_view_options(parser: argparse.ArgumentParser | argparse._ArgumentGroup) -> None:
    """--view-host and --view-port, shared by every command that serves the view."""
    parser.add_argument("--view-host", default="127.0.0.1",
                        help="address the view's server binds to (default 127.0.0.1: this machine only)")
    parser.add_argument("--view-port", type=port_number, default=0, help="its TCP port (default 0: a free one)")


def start_server(scene: dict, args: argparse.Namespace, **kw) -> ViewServer:
    """A started ViewServer on --view-host/--view-port; raises OSError when the address is taken or invalid."""
    server = ViewServer(scene, host=args.view_host, port=args.view_port, **kw).start()
    print(f"view: {server.url}", flush=True)
    return server


def serve_until_interrupted(server: ViewServer) -> int:
    """Block until Ctrl-C or SIGTERM, then close the server; returns exit code 0."""
    done = threading.Event()
    previous = {}
    if threading.current_thread() is threading.main_thread():
        for sig in (signal.SIGINT, signal.SIGTERM):
            previous[sig] = signal.signal(sig, lambda *_: done.set())
    print("serving the replay; Ctrl-C stops", flush=True)
    try:
        while not done.wait(0.5):
            pass
    finally:
        server.close()
        for sig, handler in previous.items():
            signal.signal(sig, handler)
    return 0


def show_replay(replay: dict, geometry: dict, args: argparse.Namespace, title: str,
                wind: list[float] | None = None) -> int:
    """Serve `replay` (drawn as `geometry`, with the steady `wind` in ENU m/s) until interrupted."""
    scene = {"title": title, "wind": wind, "vehicles": [{**geometry, "name": v["label"] if len(replay["vehicles"]) > 1
                                                         else geometry["name"]} for v in replay["vehicles"]]}
    try:
        server = start_server(scene, args, replay=replay)
    except OSError as error:
        print(f"quadfmu {args.command}: --view-host {args.view_host} --view-port {args.view_port}: {error}",
              file=sys.stderr)
        return USAGE_ERROR
    return serve_until_interrupted(server)


def scenario_geometry(scenario) -> dict:
    """The drawn vehicle of a scenario: quad.fmu's defaults with the scenario's start values."""
    return vehicle_geometry(scenario.start_values, scenario.name)


def scenario_wind(scenario) -> list[float]:
    """A scenario's steady wind (its constant wind_x/y/z inputs), ENU m/s."""
    return [float(scenario.constants.get(f"wind_{a}", 0.0)) for a in "xyz"]


def _view(args: argparse.Namespace) -> int:
    try:
        replay = load_replay(args.result, run=args.run)
    except ReplayError as error:
        print(f"quadfmu view: error: {error}", file=sys.stderr)
        return USAGE_ERROR
    try:
        geometry = preset_geometry(args.vehicle)
    except KeyError as error:
        print(f"quadfmu view: error: --vehicle: {error.args[0]}", file=sys.stderr)
        return USAGE_ERROR
    title = f"{replay['file']}" + (f", run {args.run}" if args.run is not None else "")
    return show_replay(replay, geometry, args, title)


def add_view_command(sub: argparse._SubParsersAction) -> None:
    view = sub.add_parser("view", help="replay a result file in a 3D view in the browser (docs/view.md)")
    view.add_argument("result", help="a scenario run's CSV (quadfmu run --output), a mavbridge --record CSV or a "
                                     "campaign trajectory (.csv or .parquet)")
    view.add_argument("--run", help="with a run_id column: the run to show")
    view.add_argument("--vehicle", default="paper", help="the vehicle preset to draw (default paper: quad.fmu's "
                                                         "defaults; iris for PX4 flights)")
    add_view_options(view)
    view.set_defaults(func=_view)
