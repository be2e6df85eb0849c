"""simulate_batch steps N vehicles with numpy and must equal Vehicle stepping them one by one."""

import numpy as np
import pytest

from quadfmu.core import InitialConditions, Inputs, ParameterError, Params, Vehicle
from quadfmu.core.simulate import simulate_batch

N = 6
DURATION = 0.5
BATCH_TOL = 1e-12  # |batch - vehicle| / (1 + |value|), per state entry


def varied_params(formulation, ground_contact):
    base = Params(formulation=formulation, ground_contact=ground_contact)
    return [base.with_values(m=base.m * (1 + 0.1 * i), k=base.k * (1 + 0.02 * i), Ixx=base.Ixx * (1 + 0.05 * i),
                             Iyy=base.Iyy * (1 - 0.03 * i), kp=8.0 + 0.5 * i, kd_xy=1.0 + 0.1 * i)
            for i in range(N)]


def scenario(params, ground_contact, seed):
    rng = np.random.default_rng(seed)
    init = np.zeros((12, N))
    init[3:6] = rng.uniform(-1, 1, (3, N))
    init[6:9] = rng.uniform(-0.3, 0.3, (3, N))
    init[9:12] = rng.uniform(-1, 1, (3, N))
    if ground_contact:
        init[2] = [0.0, 0.0, 0.5, 1.0, 2.0, 0.05]  # two start on the ground, tilted and moving
    else:
        init[2] = rng.uniform(-1, 1, N)
    hover = np.array([q.hover_omega for q in params])
    omega = hover * rng.uniform(0.9, 1.1, (4, N))
    omega[:, 1] = 0.2 * hover[1]  # one falls to the ground
    inputs = {"omega": omega, "eta_ref": rng.uniform(-0.2, 0.2, (3, N)),
              "position_ref": rng.uniform(-1, 2, (3, N)), "thrust_ref": np.zeros(N)}
    return init, inputs


def one_by_one(params, init, inputs, modes, control_start=None):
    out = np.empty_like(init)
    for i in range(N):
        ic = InitialConditions(tuple(init[0:3, i]), tuple(init[3:6, i]), tuple(init[6:9, i]), tuple(init[9:12, i]))
        v = Vehicle(params[i], ic, control_start_time=0.0 if control_start is None else control_start[i])
        u = Inputs(mode=int(modes[i]), omega=tuple(inputs["omega"][:, i]), eta_ref=tuple(inputs["eta_ref"][:, i]),
                   position_ref=tuple(inputs["position_ref"][:, i]), thrust_ref=float(inputs["thrust_ref"][i]))
        v.advance(u, DURATION)
        out[:, i] = v.euler_state()
    return out


def assert_same(batch, single):
    err = np.abs(batch - single) / (1.0 + np.abs(single))
    assert err.max() <= BATCH_TOL, err.max()


@pytest.mark.slow  # 12 combinations; the fast loop keeps test_batch_with_mixed_modes_and_control_start
@pytest.mark.parametrize("ground_contact", [False, True], ids=["free", "ground"])
@pytest.mark.parametrize("formulation", [1, 2])
@pytest.mark.parametrize("mode", [0, 1, 2])
def test_batch_equals_vehicle(mode, formulation, ground_contact):
    params = varied_params(formulation, ground_contact)
    init, inputs = scenario(params, ground_contact, seed=10 * mode + formulation)
    batch = simulate_batch(params, init, dict(inputs, mode=mode), DURATION)
    single = one_by_one(params, init, inputs, [mode] * N)
    assert_same(batch, single)
    if ground_contact:
        assert np.all(batch[2] >= 0.0)
        if mode == 0:
            assert batch[2, 1] == 0.0  # the slow one is resting on the ground


@pytest.mark.parametrize("formulation", [1, 2])
def test_batch_with_mixed_modes_and_control_start(formulation):
    params = varied_params(formulation, True)
    init, inputs = scenario(params, True, seed=99)
    modes = np.array([0, 1, 2, 2, 1, 0])
    control_start = np.array([0.0, 0.2, 0.3, 0.0, 0.6, 0.1])
    batch = simulate_batch(params, init, dict(inputs, mode=modes), DURATION, control_start_time=control_start)
    assert_same(batch, one_by_one(params, init, inputs, modes, control_start))


def test_batch_with_one_params_and_scalar_inputs():
    p = Params()
    init = np.zeros((12, 3))
    init[2] = [1.0, 2.0, 3.0]
    batch = simulate_batch(p, init, {"mode": 0, "omega": p.hover_omega}, 1.0)
    assert np.abs(batch - init).max() <= 1e-12  # hover equilibrium for all three


def test_batch_refuses_mixed_numerics():
    params = [Params(), Params(formulation=2)]
    with pytest.raises(ParameterError, match="formulation"):
        simulate_batch(params, np.zeros((12, 2)), {}, 0.1)
    with pytest.raises(ParameterError, match="integrator"):
        simulate_batch(Params(integrator=4), np.zeros((12, 2)), {}, 0.1)
