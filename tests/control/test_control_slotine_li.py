"""The Slotine–Li adaptive controller block."""

import math

import numpy as np
import pytest

import balsi
from balsi.analysis import SlotineLiGains, slotine_li_case
from balsi.control import SlotineLiController, inverse_dynamics_regressor
from balsi.core import InvalidArgumentError
from balsi.models import EulerLagrangeModel, Pendulum, TwoLinkArm
from balsi.scenario import load_scenario


@pytest.mark.parametrize("arm", [TwoLinkArm(), TwoLinkArm(delta_e=0.4, gravity_sign=1, me=1.3), Pendulum()])
def test_regressor_reproduces_inverse_dynamics(arm):
    """Y(q, q̇, v, a) θ = M a + C v + G for v ≠ q̇ (checked against the model's M, C, G)."""
    Y = inverse_dynamics_regressor(arm)
    rng = np.random.default_rng(3)
    theta = arm.base_parameters()
    for _ in range(20):
        q, qd, v, a = (rng.uniform(-2, 2, arm.n_dof) for _ in range(4))
        direct = arm.mass_matrix(q) @ a + arm.coriolis_matrix(q, qd) @ v + arm.gravity(q)
        np.testing.assert_allclose(Y(q, qd, v, a) @ theta, direct, rtol=1e-12, atol=1e-12)
        np.testing.assert_allclose(Y(q, qd, qd, a) @ theta, arm.inverse_dynamics(q, qd, a), rtol=1e-12, atol=1e-12)


@pytest.mark.parametrize("name", ["paper", "pendulum"])
def test_lyapunov_function_decreases_as_designed(name):
    """V = ½ sᵀMs + ½ θ̃ᵀΓ⁻¹θ̃ satisfies V(0) − V(t) = ∫ sᵀ K_D s along the closed loop (any model)."""
    kd, gamma, lam = 6.0, 3.0, 1.2
    sc = load_scenario(name).replace({"simulation.horizon": 3.0, "simulation.output_step": 0.002})
    case = slotine_li_case(sc.build(identify=False), SlotineLiGains(lam=lam, kd=kd, gamma=gamma))
    res = balsi.simulate(case)
    arm, ctrl = case.model, case.controller_block
    theta = arm.base_parameters()
    unk = [list(arm.parameter_names).index(p) for p in ctrl.unknown]
    plant = case.plant_block.name
    q = np.array([res.state(f"{plant}_{s}") for s in arm.signals["q"]])
    qd = np.array([res.state(f"{plant}_{s}") for s in arm.signals["qd"]])
    e = q - np.array(case.q_des)[:, None]
    s = qd + lam * e
    th = np.array([res.state(f"controller_theta[{p}]") for p in ctrl.unknown])
    V = np.array([0.5 * s[:, k] @ arm.mass_matrix(q[:, k]) @ s[:, k] for k in range(res.t.size)])
    V += 0.5 * np.sum((th - theta[unk][:, None]) ** 2, axis=0) / gamma
    power = kd * np.sum(s * s, axis=0)
    dissipated = np.concatenate([[0.0], np.cumsum(0.5 * np.diff(res.t) * (power[1:] + power[:-1]))])
    np.testing.assert_allclose(V[0] - V, dissipated, rtol=2e-4, atol=2e-5 * V[0])
    assert np.all(np.diff(V) <= 1e-9 * V[0])


def test_known_parameters_stay_and_outputs_match_ce_interface():
    arm = TwoLinkArm()
    theta0 = arm.base_parameters() * 0.5
    ctrl = SlotineLiController(arm, theta0, unknown=["a2", "a4"])
    assert ctrl.state_labels == ["theta[a2]", "theta[a4]"]
    assert ctrl.output_labels == ["tau1", "tau2", "e_q1", "e_q2", "e_qd1", "e_qd2"] + [
        f"{p}_hat" for p in arm.parameter_names]
    u = np.concatenate([[0.1, 0.2], [0.3, -0.1], [0.0, 0.0], [0.0, 0.0], [0.0, 0.0]])
    out = ctrl.outfcn(0.0, np.array([7.0, 8.0]), u, {})
    np.testing.assert_allclose(out[6:], [theta0[0], 7.0, theta0[2], 8.0, *theta0[4:]])


class _NotLinear(TwoLinkArm):
    def _gravity(self, q, theta):  # an offset: not linear in θ
        return super()._gravity(q, theta) + 1.0


def test_errors():
    arm = TwoLinkArm()
    with pytest.raises(InvalidArgumentError, match="not linear in its parameters"):
        SlotineLiController(_NotLinear(), arm.base_parameters())
    with pytest.raises(InvalidArgumentError, match="regressor must return shape"):
        SlotineLiController(arm, arm.base_parameters(), regressor=lambda q, qd, v, a: np.zeros((2, 3)))
    with pytest.raises(InvalidArgumentError, match="kd must be positive definite"):
        SlotineLiController(arm, arm.base_parameters(), kd=-1.0)
    with pytest.raises(InvalidArgumentError, match="theta0 must have length 7"):
        SlotineLiController(arm, [1.0])
    with pytest.raises(InvalidArgumentError, match="unknown: unknown name 'zz'"):
        SlotineLiController(arm, arm.base_parameters(), unknown=["zz"])
    with pytest.raises(TypeError, match="model must be an EulerLagrangeModel"):
        SlotineLiController(object(), [1.0])
    with pytest.raises(TypeError, match="unexpected keyword argument.*Kd"):
        SlotineLiController(arm, arm.base_parameters(), Kd=1.0)
    assert isinstance(arm, EulerLagrangeModel) and math.isfinite(arm.g)
