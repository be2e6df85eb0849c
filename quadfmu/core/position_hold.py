"""Position hold (beyond the paper): an outer loop from position and yaw setpoints to the
attitude setpoints and collective thrust of the attitude PID.

A PD law gives the wanted acceleration; its horizontal part is limited to g tan(max_tilt) and
turned into roll and pitch setpoints for the current yaw; the thrust keeps the vertical force at
m (g + a_z) for the attitude the vehicle actually has, so altitude does not wait for attitude.
"""

from __future__ import annotations

from .attitude_pid import MIN_TILT_COSINE
from .backend import SCALAR
from .params import Params


def position_setpoints(position, velocity, attitude, position_ref, p: Params, xm=SCALAR):
    """Returns (phi_ref, theta_ref, thrust) for the attitude PID; psi_ref passes through."""
    x, y, z = position
    vx, vy, vz = velocity
    ph, th, ps = attitude
    ax = p.kp_xy * (position_ref[0] - x) - p.kd_xy * vx
    ay = p.kp_xy * (position_ref[1] - y) - p.kd_xy * vy
    az = xm.clip(p.kp_z * (position_ref[2] - z) - p.kd_z * vz, -0.8 * p.g, 2.0 * p.g)
    a_max = p.g * xm.sin(p.max_tilt) / xm.cos(p.max_tilt)
    a_h = xm.sqrt(ax * ax + ay * ay)
    scale = xm.where(a_h > a_max, a_max / xm.maximum(a_h, 1e-300), 1.0)
    ax, ay = ax * scale, ay * scale
    sps, cps = xm.sin(ps), xm.cos(ps)
    # Wanted body z axis, in the frame turned by the current yaw: (c_ph s_th, -s_ph, c_ph c_th).
    f1 = ax * cps + ay * sps
    f2 = -ax * sps + ay * cps
    f3 = p.g + az
    theta_ref = xm.atan2(f1, f3)
    phi_ref = xm.atan2(-f2, xm.sqrt(f1 * f1 + f3 * f3))
    tilt = xm.maximum(xm.cos(ph) * xm.cos(th), MIN_TILT_COSINE)
    thrust = p.m * f3 / tilt
    return phi_ref, theta_ref, thrust
