"""The built-in models' equations: Python, numba and C (gcc) agree to 1e-12 at random states.

Each model's mathematics is one module (balsi.models.*_equations); the Python methods call
it, the compiled kernels are it under numba, and the FMU's C is its translation. The values
themselves are checked against a symbolic Euler–Lagrange derivation in test_models_symbolic
and test_kernels_models; here every backend is run on the same random states.
"""

import numpy as np
import pytest

from balsi.core.kernels import resolve
from balsi.fmi import build as fmi_build
from balsi.fmi.equations import generated_headers
from balsi.fmi.spec import read_spec
from balsi.models import Pendulum, TwoLinkArm
from balsi.models import pendulum_equations as pendulum_eq
from balsi.models import two_link_equations as two_link_eq

from support.c_equations import CEquations

TOL = 1e-12
MODELS = [
    (two_link_eq, (TwoLinkArm(), TwoLinkArm(gravity_sign=1, delta_e=0.4, me=1.3))),
    (pendulum_eq, (Pendulum(), Pendulum(m=2.0, lc=0.3, I=0.1, g=3.7))),
]


def close(actual, expected):
    expected = np.asarray(expected, dtype=float)
    scale = max(float(np.abs(expected).max()), 1.0)
    np.testing.assert_allclose(actual, expected, rtol=TOL, atol=TOL * scale)




@pytest.mark.parametrize("eq, models", MODELS, ids=["two_link", "pendulum"])
def test_python_numba_and_c_agree_at_random_states(eq, models, tmp_path):
    c_forms = CEquations(eq.FUNCTIONS, tmp_path, prefix="m_")
    rng = np.random.default_rng(11)
    for model in models:
        n, p = model.n_dof, model.n_params
        kernel = model.model_kernel()
        names = {"mass_and_bias": kernel.mass_and_bias, "momentum_equation": kernel.momentum_equation,
                 "regressor": kernel.regressor}
        c = np.array(model.constants(), dtype=float)
        c_arg = c if c.size else np.zeros(1)  # ctypes needs a buffer even when c is empty
        for _ in range(300):
            q, qd, tau, v, a = (rng.normal(0.0, s, n) for s in (3.0, 2.0, 20.0, 2.0, 5.0))
            theta = model.base_parameters() * rng.uniform(0.5, 1.5, p)
            for name, inputs, shapes in (
                ("mass_and_bias", (q, qd, theta), [(n, n), (n,)]),
                ("momentum_equation", (q, qd, tau), [(2 * n, p + 1)]),
                ("regressor", (q, qd, v, a), [(n, p)]),
            ):
                got = {}
                for backend in ("python", "numba", "c"):
                    outs = [np.zeros(s) for s in shapes]
                    if backend == "python":
                        getattr(eq, name)(*[x.tolist() for x in inputs], c.tolist(), *outs)
                    elif backend == "numba":
                        for o in outs:
                            o[...] = np.nan  # the compiled kernel zeroes its outputs itself
                        resolve(names[name])(*inputs, c, *outs)
                    else:
                        c_forms(name, *inputs, c_arg, *outs)
                    got[backend] = outs
                for backend in ("numba", "c"):
                    for x, y in zip(got[backend], got["python"], strict=True):
                        close(x, y)
            u_py = eq.potential_energy(q.tolist(), theta.tolist(), c.tolist())
            assert abs(c_forms("potential_energy", q, theta, c_arg) - u_py) <= TOL * max(abs(u_py), 1.0)
        phys = np.array([float(getattr(model, k)) for k in eq.PHYSICAL])
        th_c = np.zeros(p)
        c_forms("base_parameters", phys, th_c)
        close(th_c, model.base_parameters())


