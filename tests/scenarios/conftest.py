"""Fixtures for the scenario tests: every shipped scenario run once through fmpy; a small Dask cluster."""

from __future__ import annotations

import pytest

from quadfmu.scenarios import run_scenario, scenario_names


@pytest.fixture(scope="session")
def scenario_runs(quad_fmu):
    """name -> RunOutcome of each scenario in scenarios/, run through fmpy on the session's quad.fmu."""
    return {name: run_scenario(name, fmu=quad_fmu) for name in scenario_names()}


@pytest.fixture(scope="module")
def dask_client():
    """A LocalCluster of 2 single-threaded worker processes, shut down after the module."""
    from dask.distributed import Client

    from quadfmu.scenarios.sweep import local_cluster

    cluster = local_cluster(2)
    client = Client(cluster, timeout="60s")
    client.wait_for_workers(2, timeout=60)
    try:
        yield client
    finally:
        client.close()
        cluster.close(timeout=30)
