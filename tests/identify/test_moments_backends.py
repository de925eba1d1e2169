"""The identifier's moment integrands: Python, numba and C from one statement.

``balsi.identify.moment_equations`` is run under numba (the compiled identifier's
derivative), interpreted, and as C (translated for the identifier's sizes, fed by the
model's own C momentum equation). Each must agree to 1e-12 with the Python path's
derivative, the identifier's numpy ``updfcn`` (a separate implementation: one product
with a reduction matrix and a Gram product), on random moment states, estimates and
signals, for the paper's arm, the three-link robot and a model with friction, with all
and with some parameters unknown.
"""

import numpy as np
import pytest

from balsi.core.equations import interpreted
from balsi.core.kernels import resolve
from balsi.identify import BaLSIIdentifier, MomentumRegression
from balsi.identify.kernels import identifier_kernel
from balsi.identify.moment_equations import MOMENT_FUNCTIONS
from balsi.models import TwoLinkArm, robots

from support.controller_c import ControllerC
from support.model_cases import close

N_POINTS = 200
RTOL = 1e-12


def _cases():
    arm = TwoLinkArm()
    yield "paper", arm, ["a1", "a2", "a3", "a4"]
    yield "paper-all", arm, list(arm.parameter_names)
    three = robots.load_robot("three_link_spatial")
    yield "three-link", three, list(three.parameter_names)[::2]
    fric = TwoLinkArm(friction={"joint1": {"viscous": 0.3, "coulomb": 0.2}}, armature={"joint2": 0.05})
    yield "arm-friction", fric, [n for n in fric.parameter_names if not n.startswith("b")]


@pytest.mark.parametrize("name, model, unknown", list(_cases()), ids=[c[0] for c in _cases()])
def test_moment_flow_agrees_in_python_numba_and_c(name, model, unknown, tmp_path):
    theta0 = model.base_parameters()
    ident = BaLSIIdentifier(MomentumRegression(model), theta0, unknown=unknown, period=5.0)
    kernel = identifier_kernel(ident)
    derivative = resolve(kernel.derivative)
    names = model.parameter_names
    unk = tuple(names.index(u) for u in unknown)
    known = tuple(i for i in range(len(names)) if names[i] not in unknown)
    n, p, pu = model.n_dof, model.n_params, len(unknown)
    q = pu + 1
    nc = ident.moments.size
    c = ControllerC(model, tmp_path, unknown=unk)
    flow = interpreted(MOMENT_FUNCTIONS, {"M": n, "P": p, "PU": pu, "UNKNOWN": unk, "KNOWN": known})["moment_flow"]
    rng = np.random.default_rng(24)
    for _ in range(N_POINTS):
        x = rng.normal(0.0, 1.0, ident.nstates)
        x[nc : nc + p] = theta0 * rng.uniform(0.5, 1.5, p)
        u = rng.normal(0.0, 2.0, ident.ninputs)
        python = ident.updfcn(0.3, x, u, {})
        dx = np.full(ident.nstates, np.nan)
        derivative(0.3, x, u, kernel.params, dx)
        close(dx, python, RTOL)
        theta, J = x[nc : nc + p], x[n * q : 2 * n * q]
        W, gram = c.flow(u[: 3 * n], theta, J)
        close(np.concatenate((W, gram)), python[:nc], RTOL)
        A = model._momentum_equation(u[:n], u[n : 2 * n], u[2 * n : 3 * n])
        W, gram = [0.0] * (2 * n * q), [0.0] * (q * (q + 1) // 2)
        flow(A, theta.tolist(), J.tolist(), W, gram)
        close(np.concatenate((W, gram)), python[:nc], RTOL)