@pytest.mark.parametrize("eq, models", MODELS, ids=["two_link", "pendulum"])
def test_model_methods_are_the_equations(eq, models):
    """The Python methods return what the equations compute (and are consistent with each other)."""
    rng = np.random.default_rng(12)
    for model in models:
        n = model.n_dof
        for _ in range(50):
            q, qd, v, a = (rng.normal(0.0, 2.0, n) for _ in range(4))
            theta = model.base_parameters()
            Y = model._regressor(q, qd, v, a)
            M, C, G = model.mass_matrix(q), model.coriolis_matrix(q, qd), model.gravity(q)
            close(Y @ theta, M @ a + C @ v + G)
            close(model.momentum_regressor(q, qd) @ theta, M @ qd)
            close(model.momentum_rate_regressor(q, qd) @ theta, C.T @ qd - G)
            tau = rng.normal(0.0, 10.0, n)
            close(model.forward_dynamics(q, qd, tau), np.linalg.solve(M, tau - C @ qd - G))
            close(model._computed_torque(q.tolist(), qd.tolist(), a.tolist(), theta.tolist()), M @ a + C @ qd + G)


def test_arm_derivative_in_the_fmu_header_matches_central_differences(tmp_path):
    c_forms = CEquations(two_link_eq.FUNCTIONS, tmp_path, prefix="m_", tangents=["mass_and_bias"])
    rng = np.random.default_rng(13)
    arm = TwoLinkArm(delta_e=0.3)
    c = np.array(arm.constants())
    for _ in range(100):
        q, qd, theta = rng.normal(0.0, 2.0, 2), rng.normal(0.0, 2.0, 2), arm.base_parameters()
        dq, dqd = rng.normal(size=2), rng.normal(size=2)
        M, b, dM, db = np.zeros(4), np.zeros(2), np.zeros(4), np.zeros(2)
        c_forms("mass_and_bias_d", q, qd, theta, c, M, b, dq, dqd, np.zeros(7), np.zeros(1), dM, db)
        h = 1e-6
        plus, minus = arm._mass_and_bias(q + h * dq, qd + h * dqd, theta), arm._mass_and_bias(q - h * dq, qd - h * dqd,
                                                                                              theta)
        np.testing.assert_allclose(dM, ((plus[0] - minus[0]) / (2 * h)).ravel(), rtol=1e-6, atol=1e-6)
        np.testing.assert_allclose(db, (plus[1] - minus[1]) / (2 * h), rtol=1e-6, atol=1e-6)


def test_fmu_header_is_the_translation_with_the_fmu_variables():
    spec = read_spec(fmi_build.sources_root() / "models" / "TwoLinkArm")
    header = generated_headers(spec)["two_link_equations.h"]
    assert "static inline void two_link_mass_and_bias(" in header and "two_link_mass_and_bias_d(" in header
    assert "#define TWO_LINK_PHYSICAL {R(m1), R(l1), R(lc1), R(I1), R(me), R(lce), R(Ie), R(delta_e), R(g)}" in header
    assert "#define TWO_LINK_CONSTANTS {(double)I(gravity_sign)}" in header


def _with_equations_table(tmp_path, table):
    src = fmi_build.sources_root() / "models" / "TwoLinkArm"
    folder = tmp_path / "TwoLinkArm"
    folder.mkdir()
    text = (src / "model.toml").read_text()
    start = text.index("[model.equations]")
    end = text.index("\n\n", start)
    (folder / "model.toml").write_text(text[:start] + table + text[end:])
    (folder / "model.c").write_text((src / "model.c").read_text())
    return read_spec(folder)


