"""libcosim runs quad.fmu + mavlink_gateway.fmu from scenarios/ground_station in real time
(`quadfmu cosim ... --real-time`), and a pymavlink ground station flies it on wall time."""

from __future__ import annotations

import math
import re
import subprocess
import sys
import time
from pathlib import Path
from xml.etree import ElementTree as ET

import pytest
from gateway_loop import Lockstep, fly_takeoff_hold_land
from mavbridge_gcs import GroundStation
from mavbridge_gcs import free_port as free_udp_port
from pymavlink.dialects.v20 import development as M
from test_gateway_fmpy import FLIGHTS

from mavbridge.gateway.variables import GATEWAY_COMMANDS, GATEWAY_STATE

pytestmark = pytest.mark.slow  # real time, subprocesses or clusters: outside `-m "not slow"`

REPO = Path(__file__).resolve().parents[2]
SYSTEM = REPO / "scenarios" / "ground_station" / "SystemStructure.ssd"
SSD = "{http://ssp-standard.org/SSP1/SystemStructureDescription}"
STOP_TIME = 32.0


def test_system_structure_wires_every_gateway_variable_both_ways():
    root = ET.parse(SYSTEM).getroot()
    sources = {c.get("name"): c.get("source") for c in root.iter(f"{SSD}Component")}
    assert sources == {"quad": "quad.fmu", "gateway": "mavlink_gateway.fmu"}  # from the cache
    links = {(c.get("startElement"), c.get("startConnector"), c.get("endElement"), c.get("endConnector"))
             for c in root.iter(f"{SSD}Connection")}
    expected = ({("quad", n, "gateway", n) for n in GATEWAY_STATE}
                | {("gateway", n, "quad", n) for n in GATEWAY_COMMANDS})
    assert links == expected


@pytest.fixture
def system(tmp_path, quad_fmu, gateway_fmu):
    """The shipped system structure, pointing at this session's freshly built FMUs."""
    text = SYSTEM.read_text().replace('source="quad.fmu"', f'source="{quad_fmu}"')
    text = text.replace('source="mavlink_gateway.fmu"', f'source="{gateway_fmu}"')
    path = tmp_path / "SystemStructure.ssd"
    path.write_text(text)
    return path


def test_ground_station_flies_the_quad_on_libcosim_in_real_time(system, tmp_path, quad_fmu, gateway_fmu):
    port = free_udp_port()
    gcs = GroundStation(port, heartbeat=True)
    log = open(tmp_path / "cosim.log", "w")  # noqa: SIM115 - closed below
    started = time.monotonic()
    proc = subprocess.Popen([sys.executable, "-m", "quadfmu.cli", "cosim", str(system), "--real-time",
                             "--stop-time", str(STOP_TIME), "--set", f"gateway.links=udpout:127.0.0.1:{port}",
                             "--show", "x,y,z,armed"], stdout=subprocess.PIPE, stderr=log, text=True)
    try:
        gcs.connect(timeout=30.0)
        assert gcs.arm().result == M.MAV_RESULT_ACCEPTED
        gcs.wait("HEARTBEAT", lambda m: m.base_mode & M.MAV_MODE_FLAG_SAFETY_ARMED, timeout=3.0)
        assert gcs.takeoff(5.0).result in (M.MAV_RESULT_ACCEPTED, M.MAV_RESULT_IN_PROGRESS)
        gcs.wait_position(lambda m: abs(m.z + 5.0) <= 0.3, timeout=15.0)
        held = [m.z for _, m in gcs.collect(3.0) if m.get_type() == "LOCAL_POSITION_NED"]
        assert len(held) > 50 and max(abs(z + 5.0) for z in held) <= 0.3, (min(held), max(held))
        assert gcs.land().result in (M.MAV_RESULT_ACCEPTED, M.MAV_RESULT_IN_PROGRESS)
        gcs.wait("EXTENDED_SYS_STATE", lambda m: m.landed_state == M.MAV_LANDED_STATE_ON_GROUND, timeout=25.0,
                 since=time.monotonic() + 1.0)
        gcs.wait("HEARTBEAT", lambda m: not m.base_mode & M.MAV_MODE_FLAG_SAFETY_ARMED, timeout=5.0)
        out, _ = proc.communicate(timeout=STOP_TIME + 30.0)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait(timeout=10)
        gcs.close()
        log.close()
    elapsed = time.monotonic() - started
    assert proc.returncode == 0, (tmp_path / "cosim.log").read_text()[-3000:]
    assert elapsed >= 0.8 * STOP_TIME, f"{STOP_TIME} s of simulation in {elapsed:.1f} s: not paced in real time"
    final = dict(re.findall(r"(\w+)=(\S+?)(?:,|$)", [line for line in out.splitlines() if line.startswith("quad:")][0]))
    position = tuple(float(final[k]) for k in "xyz")
    assert abs(position[2]) < 0.05, position
    # the same flight, as fast as possible in the fmpy master loop, ends in the same place
    fmpy_flight = FLIGHTS.get("fmpy")
    if fmpy_flight is None:  # this test run alone: fly it here
        loop = Lockstep(quad_fmu, gateway_fmu, free_udp_port(), name="compare")
        try:
            fmpy_flight = fly_takeoff_hold_land(loop)
        finally:
            loop.close()
    assert math.dist(position, (fmpy_flight["x"], fmpy_flight["y"], fmpy_flight["z"])) <= 0.1
