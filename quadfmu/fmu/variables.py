"""FMU variable tables (docs/fmu.md), the single source of truth for the slave and the builder.

Value references are the positions in a table, so the slave registers in table order and the
builder writes modelDescription.xml from the same table.
"""

from __future__ import annotations

from typing import NamedTuple

from ..core.params import Params
from ..core.sensors import HOME_ALT_RANGE, SensorConfig
from ..core.vehicle import Inputs

# Start values are the core's defaults, read here, never written twice.
DEFAULTS = Params()
SENSOR_DEFAULTS = SensorConfig()
INPUT_DEFAULTS = Inputs()


class Var(NamedTuple):
    name: str
    type: str  # Real | Integer | Boolean | String
    causality: str  # parameter | input | output
    variability: str  # fixed | tunable | continuous | discrete
    unit: str | None
    start: object
    description: str


# SI base-unit exponents of every unit used (FMI 2.0 UnitDefinitions/BaseUnit attributes).
UNITS = {
    "1": {},
    "m": {"m": 1},
    "s": {"s": 1},
    "kg": {"kg": 1},
    "rad": {"rad": 1},
    "m/s": {"m": 1, "s": -1},
    "m/s2": {"m": 1, "s": -2},
    "rad/s": {"rad": 1, "s": -1},
    "rad.s": {"rad": 1, "s": 1},
    "N": {"kg": 1, "m": 1, "s": -2},
    "N.m": {"kg": 1, "m": 2, "s": -2},
    "N.s2": {"kg": 1, "m": 1},
    "N.m.s2": {"kg": 1, "m": 2},
    "kg.m2": {"kg": 1, "m": 2},
    "J": {"kg": 1, "m": 2, "s": -2},
    "1/s": {"s": -1},
    "1/s2": {"s": -2},
    "1/s3": {"s": -3},
    "deg": {"rad": 1, "factor": 0.017453292519943295},
    # sensors
    "T": {"kg": 1, "s": -2, "A": -1},
    "Pa": {"kg": 1, "m": -1, "s": -2},
    "K": {"K": 1},
    "Hz": {"s": -1},
    # noise densities: square roots of hertz have no integer SI exponents, so no BaseUnit
    "rad/s/sqrt(Hz)": None,
    "rad/s2/sqrt(Hz)": None,
    "m/s2/sqrt(Hz)": None,
    "m/s3/sqrt(Hz)": None,
    # air: drag, wind, turbulence, ground effect
    "m2": {"m": 2},
    "kg/m3": {"kg": 1, "m": -3},
}


def _p(name, unit, start, description, variability="tunable", type_="Real"):
    return Var(name, type_, "parameter", variability, unit, start, description)


def _in(name, unit, start, description, type_="Real"):
    return Var(name, type_, "input", "discrete" if type_ != "Real" else "continuous", unit, start, description)


def _out(name, unit, description, type_="Real"):
    return Var(name, type_, "output", "discrete" if type_ != "Real" else "continuous", unit, None, description)


_ENU = (("x", "east"), ("y", "north"), ("z", "up"))

