"""quad.fmu's own tests of tests/fmu, run on quad_native.fmu: outputs equal to the core for
every case there, independent of the communication step; tunable changes mid-run as the core
applies them; two instances in one process; reset cycles without growth.

Only the fixtures differ: here `quad`, `quad_fmu` and `quad_dir` are the native FMU's. One
difference is by design: a fixed parameter set after initialisation is refused at once by
fmi2SetReal with fmi2Error (test_native_errors.py), not at the next doStep, so those rows of
the rejected-change table are left to that test.
"""

from __future__ import annotations

import pytest
from borrowed import borrow

from quadfmu.fmu.variables import QUAD_VARIABLES

vs_core = borrow("test_fmu_vs_core")
tunable = borrow("test_fmu_tunable")
instances = borrow("test_fmu_instances")


@pytest.fixture
def quad(native):
    return native


@pytest.fixture
def quad_fmu(native_fmu):
    return native_fmu


@pytest.fixture
def quad_dir(native_dir):
    return native_dir


test_fmu_outputs_equal_the_core = vs_core.test_fmu_outputs_equal_the_core
test_outputs_do_not_depend_on_the_communication_step = vs_core.test_outputs_do_not_depend_on_the_communication_step
test_tunable_change_mid_run_changes_the_trajectory_as_the_core_does = \
    tunable.test_tunable_change_mid_run_changes_the_trajectory_as_the_core_does
test_two_instances_step_independently = instances.test_two_instances_step_independently
test_reset_cycles_leave_memory_flat = instances.test_reset_cycles_leave_memory_flat

FIXED = {v.name for v in QUAD_VARIABLES if v.variability == "fixed"}
REJECTED = [row for mark in tunable.test_rejected_change_discards_and_keeps_the_old_value.pytestmark
            for row in mark.args[1] if row[0] not in FIXED]


@pytest.mark.parametrize("name, value, reason", REJECTED)
def test_rejected_tunable_change_discards_and_keeps_the_old_value(quad, name, value, reason):
    tunable.test_rejected_change_discards_and_keeps_the_old_value(quad, name, value, reason)


def test_the_table_above_is_not_empty():
    assert {row[0] for row in REJECTED} == {"m", "kp", "Ixx"}
