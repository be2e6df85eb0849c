"""Names for the FMU's integer codes. The values are the FMU contract (docs/fmu.md): never renumber."""

from __future__ import annotations

from enum import IntEnum


class Mode(IntEnum):
    """Input `mode`: what the inputs command."""

    ROTOR_SPEEDS = 0  # omega1..4, open loop
    ATTITUDE = 1  # attitude PID: phi_ref, theta_ref, psi_ref, thrust_ref
    POSITION = 2  # position hold: x_ref, y_ref, z_ref, psi_ref
    MOTORS = 3  # normalised motor commands motor1..4 in [0, 1] (plant mode for external autopilots)


class Formulation(IntEnum):
    """Parameter `formulation`: which equations of motion."""

    EULER_LAGRANGE = 1  # the paper's, corrected
    QUATERNION = 2  # Newton-Euler on a unit quaternion: no gimbal lock


class Frame(IntEnum):
    """Parameter `frame`: the rotor layout."""

    PLUS = 1  # rotor i at body angle i * 90 deg from +x (the paper's)
    X = 2  # rotor i at i * 90 - 45 deg


class Integrator(IntEnum):
    """Parameter `integrator`."""

    EULER = 1  # explicit Euler (the paper's)
    SEMI_IMPLICIT_EULER = 2  # the seed author's code
    RK4 = 3
    RK45 = 4  # adaptive Dormand-Prince, max step h, tolerance rtol
