"""Joint friction and armature on a plain EulerLagrangeModel subclass (``with_friction``).

Independent references:
- the closed-form solution of one joint, (J + i_a) q̈ + f_v q̇ + f_c = τ at a rate that keeps
  s(q̇) = 1 exactly in double precision;
- the same models written as DescribedModels (Pendulum, TwoLinkArm), whose friction terms are
  a separate implementation (their equations module plus ``_FrictionForms``);
- the true friction coefficients, which the identifier must recover from a closed loop.
"""

import math
import pickle
from dataclasses import dataclass

import control as ct
import numpy as np
import pytest

import balsi
from balsi.control import CertaintyEquivalenceController, ConstantReference
from balsi.core import InvalidArgumentError
from balsi.identify import BaLSIIdentifier, MomentumRegression
from balsi.models import EulerLagrangeModel, Pendulum, TwoLinkArm

from support.model_cases import UserPendulum

FRICTION = {"joint1": {"viscous": 0.3, "coulomb": 0.2}, "joint2": {"viscous": 0.1, "coulomb": 0.15}}
ARMATURE = {"joint1": 0.05, "joint2": 0.02}
VC = 0.05


class PlainPendulum(EulerLagrangeModel):
    """A pendulum written by hand with its own constructor, θ = [J, m g l]."""

    n_dof, parameter_names = 1, ("J", "mgl")

    def __init__(self, J=0.5, mgl=4.905):
        self.J, self.mgl = J, mgl

    def base_parameters(self):
        return np.array([self.J, self.mgl])

    def _mass_matrix(self, q, th):
        return np.array([[th[0]]])

    def _coriolis_matrix(self, q, qd, th):
        return np.zeros((1, 1))

    def _gravity(self, q, th):
        return np.array([th[1] * math.sin(q[0])])

    def _potential_energy(self, q, th):
        return -th[1] * math.cos(q[0])

    def _momentum_regressor(self, q, qd):
        return np.array([[qd[0], 0.0]])

    def _momentum_rate_regressor(self, q, qd):
        return np.array([[0.0, -math.sin(q[0])]])


@dataclass(frozen=True)
class PlainArm(EulerLagrangeModel):
    """The paper's arm as a plain subclass: its five methods read a frictionless TwoLinkArm."""

    arm: TwoLinkArm = TwoLinkArm(delta_e=0.3)
    n_dof, parameter_names = 2, TwoLinkArm.parameter_names

    def base_parameters(self):
        return self.arm.base_parameters()

    def _mass_matrix(self, q, th):
        return self.arm.mass_matrix(q, th)

    def _coriolis_matrix(self, q, qd, th):
        return self.arm.coriolis_matrix(q, qd, th)

    def _gravity(self, q, th):
        return self.arm.gravity(q, th)

    def _momentum_regressor(self, q, qd):
        return self.arm.momentum_regressor(q, qd)

    def _momentum_rate_regressor(self, q, qd):
        return self.arm.momentum_rate_regressor(q, qd)


class KernelPendulum(PlainPendulum):
    """A plain subclass with compiled kernels (the described pendulum's, same dynamics)."""

    def model_kernel(self):
        return Pendulum().model_kernel()


def test_single_joint_with_friction_and_armature_is_the_closed_form():
    # No gravity, q̇ > 0 throughout: (J + ia) q̈ + d q̇ + fc = τ, so with r = (τ − fc)/d,
    # q̇ = r + (q̇0 − r) e^{−d t / Jt}. tanh(q̇ / v_c) is 1.0 in double precision for q̇ > 20 v_c.
    J, ia, d, fc, tau, qd0 = 0.5, 0.2, 0.8, 0.3, 1.9, 2.5
    model = PlainPendulum(J, 0.0).with_friction({"joint1": {"viscous": d, "coulomb": fc}}, {"joint1": ia})
    assert model.parameter_names == ("J", "mgl", "joint1_fv", "joint1_fc")  # the armature joined J
    t = np.linspace(0.0, 4.0, 81)
    res = balsi.simulate(model.plant(), [0.1, qd0], 4.0, inputs=lambda s: np.array([tau]), t_eval=t,
                         rtol=1e-12, atol=1e-13)
    Jt, r = J + ia, (tau - fc) / d
    rate = r + (qd0 - r) * np.exp(-d * t / Jt)
    angle = 0.1 + r * t + (qd0 - r) * Jt / d * (1.0 - np.exp(-d * t / Jt))
    assert rate.min() > 1.0
    np.testing.assert_allclose(res.x[1], rate, atol=1e-9)
    np.testing.assert_allclose(res.x[0], angle, atol=1e-9)


