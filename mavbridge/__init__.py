"""mavbridge: quad.fmu as a MAVLink vehicle for QGroundControl, MAVProxy and MAVSDK, and as the
physics of real PX4 and ArduPilot SITL. Laid out by role; imports go down this list, never up:

    cli.py, bridge.py  the `mavbridge` command; the built-in autopilot's loop: vehicles, instances, signals
    gateway/     mavlink_gateway.fmu: the built-in autopilot as an FMU (slave, variables, build spec)
    plant/       plant mode: PX4 and ArduPilot SITL fly quad.fmu in lockstep (no built-in autopilot)
    autopilot/   the built-in autopilot: messages in, FMU inputs and messages out (no sockets, no FMU,
                 no clock): core, modes, setpoints, flight, failsafe, command_service, param_service,
                 missions, telemetry; station (one ground-station session over a link)
    wire/        MAVLink on the wire: dialect, codec (MAVLink 2 encoder, parser, signing), link
                 (connection strings -> non-blocking sockets), tlog (telemetry log)
    hosting.py   quad.fmu through fmpy and quadfmu.host: start values, inputs, parameters, steps
    contract.py  what the autopilot and the host exchange (FMU inputs, parameters, verdicts): plain data
    geo.py, air.py, clock.py   home positions, --wind/--turbulence, absolute-deadline pacing
    tap.py       copies of a vehicle's true state for observers (a view, a recorder), off the loop's path

The plant and the bridge both step quad.fmu through hosting.py; the plant does not import the
built-in autopilot, and hosting.py imports none of the role packages.
"""

__version__ = "0.1.0"
