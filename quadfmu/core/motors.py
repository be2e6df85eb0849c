"""Motors: an autopilot's normalised command -> rotor speed, and the first-order motor lag.

Command curve (mode 3). An autopilot sends each motor a command c in [0, 1]. Below `motor_min`
the propeller makes no thrust (ArduPilot's MOT_SPIN_MIN dead band); from `motor_min` to
`motor_max` the thrust rises along
    u = (c - motor_min) / (motor_max - motor_min)        (clipped to [0, 1])
    thrust / thrust_max = (1 - motor_expo) u + motor_expo u^2
    omega = omega_max sqrt(thrust / thrust_max)
motor_expo = 0 is thrust linear in the command, PX4's assumption (THR_MDL_FAC = 0); ArduPilot
linearises its output for a thrust curve of exactly this shape (MOT_THST_EXPO, 0.65 by default,
with MOT_SPIN_MIN / MOT_SPIN_MAX as the ends), so either autopilot's mixer sees the plant it
assumes.

Motor lag. A motor's speed follows its command with time constant motor_tau_up when speeding
up and motor_tau_down when slowing down (PX4's Gazebo motor model): over a step dt the speed
moves by the fraction 1 - exp(-dt / tau) of the gap, which is the exact response of
tau w' = w_cmd - w for a command held over the step. tau = 0 is instant (the paper).
"""

from __future__ import annotations

import math

from .backend import SCALAR


def rotor_speed_for_command(command, omega_max, motor_min=0.0, motor_max=1.0, motor_expo=0.0, xm=SCALAR):
    """Rotor speed (rad/s) of a normalised motor command in [0, 1] along the command curve."""
    u = xm.clip((command - motor_min) / (motor_max - motor_min), 0.0, 1.0)
    return omega_max * xm.sqrt((1.0 - motor_expo) * u + motor_expo * u * u)


def command_for_rotor_speed(omega, omega_max, motor_min=0.0, motor_max=1.0, motor_expo=0.0):
    """Inverse of rotor_speed_for_command for a speed within (0, omega_max]: the trim command."""
    f = (omega / omega_max) ** 2
    if motor_expo == 0.0:
        u = f
    else:
        u = (-(1.0 - motor_expo) + math.sqrt((1.0 - motor_expo) ** 2 + 4.0 * motor_expo * f)) / (2.0 * motor_expo)
    return motor_min + u * (motor_max - motor_min)


def lag_fraction(dt: float, tau: float) -> float:
    """How far a first-order lag closes the gap to its command in dt: 1 - exp(-dt / tau)."""
    return 1.0 if tau <= 0.0 else -SCALAR.expm1(-dt / tau)


def lagged_speeds(speeds, commands, dt: float, tau_up: float, tau_down: float) -> tuple:
    """Rotor speeds after dt of first-order lag towards the commanded speeds."""
    up, down = lag_fraction(dt, tau_up), lag_fraction(dt, tau_down)
    return tuple(w + (c - w) * SCALAR.where(c > w, up, down) for w, c in zip(speeds, commands))
