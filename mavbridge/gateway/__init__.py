"""mavlink_gateway.fmu: the built-in autopilot as an FMU beside quad.fmu in any co-simulation.

    slave      the FMU's slave class (pythonfmu): sockets and the autopilot, stepped by the host
    variables  its variable table (mirrors quad.fmu's inputs and outputs)
    build      its spec for quadfmu's builder (the `quadfmu.fmus` entry point) and its documentation
"""
