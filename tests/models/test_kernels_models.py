"""Compiled kernels of the models and plant blocks against the Python code and sympy.

Each kernel is compared with the Python method it mirrors at 1000 random points, and
with an independent symbolic Euler–Lagrange derivation (the two-link arm's from
tests/test_models_symbolic.py, the pendulum's and a coupled three-joint model's here).
"""

import dataclasses
import functools
import subprocess
import sys

import numba
import numpy as np
import pytest
import sympy as sp

from balsi.core import InvalidArgumentError
from balsi.core.kernels import dependency_stamp, kernel_module, resolve
from balsi.models import EulerLagrangeModel, Pendulum, TwoLinkArm, noisy_plant
from balsi.models.kernels import ModelKernel, noisy_output, plant_derivative, solve_small

from support.model_cases import N_POINTS, UserPendulum, close, random_arms, random_states
from support.symbolic_arm import PARAMETER_SETS, symbolic_arm
from support.symbolic_arm import stack as _stack


def evaluate_model_kernel(kernel, n_dof, n_params, q, qd, tau, theta):
    """Run a ModelKernel's two functions at every point (theta per point)."""
    mass_and_bias, momentum = resolve(kernel.mass_and_bias), resolve(kernel.momentum_equation)
    c = kernel.constants
    Ms, bs, Ws = [], [], []
    for qk, wk, tk, thk in zip(q, qd, tau, theta):
        M, b, W = np.empty((n_dof, n_dof)), np.empty(n_dof), np.empty((2 * n_dof, n_params + 1))
        W[:] = np.nan  # every entry must be written
        mass_and_bias(qk, wk, thk, c, M, b)
        momentum(qk, wk, tk, c, W)
        Ms.append(M), bs.append(b), Ws.append(W)
    return np.array(Ms), np.array(bs), np.array(Ws)


# -- the two-link arm -------------------------------------------------------------------


def test_two_link_kernels_match_python_at_random_points():
    rng = np.random.default_rng(13)
    for arm in [TwoLinkArm(), TwoLinkArm(gravity_sign=1), *random_arms(rng, 4)]:
        q, qd, tau = random_states(rng, 2)
        # θ anywhere (the kernels are defined for any θ, not only physical ones).
        theta = arm.base_parameters() * rng.uniform(0.2, 2.0, (N_POINTS, 7)) + rng.normal(0.0, 0.3, (N_POINTS, 7))
        M, b, W = evaluate_model_kernel(arm.model_kernel(), 2, 7, q, qd, tau, theta)
        ref = [arm._mass_and_bias(qk, wk, thk) for qk, wk, thk in zip(q, qd, theta)]
        close(M, [r[0] for r in ref])
        close(b, [r[1] for r in ref])
        close(W, [arm._momentum_equation(qk, wk, tk) for qk, wk, tk in zip(q, qd, tau)])
        # And the unoptimised public matrices (a second Python path).
        close(M, [arm.mass_matrix(qk, thk) for qk, thk in zip(q, theta)], rtol=1e-13)
        close(b, [arm.coriolis_matrix(qk, wk, thk) @ wk + arm.gravity(qk, thk) for qk, wk, thk in zip(q, qd, theta)],
              rtol=1e-13)


