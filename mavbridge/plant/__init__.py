"""Plant mode: quad.fmu as the simulator of a real autopilot's SITL (PX4, ArduPilot), in lockstep.

lockstep   the loop: serving every vehicle's sockets, pacing, pause and stop, statistics
vehicle    one vehicle: its FMU instance, pacing, taps, stall reports, what each frame costs
px4        PX4's HIL_* MAVLink simulator interface over TCP: the handshake, probation, lockstep
ardupilot  ArduPilot's JSON physics interface over UDP: frames, re-sends, restarts
profiles   what each autopilot expects: ports, rates, motor order and spin, thrust curve
mavframe   MAVLink 2 frames of PX4's hot messages, packed and checked with struct layouts
fmuframe   the FMU calls of one frame, straight to its C functions on preallocated arrays
launch     starting the SITL binaries in fresh working directories
run        the `mavbridge --autopilot` command (one process per vehicle with --instances)
"""
