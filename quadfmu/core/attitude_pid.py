"""Attitude PID of paper sec. 4 with honest signs (errata 5-7).

    e = eta_ref - eta,   u = kp e + ki int(e) dt - kd eta_dot   (commanded eta_ddot)
    tau = W^-T (J u + C eta_dot),   T = thrust_ref or m g / (cos theta cos phi)
then the corrected mixer (eq. 40) gives the rotor speeds. With an exact inverse the error obeys
s^3 + kd s^2 + kp s + ki = 0. The integral is clamped to +-i_limit and frozen while a rotor
saturates (anti-windup).
"""

from __future__ import annotations

from .backend import SCALAR
from .coriolis import coriolis_product, torque_for_euler_acceleration
from .frames import wrap_angle
from .mixer import rotor_speeds_for_wrench
from .params import Params

# Below this cos(theta) cos(phi) the hover thrust m g / (c_th c_ph) is capped: the vehicle is
# on its side or inverted and no collective thrust can hold the weight.
MIN_TILT_COSINE = 0.1


def attitude_control(eta, eta_dot, eta_ref, thrust_ref, integral, p: Params, h, xm=SCALAR):
    """One controller sample.

    eta, eta_dot, eta_ref, integral: 3-tuples. thrust_ref <= 0 means hold the weight.
    Returns ((w1, w2, w3, w4), saturated, new_integral, wrench_command).
    """
    ph, th, ps = eta
    dph, dth, dps = eta_dot
    e0 = eta_ref[0] - ph
    e1 = eta_ref[1] - th
    e2 = wrap_angle(eta_ref[2] - ps, xm)
    i0, i1, i2 = integral
    kp, ki, kd = p.kp, p.ki, p.kd
    u0 = kp * e0 + ki * i0 - kd * dph
    u1 = kp * e1 + ki * i1 - kd * dth
    u2 = kp * e2 + ki * i2 - kd * dps
    sph, cph = xm.sin(ph), xm.cos(ph)
    sth, cth = xm.sin(th), xm.cos(th)
    c_eta_dot = coriolis_product(sph, cph, sth, cth, dph, dth, dps, dph, dth, dps, p.Ixx, p.Iyy, p.Izz)
    tx, ty, tz = torque_for_euler_acceleration(sph, cph, sth, cth, u0, u1, u2, c_eta_dot, p.Ixx, p.Iyy, p.Izz)
    thrust = xm.where(thrust_ref > 0.0, thrust_ref, p.m * p.g / xm.maximum(cth * cph, MIN_TILT_COSINE))
    w1, w2, w3, w4, saturated = rotor_speeds_for_wrench(thrust, tx, ty, tz, p.k, p.l, p.b, p.omega_max, xm,
                                                         p.frame, p.spin_direction)
    lim = p.i_limit
    hold = xm.where(saturated, 0.0, h)
    new_integral = (
        xm.clip(i0 + hold * e0, -lim, lim),
        xm.clip(i1 + hold * e1, -lim, lim),
        xm.clip(i2 + hold * e2, -lim, lim),
    )
    return (w1, w2, w3, w4), saturated, new_integral, (thrust, tx, ty, tz)
