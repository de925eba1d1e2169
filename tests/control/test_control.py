"""The certainty-equivalence controller, references and the trigger's V and a."""

import math

import control as ct
import numpy as np
import pytest
from scipy.linalg import expm

import balsi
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
from balsi.identify import FixedEstimate
from balsi.models import TwoLinkArm


def closed_loop(arm, reference, alpha, beta, theta_hat):
    blocks = [
        arm.plant(name="arm"),
        reference,
        CertaintyEquivalenceController(arm, alpha, beta),
        FixedEstimate(theta_hat, arm.parameter_names),
    ]
    sig = arm.signals
    return ct.interconnect(blocks, inputs=[], outputs=sig["e_q"] + sig["e_qd"] + sig["tau"], check_unused=False)


@pytest.mark.parametrize(
    "alpha, beta, reference",
    [
        (None, None, ConstantReference([-math.pi / 2, 0.0])),
        ([[2.0, 0.5], [0.5, 1.0]], [0.7, 3.0], SinusoidalReference([0.4, 0.8], [1.1, 2.0], [0.0, 0.5], [-1.0, 0.3])),
        (0.5, 2.0, MinimumJerkReference([0.2, -0.3], [1.0, 0.5], duration=3.0, t_start=1.0)),
    ],
)
def test_error_dynamics_with_true_parameters_are_the_linear_backstepping_ones(alpha, beta, reference):
    """With θ̂ = θ: ė1 = −α e1 + z, ż = −e1 − β z exactly (compared with expm)."""
    arm = TwoLinkArm(delta_e=0.25)
    sys = closed_loop(arm, reference, alpha, beta, arm.base_parameters())
    x0 = [0.1, 0.6, -0.4, 0.3]
    T = np.linspace(0.0, 6.0, 61)
    res = balsi.simulate(sys, {"arm": x0}, 6.0, t_eval=T, rtol=1e-11, atol=1e-13)
    e = res.y[:4]
    ctrl = CertaintyEquivalenceController(arm, alpha, beta)
    a, b, eye = ctrl.alpha, ctrl.beta, np.eye(2)
    A = np.block([[-a, eye], [-eye, -b]])  # in (e1, z) coordinates, eqs. (34)–(35) closed by (39)
    to_ez = np.block([[eye, np.zeros((2, 2))], [a, eye]])
    ez0 = to_ez @ e[:, 0]
    expected = np.array([expm(A * t) @ ez0 for t in T]).T
    np.testing.assert_allclose(to_ez @ e, expected, atol=1e-8)


def test_torque_equals_the_papers_formula_42():
    """τ = M(h − (I + βα)e1 − (α + β)e2), h = q̈d + M⁻¹(C q̇d + G + C e2), at θ̂ ≠ θ."""
    arm = TwoLinkArm()
    alpha, beta = np.array([[1.5, 0.2], [0.2, 0.8]]), np.diag([2.0, 0.5])
    ctrl = CertaintyEquivalenceController(arm, alpha, beta)
    rng = np.random.default_rng(3)
    theta_hat = arm.base_parameters() * rng.uniform(0.5, 1.5, 7)
    for _ in range(100):
        q, qd, qdes, qddes, qdddes = rng.normal(size=(5, 2))
        M = arm.mass_matrix(q, theta_hat)
        C = arm.coriolis_matrix(q, qd, theta_hat)
        G = arm.gravity(q, theta_hat)
        e1, e2 = q - qdes, qd - qddes
        h = qdddes + np.linalg.solve(M, C @ qddes + G + C @ e2)
        tau_paper = M @ (h - (np.eye(2) + beta @ alpha) @ e1 - (alpha + beta) @ e2)
        np.testing.assert_allclose(ctrl.torque(q, qd, qdes, qddes, qdddes, theta_hat), tau_paper, rtol=1e-9, atol=1e-9)


def test_controller_signals_connect_by_name():
    arm = TwoLinkArm()
    ctrl = CertaintyEquivalenceController(arm)
    assert ctrl.output_labels == ["tau1", "tau2", "e_q1", "e_q2", "e_qd1", "e_qd2"]
    assert ctrl.input_labels[-7:] == [f"{p}_hat" for p in arm.parameter_names]
    assert ctrl.nstates == 0


@pytest.mark.parametrize(
    "gain, match",
    [
        (-1.0, "alpha must be positive definite"),
        ([[1.0, 3.0], [3.0, 1.0]], "alpha must be positive definite"),
        ([1.0, 2.0, 3.0], "alpha as a diagonal must have length 2"),
        (np.ones((3, 3)), "alpha must be 2x2"),
        ([[np.nan, 0], [0, 1]], "alpha must be finite"),
    ],
)
def test_gain_validation(gain, match):
    with pytest.raises(balsi.InvalidArgumentError, match=match):
        CertaintyEquivalenceController(TwoLinkArm(), alpha=gain)


