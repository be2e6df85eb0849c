"""ENU/FLU (inside) <-> NED/FRD (MAVLink) conversions: consistent with each other and with the
physical meaning of the angles (REP-103 / MAVROS mapping, docs/model.md)."""

import math

import numpy as np
import pytest

from quadfmu.core import InitialConditions, Inputs, Params, Vehicle
from quadfmu.core.backend import ARRAY
from quadfmu.core.frames import (
    enu_to_ned,
    euler_enu_to_ned,
    euler_from_quaternion,
    euler_ned_to_enu,
    ned_to_enu,
    quaternion_enu_to_ned,
    quaternion_from_euler,
    rates_flu_to_frd,
    rotation_from_quaternion,
    rotation_matrix,
    wrap_angle,
)

TOL = 1e-12
T_ENU_TO_NED = np.array([[0.0, 1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, -1.0]])
T_FLU_TO_FRD = np.diag([1.0, -1.0, -1.0])  # its own inverse


def rx(a):
    c, s = math.cos(a), math.sin(a)
    return np.array([[1, 0, 0], [0, c, -s], [0, s, c]])


def ry(a):
    c, s = math.cos(a), math.sin(a)
    return np.array([[c, 0, s], [0, 1, 0], [-s, 0, c]])


def rz(a):
    c, s = math.cos(a), math.sin(a)
    return np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]])


def aerospace_zyx(roll, pitch, yaw):
    """FRD -> NED rotation of the standard aerospace convention."""
    return rz(yaw) @ ry(pitch) @ rx(roll)


def random_attitudes(n, seed=0):
    rng = np.random.default_rng(seed)
    return [(rng.uniform(-math.pi, math.pi), rng.uniform(-1.5, 1.5), rng.uniform(-math.pi, math.pi))
            for _ in range(n)]


def test_positions_and_velocities():
    assert enu_to_ned(1.0, 2.0, 3.0) == (2.0, 1.0, -3.0)  # east 1, north 2, up 3
    assert ned_to_enu(*enu_to_ned(1.5, -2.5, 3.5)) == (1.5, -2.5, 3.5)


def test_euler_quaternion_and_matrix_conversions_agree():
    for phi, theta, psi in random_attitudes(500):
        B = np.array(rotation_matrix(phi, theta, psi))
        assert np.abs(B - rz(psi) @ ry(theta) @ rx(phi)).max() <= TOL  # paper eq. 6
        roll, pitch, yaw = euler_enu_to_ned(phi, theta, psi)
        r_euler = aerospace_zyx(roll, pitch, yaw)
        q_ned = quaternion_enu_to_ned(*quaternion_from_euler(phi, theta, psi))
        assert abs(sum(c * c for c in q_ned) - 1.0) <= TOL
        r_quat = np.array(rotation_from_quaternion(*q_ned))
        r_frames = T_ENU_TO_NED @ B @ T_FLU_TO_FRD
        assert np.abs(r_euler - r_quat).max() <= TOL
        assert np.abs(r_euler - r_frames).max() <= TOL
        # the NED quaternion's own ZYX angles are the converted ones
        back = euler_from_quaternion(*q_ned)
        diff = np.array(back) - np.array((roll, pitch, yaw))
        assert np.abs(np.arctan2(np.sin(diff), np.cos(diff))).max() <= 1e-9
        # and the inverse conversion returns the ENU angles
        e = np.array(euler_ned_to_enu(roll, pitch, yaw)) - np.array((phi, theta, psi))
        assert np.abs(np.arctan2(np.sin(e), np.cos(e))).max() <= TOL


def test_body_rates_flu_to_frd_follow_the_rotation():
    """FRD body rates of R_ned(t) = T B(t) F are rates_flu_to_frd of the FLU body rates."""
    hc = 1e-30
    rng = np.random.default_rng(1)
    for phi, theta, psi in random_attitudes(200, seed=2):
        eta, eta_dot = np.array((phi, theta, psi)), rng.uniform(-3, 3, 3)
        B = np.array(rotation_matrix(*eta))
        B_dot = np.imag(np.array(rotation_matrix(*(eta + 1j * hc * eta_dot), xm=ARRAY))) / hc
        S_flu = B.T @ B_dot
        R, R_dot = T_ENU_TO_NED @ B @ T_FLU_TO_FRD, T_ENU_TO_NED @ B_dot @ T_FLU_TO_FRD
        S_frd = R.T @ R_dot
        flu = (S_flu[2, 1], S_flu[0, 2], S_flu[1, 0])
        frd = (S_frd[2, 1], S_frd[0, 2], S_frd[1, 0])
        assert np.allclose(rates_flu_to_frd(*flu), frd, rtol=0, atol=1e-12 * max(map(abs, flu)))


@pytest.mark.parametrize(("psi_deg", "yaw_deg"), [(0, 90), (90, 0), (180, -90), (-90, 180), (45, 45), (135, -45)])
def test_yaw_meaning(psi_deg, yaw_deg):
    """psi = 0: nose east (ENU x) = NED heading 90 deg; psi = 90: nose north = heading 0."""
    psi = math.radians(psi_deg)
    _, _, yaw = euler_enu_to_ned(0.0, 0.0, psi)
    assert yaw == pytest.approx(math.radians(yaw_deg), abs=1e-15)
    assert -math.pi < yaw <= math.pi
    nose_enu = np.array(rotation_matrix(0.0, 0.0, psi))[:, 0]
    north, east, _ = enu_to_ned(*nose_enu)
    heading = math.atan2(east, north)  # compass heading of the nose, clockwise from north
    assert abs(wrap_angle(heading - yaw)) <= 1e-12


def fly(euler, duration=0.3):
    p = Params()
    v = Vehicle(p, InitialConditions(position=(0.0, 0.0, 10.0), euler=euler))
    v.advance(Inputs(mode=0, omega=(p.hover_omega * 1.1,) * 4), duration)
    return v.outputs()


def test_nose_down_accelerates_forward_in_both_frames():
    o = fly((0.0, 0.2, 0.0))  # ENU: theta > 0, nose east and down
    assert o["vx"] > 0.1  # toward +x = east
    north, east, down = enu_to_ned(o["vx"], o["vy"], o["vz"])
    roll, pitch, yaw = euler_enu_to_ned(o["phi"], o["theta"], o["psi"])
    assert east > 0.1 and abs(north) < 1e-9
    assert pitch < 0  # FRD: nose down is negative pitch
    assert yaw == pytest.approx(math.pi / 2, abs=1e-12)
    # the NED picture by itself: thrust along -z_FRD tilted nose-down while heading east
    a = aerospace_zyx(roll, pitch, yaw) @ np.array([0.0, 0.0, -1.0])
    assert a[1] > 0  # east


def test_right_wing_down_accelerates_right_in_both_frames():
    o = fly((0.2, 0.0, 0.0))  # ENU: phi > 0 rolls about the nose (east), left side up
    assert o["vy"] < -0.1  # toward the right of the nose = south
    north, east, down = enu_to_ned(o["vx"], o["vy"], o["vz"])
    roll, pitch, yaw = euler_enu_to_ned(o["phi"], o["theta"], o["psi"])
    assert roll > 0  # FRD: right wing down is positive roll
    assert north < -0.1  # heading east, the right is south
