"""The flight process's cleanup when it is killed: the processes its autopilot started go with it."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time

import pytest
from procs import alive, started

# A stand-in for a flight: the autopilot (sh) starts a process of its own (sleep, like PX4's rcS),
# which has no PR_SET_PDEATHSIG of its own.
FLIGHT = """
import subprocess, sys, time
from mavbridge.campaign.flight import die_with_parent, guard_group
if sys.argv[1] == "guarded":
    guard_group()
autopilot = subprocess.Popen(["sh", "-c", "sleep 300 & echo $!; wait"], stdout=subprocess.PIPE, text=True,
                             preexec_fn=die_with_parent)
print(autopilot.pid, autopilot.stdout.readline().strip(), flush=True)
time.sleep(300)
"""


@pytest.mark.parametrize("guarded", [True, False])
def test_a_killed_flights_autopilot_leaves_nothing_behind_with_the_guard_and_its_children_without(guarded):
    flight = subprocess.Popen([sys.executable, "-c", FLIGHT, "guarded" if guarded else "bare"],
                              stdout=subprocess.PIPE, text=True, start_new_session=True)
    pids = []
    try:
        pids = [int(p) for p in flight.stdout.readline().split()]
        procs = started(pids)
        assert len(pids) == 2 and alive(procs).keys() == set(pids), pids
        flight.kill()  # as a worker killed mid-flight takes its flight along: no chance to clean up
        flight.wait(timeout=10)
        # Guarded, all of them go; bare, the autopilot goes (and then its child's fate is plain).
        awaited = procs if guarded else {pids[0]: procs[pids[0]]}
        deadline = time.monotonic() + 10
        while alive(awaited) and time.monotonic() < deadline:
            time.sleep(0.05)
        time.sleep(0.2)
        left = sorted(alive(procs))
        if guarded:
            assert left == [], f"still running after the flight was killed: {alive(procs)}"
        else:  # the premise: PR_SET_PDEATHSIG takes the autopilot, not what the autopilot started
            assert left == [pids[1]], left
    finally:
        for pid in pids:
            try:
                os.kill(pid, signal.SIGKILL)
            except ProcessLookupError:
                pass