def _same_model(plain, described, n, rng, count=40):
    assert plain.parameter_names == described.parameter_names
    np.testing.assert_allclose(plain.base_parameters(), described.base_parameters(), rtol=1e-14, atol=1e-15)
    assert plain.describe_base() == described.describe_base()
    for _ in range(count):
        q, qd, v, a, tau = rng.normal(0, 2, n), rng.normal(0, 0.1, n), rng.normal(size=n), rng.normal(size=n), \
            rng.normal(0, 5, n)
        th = described.base_parameters() * rng.uniform(0.5, 1.5, described.n_params)
        pairs = [
            (plain.mass_matrix(q, th), described.mass_matrix(q, th)),
            (plain.gravity(q, th), described.gravity(q, th)),
            (plain.coriolis_matrix(q, qd, th), described.coriolis_matrix(q, qd, th)),
            (plain.momentum_regressor(q, qd), described.momentum_regressor(q, qd)),
            (plain.momentum_rate_regressor(q, qd), described.momentum_rate_regressor(q, qd)),
            (plain._momentum_equation(q, qd, tau), described._momentum_equation(q, qd, tau)),
            (plain.forward_dynamics(q, qd, tau, th), described.forward_dynamics(q, qd, tau, th)),
            (plain.inverse_dynamics(q, qd, a, th), described.inverse_dynamics(q, qd, a, th)),
            (plain._computed_torque(q.tolist(), qd.tolist(), a.tolist(), th.tolist()),
             described._computed_torque(q.tolist(), qd.tolist(), a.tolist(), th.tolist())),
            (plain.inverse_dynamics_regressor(q, qd, v, a), described.inverse_dynamics_regressor(q, qd, v, a)),
            (plain.plant(theta=th).updfcn(0.0, np.concatenate((q, qd)), tau, {}),
             described.plant(theta=th).updfcn(0.0, np.concatenate((q, qd)), tau, {})),
        ]
        for mine, theirs in pairs:
            np.testing.assert_allclose(np.asarray(mine, float), np.asarray(theirs, float), rtol=1e-12, atol=1e-12)


def test_a_plain_pendulum_with_friction_is_the_described_pendulum():
    fric, arm = {"joint1": {"viscous": 0.3, "coulomb": 0.2}}, {"joint1": 0.1}
    plain = PlainPendulum().with_friction(fric, arm, coulomb_velocity=VC)
    described = Pendulum(friction=fric, armature=arm, coulomb_velocity=VC)
    _same_model(plain, described, 1, np.random.default_rng(1))
    q, qd = [0.4], [0.7]
    assert plain.energy(q, qd) == pytest.approx(described.energy(q, qd), rel=1e-14)


def test_a_plain_two_joint_arm_with_friction_is_the_described_arm():
    plain = PlainArm().with_friction(FRICTION, ARMATURE, coulomb_velocity=VC)
    described = TwoLinkArm(delta_e=0.3, friction=FRICTION, armature=ARMATURE, coulomb_velocity=VC)
    assert plain.parameter_names[7:] == ("joint2_ia", "joint1_fv", "joint2_fv", "joint1_fc", "joint2_fc")
    _same_model(plain, described, 2, np.random.default_rng(2))


def test_the_armature_of_a_one_joint_model_joins_its_inertia():
    model = UserPendulum().with_friction(armature={"joint1": 0.1}, friction={"joint1": {"coulomb": 0.3}})
    assert model.parameter_names == ("J", "mgl", "joint1_fc")
    assert model.describe_base() == {"J": "J + joint1_ia", "mgl": "mgl", "joint1_fc": "joint1_fc"}
    np.testing.assert_allclose(model.base_parameters(), [0.6, 2.0, 0.3], rtol=0, atol=1e-15)
    np.testing.assert_allclose(model.mass_matrix([1.0]), [[0.6]], rtol=0, atol=1e-15)
    # Y_M has no column for the armature, Y_CG the Coulomb column −tanh(q̇ / v_c).
    np.testing.assert_allclose(model.momentum_regressor([0.2], [0.5]), [[0.5, 0.0, 0.0]], atol=1e-15)
    np.testing.assert_allclose(model.momentum_rate_regressor([0.2], [0.005]),
                               [[0.0, -math.sin(0.2), -math.tanh(0.5)]], atol=1e-15)


