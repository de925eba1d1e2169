"""Linearisation of balsi diagrams with held states as parameters, on any scenario."""

import math

import control as ct
import numpy as np
import pytest

from balsi.analysis import (
    backstepping_error_matrix,
    eigenvalue_distance,
    freeze_held_states,
    linearise,
    linearise_at_set_point,
    set_estimate,
    stability_map,
)
from balsi.analysis.stability import set_point_state
from balsi.control import SlotineLiController
from balsi.core import HybridIOSystem, InvalidArgumentError, SimulationError
from balsi.core.events import periodic_event
from balsi.models import Pendulum, TwoLinkArm
from balsi.scenario import load_scenario

PAPER = load_scenario("paper")
PLANT = ("plant_q1", "plant_q2", "plant_qd1", "plant_qd2")


def paper(identify=True, **changes):
    """The paper scenario's case with the given dotted-key changes."""
    return PAPER.replace(changes).build(identify=identify) if changes else PAPER.build(identify=identify)


def _toml(gain):
    return gain if np.isscalar(gain) else np.asarray(gain).tolist()

GAINS = [
    (1.0, 1.0),
    (2.0, 0.5),
    (np.diag([1.5, 0.7]), np.diag([0.4, 3.0])),
    (np.array([[2.0, 0.3], [0.1, 0.8]]), np.array([[1.2, -0.2], [0.3, 0.9]])),
]


@pytest.mark.parametrize("alpha,beta", GAINS)
@pytest.mark.parametrize("q_des", [(-math.pi / 2, 0.0), (0.3, 1.1)])
def test_eigenvalues_equal_backstepping_error_dynamics(alpha, beta, q_des):
    """θ̂ = θ: the linearised loop's spectrum is that of ė1 = −αe1 + z, ż = −e1 − βz (to 1e-6)."""
    changes = {"controller.alpha": _toml(alpha), "controller.beta": _toml(beta), "reference.q_des": list(q_des)}
    case = paper(**changes)
    lin = linearise(case, set_point_state(case), theta_hat=case.theta_true)
    assert lin.loop.kept == PLANT
    assert lin.residual < 1e-9
    np.testing.assert_allclose(lin.x[:2], q_des, atol=1e-9)
    ctrl = case.controller_block
    analytic = np.linalg.eigvals(backstepping_error_matrix(ctrl.alpha, ctrl.beta))
    assert eigenvalue_distance(lin.eigenvalues, analytic) < 1e-6


def test_trim_finds_set_point_from_elsewhere():
    case = paper(**{"controller.alpha": 2.0, "controller.beta": 1.0})
    x = set_estimate(case, None, case.theta_true)  # arm at q0 = (0, π/6), moving
    lin = linearise(case, x)
    np.testing.assert_allclose(lin.x, [-math.pi / 2, 0.0, 0.0, 0.0], atol=1e-8)
    assert lin.spectral_abscissa < 0


def test_identifier_moments_are_dropped_and_held_states_frozen():
    case = paper()
    loop = freeze_held_states(case)
    ident = case.estimator_block
    labels = case.system.state_labels
    held = {f"identifier_{s}" for s in ident.held_states}
    moments = {lab for lab in labels if lab.startswith("identifier_")} - held
    assert set(loop.frozen) == held
    assert set(loop.sinks) == moments
    # The moments do not feed back: keeping one gives a block-triangular Jacobian whose
    # loop block is unchanged, so the loop's spectrum is exactly what dropping them keeps.
    x = set_estimate(case, set_point_state(case), case.theta_true)
    loop_A = linearise(case, x).linsys.A
    for moment in sorted(moments)[:4]:
        A = linearise(case, x, keep=[moment]).linsys.A
        assert A.shape == (5, 5)
        np.testing.assert_allclose(A[:4, 4], 0.0, atol=1e-12)
        np.testing.assert_allclose(A[:4, :4], loop_A, atol=1e-9)


def test_continuous_estimate_is_kept_or_frozen_on_request():
    """Slotine–Li adapts θ̂ continuously: it stays a state unless frozen explicitly."""
    arm = TwoLinkArm()
    ctrl = SlotineLiController(arm, arm.base_parameters(), unknown=["a1", "a2"], kd=4.0, lam=1.5)
    base = paper()
    sys = ct.interconnect([arm.plant(name="arm"), base.reference_block, ctrl], inputs=[],
                          outputs=["q1", "q2"], check_unused=False)
    x = np.concatenate([[-math.pi / 2, 0.0, 0.0, 0.0], arm.base_parameters()[:2]])
    kept = linearise(sys, x, trim=False)
    assert kept.linsys.nstates == 6
    frozen = linearise(sys, x, trim=False, freeze=["controller_theta[a1]", "controller_theta[a2]"])
    assert frozen.loop.kept == ("arm_q1", "arm_q2", "arm_qd1", "arm_qd2")
    # At rest with θ̂ = θ: M(q) ë + (C + K_D)(ė + Λe) = 0, so with M = M(q_des) and C = 0
    # d/dt [e, ė] = [[0, I], [−M⁻¹K_D Λ, −(Λ + M⁻¹K_D)]].
    m_inv_kd = np.linalg.solve(arm.mass_matrix([-math.pi / 2, 0.0]), 4.0 * np.eye(2))
    A = np.block([[np.zeros((2, 2)), np.eye(2)], [-1.5 * m_inv_kd, -(1.5 * np.eye(2) + m_inv_kd)]])
    assert eigenvalue_distance(frozen.eigenvalues, np.linalg.eigvals(A)) < 1e-6


