"""Aerodynamic drag on the air-relative velocity, and the right-hand side that adds it.

Two forces, both on v_a = v - w (vehicle velocity minus the air's velocity, ENU), resolved in
the body frame (u = B^T v_a) and turned back with B:
- rotor (induced) drag, linear in the body-horizontal airspeed and in the rotor speeds
  (Kai, Allibert, Hua, Hamel 2017; Faessler, Franchi, Scaramuzza 2018 model the same force as
  -R D R^T v with D constant near hover):  F_rd = -rotor_drag * sum(w_i) * (u_x, u_y, 0);
- body (parasitic) drag, quadratic, a drag area C_d A per body axis:
  F_bd = -rho/2 |v_a| (A_x u_x, A_y u_y, A_z u_z).
Both act at the centre of mass (no torque). Ground effect (ground_effect.py) scales the rotor
thrust and the roll and pitch torques it makes, by the gain at the rotor plane's height.

The air-aware right-hand side takes u = (T, tau_x, tau_y, tau_z, wind_x, wind_y, wind_z,
sum of rotor speeds): the wrench plus what the air needs, all held over a step.
"""

from __future__ import annotations

from .backend import SCALAR
from .ground_effect import ground_effect_gain
from .params import Params


def _any_positive(*values) -> bool:
    """Is any value > 0? Values are floats (one vehicle) or arrays (a batch's stacked parameters)."""
    return any(bool(v > 0.0) if isinstance(v, (int, float)) else bool((v > 0.0).any()) for v in values)


def drag_enabled(p: Params) -> bool:
    return _any_positive(p.rotor_drag, p.drag_area_x, p.drag_area_y, p.drag_area_z)


def ground_effect_enabled(p: Params) -> bool:
    return _any_positive(p.rotor_radius)


def air_enabled(p: Params) -> bool:
    """Does any effect act on the right-hand side? (Off: the vacuum rhs runs unchanged, bit for bit.)"""
    return drag_enabled(p) or ground_effect_enabled(p)


def drag_force(ax, ay, az, rotation, omega_sum, rotor_drag, area_x, area_y, area_z, rho, xm=SCALAR):
    """Inertial drag force (N) for the air-relative velocity (ax, ay, az) and attitude B = rotation."""
    (b00, b01, b02), (b10, b11, b12), (b20, b21, b22) = rotation
    ux = b00 * ax + b10 * ay + b20 * az
    uy = b01 * ax + b11 * ay + b21 * az
    uz = b02 * ax + b12 * ay + b22 * az
    q = 0.5 * rho * xm.sqrt(ax * ax + ay * ay + az * az)
    rotor = rotor_drag * omega_sum
    fx = -(rotor + q * area_x) * ux
    fy = -(rotor + q * area_y) * uy
    fz = -(q * area_z) * uz
    return (b00 * fx + b01 * fy + b02 * fz, b10 * fx + b11 * fy + b12 * fz, b20 * fx + b21 * fy + b22 * fz)


def with_air(rhs, p: Params, rotation_of_state, xm=SCALAR):
    """Wrap a vacuum rhs(s, wrench) into rhs(s, u) with drag and ground effect (u: see the module doc).

    rotation_of_state(s, xm) -> B, the body -> inertial rotation of a state in rhs's layout.
    """
    m = p.m
    drag = drag_enabled(p)
    coefficients = (p.rotor_drag, p.drag_area_x, p.drag_area_y, p.drag_area_z, p.air_density)
    ground_effect = ground_effect_enabled(p)
    radius, offset = p.rotor_radius, p.rotor_height
    on = radius > 0.0  # per vehicle in a batch: some may fly without ground effect
    safe_radius = xm.where(on, radius, 1.0)

    def air_rhs(s, u):
        thrust, tx, ty, tz, wx, wy, wz, omega_sum = u
        if ground_effect:
            gain = xm.where(on, ground_effect_gain(s[2] + offset, safe_radius, xm), 1.0)
            thrust, tx, ty = gain * thrust, gain * tx, gain * ty
        d = rhs(s, (thrust, tx, ty, tz))
        if not drag:
            return d
        fx, fy, fz = drag_force(s[3] - wx, s[4] - wy, s[5] - wz, rotation_of_state(s, xm), omega_sum,
                                *coefficients, xm)
        return (*d[0:3], d[3] + fx / m, d[4] + fy / m, d[5] + fz / m, *d[6:])

    return air_rhs


def air_outputs(p: Params, z, velocity, rotation, wind, gust, omega_sum) -> dict:
    """The FMU's air outputs: gust (m/s, ENU), drag force (N, ENU) and ground-effect thrust gain."""
    vx, vy, vz = velocity
    fx, fy, fz = drag_force(vx - wind[0], vy - wind[1], vz - wind[2], rotation, omega_sum, p.rotor_drag,
                            p.drag_area_x, p.drag_area_y, p.drag_area_z, p.air_density)
    gain = ground_effect_gain(z + p.rotor_height, p.rotor_radius) if p.rotor_radius > 0.0 else 1.0
    return {"gust_x": gust[0], "gust_y": gust[1], "gust_z": gust[2], "drag_x": fx, "drag_y": fy, "drag_z": fz,
            "ground_effect_gain": gain}
