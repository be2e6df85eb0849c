"""quad.fmu and mavlink_gateway.fmu wired by name in a master loop written here, on fmpy.

Lockstep and as fast as possible: after each step the ground station reads what arrived, and it
sends its heartbeat on simulation time, so a flight is reproducible whatever the machine's speed.
"""

from __future__ import annotations

import math

import fmuhost
from mavbridge_gcs import GroundStation
from pymavlink.dialects.v20 import development as M

from mavbridge.gateway.variables import GATEWAY_COMMANDS, GATEWAY_STATE

STEP = 0.004


class Lockstep:
    def __init__(self, quad_fmu, gateway_fmu, port: int, name: str = "lock", **gateway_values) -> None:
        self.gcs = GroundStation(port)
        self.quad = fmuhost.Quad(quad_fmu, name=f"{name}_quad").start(ground_contact=True, psi0=math.pi / 2,
                                                                      mode=0)
        values = {"links": f"udpout:127.0.0.1:{port}", **gateway_values}
        self.gateway = fmuhost.Quad(gateway_fmu, name=f"{name}_gateway").start(**values)
        self.next_heartbeat = 0.0

    @property
    def t(self) -> float:
        return self.quad.t

    def step(self) -> None:
        self.gateway.set(**dict(zip(GATEWAY_STATE, self.quad.get(*GATEWAY_STATE))))
        self.gateway.step(STEP)
        self.quad.set(**dict(zip(GATEWAY_COMMANDS, self.gateway.get(*GATEWAY_COMMANDS))))
        self.quad.step(STEP)
        self.gcs.pump(0.0)
        if self.gcs.peer is not None and self.t >= self.next_heartbeat:
            self.next_heartbeat = self.t + 1.0
            self.gcs.mav.heartbeat_send(M.MAV_TYPE_GCS, M.MAV_AUTOPILOT_INVALID, 0, 0, M.MAV_STATE_ACTIVE)

    def run(self, seconds: float) -> None:
        for _ in range(round(seconds / STEP)):
            self.step()

    def run_until(self, predicate, seconds: float) -> bool:
        """Step until predicate() holds, at most `seconds` of simulation time."""
        for _ in range(round(seconds / STEP)):
            self.step()
            if predicate():
                return True
        return False

    def command(self, command: int, *params: float, seconds: float = 1.0):
        """Send a COMMAND_LONG and step until its COMMAND_ACK (at most `seconds` of sim time)."""
        p = list(params) + [0.0] * (7 - len(params))
        n = len(self.acks(command))
        self.gcs.mav.command_long_send(1, 1, command, 0, *p)
        assert self.run_until(lambda: len(self.acks(command)) > n, seconds), f"no COMMAND_ACK for {command}"
        return self.acks(command)[n]

    def acks(self, command: int) -> list:
        return [m for _, m in self.gcs.log if m.get_type() == "COMMAND_ACK" and m.command == command]

    def latest(self, mtype: str):
        return self.gcs.latest(mtype)

    def close(self) -> None:
        self.gateway.free()
        self.quad.free()
        self.gcs.close()


def fly_takeoff_hold_land(loop: Lockstep) -> dict:
    """Arm, take off to 5 m, hold, land; asserts as mavbridge's flight test does; returns numbers."""
    assert loop.run_until(lambda: loop.gcs.peer is not None, 2.0), "no telemetry from the gateway"
    loop.run(1.0)
    assert loop.command(M.MAV_CMD_COMPONENT_ARM_DISARM, 1).result == M.MAV_RESULT_ACCEPTED
    loop.run(0.5)
    assert loop.latest("HEARTBEAT").base_mode & M.MAV_MODE_FLAG_SAFETY_ARMED
    takeoff = loop.command(M.MAV_CMD_NAV_TAKEOFF, 0, 0, 0, math.nan, math.nan, math.nan, 5.0)
    assert takeoff.result in (M.MAV_RESULT_ACCEPTED, M.MAV_RESULT_IN_PROGRESS)
    reached = loop.run_until(lambda: abs(loop.latest("LOCAL_POSITION_NED").z + 5.0) <= 0.3, 15.0)
    assert reached, f"z = {loop.latest('LOCAL_POSITION_NED').z}"
    held = []
    for _ in range(round(3.0 / STEP)):
        loop.step()
        held.append(loop.latest("LOCAL_POSITION_NED").z)
    assert max(abs(z + 5.0) for z in held) <= 0.3, (min(held), max(held))
    assert loop.command(M.MAV_CMD_NAV_LAND, 0, 0, 0, math.nan, math.nan, math.nan, 0).result in (
        M.MAV_RESULT_ACCEPTED, M.MAV_RESULT_IN_PROGRESS)

    def landed_and_disarmed():
        hb, ext = loop.latest("HEARTBEAT"), loop.latest("EXTENDED_SYS_STATE")
        return (ext is not None and ext.landed_state == M.MAV_LANDED_STATE_ON_GROUND
                and not hb.base_mode & M.MAV_MODE_FLAG_SAFETY_ARMED)

    assert loop.run_until(landed_and_disarmed, 30.0), "did not land and disarm"
    x, y, z = loop.quad.get("x", "y", "z")
    return {"x": x, "y": y, "z": z, "hold_min": min(held), "hold_max": max(held), "t": loop.t}
