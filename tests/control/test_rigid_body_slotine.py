"""RigidBodyModel's direct Slotine–Li regressor against pinocchio's RNEA on the physical robot."""

from __future__ import annotations

import numpy as np
import pytest

pytest.importorskip("pinocchio")

import pinocchio as pin  # noqa: E402

from balsi.control.slotine_li import inverse_dynamics_regressor  # noqa: E402
from balsi.models import robots  # noqa: E402
from balsi.scenario import load_scenario  # noqa: E402


@pytest.mark.parametrize("name", ["three_link_spatial", "ur5_like"])
def test_regressor_times_true_theta_is_pinocchio_rnea(name):
    model = robots.load_robot(name)
    if name == "ur5_like":
        model = model.with_payload("tool0", 1.5, (0.01, -0.02, 0.05), np.diag([2e-3, 3e-3, 1e-3]))
    pm = model.physical_model()
    pd = pm.createData()
    rng = np.random.default_rng(4)
    theta = model.base_parameters()
    for _ in range(50):
        q, qd, a = (rng.uniform(-2, 2, model.n_dof) for _ in range(3))
        qp = model.pinocchio_configuration(q)
        expected = pin.rnea(pm, pd, qp, qd, a)  # M a + C q̇ + G on the physical inertias
        np.testing.assert_allclose(model.inverse_dynamics_regressor(q, qd, qd, a) @ theta, expected,
                                   rtol=1e-10, atol=1e-10)


def test_the_reference_rate_enters_through_the_christoffel_form():
    # v ≠ q̇: Y θ = M a + C(q, q̇) v + G, with C from the model's own Christoffel matrix.
    model = robots.load_robot("three_link_spatial")
    rng = np.random.default_rng(5)
    theta = model.base_parameters()
    for _ in range(20):
        q, qd, v, a = (rng.uniform(-2, 2, model.n_dof) for _ in range(4))
        expected = model.mass_matrix(q, theta) @ a + model.coriolis_matrix(q, qd, theta) @ v + model.gravity(q, theta)
        np.testing.assert_allclose(model.inverse_dynamics_regressor(q, qd, v, a) @ theta, expected,
                                   rtol=1e-10, atol=1e-10)


def test_slotine_li_uses_it_at_five_pinocchio_calls_per_evaluation(monkeypatch):
    from balsi.analysis.baselines import SlotineLiGains, slotine_li_case
    from balsi.hybrid.simulator import simulate

    model = robots.load_robot("ur5_like")
    Y = inverse_dynamics_regressor(model)
    assert Y == model.inverse_dynamics_regressor
    calls = []
    original = model._std_torque
    monkeypatch.setattr(model, "_std_torque", lambda *a: calls.append(1) or original(*a))
    Y(np.zeros(6), np.ones(6), np.ones(6), np.ones(6))
    assert len(calls) == 5  # column by column (M, C, G per parameter): several hundred on this arm
    case = slotine_li_case(load_scenario("ur5-payload").replace("simulation.horizon", 0.05).build(identify=False),
                           SlotineLiGains())
    assert simulate(case).status == "complete"  # the six-joint comparison loop runs (it used to crawl)
