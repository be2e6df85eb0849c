"""`mavbridge`: fly quad.fmu from a ground station. A thin layer over mavbridge.bridge.

    mavbridge [--fmu quad.fmu] [--out udpout:127.0.0.1:14550 ...] [--sysid 1] [--instances N]
              [--speed 1.0] [--step 0.004] [--home LAT,LON,ALT] [--tlog PATH] [--signing-key HEX]
              [--wind N,E,D] [--turbulence SIGMA[,SIGMA_Z]]
    mavbridge --autopilot px4|ardupilot [--vehicle iris|paper] [--frame plus|x] [--instances K]
              [--speed S] [--launch PATH] [--autopilot-params FILE] [--sensor-noise] [--seed N]
    either: [--view [--view-host 127.0.0.1] [--view-port 0]] [--record FILE.csv]

With --autopilot px4 or ardupilot the bridge is the plant of that autopilot's SITL (mavbridge.plant):
no ground-station link of its own; ground stations talk to the autopilot.

Bad values end with a message naming the value and exit code 2. Ctrl-C or SIGTERM shut down
cleanly (sockets closed, tlog complete).
"""

from __future__ import annotations

import argparse
import json
import logging
import math
import sys
from pathlib import Path

from quadfmu.core.codes import Formulation
from quadfmu.core.sensors import HOME_ALT_RANGE, HOME_ALT_REASON

from .air import air_start_values, parse_turbulence, parse_wind
from .geo import PX4_SITL_HOME, Home
from .view import FlightOutputs
from .view import add_arguments as add_view_arguments
from .wire.codec import parse_signing_key
from .wire.link import parse_endpoint


def _number(text: str, what: str) -> float:
    try:
        v = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{what} {text!r} is not a number") from None
    if not math.isfinite(v):
        raise argparse.ArgumentTypeError(f"{what} {text!r} is not finite")
    return v


def _speed(text: str) -> float:
    v = _number(text, "speed")
    if v < 0:
        raise argparse.ArgumentTypeError(f"speed {text!r} must be >= 0 (0 = as fast as possible)")
    return v


def _step(text: str) -> float:
    v = _number(text, "step")
    if not 0 < v <= 1.0:
        raise argparse.ArgumentTypeError(f"step {text!r} must be in (0, 1] s")
    return v


def _duration(text: str) -> float:
    v = _number(text, "duration")
    if v <= 0:
        raise argparse.ArgumentTypeError(f"duration {text!r} must be > 0")
    return v


def _int_in(lo: int, hi: int, what: str):
    def parse(text: str) -> int:
        try:
            v = int(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"{what} {text!r} is not an integer") from None
        if not lo <= v <= hi:
            raise argparse.ArgumentTypeError(f"{what} {text!r} must be in {lo}..{hi}")
        return v
    return parse


def _home(text: str) -> Home:
    parts = text.split(",")
    if len(parts) != 3:
        raise argparse.ArgumentTypeError(f"home {text!r} must be LAT,LON,ALT")
    lat, lon, alt = (_number(p, "home") for p in parts)
    if not -90 <= lat <= 90:
        raise argparse.ArgumentTypeError(f"home latitude {parts[0]!r} must be in [-90, 90]")
    if not -180 <= lon <= 180:
        raise argparse.ArgumentTypeError(f"home longitude {parts[1]!r} must be in [-180, 180]")
    if not HOME_ALT_RANGE[0] <= alt <= HOME_ALT_RANGE[1]:  # the barometer's atmosphere ends there
        raise argparse.ArgumentTypeError(f"home altitude {parts[2]!r} {HOME_ALT_REASON}")
    return Home(lat, lon, alt)


def _out(text: str) -> str:
    try:
        parse_endpoint(text)
    except ValueError as error:
        raise argparse.ArgumentTypeError(str(error)) from None
    return text


def _key(text: str) -> bytes:
    try:
        return parse_signing_key(text)
    except ValueError as error:
        raise argparse.ArgumentTypeError(str(error)) from None


def _fmu(text: str) -> Path:
    p = Path(text)
    if not p.is_file():
        raise argparse.ArgumentTypeError(f"FMU {text!r} does not exist")
    return p


def _frame(text: str) -> int:
    from .plant.profiles import FRAME_NAMES

    if text.lower() not in FRAME_NAMES:
        raise argparse.ArgumentTypeError(f"frame {text!r} must be one of {', '.join(FRAME_NAMES)}")
    return FRAME_NAMES[text.lower()]


def _vehicle(text: str) -> str:
    from quadfmu.vehicles import preset_names

    if text not in preset_names():
        raise argparse.ArgumentTypeError(f"vehicle {text!r} must be one of {', '.join(preset_names())}")
    return text


