"""Compiled kernels of the controller, the references and the trigger's V and a.

Each kernel is compared with the block's Python output at random points, and with an
independent property: the closed loop of the compiled plant and controller has the
designed linear error dynamics; the references' rates are the derivatives of their
positions; V and a against their formulas written with numpy.
"""

import dataclasses

import numpy as np
import pytest

from balsi.control import (
    BacksteppingLyapunov,
    CertaintyEquivalenceController,
    ConstantReference,
    MinimumJerkReference,
    QuadraticMargin,
    SinusoidalReference,
    TrackingLyapunov,
    TrajectoryReference,
)
from balsi.core import InvalidArgumentError
from balsi.core.kernels import resolve
from balsi.models import Pendulum, TwoLinkArm

from support.model_cases import UserPendulum, close, random_arms

N_POINTS = 1000
EMPTY = np.zeros(0)

# -- the certainty-equivalence controller ---------------------------------------------


def _controllers():
    rng = np.random.default_rng(31)
    arm = random_arms(rng, 1)[0]
    return [
        (TwoLinkArm(), {}),
        (TwoLinkArm(gravity_sign=1), {"alpha": 2.0, "beta": [1.0, 3.0]}),
        (arm, {"alpha": [[2.0, 0.4], [0.1, 1.5]], "beta": [[1.0, -0.2], [0.3, 2.0]]}),
        (Pendulum(), {"alpha": 3.0, "beta": 0.5}),
    ]


@pytest.mark.parametrize("model, gains", _controllers(), ids=lambda v: repr(v)[:40])
def test_controller_output_matches_python(model, gains):
    ctrl = CertaintyEquivalenceController(model, **gains)
    k = ctrl.compiled_kernel({})
    assert k.derivative is None and k.guards == ()
    output = resolve(k.output)
    n, p = model.n_dof, model.n_params
    rng = np.random.default_rng(2)
    for _ in range(N_POINTS):
        theta_hat = model.base_parameters() * rng.uniform(0.0, 2.0, p) + rng.normal(0.0, 0.5, p)
        u = np.concatenate((rng.uniform(-4.0, 4.0, n), rng.normal(0.0, 2.0, 4 * n), theta_hat))
        y = np.full(3 * n, np.nan)
        output(0.7, EMPTY, u, k.params, y)
        close(y, ctrl.outfcn(0.7, None, u, {}))


@pytest.mark.parametrize("model, gains", _controllers(), ids=lambda v: repr(v)[:40])
def test_compiled_closed_loop_has_the_designed_error_dynamics(model, gains):
    """With θ̂ = θ: ë = −(I + βα) e1 − (α + β) e2, whatever q, q̇ and the reference."""
    ctrl = CertaintyEquivalenceController(model, **gains)
    plant = model.plant()
    kc, kp = ctrl.compiled_kernel({}), plant.compiled_kernel({})
    output, derivative = resolve(kc.output), resolve(kp.derivative)
    n = model.n_dof
    A = ctrl.error_dynamics()
    rng = np.random.default_rng(9)
    for _ in range(200):
        x = np.concatenate((rng.uniform(-3.0, 3.0, n), rng.normal(0.0, 1.0, n)))
        ref = rng.normal(0.0, 1.0, 3 * n)
        y, dx = np.empty(3 * n), np.empty(2 * n)
        output(0.0, EMPTY, np.concatenate((x, ref, model.base_parameters())), kc.params, y)
        derivative(0.0, x, y[:n], kp.params, dx)
        e = y[n:]
        np.testing.assert_allclose(e, x - ref[: 2 * n], atol=1e-14)
        error_rate = np.concatenate((e[n:], dx[n:] - ref[2 * n :]))
        np.testing.assert_allclose(error_rate, A @ e, atol=1e-9 * (1.0 + np.abs(y[:n]).max()))


def test_controller_without_model_kernel_runs_in_python():
    assert CertaintyEquivalenceController(UserPendulum()).compiled_kernel({}) is None

    @dataclasses.dataclass(frozen=True)
    class Biased(TwoLinkArm):
        def _computed_torque(self, q, qd, v, theta):
            t1, t2 = super()._computed_torque(q, qd, v, theta)
            return t1 + 0.1, t2

    assert CertaintyEquivalenceController(Biased()).compiled_kernel({}) is None