def test_generic_hybrid_block_held_gain():
    """Any block: a held gain k (changed only by an event) is a parameter of the flow."""
    plant = ct.nlsys(lambda t, x, u, p: [x[1], -math.sin(x[0]) + u[0]], None, states=["th", "om"],
                     inputs=["u"], outputs=["th", "om"], name="pend")
    gain = HybridIOSystem(lambda t, x, u, p: [0.0], lambda t, x, u, p: [-x[0] * (u[0] + u[1])],
                          inputs=["th", "om"], outputs=["u"], states=["k"], held_states=["k"],
                          events=[periodic_event("double", 1.0, lambda t, x, u, p: 2 * x)],
                          default_state=[3.0], name="gain", feedthrough=True)
    sys = ct.interconnect([plant, gain], inputs=[], outputs=["th", "u"])
    lin = linearise(sys, [0.2, 0.0, 3.0])
    # θ'' = −sin θ − k(θ + ω): A = [[0, 1], [−1 − k, −k]] at θ = 0.
    assert eigenvalue_distance(lin.eigenvalues, np.linalg.eigvals([[0, 1], [-4.0, -3.0]])) < 1e-8
    lin5 = linearise(sys, [0.0, 0.0, 5.0], held={"gain_k": 5.0})
    assert eigenvalue_distance(lin5.eigenvalues, np.linalg.eigvals([[0, 1], [-6.0, -5.0]])) < 1e-8


def test_non_adaptive_stability_map_matches_mass_matrix_criterion():
    """θ̂ ≠ θ, gravity known, scalar gains: A = [[0, I], [−k1 W, −k2 W]], W = M⁻¹M̂ at q_des.

    W's eigenvalues w are real (M ≻ 0), each giving λ² + k2 w λ + k1 w = 0; stable iff
    M̂(q_des) ≻ 0. Check the map's abscissa against these roots, point by point.
    """
    xs, ys = np.array([0.4, 0.7, 1.0, 1.6]), np.array([0.2, 0.5, 1.0, 1.8])
    m = stability_map(paper(), x_scales=xs, y_scales=ys, x_group=("a1",), y_group=("a2", "a3"))
    arm = TwoLinkArm()
    q_des = [-math.pi / 2, 0.0]
    k1, k2 = 2.0, 2.0  # α = β = 1: 1 + αβ and α + β
    for i, sy in enumerate(ys):
        for j, sx in enumerate(xs):
            th = arm.base_parameters()
            th[0] *= sx
            th[1:3] *= sy
            w = np.linalg.eigvals(np.linalg.solve(arm.mass_matrix(q_des), arm.mass_matrix(q_des, th)))
            roots = np.concatenate([np.roots([1.0, k2 * wk.real, k1 * wk.real]) for wk in w])
            assert m.abscissa[i, j] == pytest.approx(np.max(roots.real), abs=1e-6)
            assert m.stable[i, j] == bool(np.min(np.linalg.eigvalsh(arm.mass_matrix(q_des, th))) > 0)
    assert m.stable.any() and not m.stable.all()


def test_paper_initial_guess_is_unstable_without_adaptation():
    case = paper()
    lin = linearise(case, set_point_state(case))  # θ̂ = θ̂0 held
    assert lin.spectral_abscissa > 0.5


def test_errors_name_the_argument():
    case = paper()
    with pytest.raises(InvalidArgumentError, match="freeze: 'nope'"):
        freeze_held_states(case, freeze=["nope"])
    with pytest.raises(InvalidArgumentError, match="keep: .*held or frozen"):
        freeze_held_states(case, keep=[f"{case.estimator_block.name}_threshold"])
    with pytest.raises(InvalidArgumentError, match="held: 'plant_q1' is not a held"):
        linearise(case, held={"plant_q1": 0.0})
    with pytest.raises(InvalidArgumentError, match="theta_hat: the diagram has no BaLSIIdentifier"):
        linearise(paper(False), theta_hat=np.zeros(7))
    with pytest.raises(InvalidArgumentError, match="theta_hat must have length 7"):
        linearise(case, theta_hat=[1.0, 2.0])
    with pytest.raises(InvalidArgumentError, match="x must have length"):
        linearise(case, [0.0, 1.0])
    with pytest.raises(InvalidArgumentError, match="x_group and y_group must be disjoint"):
        stability_map(case, x_group=("a1",), y_group=("a1",), x_scales=[1.0], y_scales=[1.0])
    with pytest.raises(TypeError, match="unexpected keyword argument.*tol"):
        linearise(case, tol=1.0)
    drift = ct.nlsys(lambda t, x, u, p: [1.0 + x[0] ** 2], None, states=["x"], inputs=["u"], outputs=["x"], name="d")
    with pytest.raises(SimulationError, match="no operating point"):
        linearise(drift, [0.0])
    single = ct.nlsys(lambda t, x, u, p: [-x[0]], None, states=["x"], inputs=[], outputs=["x"], name="s")
    with pytest.raises(InvalidArgumentError, match="one output and no inputs"):
        linearise(single, [0.0])