@pytest.mark.parametrize("params", PARAMETER_SETS)
def test_two_link_kernels_match_symbolic_derivation(params):
    arm = TwoLinkArm(**params)
    rng = np.random.default_rng(5)
    q, qd, tau = random_states(rng, 2)
    theta = np.tile(arm.base_parameters(), (N_POINTS, 1))
    M, b, W = evaluate_model_kernel(arm.model_kernel(), 2, 7, q, qd, tau, theta)
    sym = symbolic_arm()
    phys = [arm.m1, arm.l1, arm.lc1, arm.I1, arm.me, arm.lce, arm.Ie, arm.delta_e, arm.g, arm.gravity_sign]
    args = (q[:, 0], q[:, 1], qd[:, 0], qd[:, 1], *phys)
    M_ref, C_ref, G_ref = _stack(sym["M"](*args), N_POINTS), _stack(sym["C"](*args), N_POINTS), _stack(
        sym["G"](*args), N_POINTS
    )[:, :, 0]
    momentum = _stack(sym["momentum"](*args), N_POINTS)[:, :, 0]
    rate = _stack(sym["rate"](*args), N_POINTS)[:, :, 0]
    tol = 1e-12
    close(M, M_ref, tol)
    close(b, np.einsum("kij,kj->ki", C_ref, qd) + G_ref, tol)
    th = arm.base_parameters()
    close(W[:, :2, :7] @ th, momentum, tol)  # Y_M θ = M q̇
    close(W[:, 2:, :7] @ th, -rate, tol)  # −Y_CG θ = −(Cᵀ q̇ − G)
    np.testing.assert_array_equal(W[:, :2, 7], 0.0)
    np.testing.assert_array_equal(W[:, 2:, 7], tau)


# -- the pendulum -----------------------------------------------------------------------


@functools.lru_cache(maxsize=1)
def symbolic_pendulum():
    """M, C q̇ + G, M q̇ and Cᵀq̇ − G from the Lagrangian of a link on a pivot."""
    q, w, m, lc, inertia, g = sp.symbols("q w m lc I g", real=True)
    # Centre of mass at angle q from the downward vertical.
    pos = sp.Matrix([lc * sp.sin(q), -lc * sp.cos(q)])
    vel = pos.diff(q) * w
    kinetic = (m * vel.dot(vel) + inertia * w**2) / 2
    potential = m * g * pos[1]
    M = sp.diff(kinetic, w, 2)
    G = sp.diff(potential, q)
    C = sp.diff(M, q) * w / 2  # the 1-D Christoffel symbol
    args = (q, w, m, lc, inertia, g)
    return {key: sp.lambdify(args, expr, "numpy") for key, expr in
            {"M": M, "bias": C * w + G, "momentum": M * w, "rate": C * w - G}.items()}


PENDULA = [{}, {"m": 2.3, "lc": 0.8, "I": 0.05, "g": 9.80665}, {"m": 0.4, "lc": 0.0, "I": 1.0}]


@pytest.mark.parametrize("params", PENDULA)
def test_pendulum_kernels_match_python_and_symbolic(params):
    pend = Pendulum(**params)
    rng = np.random.default_rng(8)
    q, qd, tau = random_states(rng, 1)
    theta = pend.base_parameters() * rng.uniform(0.2, 2.0, (N_POINTS, 2)) + rng.normal(0.0, 0.3, (N_POINTS, 2))
    M, b, W = evaluate_model_kernel(pend.model_kernel(), 1, 2, q, qd, tau, theta)
    ref = [pend._mass_and_bias(qk, wk, thk) for qk, wk, thk in zip(q, qd, theta)]
    close(M, [r[0] for r in ref])
    close(b, [r[1] for r in ref])
    close(W, [pend._momentum_equation(qk, wk, tk) for qk, wk, tk in zip(q, qd, tau)])
    # Symbolic, at the true θ.
    th = pend.base_parameters()
    M, b, W = evaluate_model_kernel(pend.model_kernel(), 1, 2, q, qd, tau, np.tile(th, (N_POINTS, 1)))
    sym = symbolic_pendulum()
    args = (q[:, 0], qd[:, 0], pend.m, pend.lc, pend.I, pend.g)
    bcast = lambda v: np.broadcast_to(np.asarray(v, dtype=float), (N_POINTS,))  # noqa: E731
    close(M[:, 0, 0], bcast(sym["M"](*args)), 1e-12)
    close(b[:, 0], bcast(sym["bias"](*args)), 1e-12)
    close(W[:, 0, :2] @ th, bcast(sym["momentum"](*args)), 1e-12)
    close(W[:, 1, :2] @ th, -bcast(sym["rate"](*args)), 1e-12)
    np.testing.assert_array_equal(W[:, :, 2], np.column_stack((np.zeros(N_POINTS), tau[:, 0])))


# -- a coupled three-joint model with its kernels in this file (the generic solve) -------


