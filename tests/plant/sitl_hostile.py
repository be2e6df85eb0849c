"""A real PX4 flight while hostile clients hold the plant's port (run as sitl_flight.py is, in
its own network and mount namespace):

    QUADFMU_NETNS=1 unshare -n -m python sitl_hostile.py --fmu quad.fmu

Before PX4 starts, one client connects to the simulator port and sends half a MAVLink frame,
and 200 more connect and say nothing; they all stay open. PX4 must connect, boot, arm and take
off all the same. The last line printed is `RESULT {json}`.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import socket
import sys
import traceback

from sitl_flight import PX4_DIR, Flight, Gcs, _arm, isolate, start_px4

from mavbridge.plant.px4 import PROBATION
from mavbridge.wire.codec import Encoder
from mavbridge.wire.dialect import mavlink as M


def hostile_flight(args) -> dict:
    f = Flight(args, "px4")
    result: dict = {"events": f.events}
    clients: list[socket.socket] = []
    try:
        f.thread.start()
        port = f.vehicle.port()
        heartbeat = Encoder(1, 1).encode(M.MAVLink_heartbeat_message(M.MAV_TYPE_QUADROTOR, M.MAV_AUTOPILOT_PX4,
                                                                     0, 0, 0, 3))
        holder = socket.create_connection(("127.0.0.1", port), timeout=5)
        holder.sendall(heartbeat[:len(heartbeat) // 2])
        clients = [holder] + [socket.create_connection(("127.0.0.1", port), timeout=5) for _ in range(200)]
        f.proc = start_px4(PX4_DIR, 0, f.tmp)
        g = f.gcs = Gcs("udpin:127.0.0.1:14550")
        f.wait("heartbeat", lambda: g.heartbeat() is not None, 30, wall_timeout=60)
        _arm(f, g, 60)
        g.command(M.MAV_CMD_NAV_TAKEOFF, math.nan, 0, 0, math.nan, math.nan, math.nan, math.nan)
        f.wait("airborne", lambda: f.north_east_up()[2] > 2.3, 30)
        # Free-running, PX4 can be airborne before the last silent clients' probation (wall time) is
        # over: wait for it, so the count says whether they were closed, not how fast this machine is.
        f.wait("silent clients closed", lambda: f.vehicle.link.refused >= len(clients), 1e9,
               wall_timeout=PROBATION + 10)
        result.update(ok=True, airborne_at=f.t, refused=f.vehicle.link.refused)
    except Exception as error:  # noqa: BLE001 - reported with the logs
        result.update(ok=False, error=f"{type(error).__name__}: {error}", trace=traceback.format_exc(),
                      logs=f.log_tail())
    finally:
        for c in clients:
            c.close()
    result["stats"] = f.close()
    return result


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser()
    p.add_argument("--fmu", required=True)
    args = p.parse_args(argv)
    # What sitl_flight's Flight reads from its options, at their defaults.
    args.vehicle = args.frame = args.noise = args.wind = args.turbulence = None
    args.speed, args.param = 0.0, []
    if os.environ.get("QUADFMU_NETNS") == "1":
        isolate(args)
    print("RESULT " + json.dumps(hostile_flight(args), default=str), flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
