"""Joint friction and armature of the described models against independent references.

- a closed-form solution: one joint with J q̈ + d q̇ = τ (constant τ);
- the dynamics built by hand from the frictionless model's M, C, G and a sympy derivation of
  the friction torque from a Rayleigh dissipation function;
- brute-force Gauss–Legendre quadrature of the momentum equation along a trajectory that
  scipy integrates from those hand-built dynamics (not from the model under test).
"""

import math

import numpy as np
import pytest
import sympy as sp
from scipy.integrate import solve_ivp

import balsi
from balsi.core import InvalidArgumentError
from balsi.models import Pendulum, TwoLinkArm
from balsi.models.friction import COULOMB_VELOCITY

from support.quadrature import cumulative

FRICTION = {"joint1": {"viscous": 0.3, "coulomb": 0.2}, "joint2": {"viscous": 0.1, "coulomb": 0.15}}
ARMATURE = {"joint1": 0.05, "joint2": 0.02}
VC = 0.05


def rayleigh_torque():
    """∂D/∂q̇ of D = ½ f_v q̇² + f_c v_c log cosh(q̇ / v_c), derived by sympy, as a numpy function."""
    w, fv, fc, vc = sp.symbols("w fv fc vc", real=True)
    dissipation = fv * w**2 / 2 + fc * vc * sp.log(sp.cosh(w / vc))
    return sp.lambdify((w, fv, fc, vc), sp.diff(dissipation, w), "numpy")


def hand_built(arm_plain, fv, fc, ia, vc):
    """q̈ from the frictionless model's M, C, G plus diag(ia) and the Rayleigh torque."""
    torque = rayleigh_torque()

    def qdd(q, qd, tau):
        M = arm_plain.mass_matrix(q) + np.diag(ia)
        bias = arm_plain.coriolis_matrix(q, qd) @ qd + arm_plain.gravity(q) + torque(qd, fv, fc, vc)
        return np.linalg.solve(M, tau - bias)

    return qdd


def test_single_joint_with_viscous_friction_and_armature_is_the_closed_form():
    # No gravity: (J + ia) q̈ + d q̇ = τ, so q̇ = τ/d + (q̇0 − τ/d) e^{−d t / Jt}.
    J, ia, d, tau, qd0 = 0.5, 0.2, 0.8, 1.3, -0.4
    pend = Pendulum(g=0.0, armature={"joint1": ia}, friction={"joint1": {"viscous": d}})
    assert pend.parameter_names == ("J", "mgl", "joint1_fv")  # the armature joined J
    t = np.linspace(0.0, 4.0, 81)
    res = balsi.simulate(pend.plant(), [0.1, qd0], 4.0, inputs=lambda s: np.array([tau]), t_eval=t,
                         rtol=1e-12, atol=1e-13)
    Jt = J + ia
    rate = tau / d + (qd0 - tau / d) * np.exp(-d * t / Jt)
    angle = 0.1 + tau / d * t + (qd0 - tau / d) * Jt / d * (1.0 - np.exp(-d * t / Jt))
    np.testing.assert_allclose(res.x[1], rate, atol=1e-9)
    np.testing.assert_allclose(res.x[0], angle, atol=1e-9)


def test_forward_dynamics_is_the_hand_built_model_with_the_rayleigh_torque():
    arm = TwoLinkArm(delta_e=0.3, friction=FRICTION, armature=ARMATURE, coulomb_velocity=VC)
    qdd = hand_built(TwoLinkArm(delta_e=0.3), np.array([0.3, 0.1]), np.array([0.2, 0.15]), np.array([0.05, 0.02]), VC)
    rng = np.random.default_rng(3)
    for _ in range(50):
        q, qd, tau = rng.normal(0, 2, 2), rng.normal(0, 0.1, 2), rng.normal(0, 5, 2)
        np.testing.assert_allclose(arm.forward_dynamics(q, qd, tau), qdd(q, qd, tau), rtol=1e-12, atol=1e-12)
        a = rng.normal(size=2)
        np.testing.assert_allclose(arm.inverse_dynamics(q, qd, qdd(q, qd, tau)), tau, rtol=1e-11, atol=1e-11)
        np.testing.assert_allclose(arm._regressor(q, qd, qd, a) @ arm.base_parameters(),
                                   arm.mass_matrix(q) @ a + arm.coriolis_matrix(q, qd) @ qd + arm.gravity(q)
                                   + rayleigh_torque()(qd, np.array([0.3, 0.1]), np.array([0.2, 0.15]), VC),
                                   rtol=1e-12, atol=1e-12)


