"""The certainty-equivalence law and the trigger's V and a: Python, numba and C from one statement.

``balsi.control.law_equations`` is run three ways: interpreted (the controller block's
Python output, the Lyapunov objects), under numba (the compiled kernels) and as the C a
controller FMU compiles (with the model's own C). They must agree to 1e-12 on random
states for the paper's arm, the three-link robot and models with friction; the law is
also checked against the independent formula M(q, θ̂) v + C(q, q̇, θ̂) q̇ + G(q, θ̂) + friction
from the model's numpy methods, with K1 = I + βα and K2 = α + β multiplied out by numpy.
"""

import numpy as np
import pytest

from balsi.control import BacksteppingLyapunov, CertaintyEquivalenceController, QuadraticMargin, TrackingLyapunov
from balsi.core.kernels import resolve
from balsi.models import TwoLinkArm, robots

from support.controller_c import ControllerC
from support.model_cases import close

N_POINTS = 200
RTOL = 1e-12
EMPTY = np.zeros(0)
_FRICTION = {"joint1": {"viscous": 0.3, "coulomb": 0.2}, "joint2": {"viscous": 0.1}}


def _models():
    yield "paper", TwoLinkArm
    yield "three-link", lambda: robots.load_robot("three_link_spatial")
    yield "arm-friction", lambda: TwoLinkArm(friction=_FRICTION, armature={"joint2": 0.05})
    yield "three-link-friction", lambda: robots.load_robot(
        "three_link_spatial", friction={"waist": {"viscous": 0.4, "coulomb": 0.2}}, armature={"shoulder": 0.05})


def _gains(rng, n):
    a = np.eye(n) * rng.uniform(0.5, 3.0, n) + 0.1 * rng.normal(size=(n, n))
    b = np.eye(n) * rng.uniform(0.5, 3.0, n) + 0.1 * rng.normal(size=(n, n))
    return a @ a.T, b @ b.T  # positive definite, not diagonal


def _independent(model, q, qd, q_des, qd_des, qdd_des, theta, alpha, beta):
    n = model.n_dof
    e1, e2 = q - q_des, qd - qd_des
    v = qdd_des - (np.eye(n) + beta @ alpha) @ e1 - (alpha + beta) @ e2
    return model.inverse_dynamics(q, qd, v, theta), np.concatenate((e1, e2))


@pytest.mark.parametrize("name, make", list(_models()), ids=[n for n, _ in _models()])
def test_law_agrees_in_python_numba_and_c_and_with_the_formula(name, make, tmp_path):
    model = make()
    n, p = model.n_dof, model.n_params
    rng = np.random.default_rng(19)
    alpha, beta = _gains(rng, n)
    ctrl = CertaintyEquivalenceController(model, alpha=alpha, beta=beta)
    kernel = ctrl.compiled_kernel({})
    compiled = resolve(kernel.output)
    c = ControllerC(model, tmp_path)
    theta0 = model.base_parameters()
    for _ in range(N_POINTS):
        q, q_des = rng.uniform(-3.0, 3.0, n), rng.uniform(-3.0, 3.0, n)
        qd, qd_des, qdd_des = rng.normal(0.0, 2.0, (3, n))
        theta = theta0 * rng.uniform(0.5, 1.5, p) + rng.normal(0.0, 0.05, p)
        u = np.concatenate((q, qd, q_des, qd_des, qdd_des, theta))
        python = ctrl.outfcn(0.0, None, u, {})
        y = np.full(3 * n, np.nan)
        compiled(0.0, EMPTY, u, kernel.params, y)
        close(y, python, RTOL)
        close(c.law(q, qd, q_des, qd_des, qdd_des, theta, alpha.ravel(), beta.ravel()), python, RTOL)
        tau, e = _independent(model, q, qd, q_des, qd_des, qdd_des, theta, alpha, beta)
        close(python, np.concatenate((tau, e)), 1e-10)


def test_levels_agree_in_python_numba_and_c(tmp_path):
    n = 3
    c = ControllerC(robots.load_robot("three_link_spatial"), tmp_path)
    rng = np.random.default_rng(20)
    alpha = _gains(rng, n)[0]
    levels = [("tracking", TrackingLyapunov(1.3, 2.1)), ("backstepping", BacksteppingLyapunov(alpha=alpha)),
              ("backstepping", BacksteppingLyapunov(alpha=0.7))]
    margin = QuadraticMargin(0.6)
    for _ in range(N_POINTS):
        e = rng.normal(0.0, 2.0, 2 * n)
        e1, e2 = e[:n], e[n:]
        for which, V in levels:
            ref, data = V.kernel()
            value = V(None, e)
            close(resolve(ref)(EMPTY, e, data), value, RTOL)
            close(c.level(which, e, data), value, RTOL)
            z = e2 + (alpha @ e1 if V.n_dof else 0.7 * e1) if which == "backstepping" else None
            expected = (0.5 * (1.3 * e1 @ e1 + 2.1 * e2 @ e2) if z is None else 0.5 * (e1 @ e1 + z @ z))
            close(value, expected, RTOL)
        ref, data = margin.kernel()
        close(resolve(ref)(e, data), margin(e), RTOL)
        close(c.level("margin", e, data), margin(e), RTOL)
        close(margin(e), 0.6 * e @ e, RTOL)