QUAD_VARIABLES: tuple[Var, ...] = (
    # physical parameters
    _p("m", "kg", DEFAULTS.m, "mass"),
    _p("g", "m/s2", DEFAULTS.g, "gravitational acceleration"),
    _p("l", "m", DEFAULTS.l, "arm length, centre of mass to rotor hub"),
    _p("k", "N.s2", DEFAULTS.k, "thrust coefficient, f = k w^2"),
    _p("b", "N.m.s2", DEFAULTS.b, "rotor drag-torque coefficient, tau = b w^2"),
    _p("Ixx", "kg.m2", DEFAULTS.Ixx, "principal moment of inertia about body x"),
    _p("Iyy", "kg.m2", DEFAULTS.Iyy, "principal moment of inertia about body y"),
    _p("Izz", "kg.m2", DEFAULTS.Izz, "principal moment of inertia about body z"),
    _p("omega_max", "rad/s", DEFAULTS.omega_max, "rotor speed limit; speeds clamp to [0, omega_max]"),
    # attitude PID (paper sec. 4) and position hold
    _p("kp", "1/s2", DEFAULTS.kp, "attitude PID proportional gain (per axis)"),
    _p("ki", "1/s3", DEFAULTS.ki, "attitude PID integral gain (per axis)"),
    _p("kd", "1/s", DEFAULTS.kd, "attitude PID derivative gain (per axis)"),
    _p("i_limit", "rad.s", DEFAULTS.i_limit, "anti-windup bound on the integral of the attitude error"),
    _p("kp_xy", "1/s2", DEFAULTS.kp_xy, "position hold: horizontal proportional gain"),
    _p("kd_xy", "1/s", DEFAULTS.kd_xy, "position hold: horizontal derivative gain"),
    _p("kp_z", "1/s2", DEFAULTS.kp_z, "position hold: vertical proportional gain"),
    _p("kd_z", "1/s", DEFAULTS.kd_z, "position hold: vertical derivative gain"),
    _p("max_tilt", "rad", DEFAULTS.max_tilt, "position hold: largest tilt it commands"),
    # initial conditions
    _p("x0", "m", 0.0, "initial x (east)", "fixed"),
    _p("y0", "m", 0.0, "initial y (north)", "fixed"),
    _p("z0", "m", 0.0, "initial z (up)", "fixed"),
    _p("vx0", "m/s", 0.0, "initial x velocity", "fixed"),
    _p("vy0", "m/s", 0.0, "initial y velocity", "fixed"),
    _p("vz0", "m/s", 0.0, "initial z velocity", "fixed"),
    _p("phi0", "rad", 0.0, "initial roll angle (ZYX Euler)", "fixed"),
    _p("theta0", "rad", 0.0, "initial pitch angle (ZYX Euler)", "fixed"),
    _p("psi0", "rad", 0.0, "initial yaw angle (ZYX Euler)", "fixed"),
    _p("dphi0", "rad/s", 0.0, "initial roll-angle rate", "fixed"),
    _p("dtheta0", "rad/s", 0.0, "initial pitch-angle rate", "fixed"),
    _p("dpsi0", "rad/s", 0.0, "initial yaw-angle rate", "fixed"),
    _p("control_start_time", "s", 0.0, "modes 1 and 2 act only from this time on; before, rotors take omega1..4"),
    # numerics (fixed)
    _p("formulation", None, DEFAULTS.formulation, "1 = Euler-Lagrange (paper, corrected), 2 = quaternion Newton-Euler",
       "fixed", "Integer"),
    _p("integrator", None, DEFAULTS.integrator,
       "1 = explicit Euler (paper), 2 = semi-implicit Euler, 3 = RK4, 4 = adaptive RK45",
       "fixed", "Integer"),
    _p("h", "s", DEFAULTS.h, "internal fixed step and controller sample period (max step for RK45)", "fixed"),
    _p("rtol", "1", DEFAULTS.rtol, "RK45 relative tolerance", "fixed"),
    _p("ground_contact", None, DEFAULTS.ground_contact,
       "ground plane at z = 0 (the paper has none)", "fixed", "Boolean"),
    # --- frame, motors and sensors for external autopilots (plant mode) ---
    _p("frame", None, DEFAULTS.frame,
       "rotor layout: 1 = plus (the paper's), 2 = X (rotor i at i*90 - 45 deg)", "fixed", "Integer"),
    _p("spin_direction", None, DEFAULTS.spin_direction,
       "1 = rotors 1 and 3 spin clockwise seen from above (the paper's), -1 = mirrored",
       "fixed", "Integer"),
    _p("motor_tau_up", "s", DEFAULTS.motor_tau_up, "motor lag time constant while speeding up; 0 = instant"),
    _p("motor_tau_down", "s", DEFAULTS.motor_tau_down, "motor lag time constant while slowing down; 0 = instant"),
    _p("motor_min", "1", DEFAULTS.motor_min, "mode 3: motor command below which a rotor makes no thrust"),
    _p("motor_max", "1", DEFAULTS.motor_max, "mode 3: motor command that gives omega_max"),
    _p("motor_expo", "1", DEFAULTS.motor_expo,
       "mode 3: thrust curve (1-e) u + e u^2 of the command; 0 = thrust linear (PX4)"),
    _p("home_lat", "deg", SENSOR_DEFAULTS.home_lat, "home latitude (WGS-84) of the GPS output", "fixed"),
    _p("home_lon", "deg", SENSOR_DEFAULTS.home_lon, "home longitude (WGS-84)", "fixed"),
    _p("home_alt", "m", SENSOR_DEFAULTS.home_alt, "home altitude above mean sea level (barometer and GPS), "
       f"{HOME_ALT_RANGE[0]:g} to {HOME_ALT_RANGE[1]:g} m", "fixed"),
    _p("mag_north", "T", SENSOR_DEFAULTS.mag_north,
       "earth field at home, north (WMM2025, PX4 SITL home, 2026.0)", "fixed"),
    _p("mag_east", "T", SENSOR_DEFAULTS.mag_east, "earth field at home, east", "fixed"),
    _p("mag_down", "T", SENSOR_DEFAULTS.mag_down, "earth field at home, down", "fixed"),
    _p("sensor_noise", None, SENSOR_DEFAULTS.sensor_noise,
       "sensor noise and bias random walk on (false: ideal sensors)", "fixed", "Boolean"),
    _p("seed", None, SENSOR_DEFAULTS.seed, "seed of the sensor-noise generator", "fixed", "Integer"),
    _p("gps_rate", "Hz", SENSOR_DEFAULTS.gps_rate, "GPS fix rate; fixes are held in between", "fixed"),
    _p("gyro_noise", "rad/s/sqrt(Hz)", SENSOR_DEFAULTS.gyro_noise, "gyroscope white-noise density", "fixed"),
    _p("gyro_bias_walk", "rad/s2/sqrt(Hz)", SENSOR_DEFAULTS.gyro_bias_walk, "gyroscope bias random walk", "fixed"),
    _p("accel_noise", "m/s2/sqrt(Hz)", SENSOR_DEFAULTS.accel_noise, "accelerometer white-noise density", "fixed"),
    _p("accel_bias_walk", "m/s3/sqrt(Hz)", SENSOR_DEFAULTS.accel_bias_walk, "accelerometer bias random walk", "fixed"),
    _p("baro_noise", "Pa", SENSOR_DEFAULTS.baro_noise, "barometer noise per sample (1 sigma)", "fixed"),
    _p("mag_noise", "T", SENSOR_DEFAULTS.mag_noise, "magnetometer noise per sample and axis (1 sigma)", "fixed"),
    _p("gps_noise_h", "m", SENSOR_DEFAULTS.gps_noise_h, "GPS horizontal position noise per fix (1 sigma)", "fixed"),
    _p("gps_noise_v", "m", SENSOR_DEFAULTS.gps_noise_v, "GPS vertical position noise per fix (1 sigma)", "fixed"),
    _p("gps_vel_noise", "m/s", SENSOR_DEFAULTS.gps_vel_noise, "GPS velocity noise per fix and axis (1 sigma)", "fixed"),
    # inputs
    _in("mode", None, INPUT_DEFAULTS.mode, "0 = rotor speeds from omega1..4; 1 = attitude PID; 2 = position hold; "
        "3 = motor commands motor1..4", "Integer"),
    _in("omega1", "rad/s", 0.0, "rotor 1 speed command (mode 0, and before control_start_time)"),
    _in("omega2", "rad/s", 0.0, "rotor 2 speed command"),
    _in("omega3", "rad/s", 0.0, "rotor 3 speed command"),
    _in("omega4", "rad/s", 0.0, "rotor 4 speed command"),
    _in("phi_ref", "rad", 0.0, "roll setpoint (mode 1)"),
    _in("theta_ref", "rad", 0.0, "pitch setpoint (mode 1)"),
    _in("psi_ref", "rad", 0.0, "yaw setpoint (modes 1 and 2)"),
    _in("thrust_ref", "N", 0.0, "collective thrust (mode 1); 0 = hold the weight, m g / (c_th c_ph)"),
    _in("x_ref", "m", 0.0, "x setpoint (mode 2)"),
    _in("y_ref", "m", 0.0, "y setpoint (mode 2)"),
    _in("z_ref", "m", 0.0, "z setpoint (mode 2)"),
    _in("efficiency1", "1", 1.0, "rotor 1 thrust and drag factor (fault injection)"),
    _in("efficiency2", "1", 1.0, "rotor 2 thrust and drag factor"),
    _in("efficiency3", "1", 1.0, "rotor 3 thrust and drag factor"),
    _in("efficiency4", "1", 1.0, "rotor 4 thrust and drag factor"),
    *(_in(f"motor{i}", "1", 0.0, f"rotor {i} normalised motor command in [0, 1] (mode 3)") for i in range(1, 5)),
    # outputs
    _out("x", "m", "position x (east, ENU)"),
    _out("y", "m", "position y (north)"),
    _out("z", "m", "position z (up)"),
    _out("vx", "m/s", "velocity x"),
    _out("vy", "m/s", "velocity y"),
    _out("vz", "m/s", "velocity z"),
    _out("phi", "rad", "roll angle (ZYX Euler, FLU body in ENU)"),
    _out("theta", "rad", "pitch angle"),
    _out("psi", "rad", "yaw angle"),
    _out("dphi", "rad/s", "roll-angle rate"),
    _out("dtheta", "rad/s", "pitch-angle rate"),
    _out("dpsi", "rad/s", "yaw-angle rate"),
    _out("p", "rad/s", "body rate about body x (FLU)"),
    _out("q", "rad/s", "body rate about body y (FLU)"),
    _out("r", "rad/s", "body rate about body z (FLU)"),
    _out("qw", "1", "attitude quaternion w (body -> inertial)"),
    _out("qx", "1", "attitude quaternion x"),
    _out("qy", "1", "attitude quaternion y"),
    _out("qz", "1", "attitude quaternion z"),
    _out("omega1_out", "rad/s", "rotor 1 speed actually applied"),
    _out("omega2_out", "rad/s", "rotor 2 speed actually applied"),
    _out("omega3_out", "rad/s", "rotor 3 speed actually applied"),
    _out("omega4_out", "rad/s", "rotor 4 speed actually applied"),
    _out("thrust", "N", "total thrust along body z"),
    _out("tau_x", "N.m", "body torque about x"),
    _out("tau_y", "N.m", "body torque about y"),
    _out("tau_z", "N.m", "body torque about z"),
    *(_out(f"rotor{i}_{a}", "m", f"rotor {i} hub position {a} (inertial)") for i in range(1, 5) for a in "xyz"),
    _out("energy", "J", "total mechanical energy (kinetic + potential)"),
    _out("saturated", None, "a rotor command was clamped during the last step", "Boolean"),
    _out("landed", None, "resting on the ground plane", "Boolean"),
    # sensors: body FLU like the rest of the FMU
    _out("acc_x", "m/s2", "accelerometer: specific force along body x (FLU)"),
    _out("acc_y", "m/s2", "accelerometer: specific force along body y"),
    _out("acc_z", "m/s2", "accelerometer: specific force along body z (+g at rest, level)"),
    _out("gyro_x", "rad/s", "gyroscope: body rate about x (FLU)"),
    _out("gyro_y", "rad/s", "gyroscope: body rate about y"),
    _out("gyro_z", "rad/s", "gyroscope: body rate about z"),
    _out("mag_x", "T", "magnetometer: earth field along body x (FLU)"),
    _out("mag_y", "T", "magnetometer: earth field along body y"),
    _out("mag_z", "T", "magnetometer: earth field along body z"),
    _out("baro_pressure", "Pa", "barometer: static pressure (ISA) at home_alt + z"),
    _out("baro_temperature", "K", "barometer: air temperature (ISA)"),
    _out("gps_lat", "deg", "GPS latitude (WGS-84)"),
    _out("gps_lon", "deg", "GPS longitude (WGS-84)"),
    _out("gps_alt", "m", "GPS altitude: home_alt + height above home (geoid separation ignored, i.e. AMSL)"),
    _out("gps_vn", "m/s", "GPS velocity north"),
    _out("gps_ve", "m/s", "GPS velocity east"),
    _out("gps_vd", "m/s", "GPS velocity down"),
    # air: drag, wind, turbulence, ground effect (docs/air.md); each off at its default
    _p("rotor_drag", "kg", DEFAULTS.rotor_drag,
       "rotor (induced) drag, -rotor_drag * sum(w_i) * body-horizontal airspeed "
       "(linear rotor-drag model, Kai et al. 2017, Faessler et al. 2018); 0 = off"),
    _p("drag_area_x", "m2", DEFAULTS.drag_area_x, "body drag area C_d A along body x, -rho/2 |v_a| C_d A u_x; 0 = off"),
    _p("drag_area_y", "m2", DEFAULTS.drag_area_y, "body drag area C_d A along body y; 0 = off"),
    _p("drag_area_z", "m2", DEFAULTS.drag_area_z, "body drag area C_d A along body z; 0 = off"),
    _p("air_density", "kg/m3", DEFAULTS.air_density, "air density rho (ISA sea level)"),
    _p("turbulence_intensity", "m/s", DEFAULTS.turbulence_intensity,
       "Dryden turbulence sigma along and across the wind "
       "(MIL-F-8785C); 0 = off"),
    _p("turbulence_intensity_z", "m/s", DEFAULTS.turbulence_intensity_z, "Dryden turbulence sigma, vertical; 0 = off"),
    _p("turbulence_length", "m", DEFAULTS.turbulence_length,
       "Dryden length scale L_u = L_v (MIL-F-8785C at 10 m height: 68 m)"),
    _p("turbulence_length_z", "m", DEFAULTS.turbulence_length_z,
       "Dryden length scale L_w (MIL-F-8785C: the height, 10 m)"),
    _p("turbulence_airspeed", "m/s", DEFAULTS.turbulence_airspeed,
       "speed carrying the frozen turbulence past the vehicle (Taylor); "
       "set it to the mean wind speed"),
    _p("turbulence_seed", None, DEFAULTS.turbulence_seed,
       "seed of the turbulence noise (same seed, same gusts)", "fixed", "Integer"),
    _p("rotor_radius", "m", DEFAULTS.rotor_radius, "rotor radius R for ground effect, T/T_inf = 1/(1 - (R/4z)^2) "
       "(Cheeseman and Bennett 1955); 0 = off; needs ground_contact"),
    _p("rotor_height", "m", DEFAULTS.rotor_height,
       "height of the rotor plane above z (the point resting on the ground)"),
    *(_in(f"wind_{a}", "m/s", 0.0, f"wind: the air's velocity, {a} ({d}, ENU)") for a, d in _ENU),
    *(_out(f"gust_{a}", "m/s", f"Dryden turbulence added to the input wind, {a} ({d})") for a, d in _ENU),
    *(_out(f"drag_{a}", "N", f"aerodynamic drag force (rotor + body), {a} ({d})") for a, d in _ENU),
    _out("ground_effect_gain", "1", "thrust factor from ground effect (1 = none)"),
)


# The initial-condition parameters in InitialConditions' order: position, velocity, angles, rates.
INITIAL_NAMES = ("x0", "y0", "z0", "vx0", "vy0", "vz0", "phi0", "theta0", "psi0", "dphi0", "dtheta0", "dpsi0")
