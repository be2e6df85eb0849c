"""Optional ground plane at z = 0: rest without penetration, lift off under enough thrust."""

import pytest

from quadfmu.core import InitialConditions, Inputs, Params, Vehicle

STEP = 1e-3  # advance one internal step at a time: every state the vehicle ever has is seen


@pytest.mark.parametrize("formulation", [1, 2])
def test_rests_on_the_ground_with_rotors_off(formulation):
    v = Vehicle(Params(formulation=formulation, ground_contact=True))
    assert v.landed
    for _ in range(2000):
        v.advance(Inputs(mode=0), STEP)
        o = v.outputs()
        assert o["z"] == 0.0 and o["vz"] == 0.0 and o["landed"]


@pytest.mark.parametrize("formulation", [1, 2])
def test_falls_lands_and_never_goes_below_the_ground(formulation):
    v = Vehicle(Params(formulation=formulation, ground_contact=True),
                InitialConditions(position=(1.0, 2.0, 1.0), velocity=(0.5, 0.0, 0.0), euler=(0.2, -0.1, 0.4),
                                  euler_rates=(0.3, 0.2, 0.1)))
    assert not v.landed
    landed_at = None
    for _ in range(1500):
        v.advance(Inputs(mode=0), STEP)
        o = v.outputs()
        assert o["z"] >= 0.0
        if o["landed"] and landed_at is None:
            landed_at = v.t
        if landed_at is not None:
            assert o["landed"] and o["z"] == 0.0  # stays down
    # free fall from 1 m takes sqrt(2/g) = 0.45 s
    assert landed_at == pytest.approx((2.0 / 9.81) ** 0.5, abs=2 * STEP)
    o = v.outputs()
    assert o["phi"] == 0.0 and o["theta"] == 0.0  # resting level ...
    assert o["psi"] != 0.0  # ... keeping its yaw
    assert o["vx"] == 0.0 and o["dpsi"] == 0.0


@pytest.mark.parametrize("formulation", [1, 2])
def test_lifts_off_with_more_than_hover_thrust(formulation):
    p = Params(formulation=formulation, ground_contact=True)
    v = Vehicle(p)
    v.advance(Inputs(mode=0, omega=(p.hover_omega,) * 4), 0.5)
    assert v.landed and v.outputs()["z"] == 0.0  # exactly the weight: stays on the ground
    v.advance(Inputs(mode=0, omega=(p.hover_omega * 1.05,) * 4), STEP)
    assert not v.landed and v.outputs()["z"] > 0.0
    v.advance(Inputs(mode=0, omega=(p.hover_omega * 1.05,) * 4), 1.0)
    o = v.outputs()
    a = p.k * 4 * (p.hover_omega * 1.05) ** 2 / p.m - p.g
    assert not o["landed"]
    assert o["z"] == pytest.approx(0.5 * a * (v.t - 0.5) ** 2, rel=1e-9)


def test_without_ground_contact_it_falls_through():
    v = Vehicle(Params(ground_contact=False))
    v.advance(Inputs(mode=0), 1.0)
    assert v.outputs()["z"] == pytest.approx(-0.5 * 9.81, rel=1e-12)
    assert not v.landed