# -- references -------------------------------------------------------------------------


def _references():
    return [
        ConstantReference([-np.pi / 2, 0.3]),
        ConstantReference([1.0]),
        SinusoidalReference([0.5, 0.2, 1.0], [1.0, 3.0, 0.25], [0.1, -2.0, 0.0], [1.0, -1.0, 0.5]),
        SinusoidalReference(0.4, 2.0, n_dof=2),
        MinimumJerkReference([0.0, 1.0], [1.0, -1.0], duration=2.0, t_start=0.5),
        MinimumJerkReference([0.3], [-0.2], duration=0.7),
    ]


@pytest.mark.parametrize("ref", _references(), ids=lambda r: type(r).__name__)
def test_reference_outputs_match_python(ref):
    k = ref.compiled_kernel({})
    assert k.derivative is None
    output = resolve(k.output)
    rng = np.random.default_rng(1)
    times = np.concatenate((rng.uniform(-2.0, 20.0, N_POINTS), [0.0, 0.5, 2.5, 0.7]))
    for t in times:
        y = np.full(3 * ref.n_dof, np.nan)
        output(t, EMPTY, EMPTY, k.params, y)
        close(y, ref.outfcn(t, None, None, {}))


@pytest.mark.parametrize("ref", _references()[2:], ids=lambda r: type(r).__name__)
def test_reference_rates_are_derivatives_of_the_position(ref):
    k = ref.compiled_kernel({})
    output = resolve(k.output)
    n = ref.n_dof

    def at(t):
        y = np.empty(3 * n)
        output(t, EMPTY, EMPTY, k.params, y)
        return y

    h = 1e-5
    for t in np.linspace(0.05, 6.0, 37):
        lo, mid, hi = at(t - h), at(t), at(t + h)
        np.testing.assert_allclose((hi[:n] - lo[:n]) / (2 * h), mid[n : 2 * n], atol=1e-8)
        np.testing.assert_allclose((hi[n : 2 * n] - lo[n : 2 * n]) / (2 * h), mid[2 * n :], atol=1e-6)


def test_minimum_jerk_holds_its_end_points():
    ref = MinimumJerkReference([0.0, 1.0], [1.0, -1.0], duration=2.0, t_start=0.5)
    k = ref.compiled_kernel({})
    y = np.empty(6)
    for t, q in ((-1.0, [0.0, 1.0]), (0.5, [0.0, 1.0]), (1.5, [0.5, 0.0]), (2.5, [1.0, -1.0]), (9.0, [1.0, -1.0])):
        resolve(k.output)(t, EMPTY, EMPTY, k.params, y)
        np.testing.assert_allclose(y[:2], q, atol=1e-15)
        if t != 1.5:
            np.testing.assert_array_equal(y[2:], 0.0)


def test_references_that_cannot_compile():
    traj = TrajectoryReference(lambda t: [t], lambda t: [1.0], lambda t: [0.0], n_dof=1)
    assert traj.compiled_kernel({}) is None

    class Shifted(SinusoidalReference):
        def _evaluate(self, t):
            return super()._evaluate(t - 1.0)

    assert Shifted(0.5, 1.0, n_dof=1).compiled_kernel({}) is None

    class Named(ConstantReference):  # no change to the output: keeps the kernel
        pass

    assert Named([0.2]).compiled_kernel({}) is not None


# -- the trigger's V and a ----------------------------------------------------------------


def _lyapunov_cases():
    return [
        (TrackingLyapunov(), 2),
        (TrackingLyapunov(0.3, 7.0), 3),
        (BacksteppingLyapunov(alpha=1.5), 2),
        (BacksteppingLyapunov(alpha=0.5), 1),
        (BacksteppingLyapunov(alpha=[1.0, 2.0, 0.5]), 3),
        (BacksteppingLyapunov(alpha=[[2.0, 0.3], [-0.4, 1.0]]), 2),
        (BacksteppingLyapunov(alpha=2.0, n_dof=1), 1),
    ]


