"""TwoLinkArm against an independent symbolic Euler–Lagrange derivation (sympy).

The derivation starts from the geometry (centres of mass, link inertias) and the
physical parameters, never from a1..a4: M is the Hessian of the kinetic energy in q̇,
C is built from Christoffel symbols, G is the gradient of the potential energy.
"""

import functools

import numpy as np
import pytest
import sympy as sp

from balsi.models import TwoLinkArm

PARAMETER_SETS = [
    {},  # the paper's values
    {"delta_e": 0.35},
    {"delta_e": -1.1, "gravity_sign": 1},
    {"m1": 2.3, "l1": 0.7, "lc1": 0.31, "I1": 0.05, "me": 0.8, "lce": 0.45, "Ie": 0.11, "delta_e": 2.4, "g": 9.80665},
    {"m1": 0.4, "l1": 1.6, "lc1": 1.2, "I1": 0.3, "me": 3.1, "lce": 0.2, "Ie": 0.02, "delta_e": 0.0, "gravity_sign": 1},
]


@functools.lru_cache(maxsize=1)
def symbolic_arm():
    q1, q2, w1, w2 = sp.symbols("q1 q2 w1 w2", real=True)
    m1, l1, lc1, I1, me, lce, Ie, de, g, sgn = sp.symbols("m1 l1 lc1 I1 me lce Ie de g sgn", real=True)
    q, w = sp.Matrix([q1, q2]), sp.Matrix([w1, w2])
    # Centres of mass: link 2's sits at angle -de from the link's axis.
    p1 = sp.Matrix([lc1 * sp.cos(q1), lc1 * sp.sin(q1)])
    p2 = sp.Matrix([l1 * sp.cos(q1), l1 * sp.sin(q1)]) + lce * sp.Matrix(
        [sp.cos(q1 + q2 - de), sp.sin(q1 + q2 - de)]
    )
    v1, v2 = p1.jacobian(q) * w, p2.jacobian(q) * w
    kinetic = (m1 * v1.dot(v1) + me * v2.dot(v2) + I1 * w1**2 + Ie * (w1 + w2) ** 2) / 2
    potential = sgn * g * (m1 * p1[1] + me * p2[1])  # sgn = +1: gravity along -y
    M = sp.hessian(kinetic, w).applyfunc(sp.simplify)
    C = sp.zeros(2, 2)
    for k in range(2):
        for j in range(2):
            C[k, j] = sum(
                (sp.diff(M[k, j], q[i]) + sp.diff(M[k, i], q[j]) - sp.diff(M[i, j], q[k])) / 2 * w[i]
                for i in range(2)
            )
    G = sp.Matrix([sp.diff(potential, qi) for qi in q])
    Mdot = sum((sp.diff(M, q[i]) * w[i] for i in range(2)), sp.zeros(2, 2))
    args = (q1, q2, w1, w2, m1, l1, lc1, I1, me, lce, Ie, de, g, sgn)
    lam = lambda expr: sp.lambdify(args, expr.tolist() if hasattr(expr, "tolist") else expr, "numpy")  # noqa: E731
    return {
        "M": lam(M),
        "C": lam(C),
        "G": lam(G),
        "Mdot": lam(Mdot),
        "momentum": lam(M * w),
        "rate": lam(C.T * w - G),
        "energy": lam(kinetic + potential),
    }


def _stack(value, n):
    """Evaluate a lambdified matrix on arrays: entries may come back as scalars."""
    rows = [[np.broadcast_to(np.asarray(e, dtype=float), (n,)) for e in row] for row in value]
    return np.moveaxis(np.array(rows), -1, 0)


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