def test_momentum_equation_holds_by_quadrature_along_an_independent_trajectory():
    """[Y_M(t) − Y_M(0) − ∫ Y_CG] θ = ∫ τ, with the trajectory from the hand-built dynamics."""
    arm = TwoLinkArm(friction=FRICTION, armature=ARMATURE, coulomb_velocity=VC)
    qdd = hand_built(TwoLinkArm(), np.array([0.3, 0.1]), np.array([0.2, 0.15]), np.array([0.05, 0.02]), VC)
    tau = lambda t: np.array([2.0 * np.sin(1.3 * t), np.cos(2.1 * t)])  # noqa: E731
    sol = solve_ivp(lambda t, x: np.concatenate((x[2:], qdd(x[:2], x[2:], tau(t)))), (0.0, 3.0),
                    [0.2, -0.3, 0.4, -0.1], method="DOP853", rtol=1e-13, atol=1e-13, dense_output=True)
    assert np.ptp(sol.y[2]) > 0.5 and np.min(np.abs(sol.y[3])) < 0.05  # q̇2 passes through the knee of s
    theta = arm.base_parameters()
    # Panels of 5 ms: s(q̇2) turns over within v_c / |q̈2| ≈ 10 ms where q̇2 changes sign.
    edges, nodes = np.linspace(0.0, 3.0, 601), np.linspace(0.2, 3.0, 15)
    rate = cumulative(lambda t: arm.momentum_rate_regressor(sol.sol(t)[:2], sol.sol(t)[2:]) @ theta, edges, nodes, 8)
    impulse = cumulative(tau, edges, nodes, 8)
    x0 = sol.sol(0.0)
    for t, r, p in zip(nodes, rate, impulse):
        x = sol.sol(t)
        lhs = (arm.momentum_regressor(x[:2], x[2:]) - arm.momentum_regressor(x0[:2], x0[2:])) @ theta - r
        np.testing.assert_allclose(lhs, p, atol=1e-8)


def test_armatures_that_only_appear_with_a_link_inertia_are_regrouped():
    arm = TwoLinkArm(armature=ARMATURE)
    assert arm.parameter_names[7:] == ("joint2_ia",)
    assert arm.describe_base()["a1"] == "a1 + joint1_ia"
    theta, plain = arm.base_parameters(), TwoLinkArm().base_parameters()
    assert theta[0] == pytest.approx(plain[0] + 0.05, abs=1e-15) and theta[7] == 0.02
    rng = np.random.default_rng(4)
    for q in rng.normal(0, 2, (20, 2)):
        np.testing.assert_allclose(arm.mass_matrix(q), TwoLinkArm().mass_matrix(q) + np.diag([0.05, 0.02]),
                                   rtol=1e-14, atol=1e-14)
    pend = Pendulum(armature={"joint1": 0.1}, friction={"joint1": {"coulomb": 0.3}})
    assert pend.parameter_names == ("J", "mgl", "joint1_fc") and pend.describe_base()["J"] == "J + joint1_ia"
    assert pend.parameter_units["joint1_fc"] == "N*m"


def test_parameters_and_columns_follow_the_documented_order():
    arm = TwoLinkArm(friction={"joint2": {"coulomb": 0.1}, "joint1": {"viscous": 0.2, "coulomb": 0.3}},
                     armature={"joint2": 0.01})
    assert arm.parameter_names[7:] == ("joint2_ia", "joint1_fv", "joint1_fc", "joint2_fc")
    q, qd = np.array([0.3, -0.2]), np.array([0.02, -0.7])
    W = arm._momentum_equation(q, qd, np.array([1.0, 2.0]))
    # Y_M gets q̇2 (row 2) for joint2_ia; −Y_CG gets +q̇1, +s(q̇1), +s(q̇2) for the friction terms.
    assert W[1, 7] == qd[1] and W[2, 8] == qd[0]
    assert W[2, 9] == pytest.approx(math.tanh(qd[0] / COULOMB_VELOCITY), abs=1e-15)
    assert W[3, 10] == pytest.approx(math.tanh(qd[1] / COULOMB_VELOCITY), abs=1e-15)
    assert W[0, 7:11].tolist() == [0.0] * 4 and W[:, 11].tolist() == [0.0, 0.0, 1.0, 2.0]


