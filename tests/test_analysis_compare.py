"""BaLSI against Slotine–Li and fixed certainty equivalence on the paper scenario."""

import numpy as np
import pytest

from balsi.analysis import CONTROLLERS, SlotineLiGains, compare
from balsi.core import InvalidArgumentError


@pytest.fixture(scope="module")
def comparison():
    return compare(horizon=12.0)


def test_same_plant_reference_and_initial_guess(comparison):
    cases = comparison.cases
    x_arm = {k: c.x0[:4] for k, c in cases.items()}
    for k in CONTROLLERS:
        np.testing.assert_array_equal(x_arm[k], x_arm["BaLSI"])
        np.testing.assert_array_equal(cases[k].meta["theta_hat0"], cases["BaLSI"].meta["theta_hat0"])
        np.testing.assert_array_equal(cases[k].meta["q_des"], cases["BaLSI"].meta["q_des"])
        plant, ref = cases[k].blocks["plant"], cases["BaLSI"].blocks["plant"]
        x, u = np.array([0.3, -0.4, 0.2, 0.1]), np.array([1.5, -2.0])
        np.testing.assert_array_equal(plant.updfcn(0.0, x, u, {}), ref.updfcn(0.0, x, u, {}))
    perr0 = comparison.table["initial_param_error"].to_numpy()
    np.testing.assert_allclose(perr0, perr0[0])


def test_outcomes(comparison):
    t = comparison.table.set_index("controller")
    assert list(t.index) == list(CONTROLLERS)
    # BaLSI identifies θ exactly and regulates; Slotine–Li regulates without identifying
    # θ (a set-point is not persistently exciting); fixed CE does neither.
    assert t.loc["BaLSI", "final_param_error"] < 1e-8 and t.loc["BaLSI", "param_converged"]
    assert t.loc["BaLSI", "final_error"] < 1e-4
    assert t.loc["Slotine–Li", "final_error"] < 1e-3
    assert t.loc["Slotine–Li", "final_param_error"] > 0.05 and not t.loc["Slotine–Li", "param_converged"]
    assert t.loc["fixed CE", "final_error"] > 0.1 and np.isnan(t.loc["fixed CE", "settling_time"])
    assert t.loc["fixed CE", "final_param_error"] == pytest.approx(t.loc["fixed CE", "initial_param_error"])
    for label, tr in comparison.traces.items():
        assert tr["effort"][-1] == pytest.approx(comparison.metrics[label].effort)
        assert np.all(np.diff(tr["effort"]) >= 0)


def test_compare_errors():
    with pytest.raises(InvalidArgumentError, match="kd must be a positive"):
        SlotineLiGains(kd=0.0)
    with pytest.raises(TypeError, match="unexpected keyword argument.*speed"):
        compare(horizon=1.0, speed=2)
