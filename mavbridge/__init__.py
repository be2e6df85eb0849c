"""mavbridge: quad.fmu as a MAVLink vehicle for QGroundControl, MAVProxy and MAVSDK.

    link       connection strings -> non-blocking sockets
    codec      MAVLink 2 encoder and robust parser, signing
    autopilot  messages in, FMU inputs and messages out (no sockets, no FMU, no clock)
      modes, setpoints, flight, failsafe, commands, params, missions, telemetry
    host       quad.fmu through fmpy
    clock      absolute-deadline pacing
    tlog       telemetry log
    bridge     vehicles, instances, the loop, signals;  cli: the `mavbridge` command
"""

__version__ = "0.1.0"