@pytest.mark.parametrize("alpha,beta", [(1.0, 1.0), (2.0, 0.5), (0.7, 3.0)])
def test_pendulum_eigenvalues_equal_backstepping_error_dynamics(alpha, beta):
    """A one-joint plant: θ̂ = θ gives ė1 = −αe1 + z, ż = −e1 − βz; θ̂ = θ̂0 the analytic W-scaled loop."""
    sc = load_scenario("pendulum").replace({"controller.alpha": alpha, "controller.beta": beta})
    case = sc.build()
    lin = linearise_at_set_point(case)
    assert lin.loop.kept == ("plant_q1", "plant_qd1")
    expected = np.linalg.eigvals(backstepping_error_matrix([[alpha]], [[beta]]))
    assert eigenvalue_distance(lin.eigenvalues, expected) < 1e-6
    # θ̂ = θ̂0 held: J q̈ + mgl sin q = τ with the CE law τ = Ĵ v + mĝl sin q,
    # v = −(1 + αβ) e1 − (α + β) ė1. The wrong gravity estimate moves the equilibrium off
    # the set-point to the root q* of (mĝl − mgl) sin q = Ĵ (1 + αβ)(q − q_des); linearised
    # there by hand: A = [[0, 1], [((mĝl − mgl) cos q* − Ĵ (1 + αβ)) / J, −Ĵ (α + β) / J]].
    from scipy.optimize import brentq

    J, mgl = case.theta_true
    Jh, mglh = case.theta_hat0
    q_des = float(case.q_des[0])
    k1, k2 = 1.0 + alpha * beta, alpha + beta
    q_star = brentq(lambda q: (mglh - mgl) * math.sin(q) - Jh * k1 * (q - q_des), -math.pi / 2, q_des)
    A = np.array([[0.0, 1.0], [((mglh - mgl) * math.cos(q_star) - Jh * k1) / J, -Jh * k2 / J]])
    lin0 = linearise_at_set_point(case, "theta_hat0")
    assert lin0.x[0] == pytest.approx(q_star, abs=1e-8)
    assert eigenvalue_distance(lin0.eigenvalues, np.linalg.eigvals(A)) < 1e-5
    assert isinstance(case.model, Pendulum)


def test_fmu_plant_linearises_like_the_python_model():
    """paper-fmu: the compiled arm (model exchange) linearised through its directional derivatives."""
    fmu = load_scenario("paper-fmu").build()
    py = paper()
    a = linearise_at_set_point(fmu, "theta_hat0")
    b = linearise_at_set_point(py, "theta_hat0")
    assert a.loop.kept == PLANT and eigenvalue_distance(a.eigenvalues, b.eigenvalues) < 1e-5
    # θ̂ = the arm's true parameters (declared by the scenario): the backstepping spectrum
    a = linearise_at_set_point(fmu, "theta")
    analytic = np.linalg.eigvals(backstepping_error_matrix(np.eye(2), np.eye(2)))
    assert eigenvalue_distance(a.eigenvalues, analytic) < 1e-5


def test_linearise_at_set_point_errors():
    case = paper()
    with pytest.raises(InvalidArgumentError, match="at must be one of"):
        linearise_at_set_point(case, "theta0")
    import dataclasses

    unknown_truth = dataclasses.replace(case, theta_true=None)
    with pytest.raises(InvalidArgumentError, match="true parameters of this case are unknown"):
        linearise_at_set_point(unknown_truth)
    assert linearise_at_set_point(unknown_truth, "theta_hat0").spectral_abscissa > 0.5


def test_a_sampled_plant_is_refused_clearly():
    """A co-simulation FMU holds its outputs between communication points: no flow to linearise."""
    cs = load_scenario("paper-fmu").replace({"plant.interface": "cs", "plant.step": 0.001}).build()
    with pytest.raises(InvalidArgumentError, match="has no continuous states .* model-exchange"):
        linearise(cs, theta_hat=cs.theta_hat0)
    with pytest.raises(InvalidArgumentError, match="model-exchange"):
        linearise_at_set_point(cs, "theta_hat0")
