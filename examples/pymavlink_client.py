"""A pymavlink ground station: start mavbridge, arm, take off to 5 m, land. Time runs 4x real time.

    python examples/pymavlink_client.py [PORT]     (UDP port for the link, default 14560)
"""

import subprocess
import sys
import time

from pymavlink import mavutil

port = int(sys.argv[1]) if len(sys.argv) > 1 else 14560
bridge = subprocess.Popen([sys.executable, "-m", "mavbridge", "--out", f"udpout:127.0.0.1:{port}",
                           "--speed", "4", "--duration", "200", "-q"])
gcs = mavutil.mavlink_connection(f"udpin:127.0.0.1:{port}", source_system=255, source_component=190)


def wait(mtype: str, condition=lambda m: True, timeout: float = 30.0):
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        m = gcs.recv_match(type=mtype, blocking=True, timeout=0.5)
        if m is not None and condition(m):
            return m
    raise TimeoutError(f"no {mtype} as expected within {timeout} s")


def command(cmd: int, *params: float) -> int:
    gcs.mav.command_long_send(1, 1, cmd, 0, *(list(params) + [0.0] * 7)[:7])
    return wait("COMMAND_ACK", lambda m: m.command == cmd).result


try:
    wait("HEARTBEAT", lambda m: m.get_srcSystem() == 1)
    print("vehicle 1 is up; arm:", command(mavutil.mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 1))
    nan = float("nan")
    print("take off to 5 m:", command(mavutil.mavlink.MAV_CMD_NAV_TAKEOFF, 0, 0, 0, nan, nan, nan, 5.0))
    up = wait("LOCAL_POSITION_NED", lambda m: m.z < -4.7)
    print(f"at {-up.z:.2f} m; land:", command(mavutil.mavlink.MAV_CMD_NAV_LAND, 0, 0, 0, nan, nan, nan, 0.0))
    wait("EXTENDED_SYS_STATE", lambda m: m.landed_state == mavutil.mavlink.MAV_LANDED_STATE_ON_GROUND, timeout=60)
    print("landed")
finally:
    gcs.close()
    bridge.terminate()
    bridge.wait(timeout=10)
