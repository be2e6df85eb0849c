"""Rotations and frame conventions (docs/model.md): ENU/FLU inside, NED/FRD for MAVLink.

`B = Rz(psi) Ry(theta) Rx(phi)` maps body vectors to inertial ones (paper eq. 4-6).
`W` maps Euler-angle rates to body rates, Omega = W eta_dot (the corrected erratum 1).
Matrices are returned as nested tuples so they work on floats and on arrays.
"""

from __future__ import annotations

import math

from .backend import SCALAR
from .errors import SingularityError
from .params import SINGULARITY_COS


def rotation_matrix(phi, theta, psi, xm=SCALAR):
    """B(phi, theta, psi), body -> inertial, paper eq. 6."""
    sph, cph = xm.sin(phi), xm.cos(phi)
    sth, cth = xm.sin(theta), xm.cos(theta)
    sps, cps = xm.sin(psi), xm.cos(psi)
    return (
        (cps * cth, sph * sth * cps - sps * cph, sph * sps + sth * cph * cps),
        (sps * cth, sph * sps * sth + cph * cps, -sph * cps + sps * sth * cph),
        (-sth, sph * cth, cph * cth),
    )


def euler_rate_matrix(phi, theta, xm=SCALAR):
    """W with Omega = W eta_dot; the paper's eq. 10 has the signs of a transposed rotation."""
    sph, cph = xm.sin(phi), xm.cos(phi)
    sth, cth = xm.sin(theta), xm.cos(theta)
    return (
        (1.0, 0.0, -sth),
        (0.0, cph, sph * cth),
        (0.0, -sph, cph * cth),
    )


def body_rates(phi, theta, dphi, dtheta, dpsi, xm=SCALAR):
    """Omega = W eta_dot."""
    sph, cph = xm.sin(phi), xm.cos(phi)
    sth, cth = xm.sin(theta), xm.cos(theta)
    return (dphi - sth * dpsi, cph * dtheta + sph * cth * dpsi, -sph * dtheta + cph * cth * dpsi)


def euler_rates(phi, theta, p, q, r, xm=SCALAR):
    """eta_dot = W^-1 Omega; singular at cos(theta) = 0."""
    sph, cph = xm.sin(phi), xm.cos(phi)
    sth, cth = xm.sin(theta), xm.cos(theta)
    dpsi = (sph * q + cph * r) / cth
    return (p + sth * dpsi, cph * q - sph * r, dpsi)


def check_euler_regular(theta: float, theta_before: float | None = None) -> None:
    """Raise SingularityError where the ZYX Euler angles lose a degree of freedom.

    With theta_before (theta at the start of the step) it also catches a step that jumps over
    the narrow |cos(theta)| < SINGULARITY_COS band: cos(theta) changing sign means theta crossed
    +-90 deg, where the Euler-Lagrange equations are not defined.
    """
    if theta_before is not None and math.cos(theta_before) * math.cos(theta) <= 0.0:
        raise SingularityError(CROSSED_POLE.format(before_deg=math.degrees(theta_before),
                                                   theta_deg=math.degrees(theta)))
    if abs(math.cos(theta)) < SINGULARITY_COS:
        raise SingularityError(AT_POLE.format(cos=abs(math.cos(theta)), theta_deg=math.degrees(theta)))


CROSSED_POLE = ("Euler singularity: theta crossed +-90 deg within one step (from {before_deg:.4f} to "
                "{theta_deg:.4f} deg); use formulation 2 (quaternion)")
AT_POLE = (f"Euler singularity: |cos(theta)| = {{cos:.3g}} < {SINGULARITY_COS} at theta = {{theta_deg:.4f}} deg; "
           "use formulation 2 (quaternion)")


def quaternion_from_euler(phi, theta, psi, xm=SCALAR):
    """Unit quaternion (w, x, y, z) of B(phi, theta, psi)."""
    c1, s1 = xm.cos(0.5 * psi), xm.sin(0.5 * psi)
    c2, s2 = xm.cos(0.5 * theta), xm.sin(0.5 * theta)
    c3, s3 = xm.cos(0.5 * phi), xm.sin(0.5 * phi)
    return (
        c1 * c2 * c3 + s1 * s2 * s3,
        c1 * c2 * s3 - s1 * s2 * c3,
        c1 * s2 * c3 + s1 * c2 * s3,
        s1 * c2 * c3 - c1 * s2 * s3,
    )


def euler_from_quaternion(qw, qx, qy, qz, xm=SCALAR):
    """ZYX Euler angles (phi, theta, psi) of a unit quaternion; theta in [-pi/2, pi/2]."""
    sin_theta = xm.clip(2.0 * (qw * qy - qz * qx), -1.0, 1.0)
    phi = xm.atan2(2.0 * (qw * qx + qy * qz), 1.0 - 2.0 * (qx * qx + qy * qy))
    theta = xm.asin(sin_theta)
    psi = xm.atan2(2.0 * (qw * qz + qx * qy), 1.0 - 2.0 * (qy * qy + qz * qz))
    return phi, theta, psi


def rotation_from_quaternion(qw, qx, qy, qz):
    """The matrix B of a unit quaternion."""
    return (
        (1 - 2 * (qy * qy + qz * qz), 2 * (qx * qy - qw * qz), 2 * (qx * qz + qw * qy)),
        (2 * (qx * qy + qw * qz), 1 - 2 * (qx * qx + qz * qz), 2 * (qy * qz - qw * qx)),
        (2 * (qx * qz - qw * qy), 2 * (qy * qz + qw * qx), 1 - 2 * (qx * qx + qy * qy)),
    )


def wrap_angle(angle, xm=SCALAR):
    """Wrap to (-pi, pi]."""
    wrapped = xm.atan2(xm.sin(angle), xm.cos(angle))
    return xm.where(wrapped == -xm.pi, xm.pi, wrapped)


# --- ENU/FLU (inside) <-> NED/FRD (MAVLink), the ROS REP-103 / MAVROS mapping -------------

def enu_to_ned(x, y, z):
    """Position or velocity: x_N = y_ENU, y_E = x_ENU, z_D = -z_U."""
    return y, x, -z


def ned_to_enu(north, east, down):
    """Inverse of enu_to_ned."""
    return east, north, -down


def euler_enu_to_ned(phi, theta, psi, xm=SCALAR):
    """(roll, pitch, yaw) in FRD/NED from ZYX Euler angles in FLU/ENU."""
    return phi, -theta, wrap_angle(0.5 * xm.pi - psi, xm)


def euler_ned_to_enu(roll, pitch, yaw, xm=SCALAR):
    """Inverse of euler_enu_to_ned."""
    return roll, -pitch, wrap_angle(0.5 * xm.pi - yaw, xm)


def rates_flu_to_frd(p, q, r):
    """Body rates FLU -> FRD (y and z axes flip)."""
    return p, -q, -r


def quaternion_enu_to_ned(qw, qx, qy, qz):
    """Attitude quaternion FRD->NED from FLU->ENU: q_ned = q_(ENU->NED) * q * q_(FRD->FLU)."""
    # q_(ENU->NED) = (0, s, s, 0) and q_(FRD->FLU) = (0, 1, 0, 0), with s = sqrt(1/2).
    s = math.sqrt(0.5)
    # a = q_(ENU->NED) * q
    aw = -s * qx - s * qy
    ax = s * qw + s * qz
    ay = s * qw - s * qz
    az = s * qy - s * qx
    # a * (0, 1, 0, 0)
    return -ax, aw, az, -ay
