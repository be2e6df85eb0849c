"""How mavlink_gateway.fmu is built: its spec for quadfmu's builder, and its documentation page.

quadfmu finds this spec through the `quadfmu.fmus` entry point (pyproject.toml), so
`quadfmu build --gateway` and `quadfmu cosim` build the gateway without quadfmu importing
mavbridge. The files the FMU carries are slave.py's imports, followed by the builder.
"""

from __future__ import annotations

from pathlib import Path

from quadfmu.fmu.build import PACKAGE_ROOT, FmuSpec, build_fmu
from quadfmu.fmu.documentation import variables_table

from .variables import GATEWAY_COMMANDS, GATEWAY_STATE, GATEWAY_VARIABLES

BRIDGE_ROOT = Path(__file__).resolve().parent.parent  # mavbridge/


def gateway_spec() -> FmuSpec:
    """mavlink_gateway.fmu: mavbridge's MAVLink services around quad.fmu's inputs and outputs."""
    return FmuSpec(
        model_identifier="mavlink_gateway",
        description="MAVLink 2 gateway for quad.fmu: ground stations (QGroundControl, MAVProxy, MAVSDK) fly it "
                    "inside any FMI co-simulation; needs pymavlink in the host's Python",
        variables=GATEWAY_VARIABLES,
        slave_source=BRIDGE_ROOT / "gateway" / "slave.py",
        slave_package="mavbridge.gateway",
        packages=(("quadfmu", PACKAGE_ROOT), ("mavbridge", BRIDGE_ROOT)),
        default_experiment={"startTime": "0", "stopTime": "10", "stepSize": "0.004"},
        documentation=write_gateway_documentation,
    )


def build_gateway(dest: Path | str = "mavlink_gateway.fmu") -> Path:
    """Build mavlink_gateway.fmu (default: in the current directory)."""
    return build_fmu(gateway_spec(), Path(dest))


def write_gateway_documentation(folder: Path) -> None:
    """Write index.html for mavlink_gateway.fmu."""
    (folder / "index.html").write_text(f"""<!DOCTYPE html>
<html><head><meta charset="utf-8"><title>mavlink_gateway.fmu</title></head><body>
<h1>mavlink_gateway.fmu: ground stations fly quad.fmu in any FMI co-simulation</h1>
<p>Connect quad.fmu's outputs {", ".join(GATEWAY_STATE)} to the inputs of the same names, and this
FMU's outputs {", ".join(GATEWAY_COMMANDS)} to quad.fmu's inputs of the same names. While the host
steps it, the gateway is a MAVLink 2 vehicle (generic autopilot, quadrotor; dialect development)
on the links of parameter <code>links</code>: HEARTBEAT, telemetry in NED/FRD at PX4 SITL's rates on
simulation time, arming, the modes STABILIZED, POSITION, OFFBOARD, TAKEOFF and LAND (AVAILABLE_MODES,
CURRENT_MODE, DO_SET_MODE, DO_SET_STANDARD_MODE), commands with exactly one COMMAND_ACK, the
parameter protocol, an empty mission, AUTOPILOT_VERSION; optional MAVLink 2 signing. These are
mavbridge's own services (the same code).</p>
<p>Each doStep reads the sockets without blocking, for at most <code>io_budget</code> seconds of wall
time; messages that arrived between steps are applied at the next step. Invalid links or key are
reported at initialisation (logged, category logStatusError) and the first doStep returns
fmi2Discard. quad.fmu's parameters appear read-only (QUAD_M, QUAD_G, QUAD_K, QUAD_OMEGA_MAX):
FMI connections cannot tune another FMU's parameters. A rollback restores the gateway's variables,
not the MAVLink session: acknowledged commands stay in effect and nothing is sent twice.</p>
<p>Runs in a Python host process (fmpy, libcosimpy) whose Python has pymavlink installed.</p>
<h2>Variables</h2>
{variables_table(GATEWAY_VARIABLES)}
</body></html>
""")