@numba.njit(cache=True)
def chain_mass_and_bias(q, qd, theta, c, M, b):
    """M = diag(θ0..θ2) + θ3 K(q) with K(q) = [[2, c1, 0], [c1, 1, c2], [0, c2, 1]]·c[0]."""
    c1, c2 = np.cos(q[1]), np.cos(q[2])
    k = theta[3] * c[0]
    M[0, 0] = theta[0] + 2.0 * k
    M[0, 1] = k * c1
    M[0, 2] = 0.0
    M[1, 0] = k * c1
    M[1, 1] = theta[1] + k
    M[1, 2] = k * c2
    M[2, 0] = 0.0
    M[2, 1] = k * c2
    M[2, 2] = theta[2] + k
    for i in range(3):
        b[i] = theta[4] * np.sin(q[i]) + theta[4] * qd[i] * qd[(i + 1) % 3]


@numba.njit(cache=True)
def chain_momentum_equation(q, qd, tau, c, W):  # not exercised here; the contract needs one
    W[:, :] = 0.0


@dataclasses.dataclass(frozen=True)
class Chain(EulerLagrangeModel):
    """A made-up coupled model (M is symmetric positive definite for the θ used here)."""

    scale: float = 0.7
    n_dof = 3
    parameter_names = ("j1", "j2", "j3", "k", "g")

    def base_parameters(self):
        return np.array([2.0, 1.5, 1.2, 0.4, 3.0])

    def _mass_matrix(self, q, th):
        c1, c2 = np.cos(q[1]), np.cos(q[2])
        k = th[3] * self.scale
        return np.diag(th[:3]) + k * np.array([[2.0, c1, 0.0], [c1, 1.0, c2], [0.0, c2, 1.0]])

    def _coriolis_matrix(self, q, qd, th):
        return th[4] * np.diag(qd[[1, 2, 0]])

    def _gravity(self, q, th):
        return th[4] * np.sin(q)

    def _momentum_regressor(self, q, qd):
        return np.zeros((3, 5))

    def _momentum_rate_regressor(self, q, qd):
        return np.zeros((3, 5))

    def model_kernel(self):
        here = __name__
        return ModelKernel(f"{here}:chain_mass_and_bias", f"{here}:chain_momentum_equation", [self.scale])


def test_generic_plant_derivative_with_three_joints():
    chain = Chain()
    rng = np.random.default_rng(3)
    q, qd, tau = random_states(rng, 3)
    theta = chain.base_parameters()
    blk = chain.plant(theta=theta)
    k = blk.compiled_kernel({})
    derivative = resolve(k.derivative)
    for qk, wk, tk in zip(q, qd, tau):
        x = np.concatenate((qk, wk))
        dx = np.empty(6)
        derivative(0.0, x, tk, k.params, dx)
        close(dx, blk.updfcn(0.0, x, tk, {}), 1e-13)  # LU with pivoting vs LAPACK


def test_solve_small_against_lapack():
    rng = np.random.default_rng(0)
    for n in range(1, 8):
        for _ in range(50):
            A = rng.normal(size=(n, n))
            A[0, 0] = 1e-3 * A[0, 0]  # needs pivoting
            r = rng.normal(size=n)
            x = np.empty(n)
            solve_small(A.copy(), r.copy(), x)
            np.testing.assert_allclose(A @ x, r, atol=1e-10 * np.linalg.cond(A))
            np.testing.assert_allclose(x, np.linalg.solve(A, r), rtol=1e-9, atol=1e-12 * np.linalg.cond(A))


# -- plant blocks ------------------------------------------------------------------------


def _plant_cases():
    rng = np.random.default_rng(21)
    return [TwoLinkArm(), TwoLinkArm(delta_e=0.4, gravity_sign=1), *random_arms(rng, 2), Pendulum(),
            Pendulum(m=2.0, lc=0.3, I=0.01)]