@pytest.mark.parametrize(
    "table, message",
    [
        ('[model.equations]\nmodule = "balsi.models.two_link_equations"', "needs module, header and prefix"),
        ('[model.equations]\nmodule = "no.such.module"\nheader = "a.h"\nprefix = "a_"', "no.such.module"),
        ('[model.equations]\nmodule = "balsi.models.two_link_equations"\nheader = "a.c"\nprefix = "a_"',
         "ending .h"),
        ('[model.equations]\nmodule = "balsi.models.pendulum_equations"\nheader = "a.h"\nprefix = "a_"',
         "names 'm', which is not a variable"),
        ('[model.equations]\nmodule = "balsi.models.two_link_equations"\nheader = "a.h"\nprefix = "a_"\n'
         'tangents = ["regressor", "nope"]', "tangents: 'nope'"),
    ],
)
def test_bad_equations_table_is_an_fmu_error(tmp_path, table, message):
    from balsi.core.errors import FMUError

    spec = _with_equations_table(tmp_path, table)
    with pytest.raises(FMUError, match=message):
        generated_headers(spec)


FRICTION_MODELS = [
    TwoLinkArm(delta_e=0.3, friction={"joint1": {"viscous": 0.3, "coulomb": 0.2}, "joint2": {"coulomb": 0.15}},
               armature={"joint1": 0.05, "joint2": 0.02}, coulomb_velocity=0.05),
    Pendulum(friction={"joint1": {"viscous": 0.4, "coulomb": 0.3}}, armature={"joint1": 0.1}),
]


@pytest.mark.parametrize("model", FRICTION_MODELS, ids=["two_link", "pendulum"])
def test_friction_models_python_and_numba_agree_at_random_states(model):
    """The friction terms: the Python forms against the generated numba kernels."""
    kernel = model.model_kernel()
    assert kernel.constants.tolist() == model.constants() and model.constants()[-1] == model.coulomb_velocity
    fns = [resolve(k) for k in (kernel.mass_and_bias, kernel.momentum_equation, kernel.regressor)]
    rng = np.random.default_rng(15)
    n, p = model.n_dof, model.n_params
    for _ in range(300):
        q, qd, tau, v, a = (rng.normal(0.0, s, n) for s in (3.0, 0.2, 20.0, 2.0, 5.0))
        theta = model.base_parameters() * rng.uniform(0.5, 1.5, p)
        M, b, W, Y = np.full((n, n), np.nan), np.full(n, np.nan), np.full((2 * n, p + 1), np.nan), np.full((n, p), 7.0)
        fns[0](q, qd, theta, kernel.constants, M, b)
        fns[1](q, qd, tau, kernel.constants, W)
        fns[2](q, qd, v, a, kernel.constants, Y)
        M_py, b_py = model._mass_and_bias(q, qd, theta)
        close(M, M_py)
        close(b, b_py)
        close(W, model._momentum_equation(q, qd, tau))
        close(Y, model._regressor(q, qd, v, a))


def test_joint_friction_in_c_is_the_python_function_and_its_tangent_the_derivative(tmp_path):
    c_forms = CEquations(two_link_eq.FUNCTIONS, tmp_path, prefix="m_", tangents=["joint_friction"])
    rng = np.random.default_rng(16)
    for _ in range(200):
        v, f, c = rng.normal(0.0, 0.1, 1), rng.uniform(0.0, 2.0, 2), rng.uniform(0.01, 0.2, 1)
        y_py, y_c, y_d, dy = [0.0, 0.0], np.zeros(2), np.zeros(2), np.zeros(2)
        two_link_eq.joint_friction(v.tolist(), f.tolist(), c.tolist(), y_py)
        c_forms("joint_friction", v, f, c, y_c)
        close(y_c, y_py)
        dv, df = rng.normal(size=1), rng.normal(size=2)
        c_forms("joint_friction_d", v, f, c, y_d, dv, df, np.zeros(1), dy)
        h = 1e-7
        plus, minus = [0.0, 0.0], [0.0, 0.0]
        two_link_eq.joint_friction((v + h * dv).tolist(), (f + h * df).tolist(), c.tolist(), plus)
        two_link_eq.joint_friction((v - h * dv).tolist(), (f - h * df).tolist(), c.tolist(), minus)
        np.testing.assert_allclose(dy, (np.array(plus) - np.array(minus)) / (2 * h), rtol=1e-5, atol=1e-6)