def _existing(text: str) -> Path:
    p = Path(text)
    if not p.exists():
        raise argparse.ArgumentTypeError(f"{text!r} does not exist")
    return p


def _param_file(text: str) -> Path:
    """An autopilot parameter file, read now: a file that is not NAME VALUE text is refused by name."""
    from .plant.launch import read_param_file

    p = _existing(text)
    try:
        read_param_file(p)
    except UnicodeDecodeError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a text file of NAME VALUE lines") from None
    except (OSError, ValueError) as error:
        raise argparse.ArgumentTypeError(f"{text!r}: {error}") from None
    return p


def _rate(text: str) -> float:
    v = _number(text, "rate")
    if not 50.0 <= v <= 10000.0:
        raise argparse.ArgumentTypeError(f"rate {text!r} must be in [50, 10000] Hz")
    return v


def make_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="mavbridge", description="Fly quad.fmu from QGroundControl, MAVProxy or MAVSDK.")
    p.add_argument("--fmu", type=_fmu, help="quad.fmu to fly (default: build or find one)")
    p.add_argument("--out", type=_out, action="append", metavar="CONNECTION",
                   help="pymavlink connection string, repeatable (default: udpout:127.0.0.1:14550 for ground "
                        "stations and udpout:127.0.0.1:14540 for offboard APIs); instance i uses each --out port "
                        "+ i (the default ground-station link stays on 14550, as in PX4 SITL)")
    p.add_argument("--sysid", type=_int_in(1, 254, "sysid"),
                   help="system id of the first vehicle (default: 1 + --first-instance)")
    p.add_argument("--instances", type=_int_in(1, 64, "instances"), default=1, help="number of vehicles")
    p.add_argument("--first-instance", type=_int_in(0, 253, "first-instance"), default=0,
                   help="instance index (port offset) of the first vehicle, to run instances in several processes")
    p.add_argument("--speed", type=_speed, default=1.0, help="real-time factor; 0 = as fast as possible")
    p.add_argument("--step", type=_step, default=0.004, help="FMU communication step (s)")
    p.add_argument("--home", type=_home, help="home LAT,LON,ALT (deg, deg, m AMSL; default: PX4 SITL's, with "
                                              "--autopilot ardupilot ArduPilot SITL's)")
    p.add_argument("--tlog", type=Path,
                   help="write a telemetry log (.tlog): every packet sent, every valid packet received")
    p.add_argument("--signing-key", type=_key, metavar="HEX",
                   help="MAVLink 2 signing key, 64 hex digits: sign everything, accept only signed packets")
    p.add_argument("--duration", type=_duration, help="stop after this much simulation time (s)")
    p.add_argument("--stats-json", type=Path, help="write run statistics (real-time factor, jitter, CPU) here at exit")
    p.add_argument("--formulation", type=int, choices=[f.value for f in Formulation], default=Formulation.QUATERNION,
                   help="quad.fmu dynamics: 2 = quaternion (default; any attitude), 1 = the paper's Euler-Lagrange "
                        "(fails at 90 deg of pitch)")
    p.add_argument("-q", "--quiet", action="store_true", help="only warnings and errors")
    p.add_argument("-v", "--verbose", action="store_true",
                   help="debug messages too: why each dropped or rejected message was dropped, with its traceback")
    plant = p.add_argument_group("plant mode (a real autopilot's SITL flies quad.fmu)")
    plant.add_argument("--autopilot", choices=("builtin", "px4", "ardupilot"), default="builtin",
                       help="builtin: mavbridge's own autopilot (default); px4 / ardupilot: be that SITL's simulator "
                            "(PX4: TCP 4560+N; ArduPilot: UDP 9002+10N), in lockstep")
    plant.add_argument("--vehicle", type=_vehicle,
                       help="vehicle preset (quadfmu.vehicles): iris or paper; default: iris for PX4, paper for "
                            "ArduPilot (the ones their stock parameters fly)")
    plant.add_argument("--frame", type=_frame, help="plus or x (default: the vehicle's)")
    plant.add_argument("--rate", type=_rate, help="physics rate in Hz (default: PX4 250, ArduPilot 1200)")
    plant.add_argument("--sensor-noise", action=argparse.BooleanOptionalAction,
                       help="sensor noise with bias random walk (default: on for PX4, whose validators fail "
                            "readings that never change; off for ArduPilot, which makes its own sensors)")
    plant.add_argument("--seed", type=_int_in(0, 2**31 - 1, "seed"), default=0, help="sensor-noise seed")
    plant.add_argument("--frame-loop", choices=("compiled", "python"),
                       help="ArduPilot: serve frames in the compiled loop (built with the system's C compiler on "
                            "first use) or the Python one (default: compiled when it builds; the frames are the same)")
    plant.add_argument("--launch", type=_existing, metavar="PATH",
                       help="also start the autopilot: PX4's SITL folder (bin/px4, etc/) or the arducopter binary")
    plant.add_argument("--autopilot-params", type=_param_file, metavar="FILE",
                       help="with --launch: parameters for the autopilot (PX4: NAME VALUE lines; ArduPilot: a .parm "
                            "file added to its defaults); default for PX4 with the paper's quad: the shipped "
                            "px4_paper.params")
    plant.add_argument("--workdir", type=Path, help="with --launch: where the autopilots run (default: a temporary "
                                                    "folder)")
    # air: drag, wind, turbulence, ground effect
    p.add_argument("--wind", type=parse_wind, metavar="N,E,D",
                   help="steady wind: the air's velocity in m/s north, east, down (turns drag on; docs/air.md)")
    p.add_argument("--turbulence", type=parse_turbulence, metavar="SIGMA[,SIGMA_Z]",
                   help="Dryden turbulence intensity in m/s, horizontal [and vertical] (turns drag on)")
    add_view_arguments(p)
    return p


