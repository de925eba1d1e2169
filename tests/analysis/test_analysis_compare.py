"""BaLSI against Slotine–Li and fixed certainty equivalence, on the paper scenario and on any other."""

import numpy as np
import pytest

from balsi.analysis import CONTROLLERS, SlotineLiGains, compare
from balsi.core import InvalidArgumentError
from balsi.hybrid.routing import FlatDiagram
from balsi.scenario import load_scenario


@pytest.fixture(scope="module")
def comparison():
    return compare(load_scenario("paper").replace("simulation.horizon", 12.0))


def _plant_state(case):
    leaf = FlatDiagram(case.system).leaf(case.plant_block.name)
    return case.x0[leaf.x0 : leaf.x1]


def test_same_plant_reference_and_initial_guess(comparison):
    cases = comparison.cases
    for k in CONTROLLERS:
        np.testing.assert_array_equal(_plant_state(cases[k]), _plant_state(cases["BaLSI"]))
        np.testing.assert_array_equal(cases[k].theta_hat0, cases["BaLSI"].theta_hat0)
        np.testing.assert_array_equal(cases[k].q_des, cases["BaLSI"].q_des)
        plant, ref = cases[k].plant_block, cases["BaLSI"].plant_block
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


def test_table_and_figure_share_the_peak_torque(comparison):
    """The plotted torque trace is max_i |τ_i(t)|: its maximum is the table's peak torque,
    computed from the response."""
    for label in CONTROLLERS:
        case, res = comparison.cases[label], comparison.responses[label]
        tau = np.array([res.output(s) for s in case.signals["tau"]])
        peak = np.abs(tau).max()  # over time and joints, straight from the simulated outputs
        assert comparison.traces[label]["torque"].max() == peak
        assert comparison.table.set_index("controller").loc[label, "peak_torque"] == peak


def test_any_scenario_and_gain_forms():
    """A one-joint plant, and gains as a per-joint list: the baselines come from the case's parts."""
    sc = load_scenario("pendulum").replace({"simulation.horizon": 6.0, "controller.alpha": [1.5]})
    c = compare(sc, slotine=SlotineLiGains(lam=[2.0], kd=[[3.0]], gamma=2.0))
    t = c.table.set_index("controller")
    assert t.loc["BaLSI", "final_param_error"] < 1e-8
    assert c.cases["Slotine–Li"].controller_block.lam.tolist() == [[2.0]]
    assert c.settings["slotine_kd"] == [[3.0]] and c.settings["digest"] == sc.digest
    default = compare(sc.replace("simulation.horizon", 1.0))
    assert default.cases["Slotine–Li"].controller_block.lam.tolist() == [[1.5]]  # Λ = the CE controller's α


def test_compare_errors():
    with pytest.raises(InvalidArgumentError, match="kd must be a positive"):
        SlotineLiGains(kd=0.0)
    with pytest.raises(InvalidArgumentError, match="lam must be a scalar, a per-joint list or a matrix"):
        SlotineLiGains(lam="fast")
    with pytest.raises(TypeError, match="unexpected keyword argument.*speed"):
        compare(load_scenario("pendulum"), speed=2)
    with pytest.raises(InvalidArgumentError, match="slotine must be SlotineLiGains"):
        compare(load_scenario("pendulum"), slotine={"kd": 1.0})
