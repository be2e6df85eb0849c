"""`--view` and `--record`: the flight's state taken out of its loop by taps (mavbridge.tap).

--view serves the 3D page (quadfmu.view) and hands it each vehicle's state at most VIEW_RATE
times a wall second; --record writes the state every RECORD_INTERVAL s of simulation time to a
CSV that `quadfmu view` replays. Both work for the built-in autopilot and the plant alike: all
they need of a vehicle is `add_tap`, `instance`, `host.param_values` and a name.
"""

from __future__ import annotations

import argparse
import csv
from pathlib import Path

from quadfmu.view.commands import add_view_options, start_server
from quadfmu.view.feed import LiveFeed
from quadfmu.view.geometry import vehicle_geometry
from quadfmu.view.server import ViewServer

from .tap import STATE_OUTPUTS, Tap

VIEW_OUTPUTS = (*STATE_OUTPUTS, "gust_x", "gust_y", "gust_z")
VIEW_RATE = 30.0  # snapshots a wall second: smooth in a browser, nothing for the loop
RECORD_INTERVAL = 0.02  # s of simulation time between recorded rows (50 Hz)
RECORD_COLUMNS = ("time", "instance", *VIEW_OUTPUTS, "armed")


def add_arguments(parser: argparse.ArgumentParser) -> None:
    group = parser.add_argument_group("seeing the flight (docs/view.md)")
    group.add_argument("--view", action="store_true",
                       help="serve a live 3D view of every vehicle; prints its address (http://127.0.0.1:PORT/)")
    add_view_options(group)
    group.add_argument("--record", type=Path, metavar="FILE",
                       help=f"write every vehicle's true state every {RECORD_INTERVAL:g} s of simulation time to this "
                            "CSV (`quadfmu view FILE` replays it)")


def outputs_of(vehicle) -> tuple[str, ...]:
    """The VIEW_OUTPUTS this vehicle's FMU has (an FMU of one's own may lack the gusts)."""
    return tuple(n for n in VIEW_OUTPUTS if n in vehicle.host.vars)


def wind_of(parameters: dict) -> list[float]:
    """The steady wind (ENU, m/s) of the FMU start values, as the page draws it."""
    return [float(parameters.get(f"wind_{a}", 0.0)) for a in "xyz"]


def start_view(vehicles: list, names: list[str], args: argparse.Namespace, title: str, wind: list[float]
               ) -> ViewServer:
    """Serve the live view of `vehicles` (each with add_tap and host.param_values); raises OSError."""
    feed = LiveFeed(len(vehicles))
    scene = {"title": title, "wind": wind,
             "vehicles": [vehicle_geometry(v.host.param_values, name) for v, name in zip(vehicles, names)]}
    server = start_server(scene, args, feed=feed)
    for i, v in enumerate(vehicles):
        v.add_tap(Tap(feed.callback(i), names=outputs_of(v), wall_interval=1.0 / VIEW_RATE))
    return server


class Recorder:
    """The --record CSV: one row per vehicle every RECORD_INTERVAL s of simulation time.

    Its tap callbacks run in the flight loop's thread and only write a row into the file's buffer."""

    def __init__(self, path: Path, vehicles: list) -> None:
        path.parent.mkdir(parents=True, exist_ok=True)
        self._file = path.open("w", newline="", encoding="utf-8")
        self._writer = csv.writer(self._file)
        self._writer.writerow(RECORD_COLUMNS)
        for v in vehicles:
            v.add_tap(Tap(self._row_writer(v.instance), names=outputs_of(v), sim_interval=RECORD_INTERVAL))

    def _row_writer(self, instance: int):
        def write(sim_time: float, values: dict) -> None:  # a missing output is an empty cell
            self._writer.writerow([f"{sim_time:.6f}", instance, *(repr(values[n]) if n in values else ""
                                                                  for n in VIEW_OUTPUTS), int(bool(values["armed"]))])
        return write

    def close(self) -> None:
        self._file.close()


class FlightOutputs:
    """What --view and --record attach to a flight's vehicles; `close` when the flight ends."""

    def __init__(self, vehicles: list, names: list[str], args: argparse.Namespace, title: str,
                 parameters: dict) -> None:
        self.server: ViewServer | None = None
        self.recorder: Recorder | None = None
        try:
            if args.record is not None:
                self.recorder = Recorder(args.record, vehicles)
            if args.view:
                self.server = start_view(vehicles, names, args, title, wind_of(parameters))
        except OSError:
            self.close()
            raise

    def close(self) -> None:
        if self.server is not None:
            self.server.close()
        if self.recorder is not None:
            self.recorder.close()