_BUILTIN_ONLY = ("out", "signing_key", "tlog", "sysid")
_PLANT_ONLY = ("vehicle", "frame", "rate", "frame_loop", "launch", "autopilot_params", "workdir")
_LAUNCH_ONLY = ("autopilot_params", "workdir")


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    if argv[:1] == ["campaign"]:  # a command of its own: docs/campaigns.md
        from .campaign.cli import main as campaign_main

        return campaign_main(argv[1:])
    parser = make_parser()
    args = parser.parse_args(argv)
    if args.autopilot != "builtin":
        used = [n for n in _BUILTIN_ONLY if getattr(args, n) is not None]
        if used:
            parser.error(f"--{used[0].replace('_', '-')} is for the built-in autopilot; with --autopilot "
                         f"{args.autopilot} ground stations talk to the autopilot")
        if args.frame_loop is not None and args.autopilot != "ardupilot":
            parser.error(f"--frame-loop {args.frame_loop} is for --autopilot ardupilot (PX4's frames are served in "
                         "Python)")
        launch_only = [n for n in _LAUNCH_ONLY if getattr(args, n) is not None]
        if launch_only and args.launch is None:
            parser.error(f"--{launch_only[0].replace('_', '-')} {getattr(args, launch_only[0])} needs --launch "
                         "(the autopilot reads it when mavbridge starts it)")
        logging.basicConfig(level=logging.WARNING if args.quiet else logging.INFO, format="mavbridge: %(message)s",
                            stream=sys.stderr)
        from .plant.run import run_plant

        return run_plant(args)
    used = [n for n in (*_PLANT_ONLY, "sensor_noise") if getattr(args, n) is not None]
    if used:
        parser.error(f"--{used[0].replace('_', '-')} needs --autopilot px4 or ardupilot")
    if args.sysid is None:
        args.sysid = 1 + args.first_instance
    if args.sysid + args.instances - 1 > 254:
        parser.error(f"sysid {args.sysid} with {args.instances} instances goes beyond system id 254")
    level = logging.DEBUG if args.verbose else logging.WARNING if args.quiet else logging.INFO
    logging.basicConfig(level=level, format="mavbridge: %(message)s",
                        stream=sys.stderr)
    from .bridge import Bridge, BridgeOptions

    options = BridgeOptions(fmu=args.fmu, outs=args.out, sysid=args.sysid, instances=args.instances,
                            first_instance=args.first_instance, speed=args.speed, step=args.step,
                            home=args.home or PX4_SITL_HOME, tlog=args.tlog, signing_key=args.signing_key,
                            duration=args.duration, formulation=Formulation(args.formulation),
                            parameters=air_start_values(args.wind, args.turbulence))
    try:
        bridge = Bridge(options)
    except (OSError, ValueError) as error:
        print(f"mavbridge: {error}", file=sys.stderr)
        return 1
    except KeyboardInterrupt:
        return 130
    log = logging.getLogger("mavbridge")
    try:
        outputs = FlightOutputs(bridge.vehicles, [f"sysid {v.sysid}" for v in bridge.vehicles], args,
                                "mavbridge, built-in autopilot", options.parameters)
    except OSError as error:
        bridge.close()
        print(f"mavbridge: --view/--record: {error}", file=sys.stderr)
        return 2
    for line in bridge.describe():
        log.info("%s", line)
    try:
        bridge.run()
    finally:
        outputs.close()
    stats = bridge.stats()
    log.info("stopped at t = %.3f s sim after %.3f s wall (real-time factor %.4f)", stats["sim_time"],
             stats["wall_time"], stats["real_time_factor"])
    if args.stats_json:
        args.stats_json.write_text(json.dumps(stats, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