@pytest.mark.parametrize("model", _plant_cases(), ids=repr)
def test_plant_derivative_matches_updfcn_and_symbolic(model):
    n, p = model.n_dof, model.n_params
    rng = np.random.default_rng(17)
    theta = model.base_parameters() * rng.uniform(0.8, 1.25, p)  # a plant away from the true θ
    blk = model.plant(theta=theta)
    k = blk.compiled_kernel({"ignored": 1.0})
    assert k.output is None and k.guards == ()
    np.testing.assert_array_equal(k.params, np.concatenate((theta, model.model_kernel().constants)))
    derivative = resolve(k.derivative)
    q, qd, tau = random_states(rng, n)
    dxs = []
    for qk, wk, tk in zip(q, qd, tau):
        x = np.concatenate((qk, wk))
        dx = np.full(2 * n, np.nan)
        derivative(0.3, x, tk, k.params, dx)
        close(dx, blk.updfcn(0.3, x, tk, {}), 1e-13)
        dxs.append(dx)
    dxs = np.array(dxs)
    np.testing.assert_array_equal(dxs[:, :n], qd)
    # Independent: M q̈ + C q̇ + G = τ with the sympy matrices, for the plant at the true θ
    # (the symbolic models are parametrised physically).
    k_true = model.plant().compiled_kernel({})
    acc = np.empty((N_POINTS, n))
    for i, (qk, wk, tk) in enumerate(zip(q, qd, tau)):
        dx = np.empty(2 * n)
        resolve(k_true.derivative)(0.0, np.concatenate((qk, wk)), tk, k_true.params, dx)
        acc[i] = dx[n:]
    if isinstance(model, TwoLinkArm):
        sym = symbolic_arm()
        phys = [model.m1, model.l1, model.lc1, model.I1, model.me, model.lce, model.Ie, model.delta_e, model.g,
                model.gravity_sign]
        args = (q[:, 0], q[:, 1], qd[:, 0], qd[:, 1], *phys)
        M = _stack(sym["M"](*args), N_POINTS)
        C, G = _stack(sym["C"](*args), N_POINTS), _stack(sym["G"](*args), N_POINTS)[:, :, 0]
        close(np.einsum("kij,kj->ki", M, acc) + np.einsum("kij,kj->ki", C, qd) + G, tau, 1e-11)
    else:
        sym = symbolic_pendulum()
        args = (q[:, 0], qd[:, 0], model.m, model.lc, model.I, model.g)
        close(sym["M"](*args) * acc[:, 0] + sym["bias"](*args), tau[:, 0], 1e-11)


def test_noisy_plant_kernel_matches_python():
    rng = np.random.default_rng(4)
    for model, kw in ((TwoLinkArm(), dict(angle_std=2e-3, rate_std=5e-3, components=12, seed=3)),
                      (Pendulum(), dict(angle_std=0.1, bandwidth=7.0, components=1, seed=9))):
        n = model.n_dof
        theta = model.base_parameters() * 1.1
        blk = noisy_plant(model, theta=theta, **kw)
        k = blk.compiled_kernel({})
        plain = model.plant(theta=theta).compiled_kernel({})
        assert k.derivative == plain.derivative
        np.testing.assert_array_equal(k.params[: plain.params.size], plain.params)
        output, derivative = resolve(k.output), resolve(k.derivative)
        nq, nqd = blk.noise
        for t in rng.uniform(0.0, 500.0, N_POINTS):
            x, tau = rng.normal(size=2 * n), rng.normal(size=n)
            y, dx = np.full(2 * n, np.nan), np.empty(2 * n)
            output(t, x, tau, k.params, y)
            close(y, blk.outfcn(t, x, tau, {}), 1e-13)
            # The noise itself, against BandLimitedNoise's vectorised sample().
            sample = np.concatenate((nq.sample([t])[:, 0], nqd.sample([t])[:, 0]))
            np.testing.assert_allclose(y - x, sample, rtol=1e-12, atol=1e-13 * max(kw["angle_std"], 1e-3))
            derivative(t, x, tau, k.params, dx)
            close(dx, blk.updfcn(t, x, tau, {}), 1e-13)


# -- blocks without a kernel, and bad input -----------------------------------------------


