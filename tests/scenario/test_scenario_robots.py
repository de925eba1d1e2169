"""The URDF robot scenarios: built-in robots by name, a payload estimated apart, the consistent Θ."""

import numpy as np
import pytest

pytest.importorskip("pinocchio")

import balsi
from balsi.cli.main import main
from balsi.core.errors import ScenarioError
from balsi.identify.consistent_set import PhysicallyConsistentSet
from balsi.scenario import load_scenario


def _estimates(res, case):
    return np.asarray(res.events[-1].info["theta_after"])[[case.theta_names.index(n) for n in case.unknown]]


def test_ur5_payload_identifies_the_payload_at_the_first_trigger():
    case = load_scenario("ur5-payload").replace("simulation.horizon", 0.5).build()
    names = ("m", "mx", "my", "mz", "Ixx", "Ixy", "Iyy", "Ixz", "Iyz", "Izz")
    assert case.unknown == tuple(f"payload_{s}" for s in names)
    assert isinstance(case.estimator_block.parameter_set, PhysicallyConsistentSet)
    res = balsi.simulate(case)
    assert [ev.kind for ev in res.events] == ["trigger"]
    truth = np.array([case.theta_true[case.theta_names.index(n)] for n in case.unknown])
    # The truth is the URDF's links plus the payload the scenario declares (2 kg at (0.01, 0, 0.05)).
    assert truth[:4] == pytest.approx([2.0, 0.02, 0.0, 0.1])
    # 18 ms of noise-free data resolve nine of the ten directions: the identifier fits those, defers
    # the weakest (an inertia combination) to later data, and says so; the mass and its first
    # moments are then right to the solver's accuracy, and the whole estimate within the bound
    # the event reports.
    info = res.events[-1].info
    assert (info["rank"], info["deferred"]) == (9, 1)
    error = _estimates(res, case) - truth
    assert np.abs(error[:4]).max() < 1e-5 * np.linalg.norm(truth)
    assert np.linalg.norm(error) <= info["sensitivity"]
    assert case.estimator_block.parameter_set.contains(res.events[-1].info["theta_after"])


def test_three_link_locks_in_after_the_first_period_and_reports_prismatic_units(tmp_path):
    out = tmp_path / "three"
    assert main(["run", "three-link", "--out", str(out), "--no-figures", "--quiet",
                 "--set", "simulation.horizon=6"]) == 0
    header = (out / "trajectory.csv").read_text().splitlines()[0].split(",")
    assert {"q1 [rad]", "q3 [m]", "qd3 [m/s]", "tau3 [N]", "tau2 [N*m]"} <= set(header)
    case = load_scenario("three-link").replace("simulation.horizon", 6.0).build()
    res = balsi.simulate(case)
    assert [ev.kind for ev in res.events] == ["trigger", "period"]
    assert res.events[-1].info["rank"] == len(case.unknown) == 12
    truth = case.theta_true
    assert np.linalg.norm(res.events[-1].info["theta_after"] - truth) < 1e-6 * np.linalg.norm(truth)


def test_robot_scenario_errors_name_the_key():
    sc = load_scenario("ur5-payload")
    with pytest.raises(ScenarioError, match=r"^plant\.urdf: .*no_such_robot"):
        sc.replace("plant.urdf", "builtin:no_such_robot").build()
    with pytest.raises(ScenarioError, match=r"^plant\.estimate: "):
        sc.replace("plant.estimate", ["no_such_body"]).build()
    with pytest.raises(ScenarioError, match=r'^identifier\.parameter_set: "consistent" needs a rigid-body model'):
        load_scenario("pendulum").replace("identifier.parameter_set", "consistent").build()
    with pytest.raises(ScenarioError, match=r"^identifier\.set_margin: applies to"):
        load_scenario("pendulum").replace("identifier.set_margin", 0.1)