def test_a_model_without_friction_is_unchanged():
    arm = TwoLinkArm(friction={}, armature=None)
    assert arm.parameter_names == TwoLinkArm.parameter_names and arm.friction_layout is None
    assert arm.constants() == [-1.0]


@pytest.mark.parametrize("kwargs, message", [
    ({"friction": {"joint3": {"viscous": 1.0}}}, r"TwoLinkArm.friction: unknown joint 'joint3'; expected one of"),
    ({"friction": {"joint1": {"viscus": 1.0}}}, r"TwoLinkArm.friction.joint1: unknown key 'viscus'"),
    ({"friction": {"joint1": {"viscous": -1.0}}}, r"friction.joint1.viscous: expected a finite number >= 0, got -1.0"),
    ({"friction": {"joint1": {"coulomb": float("nan")}}}, r"friction.joint1.coulomb: expected a finite number >= 0"),
    ({"friction": {"joint1": {"coulomb": True}}}, r"friction.joint1.coulomb: expected a finite number >= 0"),
    ({"friction": {"joint1": 0.3}}, r"friction.joint1: expected a table with keys viscous, coulomb, got float"),
    ({"friction": [0.3]}, r"TwoLinkArm.friction: expected a mapping of joint names"),
    ({"armature": {"joint1": float("inf")}}, r"TwoLinkArm.armature.joint1: expected a finite number >= 0, got inf"),
    ({"armature": {"elbow": 0.1}}, r"TwoLinkArm.armature: unknown joint 'elbow'"),
    ({"coulomb_velocity": 0.0}, r"TwoLinkArm.coulomb_velocity: expected a finite number > 0, got 0.0"),
])
def test_bad_friction_settings_are_errors_naming_them(kwargs, message):
    with pytest.raises(InvalidArgumentError, match=message):
        TwoLinkArm(**kwargs)


def test_a_model_with_friction_pickles_hashes_and_copies():
    import copy
    import dataclasses
    import pickle

    arm = TwoLinkArm(friction=FRICTION, armature=ARMATURE)
    again = pickle.loads(pickle.dumps(arm))
    assert again == arm and hash(again) == hash(arm) and again.parameter_names == arm.parameter_names
    q, qd, tau = [0.1, 0.7], [0.3, -0.02], [1.0, -2.0]
    assert again.forward_dynamics(q, qd, tau).tolist() == arm.forward_dynamics(q, qd, tau).tolist()
    assert copy.deepcopy(arm).parameter_names == arm.parameter_names
    assert dataclasses.replace(arm, me=1.5).base_parameters()[7:].tolist() == arm.base_parameters()[7:].tolist()
    settings = {"joint1": {"viscous": 0.3}}
    held = TwoLinkArm(friction=settings)
    settings["joint1"]["viscous"] = 9.0  # the caller's later change does not reach the model
    assert held.base_parameters()[-1] == 0.3


def test_a_users_described_model_gets_friction_from_the_same_fields():
    from dataclasses import dataclass, field

    from balsi.models import DescribedModel

    @dataclass(frozen=True)
    class Wheel(DescribedModel):  # the pendulum's equations under another name and joint
        m: float = 1.0
        lc: float = 0.0
        I: float = 0.3  # noqa: E741
        g: float = 0.0
        friction: object = field(default=None, kw_only=True)
        coulomb_velocity: float = field(default=0.02, kw_only=True)
        n_dof, parameter_names, equations, joint_names = 1, ("J", "mgl"), "balsi.models.pendulum_equations", ("axle",)

    wheel = Wheel(friction={"axle": {"viscous": 0.5}})
    assert wheel.parameter_names == ("J", "mgl", "axle_fv")
    assert wheel.forward_dynamics([0.0], [2.0], [1.0]).tolist() == pytest.approx([(1.0 - 0.5 * 2.0) / 0.3])

    @dataclass(frozen=True)
    class Forgetful(Wheel):
        def __post_init__(self):  # does not call DescribedModel's
            pass

    with pytest.raises(InvalidArgumentError, match="must call super"):
        Forgetful(friction={"axle": {"viscous": 0.5}}).base_parameters()
