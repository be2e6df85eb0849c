"""MAVSDK-Python 4 (native binding) against the bridge running in this process, so that what MAVSDK
reads can be compared with the FMU's own outputs."""

from __future__ import annotations

import asyncio
import math

import pytest
from mavbridge_gcs import free_port

from quadfmu.core.frames import enu_to_ned

pytestmark = pytest.mark.slow  # real time, subprocesses or clusters: outside `-m "not slow"`

mavsdk = pytest.importorskip("mavsdk")
from mavsdk.asyncio import ComponentType, Configuration, Mavsdk  # noqa: E402
from mavsdk.asyncio.plugins.action import ActionAsync  # noqa: E402
from mavsdk.asyncio.plugins.param import ParamAsync  # noqa: E402
from mavsdk.asyncio.plugins.telemetry import TelemetryAsync  # noqa: E402

YAW_DEG = 30.0


async def first(agen, timeout=5.0):
    try:
        return await asyncio.wait_for(agen.__anext__(), timeout)
    finally:
        await agen.aclose()


async def until(agen, pred, timeout):
    async def scan():
        async for item in agen:
            if pred(item):
                return item
    try:
        return await asyncio.wait_for(scan(), timeout)
    finally:
        await agen.aclose()


async def fly(port, vehicle):
    cfg = Configuration.create_with_component_type(ComponentType.GROUND_STATION)
    async with Mavsdk(cfg) as sdk:
        await sdk.add_any_connection(f"udpin://127.0.0.1:{port}")
        system = await sdk.first_autopilot(timeout_s=15.0)
        assert system is not None, "MAVSDK found no autopilot"
        assert await system.get_system_id() == 1
        tel, act, par = TelemetryAsync(system), ActionAsync(system), ParamAsync(system)
        try:
            s = vehicle.state
            att = await first(tel.subscribe_attitude_euler())
            assert att.yaw_deg == pytest.approx(YAW_DEG, abs=0.01)  # FMU psi = 60 deg ENU
            assert math.degrees(math.pi / 2 - s["psi"]) == pytest.approx(YAW_DEG, abs=1e-9)
            assert att.roll_deg == pytest.approx(0, abs=1e-6) and att.pitch_deg == pytest.approx(0, abs=1e-6)
            pos = await first(tel.subscribe_position())
            assert (pos.latitude_deg, pos.longitude_deg) == pytest.approx((47.397742, 8.545594), abs=1e-7)
            assert pos.relative_altitude_m == pytest.approx(0.0, abs=1e-3)
            assert await asyncio.wait_for(par.get_param_float("QUAD_KP"), 10) == vehicle.host.param_values["kp"]
            await asyncio.wait_for(act.set_takeoff_altitude(3.0), 10)
            await asyncio.wait_for(act.arm(), 10)
            assert await until(tel.subscribe_armed(), bool, 5)
            await asyncio.wait_for(act.takeoff(), 10)
            await until(tel.subscribe_position_velocity_ned(),
                        lambda p: abs(p.position.down_m + 3.0) < 0.05 and abs(p.velocity.down_m_s) < 0.05, 20)
            # in the hover, MAVSDK's view and the FMU's outputs agree
            pv = await first(tel.subscribe_position_velocity_ned())
            s = vehicle.state
            n, e, d = enu_to_ned(s["x"], s["y"], s["z"])
            assert (pv.position.north_m, pv.position.east_m, pv.position.down_m) == pytest.approx((n, e, d), abs=0.02)
            quat = await first(tel.subscribe_attitude_quaternion())
            att = await first(tel.subscribe_attitude_euler())
            assert att.yaw_deg == pytest.approx(YAW_DEG, abs=0.5) and abs(quat.w) > 0.9
            await asyncio.wait_for(act.land(), 10)
            await until(tel.subscribe_armed(), lambda armed: not armed, 20)
        finally:
            for plugin in (tel, act, par):
                plugin.destroy()


def test_mavsdk_finds_reads_arms_takes_off_and_lands(thread_bridge):
    port = free_port()
    tb = thread_bridge(port, speed=2.0, initial_yaw=math.radians(YAW_DEG))
    asyncio.run(asyncio.wait_for(fly(port, tb.bridge.vehicles[0]), 90))
