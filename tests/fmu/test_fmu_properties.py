"""Property-based tests (hypothesis) of FMU parameters and inputs, the same on quad.fmu and
quad_native.fmu. Each has a bounded example count and no deadline (machines are shared); none
may raise anything but the component's own error, crash, hang, or accept nonsense silently.
"""

from __future__ import annotations

import math

import pytest
from fmpy.fmi1 import FMICallException
from fmuhost import BOTH_FMUS, FMI_DISCARD, FMI_ERROR, MESSAGES, Quad
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from quadfmu.core import InputError, Inputs, Params, QuadError
from quadfmu.fmu.variables import QUAD_VARIABLES

FEW = settings(max_examples=100, deadline=None, database=None, suppress_health_check=[HealthCheck.too_slow])


PARAMETERS = [v for v in QUAD_VARIABLES if v.causality == "parameter" and v.type == "Real"]
INPUTS = [v for v in QUAD_VARIABLES if v.causality == "input" and v.type == "Real"]
doubles = st.one_of(st.floats(allow_nan=True, allow_infinity=True),
                    st.floats(-1e3, 1e3), st.sampled_from([0.0, -1.0, 1e-9, 1e9, 1e300]))


@pytest.fixture(scope="module", params=BOTH_FMUS)
def one_quad(request):
    """One instance per FMU for all examples (reset between them)."""
    instance = Quad(request.getfixturevalue("quad_fmu" if request.param == "quad" else "native_fmu"), name="property")
    yield instance
    instance.free()


def _core_verdict(start: dict) -> str:
    """Would the physics core itself refuse these values? The reason, or ""."""
    fields = set(Params.__dataclass_fields__)
    try:
        params = Params(**{**{k: v.start for k, v in ((v.name, v) for v in QUAD_VARIABLES) if k in fields},
                           **{k: v for k, v in start.items() if k in fields}})
        inputs = Inputs(mode=int(start.get("mode", 1)))
        for v in INPUTS:
            if v.name in start and not math.isfinite(start[v.name]):
                raise InputError(v.name, start[v.name])
        inputs.validate()
        del params
    except QuadError as error:
        return str(error)
    return ""


@FEW
@given(st.dictionaries(st.sampled_from([v.name for v in PARAMETERS + INPUTS]), doubles, max_size=4),
       st.integers(-(2**31), 2**31 - 1))
def test_fmu_takes_any_parameters_and_inputs_without_fatal_or_silence(one_quad, values, mode):
    quad = one_quad
    quad.reset()
    start = {**values, "mode": mode}
    refused = _core_verdict(start)
    mark = len(MESSAGES)
    statuses = []
    try:
        quad.start(**start)
    except FMICallException as error:  # quad_native.fmu refuses a setup at once
        assert quad.native, error
        statuses.append(error.status)
    while len(statuses) < 3 and not any(statuses):
        try:
            quad.slave.doStep(currentCommunicationPoint=quad.t, communicationStepSize=0.004)
            statuses.append(0)
            quad.t += 0.004
        except FMICallException as error:
            statuses.append(error.status)
    allowed = (0, FMI_DISCARD, FMI_ERROR) if quad.native else (0, FMI_DISCARD)
    assert all(s in allowed for s in statuses), statuses  # never fmi2Fatal (nor fmi2Error from quad.fmu)
    logged = [m.text for m in MESSAGES[mark:] if m.instance == quad.name and m.category == "logStatusError"]
    if refused:  # nonsense is never accepted silently
        assert statuses[0] != 0 and logged, (start, refused)
    if any(statuses):
        assert logged  # every refusal says why
    outputs = quad.get("x", "z", "phi", "qw")
    assert statuses[0] != 0 or all(math.isfinite(v) for v in outputs)
