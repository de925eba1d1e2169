"""The Jacobian of FMU plants: directional derivatives (read from the XML for FMI 3.0) against
central differences and against the analytic Jacobian of balsi.models.TwoLinkArm (sympy)."""

from __future__ import annotations

import numpy as np
import pytest
import sympy as sp

from balsi.core import InvalidArgumentError
from balsi.fmi import load
from balsi.fmi.jacobian import fmu_jacobian
from balsi.models import TwoLinkArm

from support.fmi_fixtures import VERSIONS, fmus  # noqa: F401 - pytest fixture


def analytic_jacobian(arm: TwoLinkArm):
    """d/d(x, tau) of x' = (qd, M^-1 (tau - C qd - G)), symbolically, with M, C, G checked against arm."""
    q1, q2, w1, w2, t1, t2 = sp.symbols("q1 q2 w1 w2 t1 t2")
    a1, a2, a3, a4, b1, b2c, b2s = (sp.Float(float(v), 30) for v in arm.base_parameters())
    s = int(arm.gravity_sign)
    k = a3 * sp.cos(q2) + a4 * sp.sin(q2)
    h = a3 * sp.sin(q2) - a4 * sp.cos(q2)
    M = sp.Matrix([[a1 + 2 * k, a2 + k], [a2 + k, a2]])
    C = sp.Matrix([[-h * w2, -h * (w1 + w2)], [h * w1, 0]])
    g2 = b2c * sp.cos(q1 + q2) + b2s * sp.sin(q1 + q2)
    G = sp.Matrix([s * (b1 * sp.cos(q1) + g2), s * g2])
    num = {q1: 0.3, q2: -0.7, w1: 0.4, w2: -1.1}
    qv, wv = np.array([0.3, -0.7]), np.array([0.4, -1.1])
    assert np.allclose(np.array(M.subs(num), dtype=float), arm.mass_matrix(qv), atol=1e-12)
    assert np.allclose(np.array(C.subs(num), dtype=float), arm.coriolis_matrix(qv, wv), atol=1e-12)
    assert np.allclose(np.array(G.subs(num), dtype=float).ravel(), arm.gravity(qv), atol=1e-12)
    acc = M.LUsolve(sp.Matrix([t1, t2]) - C * sp.Matrix([w1, w2]) - G)
    f = sp.Matrix([w1, w2, acc[0], acc[1]])
    J = f.jacobian([q1, q2, w1, w2, t1, t2])
    return sp.lambdify([q1, q2, w1, w2, t1, t2], J, "numpy")


@pytest.fixture(scope="module")
def jac_true():
    return analytic_jacobian(TwoLinkArm())


@pytest.mark.parametrize("v", VERSIONS)
def test_directional_derivatives_equal_the_analytic_jacobian(fmus, v, jac_true):
    rng = np.random.default_rng(3)
    with load(fmus.path("TwoLinkArm", v), "me", name="arm") as arm:
        assert arm.instance.capabilities.provides_directional_derivatives  # FMI 3.0: fmpy reads False
        for _ in range(5):
            x, u = rng.uniform(-2.0, 2.0, 4), rng.uniform(-20.0, 20.0, 2)
            dd = fmu_jacobian(arm, 0.0, x, u)
            fd = fmu_jacobian(arm, 0.0, x, u, method="fd")
            assert dd.method == "directional" and fd.method == "fd"
            J = np.array(jac_true(*x, *u), dtype=float)
            AB = np.hstack([dd.A, dd.B])
            assert np.allclose(AB, J, rtol=1e-11, atol=1e-11)
            assert np.allclose(np.hstack([fd.A, fd.B]), J, rtol=1e-7, atol=1e-7)
            # outputs: q, qd (C = I) and the discrete tau_applied (constant between events); D = 0
            assert np.allclose(dd.C, np.vstack([np.eye(4), np.zeros((2, 4))]), atol=1e-14)
            assert np.allclose(dd.D, 0.0, atol=1e-14)
            assert np.allclose(fd.C, dd.C, atol=1e-8) and np.allclose(fd.D, dd.D, atol=1e-8)
        # the instance is left at the point
        assert np.array_equal(arm.instance.get_states(), x)


def test_finite_differences_when_the_fmu_has_no_directional_derivatives(fmus):
    with load(fmus.path("Terminator", "3.0"), "me") as body:
        J = fmu_jacobian(body, 0.0, [0.5, -1.0])
        assert J.method == "fd"
        assert np.allclose(J.A, [[0.0, 1.0], [0.0, 0.0]], atol=1e-9)
        with pytest.raises(InvalidArgumentError, match="does not provide directional derivatives"):
            fmu_jacobian(body, 0.0, [0.5, -1.0], method="directional")
    with pytest.raises(InvalidArgumentError, match="method must be"):
        with load(fmus.path("TwoLinkArm", "2.0"), "me") as arm:
            fmu_jacobian(arm, 0.0, np.zeros(4), method="exact")
    with load(fmus.path("TwoLinkArm", "2.0"), "cs", step=0.01) as arm_cs:
        with pytest.raises(InvalidArgumentError, match="Model Exchange"):
            fmu_jacobian(arm_cs, 0.0, np.zeros(4))


def test_control_linearize_of_the_fmu_block_uses_its_jacobian(fmus, jac_true):
    import control as ct

    x, u = np.array([-1.5, 0.2, 0.1, -0.3]), np.array([1.0, -2.0])
    with load(fmus.path("TwoLinkArm", "3.0"), "me", name="arm") as arm:
        lin = ct.linearize(arm, x, u)
        fd = arm.linearize(x, u, method="fd")
    J = np.array(jac_true(*x, *u), dtype=float)
    assert np.allclose(np.hstack([lin.A, lin.B]), J, rtol=1e-11, atol=1e-11)
    assert np.allclose(np.hstack([fd.A, fd.B]), J, rtol=1e-7, atol=1e-7)


def test_directional_derivatives_with_friction_and_armature_equal_central_differences(fmus):
    values = dict(ia1=0.05, ia2=0.02, fv1=0.3, fv2=0.1, fc1=0.2, fc2=0.15, coulomb_velocity=0.5)
    rng = np.random.default_rng(4)
    with load(fmus.path("TwoLinkArm", "3.0"), "me", start_values=values) as arm:
        for _ in range(5):
            x, u = np.concatenate((rng.uniform(-2.0, 2.0, 2), rng.uniform(-0.5, 0.5, 2))), rng.uniform(-20, 20, 2)
            dd = fmu_jacobian(arm, 0.0, x, u)
            fd = fmu_jacobian(arm, 0.0, x, u, method="fd")
            assert dd.method == "directional"
            np.testing.assert_allclose(np.hstack([dd.A, dd.B]), np.hstack([fd.A, fd.B]), rtol=1e-6, atol=1e-6)
            assert abs(dd.A[2, 2]) > 0.1  # the friction's slope is in d(qdd1)/d(qd1)