def test_the_identifier_finds_the_friction_of_a_plain_model_on_the_python_path():
    truth = {"joint1": {"viscous": 0.3, "coulomb": 0.2}}
    model = PlainPendulum().with_friction(truth, {"joint1": 0.1})
    theta = model.base_parameters()
    guess = theta * np.array([1.0, 1.0, 2.5, 0.4])
    blocks = [
        model.plant(name="arm"),
        ConstantReference([0.8]),
        CertaintyEquivalenceController(model, alpha=1.0, beta=1.0),
        BaLSIIdentifier(MomentumRegression(model), guess, unknown=["joint1_fv", "joint1_fc"], period=1.0),
    ]
    assert blocks[0].compiled_kernel({}) is None  # the Python path
    loop = ct.interconnect(blocks, inputs=[], outputs=["q1", "joint1_fv_hat", "joint1_fc_hat"])
    res = balsi.simulate(loop, {"arm": [-0.5, 1.5]}, 3.0, rtol=1e-10, atol=1e-12)
    assert len(res.events) >= 1
    np.testing.assert_allclose(res.outputs[1:, -1], [0.3, 0.2], rtol=1e-6)


def test_a_plain_model_whose_kernel_lacks_the_terms_runs_in_python():
    plain = KernelPendulum()
    assert plain.active_model_kernel() is not None
    model = plain.with_friction({"joint1": {"viscous": 0.3}})
    assert model.active_model_kernel() is None
    assert model.plant().compiled_kernel({}) is None
    with pytest.raises(InvalidArgumentError, match=r"KernelPendulum.model_kernel: the model's compiled kernels do "
                                                   r"not have the friction and armature terms \['joint1_fv'\]"):
        model.model_kernel()
    assert UserPendulum().with_friction({"joint1": {"viscous": 0.3}}).model_kernel() is None


def test_settings_are_checked_and_copies_are_faithful():
    with pytest.raises(InvalidArgumentError, match=r"UserPendulum.friction: unknown joint 'joint2'"):
        UserPendulum().with_friction({"joint2": {"viscous": 1.0}})
    with pytest.raises(InvalidArgumentError, match=r"UserPendulum.armature.joint1: expected a finite number >= 0"):
        UserPendulum().with_friction(armature={"joint1": -1.0})
    plain = UserPendulum()
    assert plain.with_friction() is plain and plain.with_friction({}, {}) is plain
    once = PlainArm().with_friction(FRICTION)
    again = once.with_friction(armature={"joint2": 0.02})  # replaces the settings, never stacks them
    assert again.parameter_names == TwoLinkArm.parameter_names + ("joint2_ia",)
    assert pickle.loads(pickle.dumps(once)) == once and hash(pickle.loads(pickle.dumps(once))) == hash(once)
    assert once != PlainArm().with_friction(FRICTION, coulomb_velocity=0.02) and once != PlainArm()
    assert isinstance(once, PlainArm) and type(once).__name__ == "PlainArm"
    # A model with friction settings of its own keeps them in its fields.
    arm = TwoLinkArm().with_friction(FRICTION)
    assert type(arm) is TwoLinkArm and arm == TwoLinkArm(friction=FRICTION)


def test_a_rigid_body_model_is_told_to_use_its_own_keywords():
    from balsi.models import robots

    robot = robots.load_robot("two_link_planar")
    with pytest.raises(InvalidArgumentError, match=r"with_friction: expected a model without friction settings"):
        robot.with_friction({"joint1": {"viscous": 0.1}})


def test_slotine_li_uses_the_regressor_with_the_terms():
    from balsi.control import SlotineLiController, inverse_dynamics_regressor

    plain = PlainArm().with_friction(FRICTION, ARMATURE, coulomb_velocity=VC)
    described = TwoLinkArm(delta_e=0.3, friction=FRICTION, armature=ARMATURE, coulomb_velocity=VC)
    Y = inverse_dynamics_regressor(plain)
    rng = np.random.default_rng(6)
    for _ in range(20):
        q, qd, v, a = (rng.normal(size=2) for _ in range(4))
        np.testing.assert_allclose(Y(q, qd, v, a), described.inverse_dynamics_regressor(q, qd, v, a),
                                   rtol=1e-12, atol=1e-12)
    SlotineLiController(plain, plain.base_parameters())  # its linearity check passes with the friction
