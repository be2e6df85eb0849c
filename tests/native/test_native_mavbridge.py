"""`mavbridge --fmu quad_native.fmu`: the ground-station tests of tests/mavbridge, flown against
the compiled FMU. The tests and fixtures are mavbridge's own, imported here; only the bridge
fixture is swapped to start the bridge on quad_native.fmu."""

from __future__ import annotations

import pytest
from borrowed import borrow

bridge_fixtures = borrow("conftest", folder="mavbridge")
gcs_tests = borrow("test_mavbridge_gcs", folder="mavbridge")

ground_station = bridge_fixtures.ground_station
vehicle = gcs_tests.vehicle


@pytest.fixture
def start_bridge(native_fmu, tmp_path):
    """mavbridge's start_bridge, on quad_native.fmu."""
    procs = []

    def start(port: int, *extra: str, speed: float = 4.0):
        args = ["--fmu", str(native_fmu), "--out", f"udpout:127.0.0.1:{port}", "--speed", str(speed), *extra]
        p = bridge_fixtures.BridgeProcess(args, tmp_path / f"bridge{len(procs)}.log")
        procs.append(p)
        return p

    yield start
    for p in procs:
        p.stop()
        assert f"quad_native.fmu: {native_fmu}" in p.log_path.read_text()  # the bridge said which FMU it flew


test_heartbeat_identity_and_landed_start = gcs_tests.test_heartbeat_identity_and_landed_start
test_parameter_list_once_and_param_set_changes_the_running_fmu = \
    gcs_tests.test_parameter_list_once_and_param_set_changes_the_running_fmu
test_flight_arm_takeoff_roll_right_and_land = pytest.mark.slow(gcs_tests.test_flight_arm_takeoff_roll_right_and_land)
