"""TwoLinkArm against an independent symbolic Euler–Lagrange derivation (sympy).

The derivation starts from the geometry (centres of mass, link inertias) and the
physical parameters, never from a1..a4: M is the Hessian of the kinetic energy in q̇,
C is built from Christoffel symbols, G is the gradient of the potential energy.
"""

import numpy as np
import pytest

from balsi.models import TwoLinkArm

from support.symbolic_arm import PARAMETER_SETS, symbolic_arm
from support.symbolic_arm import stack as _stack


@pytest.fixture(scope="module")
def states():
    rng = np.random.default_rng(2024)
    n = 1000
    q = rng.uniform(-np.pi, np.pi, (n, 2)) * 1.5
    qd = rng.normal(0.0, 2.0, (n, 2))
    return q, qd


@pytest.mark.parametrize("params", PARAMETER_SETS)
@pytest.mark.slow
def test_matrices_equal_symbolic_derivation(params, states):
    arm = TwoLinkArm(**params)
    q, qd = states
    n = q.shape[0]
    sym = symbolic_arm()
    phys = [arm.m1, arm.l1, arm.lc1, arm.I1, arm.me, arm.lce, arm.Ie, arm.delta_e, arm.g, arm.gravity_sign]
    args = (q[:, 0], q[:, 1], qd[:, 0], qd[:, 1], *phys)
    M_ref, C_ref, G_ref = _stack(sym["M"](*args), n), _stack(sym["C"](*args), n), _stack(sym["G"](*args), n)[:, :, 0]
    mom_ref, rate_ref = _stack(sym["momentum"](*args), n)[:, :, 0], _stack(sym["rate"](*args), n)[:, :, 0]
    Mdot_ref = _stack(sym["Mdot"](*args), n)
    theta = arm.base_parameters()
    M = np.array([arm.mass_matrix(qk) for qk in q])
    C = np.array([arm.coriolis_matrix(qk, wk) for qk, wk in zip(q, qd)])
    G = np.array([arm.gravity(qk) for qk in q])
    YM = np.array([arm.momentum_regressor(qk, wk) for qk, wk in zip(q, qd)])
    YCG = np.array([arm.momentum_rate_regressor(qk, wk) for qk, wk in zip(q, qd)])
    tol = dict(rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(M, M_ref, **tol)
    np.testing.assert_allclose(C, C_ref, **tol)
    np.testing.assert_allclose(G, G_ref, **tol)
    # The identities the identifier relies on (docs/method.md, the momentum form).
    np.testing.assert_allclose(YM @ theta, mom_ref, **tol)
    np.testing.assert_allclose(YCG @ theta, rate_ref, **tol)
    np.testing.assert_allclose(Mdot_ref, C + np.transpose(C, (0, 2, 1)), **tol)
    # The fast paths used by the blocks agree with the public matrices.
    bias = np.array([arm._mass_and_bias(qk, wk, theta)[1] for qk, wk in zip(q, qd)])
    np.testing.assert_allclose(bias, np.einsum("kij,kj->ki", C, qd) + G, **tol)


@pytest.mark.parametrize("params", PARAMETER_SETS[:3])
@pytest.mark.slow
def test_energy_function_matches_symbolic(params, states):
    arm = TwoLinkArm(**params)
    q, qd = states
    sym = symbolic_arm()
    phys = [arm.m1, arm.l1, arm.lc1, arm.I1, arm.me, arm.lce, arm.Ie, arm.delta_e, arm.g, arm.gravity_sign]
    E_ref = sym["energy"](q[:, 0], q[:, 1], qd[:, 0], qd[:, 1], *phys)
    E = np.array([arm.energy(qk, wk) for qk, wk in zip(q, qd)])
    np.testing.assert_allclose(E, E_ref, rtol=1e-12, atol=1e-12)


def test_base_parameters_from_physics():
    # The paper's values: θ = [3.34, 0.97, 1.2, 0] (a1..a4), seed θ3 = a3² − a4² = 1.44.
    arm = TwoLinkArm()
    th = arm.base_parameters()
    np.testing.assert_allclose(th[:4], [3.34, 0.97, 1.2, 0.0], atol=1e-14)
    np.testing.assert_allclose(arm.seed_theta(th), [3.34, 0.97, 1.44, 0.0], atol=1e-14)
    np.testing.assert_allclose(th[4:], [2.5 * 9.81, 1.2 * 9.81, 0.0], atol=1e-12)