def _reference_value(V, e):
    """The formulas, written independently with numpy."""
    n = e.size // 2
    e1, e2 = e[:n], e[n:]
    if isinstance(V, TrackingLyapunov):
        return 0.5 * V.position_weight * np.sum(e1**2) + 0.5 * V.velocity_weight * np.sum(e2**2)
    alpha = np.asarray(V.alpha, dtype=float)
    alpha = alpha * np.eye(n) if alpha.ndim == 0 else (np.diag(alpha) if alpha.ndim == 1 else alpha)
    z = e2 + np.einsum("ij,j->i", alpha, e1)
    return 0.5 * np.sum(e1**2) + 0.5 * np.sum(z**2)


@pytest.mark.parametrize("V, n", _lyapunov_cases(), ids=lambda v: repr(v)[:50])
def test_lyapunov_kernels_match_python(V, n):
    name, p = V.kernel()
    fn = resolve(name)
    rng = np.random.default_rng(6)
    for _ in range(N_POINTS):
        e = rng.normal(0.0, 2.0, 2 * n)
        theta = rng.normal(size=7)
        value = fn(theta, e, p)
        assert isinstance(value, float)
        close(value, V(theta, e))
        close(value, _reference_value(V, e), 1e-13)


def test_margin_kernel_matches_python():
    rng = np.random.default_rng(7)
    for a in (QuadraticMargin(), QuadraticMargin(2.5)):
        name, p = a.kernel()
        fn = resolve(name)
        for _ in range(N_POINTS):
            e = rng.normal(0.0, 3.0, rng.integers(1, 9))
            close(fn(e, p), a(e))
            close(fn(e, p), a.gain * np.sum(e**2), 1e-13)


def test_backstepping_kernel_rejects_a_wrong_error_length():
    name, p = BacksteppingLyapunov(alpha=[1.0, 2.0]).kernel()
    with pytest.raises(InvalidArgumentError, match="e must have length 2 n_dof"):
        resolve(name)(EMPTY, np.zeros(6), p)
    with pytest.raises(InvalidArgumentError, match="e must have length 4"):
        BacksteppingLyapunov(alpha=[1.0, 2.0])(None, np.zeros(6))
    # A scalar α without n_dof applies to any number of joints, in both.
    V = BacksteppingLyapunov(alpha=0.7)
    name, p = V.kernel()
    e = np.arange(6.0)
    assert resolve(name)(EMPTY, e, p) == pytest.approx(V(None, e), rel=1e-15)


# -- the Slotine–Li controller ----------------------------------------------------------


def _slotine_li_cases():
    arm = TwoLinkArm(delta_e=0.3)
    return [
        (arm, {}),
        (arm, {"unknown": ["a1", "b2s", "a3"], "lam": [1.0, 2.0], "kd": [[5.0, 0.5], [0.5, 3.0]],
               "gamma": [[2.0, 0.1, 0.0], [0.1, 1.0, 0.0], [0.0, 0.0, 0.5]]}),
        (TwoLinkArm(gravity_sign=1), {"unknown": [4], "gamma": 3.0}),
        (Pendulum(), {"unknown": ["mgl"], "lam": 2.0, "kd": 1.5}),
        (Pendulum(), {"gamma": [0.5, 2.0]}),
    ]


@pytest.mark.parametrize("model, options", _slotine_li_cases(), ids=lambda v: repr(v)[:40])
def test_slotine_li_kernels_match_python(model, options):
    from balsi.control import SlotineLiController

    n, p = model.n_dof, model.n_params
    rng = np.random.default_rng(12)
    theta0 = model.base_parameters() * rng.uniform(0.5, 1.5, p)
    ctrl = SlotineLiController(model, theta0, **options)
    k = ctrl.compiled_kernel({})
    output, derivative = resolve(k.output), resolve(k.derivative)
    for _ in range(N_POINTS):
        x = ctrl.default_state * rng.uniform(0.0, 2.0, ctrl.nstates) + rng.normal(0.0, 0.3, ctrl.nstates)
        u = np.concatenate((rng.uniform(-4.0, 4.0, n), rng.normal(0.0, 2.0, 4 * n)))
        y, dx = np.full(ctrl.noutputs, np.nan), np.full(ctrl.nstates, np.nan)
        output(0.2, x, u, k.params, y)
        derivative(0.2, x, u, k.params, dx)
        close(y, ctrl.outfcn(0.2, x, u, {}), 1e-13)
        close(dx, ctrl.updfcn(0.2, x, u, {}), 1e-13)


