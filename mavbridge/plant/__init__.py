"""Plant mode: quad.fmu as the simulator of a real autopilot's SITL (PX4, ArduPilot), in lockstep.

profiles   what each autopilot expects: ports, rates, motor order and spin, thrust curve
px4        PX4's HIL_* MAVLink simulator interface over TCP
ardupilot  ArduPilot's JSON physics interface over UDP
lockstep   the loop: vehicles, pacing, waiting for the autopilot, restarts
launch     starting the SITL binaries in fresh working directories
"""
