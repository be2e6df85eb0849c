"""Air and ground: drag, wind, Dryden turbulence and ground effect against their formulas."""

from __future__ import annotations

import math

import numpy as np
import pytest

from quadfmu.core import InitialConditions, Inputs, ParameterError, Params, Vehicle, dynamics_el, dynamics_quat
from quadfmu.core.ground_effect import ground_effect_gain
from quadfmu.core.simulate import simulate_batch
from quadfmu.core.turbulence import Turbulence

HOVER = Params().hover_omega
ALL_AIR = dict(rotor_drag=1.2e-4, drag_area_x=0.012, drag_area_y=0.015, drag_area_z=0.03,
               turbulence_intensity=1.5, turbulence_intensity_z=0.7, ground_contact=True, rotor_radius=0.12)


# --- drag: closed forms -----------------------------------------------------------------------------
@pytest.mark.slow
@pytest.mark.parametrize("formulation", [1, 2])
def test_dash_reaches_the_closed_form_terminal_speed(formulation):
    """Pitched by theta with the weight held (thrust m g / cos theta) and isotropic drag area A, level flight
    settles where T sin(theta) = rho/2 A V^2: V = sqrt(2 m g tan(theta) / (rho A))."""
    area, theta = 0.05, 0.25
    p = Params(drag_area_x=area, drag_area_y=area, drag_area_z=area, formulation=formulation)
    v = Vehicle(p)
    v.advance(Inputs(mode=1, eta_ref=(0.0, theta, 0.0)), 30.0)
    expected = math.sqrt(2.0 * p.m * p.g * math.tan(theta) / (p.air_density * area))
    out = v.outputs()
    assert out["vx"] == pytest.approx(expected, rel=1e-9)  # measured: 3e-11 after 30 s
    assert abs(out["vz"]) < 1e-6 and abs(out["vy"]) < 1e-9
    assert out["drag_x"] == pytest.approx(-p.m * p.g * math.tan(theta), rel=1e-5)


def test_rotor_drag_pulls_a_hovering_vehicle_to_the_wind_speed_exponentially():
    """Level hover (T = m g, w_i = w_hover) in a steady wind W, rotor drag only:
    m v' = -c 4 w_hover (v - W), so v(t) = W (1 - exp(-t / tau)), tau = m / (4 c w_hover)."""
    c, wind = 1.5e-4, 3.0
    p = Params(rotor_drag=c)
    v = Vehicle(p)
    tau = p.m / (4.0 * c * p.hover_omega)
    for t in (0.5, 1.0, 2.0, 4.0):
        v.advance(Inputs(mode=1, wind=(0.0, wind, 0.0)), t - v.t)
        assert v.outputs()["vy"] == pytest.approx(wind * (1.0 - math.exp(-t / tau)), rel=1e-9)
    assert max(abs(v.state[i]) for i in (3, 5, 6, 7, 8)) < 1e-12  # level, no x or z motion


def test_body_drag_in_wind_follows_the_quadratic_law():
    """Level hover in wind W along x with drag area A_x: the relative speed u = W - v obeys
    u' = -(rho A / 2m) u^2, so u(t) = W / (1 + rho A W t / (2 m))."""
    area, wind = 0.04, 6.0
    p = Params(drag_area_x=area)
    v = Vehicle(p)
    k = p.air_density * area / (2.0 * p.m)
    for t in (0.5, 2.0, 5.0):
        v.advance(Inputs(mode=1, wind=(wind, 0.0, 0.0)), t - v.t)
        assert wind - v.outputs()["vx"] == pytest.approx(wind / (1.0 + k * wind * t), rel=1e-9)


# --- ground effect ------------------------------------------------------------------------------------
@pytest.mark.parametrize("ratio", [0.6, 1.0, 1.5, 2.5, 5.0])
def test_ground_effect_gain_matches_cheeseman_bennett(ratio):
    """One explicit Euler step from rest measures the vertical acceleration, hence the thrust gain."""
    radius, offset = 0.12, 0.05
    p = Params(ground_contact=True, rotor_radius=radius, rotor_height=offset, integrator=1)
    z = ratio * radius - offset
    v = Vehicle(p, InitialConditions(position=(0.0, 0.0, z)))
    speeds = (HOVER,) * 4
    v.advance(Inputs(mode=0, omega=speeds), p.h)
    thrust = 4.0 * p.k * HOVER**2
    gain = (v.state[5] / p.h + p.g) * p.m / thrust
    expected = 1.0 / (1.0 - (radius / (4.0 * ratio * radius)) ** 2)
    assert gain == pytest.approx(expected, rel=1e-12)
    assert ground_effect_gain(ratio * radius, radius) == pytest.approx(expected, rel=1e-15)


def test_ground_effect_is_held_below_half_a_radius_and_fades_far_away():
    assert ground_effect_gain(0.0, 0.1) == ground_effect_gain(0.05, 0.1) == pytest.approx(4.0 / 3.0)
    assert ground_effect_gain(2.0, 0.1) == pytest.approx(1.0, abs=2e-4)


