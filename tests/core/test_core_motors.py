"""Motors: the command curve (mode 3), the first-order lag, frames and spin directions."""

from __future__ import annotations

import math

import numpy as np
import pytest

from quadfmu.core import InitialConditions, Inputs, Params, Vehicle
from quadfmu.core.mixer import squared_speeds_for_wrench
from quadfmu.core.motors import command_for_rotor_speed, lag_fraction, rotor_speed_for_command
from quadfmu.core.rotors import ROTOR_DIRECTIONS, ROTOR_DIRECTIONS_X, wrench_from_squared_speeds


def test_the_px4_curve_is_thrust_linear_in_the_command():
    for c in (0.0, 0.1, 0.5, 0.9, 1.0):
        w = rotor_speed_for_command(c, 1000.0)
        assert (w / 1000.0) ** 2 == pytest.approx(c)


def test_the_ardupilot_curve_is_its_thrust_expo_between_spin_min_and_spin_max():
    kw = {"motor_min": 0.15, "motor_max": 0.95, "motor_expo": 0.65}
    assert rotor_speed_for_command(0.10, 1000.0, **kw) == 0.0  # armed idle (1100 us) makes no thrust
    assert rotor_speed_for_command(0.95, 1000.0, **kw) == 1000.0
    # ArduCopter's hover at 1590 us with copter.parm (MOT_THST_HOVER 0.39): u = 0.55, thrust 0.389.
    w = rotor_speed_for_command(0.59, 1000.0, **kw)
    assert (w / 1000.0) ** 2 == pytest.approx(0.35 * 0.55 + 0.65 * 0.55**2)
    for c in (0.2, 0.5, 0.8):
        assert command_for_rotor_speed(rotor_speed_for_command(c, 900.0, **kw), 900.0, **kw) == pytest.approx(c)


def test_lag_fraction_is_the_exact_first_order_response():
    assert lag_fraction(0.01, 0.0) == 1.0
    assert lag_fraction(0.02, 0.02) == pytest.approx(1.0 - math.exp(-1.0))


@pytest.mark.parametrize("tau", [0.0125, 0.04])
def test_a_motor_step_reaches_63_percent_after_one_time_constant(tau):
    p = Params(motor_tau_up=tau, motor_tau_down=2 * tau)
    v = Vehicle(p, InitialConditions(position=(0.0, 0.0, 50.0)))
    up = Inputs(mode=3, motors=(0.5,) * 4)
    target = rotor_speed_for_command(0.5, p.omega_max)
    v.advance(up, round(tau / p.h) * p.h)
    assert v.outputs()["omega1_out"] / target == pytest.approx(1.0 - math.exp(-round(tau / p.h) * p.h / tau),
                                                               rel=1e-12)
    v.advance(up, 10 * tau)
    w = v.outputs()["omega1_out"]
    assert w == pytest.approx(target, rel=1e-4)
    v.advance(Inputs(mode=3, motors=(0.0,) * 4), round(2 * tau / p.h) * p.h)  # slowing down: tau_down
    assert v.outputs()["omega1_out"] / w == pytest.approx(math.exp(-round(2 * tau / p.h) * p.h / (2 * tau)), rel=1e-9)


def test_without_lag_mode_3_applies_the_curve_at_once_and_clamps_out_of_range_commands():
    v = Vehicle(Params(), InitialConditions(position=(0.0, 0.0, 5.0)))
    v.advance(Inputs(mode=3, motors=(0.25, 1.5, -0.2, 0.5)), 0.01)
    out = v.outputs()
    assert out["omega1_out"] == pytest.approx(500.0)
    assert (out["omega2_out"], out["omega3_out"], out["omega4_out"]) == (1000.0, 0.0, pytest.approx(1000 * 0.5**0.5))
    assert out["saturated"]


def test_the_hover_command_of_mode_3_holds_the_vehicle_still():
    p = Params()
    c = command_for_rotor_speed(p.hover_omega, p.omega_max)
    v = Vehicle(p, InitialConditions(position=(0.0, 0.0, 5.0)))
    v.advance(Inputs(mode=3, motors=(c,) * 4), 2.0)
    assert abs(v.outputs()["z"] - 5.0) < 1e-9


@pytest.mark.parametrize("frame", [1, 2])
@pytest.mark.parametrize("spin", [1, -1])
def test_the_mixer_inverts_the_wrench_for_every_frame_and_spin(frame, spin):
    p = Params()
    rng = np.random.default_rng(frame * 10 + spin)
    for _ in range(50):
        gammas = rng.uniform(1e4, 1e6, 4)
        wrench = wrench_from_squared_speeds(*gammas, p.k, p.l, p.b, frame, spin)
        back = squared_speeds_for_wrench(*wrench, p.k, p.l, p.b, frame, spin)
        assert np.allclose(back, gammas, rtol=1e-12)


@pytest.mark.parametrize(("frame", "directions"), [(1, ROTOR_DIRECTIONS), (2, ROTOR_DIRECTIONS_X)])
def test_roll_and_pitch_torques_are_the_sum_of_r_cross_f(frame, directions):
    p = Params()
    gammas = (3e5, 4e5, 5e5, 6e5)
    _, tx, ty, _ = wrench_from_squared_speeds(*gammas, p.k, p.l, p.b, frame)
    rx = sum(dy * p.l * p.k * g for (dx, dy), g in zip(directions, gammas))  # (r x f)_x = y f
    ry = sum(-dx * p.l * p.k * g for (dx, dy), g in zip(directions, gammas))  # (r x f)_y = -x f
    assert (tx, ty) == pytest.approx((rx, ry), rel=1e-12)
    assert all(math.hypot(dx, dy) == pytest.approx(1.0) for dx, dy in directions)


@pytest.mark.parametrize("frame", [1, 2])
def test_spin_direction_flips_the_yaw_torque_of_the_same_rotor(frame):
    p = Params()
    *_, yaw = wrench_from_squared_speeds(1e5, 0.0, 0.0, 0.0, p.k, p.l, p.b, frame, 1)
    *_, mirrored = wrench_from_squared_speeds(1e5, 0.0, 0.0, 0.0, p.k, p.l, p.b, frame, -1)
    assert yaw > 0 and mirrored == -yaw  # rotor 1 clockwise seen from above: its reaction turns the body left


def test_the_attitude_pid_flies_the_x_frame_and_the_mirrored_spin():
    for frame, spin in ((2, 1), (1, -1), (2, -1)):
        p = Params(frame=frame, spin_direction=spin)
        v = Vehicle(p, InitialConditions(position=(0.0, 0.0, 5.0), euler=(-0.3, 0.2, 0.5)))
        v.advance(Inputs(mode=1, eta_ref=(0.0, 0.0, 0.0)), 8.0)
        out = v.outputs()
        assert max(abs(out["phi"]), abs(out["theta"]), abs(out["psi"])) < 0.02, (frame, spin)


def test_fixed_layout_parameters_cannot_change_mid_run():
    from quadfmu.core import InputError

    v = Vehicle(Params())
    with pytest.raises(InputError, match="frame"):
        v.set_params(Params(frame=2))


@pytest.mark.parametrize(("field", "value"), [("frame", 3), ("spin_direction", 0), ("motor_tau_up", -0.1),
                                              ("motor_max", 1.5), ("motor_expo", 2.0)])
def test_bad_motor_settings_are_refused_by_name(field, value):
    from quadfmu.core import ParameterError

    with pytest.raises(ParameterError, match=field):
        Params(**{field: value})
