"""TwoLinkArm: energy balance along trajectories, the seed parametrisation, blocks, errors."""

import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp

import balsi
from balsi.models import EulerLagrangeModel, TwoLinkArm


def torque(t):
    return np.array([2.0 * math.sin(1.3 * t) + 0.5, -1.0 * math.cos(0.7 * t)])


@pytest.mark.parametrize("params", [{}, {"delta_e": 0.4, "gravity_sign": 1}])
def test_energy_balance_along_simulated_trajectory(params):
    """dE/dt = q̇ᵀτ: E(t) − E(0) equals the work of the torques, integrated independently."""
    arm = TwoLinkArm(**params)
    plant = arm.plant()
    x0 = [0.3, -0.8, 0.5, -0.2]
    res = balsi.simulate(plant, x0, 6.0, inputs=torque, t_eval=np.linspace(0, 6, 601), rtol=1e-11, atol=1e-12)
    q, qd = res.x[:2], res.x[2:]
    E = np.array([arm.energy(q[:, k], qd[:, k]) for k in range(res.t.size)])

    # Work integrated by a separate ODE (not the balsi simulator): dW/dt = q̇ᵀτ.
    def rhs(t, z):
        x, tau = z[:4], torque(t)
        return np.concatenate([x[2:], arm.forward_dynamics(x[:2], x[2:], tau), [x[2:] @ tau]])

    ref = solve_ivp(rhs, (0, 6), np.r_[x0, 0.0], method="DOP853", rtol=1e-11, atol=1e-12, t_eval=res.t)
    np.testing.assert_allclose(res.x, ref.y[:4], atol=1e-8)
    np.testing.assert_allclose(E - E[0], ref.y[4], atol=1e-7)


def test_seed_theta_round_trip_and_paper_guess():
    th = TwoLinkArm.from_seed_theta([2.338, 0.291, 0.72, 0.2])
    # The paper's guess as base parameters (docs/method.md).
    np.testing.assert_allclose(th[2:], [0.8785, 0.2277], atol=1e-4)
    np.testing.assert_allclose(TwoLinkArm.seed_theta(th), [2.338, 0.291, 0.72, 0.2], rtol=1e-14)
    rng = np.random.default_rng(0)
    for _ in range(200):
        a = np.r_[rng.uniform(0.1, 5, 2), rng.uniform(0.01, 3), rng.normal()]
        np.testing.assert_allclose(TwoLinkArm.from_seed_theta(TwoLinkArm.seed_theta(a)), a, rtol=1e-10, atol=1e-12)


def test_plant_block_signals():
    plant = TwoLinkArm().plant(name="robot")
    assert plant.name == "robot"
    assert plant.state_labels == ["q1", "q2", "qd1", "qd2"]
    assert plant.input_labels == ["tau1", "tau2"]
    assert plant.output_labels == ["q1", "q2", "qd1", "qd2"]
    assert TwoLinkArm().parameter_names == ("a1", "a2", "a3", "a4", "b1", "b2c", "b2s")


def test_plant_under_gravity_compensation_stays_put():
    arm = TwoLinkArm(delta_e=0.3)
    q = np.array([0.4, -1.0])
    G = arm.gravity(q)
    res = balsi.simulate(arm.plant(), np.r_[q, 0, 0], 3.0, inputs=G)
    np.testing.assert_allclose(res.x[:, -1], np.r_[q, 0, 0], atol=1e-9)


@pytest.mark.parametrize(
    "kwargs, match",
    [
        ({"m1": -1.0}, "m1 must be positive"),
        ({"lce": -0.1}, "lce must be >= 0"),
        ({"gravity_sign": 0}, "gravity_sign must be -1 or 1"),
        ({"delta_e": float("nan")}, "delta_e must be a finite number"),
        ({"g": "9.81"}, "g must be a finite number"),
    ],
)
def test_invalid_physical_parameters(kwargs, match):
    with pytest.raises(balsi.InvalidArgumentError, match=match):
        TwoLinkArm(**kwargs)


def test_invalid_arguments_name_the_argument():
    arm = TwoLinkArm()
    with pytest.raises(balsi.InvalidArgumentError, match="q must have length 2"):
        arm.mass_matrix([0.0, 0.0, 0.0])
    with pytest.raises(balsi.InvalidArgumentError, match="theta must have length 7"):
        arm.gravity([0.0, 0.0], theta=[1.0, 2.0])
    with pytest.raises(balsi.InvalidArgumentError, match="qd must be finite"):
        arm.momentum_regressor([0.0, 0.0], [np.nan, 0.0])
    with pytest.raises(balsi.InvalidArgumentError, match="seed must have length 4"):
        TwoLinkArm.from_seed_theta([1.0, 2.0])
    with pytest.raises(balsi.InvalidArgumentError, match="at least a1..a4"):
        TwoLinkArm.seed_theta([1.0])


def test_abstract_interface_requires_the_kernels():
    class Incomplete(EulerLagrangeModel):
        n_dof, parameter_names = 1, ("J",)

        def base_parameters(self):
            return np.array([1.0])

    with pytest.raises(TypeError, match="abstract"):
        Incomplete()


def test_inverse_and_forward_dynamics_are_inverse():
    arm = TwoLinkArm(delta_e=0.2)
    rng = np.random.default_rng(5)
    for _ in range(50):
        q, qd, qdd = rng.normal(size=(3, 2))
        tau = arm.inverse_dynamics(q, qd, qdd)
        np.testing.assert_allclose(arm.forward_dynamics(q, qd, tau), qdd, atol=1e-10)
