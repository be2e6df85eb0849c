"""The built-in autopilot: MAVLink messages in, quad.fmu inputs and MAVLink messages out.

    core             Autopilot: one vehicle's state machine over the services below (no sockets, no FMU, no clock)
    modes            the flight modes (PX4's custom modes and the standard modes)
    setpoints        incoming setpoint messages -> validated setpoints -> FMU input dicts
    flight           guidance: the flight mode, the state and the sticks or setpoints -> FMU inputs
    failsafe         what happens when the link or the setpoints are lost
    command_service  COMMAND_LONG/INT: exactly one COMMAND_ACK per command
    param_service    the parameter protocol over the FMU's parameters and the autopilot's own
    missions         the mission protocol, with room for no items
    telemetry        FMU outputs -> MAVLink telemetry at PX4 SITL's rates
    station          one ground-station session: a link, its codec and the autopilot
"""