@dataclasses.dataclass(frozen=True)
class DampedArm(TwoLinkArm):
    damping: float = 0.3

    def _state_derivative(self, x, tau, theta):
        return super()._state_derivative(x, tau - self.damping * x[2:], theta)


@dataclasses.dataclass(frozen=True)
class HeavierArm(TwoLinkArm):
    """Changes only the true θ (data), so it keeps the kernels."""

    def base_parameters(self):
        return 1.5 * super().base_parameters()


def test_models_without_valid_kernels_run_in_python():
    user = UserPendulum()
    assert user.model_kernel() is None and user.active_model_kernel() is None
    assert user.plant().compiled_kernel({}) is None
    assert noisy_plant(user, 1e-3).compiled_kernel({}) is None
    damped = DampedArm()
    assert damped.model_kernel() is not None  # inherited, but it no longer describes the model
    assert damped.active_model_kernel() is None
    assert damped.plant().compiled_kernel({}) is None
    assert noisy_plant(damped, 1e-3).compiled_kernel({}) is None
    heavy = HeavierArm()
    k = heavy.plant().compiled_kernel({})
    np.testing.assert_array_equal(k.params[:7], heavy.base_parameters())


def test_model_kernel_errors():
    with pytest.raises(InvalidArgumentError, match="mass_and_bias must be 'module:function'"):
        ModelKernel("no_colon", "m:f")
    with pytest.raises(InvalidArgumentError, match="momentum_equation must be 'module:function'"):
        ModelKernel("m:f", None)
    with pytest.raises(InvalidArgumentError, match="constants must be finite"):
        ModelKernel("m:f", "m:g", [np.nan])
    mk = TwoLinkArm().model_kernel()
    with pytest.raises(InvalidArgumentError, match="kernel must be a ModelKernel"):
        plant_derivative("balsi.models.kernels:two_link_mass_and_bias", 2, 7)
    with pytest.raises(InvalidArgumentError, match="n_dof must be a positive int"):
        plant_derivative(mk, 0, 7)
    with pytest.raises(InvalidArgumentError, match="n_params must be a positive int"):
        plant_derivative(mk, 2, 7.0)
    with pytest.raises(InvalidArgumentError, match="offset must be an int >= 0"):
        noisy_output(-1, 2, 3)
    with pytest.raises(InvalidArgumentError, match="components must be an int >= 1"):
        noisy_output(0, 2, 0)
    assert mk.constants.flags.writeable is False


def test_import_balsi_and_building_blocks_do_not_import_numba():
    code = (
        "import sys, balsi\n"
        "from balsi.models import TwoLinkArm, noisy_plant\n"
        "from balsi.control import CertaintyEquivalenceController, SinusoidalReference, TrackingLyapunov\n"
        "arm = TwoLinkArm(); arm.plant(); noisy_plant(arm, 1e-3); CertaintyEquivalenceController(arm)\n"
        "SinusoidalReference(0.1, 1.0, n_dof=2); TrackingLyapunov().kernel()\n"
        "assert 'numba' not in sys.modules, 'numba imported'\n"
    )
    subprocess.run([sys.executable, "-c", code], check=True)


def test_dependency_stamp_follows_the_imported_source(tmp_path, monkeypatch):
    monkeypatch.syspath_prepend(str(tmp_path))
    path = tmp_path / "balsi_test_stamped.py"
    path.write_text("X = 1\n")
    source = "import numpy as np\nfrom balsi_test_stamped import X\n"
    first = dependency_stamp(source)
    assert first.count("\n") == 1 and first.startswith("# balsi_test_stamped: ")
    name = kernel_module(source, "stamp_test")
    path.write_text("X = 22\n")  # the stamp follows a file's mtime and size, as numba's cache does
    assert dependency_stamp(source) != first
    # So a generated module is a new one when a module it imports changes.
    assert kernel_module(source, "stamp_test") != name
    with pytest.raises(InvalidArgumentError, match="cannot be found|has no source file"):
        dependency_stamp("from balsi_no_such_module import f\n")
    with pytest.raises(InvalidArgumentError, match="has no source file"):
        dependency_stamp("from sys import path\n")