def test_ground_effect_needs_the_ground_and_parameters_are_checked():
    with pytest.raises(ParameterError, match="rotor_radius.*ground_contact"):
        Params(rotor_radius=0.1)
    for name in ("rotor_drag", "drag_area_y", "turbulence_intensity", "air_density"):
        with pytest.raises(ParameterError, match=name):
            Params(**{name: -1.0})
    with pytest.raises(ParameterError, match="turbulence_length"):
        Params(turbulence_length=0.0)
    with pytest.raises(ParameterError, match="turbulence_seed"):
        Params(turbulence_seed=1.5)


def test_hover_in_ground_effect_needs_less_rotor_speed():
    """Position hold 0.1 m over the ground: it settles where the rotor thrust times the gain carries the weight
    (a little above the setpoint: the PD loop has no integral, and the ground pushes it up)."""
    p = Params(ground_contact=True, rotor_radius=0.12, rotor_height=0.05)
    v = Vehicle(p)
    v.advance(Inputs(mode=2, position_ref=(0.0, 0.0, 0.1)), 8.0)
    out = v.outputs()
    gain = ground_effect_gain(out["z"] + 0.05, 0.12)
    assert out["ground_effect_gain"] == pytest.approx(gain, rel=1e-12) and gain > 1.02
    assert out["thrust"] * gain == pytest.approx(p.m * p.g, rel=1e-6)
    assert out["thrust"] < 0.98 * p.m * p.g
    # the PD equilibrium: gain (g + kp_z (z_ref - z)) = g
    assert out["z"] == pytest.approx(0.1 + p.g * (1.0 - 1.0 / gain) / p.kp_z, rel=1e-4)


# --- turbulence -----------------------------------------------------------------------------------------
def _dryden_u(f, sigma, tau):
    """One-sided PSD per Hz of the along-wind component: 2 pi Phi_u(2 pi f)."""
    w = 2.0 * np.pi * f
    return 2.0 * np.pi * sigma**2 * (2.0 * tau / np.pi) / (1.0 + (tau * w) ** 2)


def _dryden_v(f, sigma, tau):
    w = 2.0 * np.pi * f
    return 2.0 * np.pi * sigma**2 * (tau / np.pi) * (1.0 + 3.0 * (tau * w) ** 2) / (1.0 + (tau * w) ** 2) ** 2


@pytest.fixture(scope="module")
def gusts():
    """4000 s of gusts at h = 0.01 s, tau_h = 1 s, tau_z = 0.5 s, input wind along +y (north)."""
    p = Params(h=0.01, turbulence_intensity=2.0, turbulence_intensity_z=0.8, turbulence_length=10.0,
               turbulence_length_z=5.0, turbulence_airspeed=10.0, turbulence_seed=7)
    t = Turbulence(p)
    return p, np.array([t.gust_at(n, 0.0, 4.0) for n in range(400_000)])


@pytest.mark.slow
def test_turbulence_variance_is_the_intensity(gusts):
    p, g = gusts
    sigma = np.array([p.turbulence_intensity, p.turbulence_intensity, p.turbulence_intensity_z])
    # ~2000 correlation times: the estimate's own scatter is about 3 %
    assert g.std(axis=0) == pytest.approx(sigma, rel=0.08)
    assert np.all(np.abs(g.mean(axis=0)) < 0.1 * sigma)


@pytest.mark.slow
def test_turbulence_spectrum_is_dryden_within_20_percent_per_band(gusts):
    """Welch estimates averaged over octave bands from 0.02 to 2.5 Hz (1/20 of Nyquist: little aliasing)."""
    from scipy.signal import welch

    p, g = gusts
    fs = 1.0 / p.h
    tau_h, tau_z = 1.0, 0.5
    # wind along +y: u (along) is gust_y, v (across, to the left) is -gust_x, w is gust_z
    for column, model, sigma, tau in ((1, _dryden_u, 2.0, tau_h), (0, _dryden_v, 2.0, tau_h),
                                      (2, _dryden_v, 0.8, tau_z)):
        f, psd = welch(g[:, column], fs=fs, nperseg=8192)
        edges = 0.02 * 2.0 ** np.arange(8)
        for lo, hi in zip(edges[:-1], edges[1:]):
            band = (f >= lo) & (f < hi)
            ratio = psd[band].mean() / model(f[band], sigma, tau).mean()
            assert 0.8 < ratio < 1.2, (column, lo, ratio)
    # the two shapes differ (a factor 2 at low frequency): the test tells them apart
    assert _dryden_u(0.0, 1.0, 1.0) == pytest.approx(2.0 * _dryden_v(0.0, 1.0, 1.0))