def test_regressor_kernels_match_python_and_the_dynamics():
    """Y(q, q̇, v, a) θ = M a + C(q, q̇) v + G for any θ, and Y = the generic Python regressor."""
    from balsi.control import inverse_dynamics_regressor

    rng = np.random.default_rng(14)
    for model in (TwoLinkArm(), TwoLinkArm(delta_e=-0.7, gravity_sign=1), Pendulum()):
        n, p = model.n_dof, model.n_params
        fn, c = resolve(model.model_kernel().regressor), model.model_kernel().constants
        generic = inverse_dynamics_regressor(model)
        for _ in range(N_POINTS):
            q, qd, v, a = (rng.normal(0.0, 2.0, n) for _ in range(4))
            theta = rng.normal(0.0, 2.0, p)
            Y = np.full((n, p), np.nan)
            fn(q, qd, v, a, c, Y)
            close(Y, generic(q, qd, v, a), 1e-13)
            direct = model.mass_matrix(q, theta) @ a + model.coriolis_matrix(q, qd, theta) @ v + model.gravity(q, theta)
            close(Y @ theta, direct, 1e-13)


def test_slotine_li_without_kernels_runs_in_python():
    from balsi.control import SlotineLiController, inverse_dynamics_regressor

    arm = TwoLinkArm()
    hook = SlotineLiController(arm, arm.base_parameters(), regressor=inverse_dynamics_regressor(arm))
    assert hook.compiled_kernel({}) is None
    user = UserPendulum()
    assert SlotineLiController(user, user.base_parameters()).compiled_kernel({}) is None


def test_slotine_li_kernel_builder_errors():
    from balsi.control.kernels import slotine_li_kernels
    from balsi.models.kernels import ModelKernel

    no_regressor = ModelKernel("balsi.models.kernels:pendulum_mass_and_bias",
                               "balsi.models.kernels:pendulum_momentum_equation")
    with pytest.raises(InvalidArgumentError, match="has no regressor"):
        slotine_li_kernels(no_regressor, 1, 2, 1)
    with pytest.raises(InvalidArgumentError, match="n_unknown must be an int in 1..2"):
        slotine_li_kernels(Pendulum().model_kernel(), 1, 2, 3)
    with pytest.raises(InvalidArgumentError, match="regressor must be 'module:function'"):
        ModelKernel("m:f", "m:g", regressor="nope")


def test_two_link_regressor_matches_symbolic_derivation():
    from support.symbolic_arm import PARAMETER_SETS, symbolic_arm
    from support.symbolic_arm import stack as _stack

    sym = symbolic_arm()
    rng = np.random.default_rng(15)
    for params in PARAMETER_SETS:
        arm = TwoLinkArm(**params)
        fn, c = resolve(arm.model_kernel().regressor), arm.model_kernel().constants
        q, qd, v, a = (rng.normal(0.0, 2.0, (N_POINTS, 2)) for _ in range(4))
        phys = [arm.m1, arm.l1, arm.lc1, arm.I1, arm.me, arm.lce, arm.Ie, arm.delta_e, arm.g, arm.gravity_sign]
        args = (q[:, 0], q[:, 1], qd[:, 0], qd[:, 1], *phys)
        M, C = _stack(sym["M"](*args), N_POINTS), _stack(sym["C"](*args), N_POINTS)
        G = _stack(sym["G"](*args), N_POINTS)[:, :, 0]
        expected = np.einsum("kij,kj->ki", M, a) + np.einsum("kij,kj->ki", C, v) + G
        Yth = np.empty((N_POINTS, 2))
        for i in range(N_POINTS):
            Y = np.empty((2, 7))
            fn(q[i], qd[i], v[i], a[i], c, Y)
            Yth[i] = Y @ arm.base_parameters()
        close(Yth, expected, 1e-12)