def test_controller_rejects_unknown_keywords_and_models():
    with pytest.raises(TypeError, match="unexpected keyword argument.*gamma"):
        CertaintyEquivalenceController(TwoLinkArm(), gamma=1.0)
    with pytest.raises(TypeError, match="EulerLagrangeModel"):
        CertaintyEquivalenceController("arm")


def _numeric_derivative(fun, t, h=1e-5):
    return (fun(t + h) - fun(t - h)) / (2 * h)


@pytest.mark.parametrize(
    "ref",
    [
        SinusoidalReference([0.4, 0.8], [1.1, 2.0], [0.0, 0.5], [-1.0, 0.3]),
        MinimumJerkReference([0.2, -0.3], [1.0, 0.5], duration=3.0, t_start=1.0),
        TrajectoryReference(lambda t: [t**3], lambda t: [3 * t**2], lambda t: [6 * t], n_dof=1),
    ],
)
def test_reference_derivatives_are_consistent(ref):
    for t in np.linspace(0.3, 3.7, 9):
        q, qd, qdd = ref.evaluate(t)
        np.testing.assert_allclose(_numeric_derivative(lambda s: ref.evaluate(s)[0], t), qd, atol=1e-6)
        np.testing.assert_allclose(_numeric_derivative(lambda s: ref.evaluate(s)[1], t), qdd, atol=1e-5)


def test_minimum_jerk_reference_is_at_rest_at_both_ends():
    ref = MinimumJerkReference([0.0, 1.0], [2.0, -1.0], duration=2.0, t_start=1.0)
    for t, q in ((0.0, [0.0, 1.0]), (1.0, [0.0, 1.0]), (3.0, [2.0, -1.0]), (9.0, [2.0, -1.0])):
        pos, vel, acc = ref.evaluate(t)
        np.testing.assert_allclose(pos, q, atol=1e-14)
        np.testing.assert_allclose(vel, 0.0, atol=1e-14)
        np.testing.assert_allclose(acc, 0.0, atol=1e-14)


def test_reference_errors():
    with pytest.raises(balsi.InvalidArgumentError, match="duration must be a positive"):
        MinimumJerkReference([0.0], [1.0], duration=0.0)
    with pytest.raises(balsi.InvalidArgumentError, match="q_end must have length 1"):
        MinimumJerkReference([0.0], [1.0, 2.0], duration=1.0)
    with pytest.raises(balsi.InvalidArgumentError, match="position must be a callable"):
        TrajectoryReference(1.0, lambda t: [0.0], lambda t: [0.0], n_dof=1)
    with pytest.raises(balsi.InvalidArgumentError, match=r"velocity\(0\) must have length 2"):
        TrajectoryReference(lambda t: [0, 0], lambda t: [0.0], lambda t: [0, 0], n_dof=2)
    with pytest.raises(balsi.InvalidArgumentError, match="amplitude must have length 3"):
        SinusoidalReference([1.0, 2.0], [1.0, 2.0, 3.0])


def test_lyapunov_and_margin_values():
    e = np.array([1.0, -2.0, 0.5, 3.0])
    assert TrackingLyapunov()(None, e) == pytest.approx(0.5 * (5.0 + 2.5 * 9.25))
    assert TrackingLyapunov(2.0, 1.0)(None, e) == pytest.approx(0.5 * (10.0 + 9.25))
    assert QuadraticMargin()(e) == pytest.approx(0.8 * 14.25)
    alpha = np.array([[2.0, 0.0], [0.0, 1.0]])
    z = e[2:] + alpha @ e[:2]
    assert BacksteppingLyapunov(alpha)(None, e) == pytest.approx(0.5 * (5.0 + z @ z))
    with pytest.raises(balsi.InvalidArgumentError, match="velocity_weight must be a positive"):
        TrackingLyapunov(velocity_weight=0.0)
    with pytest.raises(balsi.InvalidArgumentError, match="gain must be a positive"):
        QuadraticMargin(gain=-1.0)


def test_error_dynamics_matrix_is_hurwitz_with_expected_spectrum():
    ctrl = CertaintyEquivalenceController(TwoLinkArm(), alpha=2.0, beta=3.0)
    # Scalar gains: s² + (α + β) s + (1 + αβ) = 0 per joint.
    roots = np.roots([1.0, 5.0, 7.0])
    eig = np.sort_complex(np.linalg.eigvals(ctrl.error_dynamics()))
    np.testing.assert_allclose(eig, np.sort_complex(np.r_[roots, roots]), atol=1e-12)