def test_turbulence_is_seeded_and_ignores_the_communication_step():
    p = Params(rotor_drag=1e-4, drag_area_x=0.02, turbulence_intensity=1.0, turbulence_intensity_z=0.5,
               turbulence_seed=3)
    finals = []
    for dt in (0.001, 0.01, 0.25):
        v = Vehicle(p)
        u = Inputs(mode=2, wind=(3.0, -1.0, 0.0))
        for _ in range(int(round(1.0 / dt))):
            v.advance(u, dt)
        finals.append((v.state, v.gust))
    assert finals[0] == finals[1] == finals[2]
    other = Vehicle(p.with_values(turbulence_seed=4))
    other.advance(Inputs(mode=2, wind=(3.0, -1.0, 0.0)), 1.0)
    assert other.gust != finals[0][1]


def test_turbulence_survives_snapshot_and_restore():
    p = Params(drag_area_x=0.02, drag_area_y=0.02, turbulence_intensity=1.0)
    v = Vehicle(p)
    u = Inputs(mode=2, wind=(2.0, 0.0, 0.0))
    v.advance(u, 0.5)
    snap = v.snapshot()
    v.advance(u, 0.5)
    first = v.state
    v.restore(snap)
    v.advance(u, 0.5)
    assert v.state == first


# --- every option off: nothing changes -----------------------------------------------------------------------
@pytest.mark.parametrize("formulation", [1, 2])
def test_air_off_keeps_the_vacuum_right_hand_side(formulation):
    """Default parameters return the plain rhs (no wrapper); wind or gusts without drag change no bit."""
    p = Params(formulation=formulation)
    module = dynamics_quat if formulation == 2 else dynamics_el
    assert module.make_rhs(p).__name__ == "rhs"
    assert module.make_rhs(p.with_values(rotor_drag=1e-4)).__name__ == "air_rhs"
    ic = InitialConditions(euler=(-0.8, -0.28, 0.0), euler_rates=(-0.6, -2.4, 3.0))
    runs = []
    for params, wind in ((p, (0.0, 0.0, 0.0)), (p, (5.0, -3.0, 1.0)),
                         (p.with_values(turbulence_intensity=2.0, turbulence_intensity_z=1.0), (5.0, 0.0, 0.0))):
        v = Vehicle(params, ic)
        v.advance(Inputs(mode=2, position_ref=(1.0, 0.0, 1.0), wind=wind), 2.0)
        runs.append(v.state)
    assert runs[0] == runs[1] == runs[2]


# --- one formula, every path ------------------------------------------------------------------------------------
@pytest.mark.slow
@pytest.mark.parametrize("formulation", [1, 2])
def test_batch_equals_vehicle_with_every_effect_on(formulation):
    p = Params(**ALL_AIR, formulation=formulation)
    params = [p, p.with_values(turbulence_seed=5, drag_area_x=0.0), p.with_values(rotor_radius=0.0)]
    ic = InitialConditions(position=(0.0, 0.0, 0.2))
    wind = np.array([[4.0, -2.0, 0.0], [0.0, 3.0, 0.5], [1.0, 1.0, 0.0]]).T
    final = simulate_batch(params, np.array([ic.el_state()] * 3).T,
                           {"mode": 2, "position_ref": [[0.5], [0.0], [1.0]], "wind": wind}, 2.0)
    for j, q in enumerate(params):
        v = Vehicle(q, ic)
        v.advance(Inputs(mode=2, position_ref=(0.5, 0.0, 1.0), wind=tuple(wind[:, j])), 2.0)
        assert np.allclose(v.euler_state(), final[:, j], rtol=0, atol=1e-12), j
    assert np.ptp(final[0]) > 0.1 and not np.allclose(final[:, 0], final[:, 1])


def test_formulations_agree_with_every_effect_on():
    ic = InitialConditions(position=(0.0, 0.0, 0.3), euler=(0.1, -0.1, 0.4))
    states = []
    for formulation in (1, 2):
        v = Vehicle(Params(**ALL_AIR, formulation=formulation), ic)
        v.advance(Inputs(mode=2, position_ref=(1.0, -1.0, 1.0), wind=(5.0, 2.0, 0.0)), 3.0)
        states.append(np.array(v.euler_state()))
    assert np.allclose(states[0], states[1], rtol=0, atol=1e-9)


def test_wind_inputs_are_checked():
    from quadfmu.core import InputError

    v = Vehicle(Params(rotor_drag=1e-4))
    with pytest.raises(InputError, match="wind_y"):
        v.advance(Inputs(wind=(0.0, math.nan, 0.0)), 0.01)


def test_the_accelerometer_feels_the_drag():
    """Level hover in a side wind: the specific force along body x is the drag over the mass (heading east)."""
    p = Params(rotor_drag=1e-4, drag_area_x=0.02)
    v = Vehicle(p)
    v.advance(Inputs(mode=1, wind=(5.0, 0.0, 0.0)), 0.5)
    out = v.outputs()
    assert out["drag_x"] > 0.2
    assert out["acc_x"] == pytest.approx(out["drag_x"] / p.m, rel=1e-9)
    assert out["acc_z"] == pytest.approx(out["thrust"] / p.m, rel=1e-9)
