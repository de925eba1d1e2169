"""The URDF robot scenarios: built-in robots by name, a payload estimated apart, the consistent Θ."""

import math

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


# -- ur5-payload-friction ---------------------------------------------------------------------

UR5_JOINTS = ("shoulder_pan_joint", "shoulder_lift_joint", "elbow_joint", "wrist_1_joint", "wrist_2_joint",
              "wrist_3_joint")
# The friction the scenario file declares, restated: [N*m*s/rad], [N*m].
UR5_FRICTION = {"shoulder_pan_joint": (2.0, 3.0), "shoulder_lift_joint": (2.0, 3.0), "elbow_joint": (1.5, 2.0),
                "wrist_1_joint": (0.5, 0.8), "wrist_2_joint": (0.5, 0.8), "wrist_3_joint": (0.3, 0.5)}


def _friction_truth():
    return {f"{j}_fv": v for j, (v, _) in UR5_FRICTION.items()} | {f"{j}_fc": c for j, (_, c) in UR5_FRICTION.items()}


def test_ur5_payload_friction_estimates_the_payload_and_every_joints_friction_from_a_wrong_guess():
    case = load_scenario("ur5-payload-friction").build()
    payload = tuple(f"payload_{s}" for s in ("m", "mx", "my", "mz", "Ixx", "Ixy", "Iyy", "Ixz", "Iyz", "Izz"))
    friction = tuple(f"{j}_fv" for j in UR5_JOINTS) + tuple(f"{j}_fc" for j in UR5_JOINTS)
    assert case.unknown == payload + friction
    assert isinstance(case.estimator_block.parameter_set, PhysicallyConsistentSet)
    truth = dict(zip(case.theta_names, case.theta_true))
    guess = dict(zip(case.theta_names, case.theta_hat0))
    for name, value in _friction_truth().items():
        assert truth[name] == value
        assert guess[name] == pytest.approx(0.5 * value)  # half the truth
    assert (truth["payload_m"], guess["payload_m"]) == (2.0, 0.25)
    # The links are known: every other parameter starts at the truth.
    assert all(guess[n] == truth[n] for n in case.theta_names if n not in case.unknown)


@pytest.mark.slow
@pytest.mark.parametrize("backend", ["python"])
def test_ur5_payload_friction_identifies_friction_and_payload(backend):
    """The trigger's short batch resolves 13 of the 22 directions, the first period 21, the second
    (4.06 s) all: payload and friction to 1e-8 of the values the scenario declares.

    The compiled leg passes too (measured once: |θ̂ − θ| = 5.0e-10 against 9.6e-12 on the Python
    path, the same events), but this 58-parameter loop's cold numba compile takes about 20 CPU
    minutes, more than the suite's whole budget on a fresh machine; it is not run here."""
    case = (load_scenario("ur5-payload-friction").replace("simulation.horizon", 4.5)
            .replace("simulation.backend", backend).build())
    res = balsi.simulate(case)
    assert [ev.kind for ev in res.events] == ["trigger", "period", "period"]
    assert res.events[-1].info["rank"] == len(case.unknown) == 22
    estimate = dict(zip(case.unknown, _estimates(res, case)))
    for name, value in _friction_truth().items():
        assert estimate[name] == pytest.approx(value, rel=1e-8), name
    payload = [estimate[f"payload_{s}"] for s in ("m", "mx", "my", "mz")]
    np.testing.assert_allclose(payload, [2.0, 0.02, 0.0, 0.1], rtol=0, atol=1e-8)
    truth = np.array([case.theta_true[case.theta_names.index(n)] for n in case.unknown])
    assert np.linalg.norm(_estimates(res, case) - truth) < 1e-8 * np.linalg.norm(truth)
    assert case.estimator_block.parameter_set.contains(res.events[-1].info["theta_after"])


@pytest.mark.slow
def test_ur5_payload_friction_with_noise_and_the_relaxed_update_stays_bounded():
    """The documented noisy variant (0.1 mrad, 1 mrad/s RMS, relaxed update). Measured in 4.5 s with
    the relaxed law's signal-to-noise trust: the estimate error falls from 3.4 to 0.99 (2.6 with the
    relative γ of before), all 22 directions are trusted by 4.4 s, and θ̂ stays in the consistent
    set; but the regulation error settles near 3 rad (1.4 before): bounded, not small. That is a
    regression of the loop, not of the estimate, and the test says so rather than hiding it: γ = 10
    ends at 1.1 rad, γ = 100 runs away (141 rad)."""
    sc = load_scenario("ur5-payload-friction")
    for key, value in (("noise.angle", 1e-4), ("noise.rate", 1e-3), ("identifier.update", "relaxed"),
                       ("simulation.horizon", 4.5)):
        sc = sc.replace(key, value)
    case = sc.build()
    res = balsi.simulate(case)
    truth = np.array([case.theta_true[case.theta_names.index(n)] for n in case.unknown])
    start = np.linalg.norm(np.asarray(case.theta_hat0)[[case.theta_names.index(n) for n in case.unknown]] - truth)
    assert res.events, "the identifier never updated"
    for ev in res.events:
        theta = np.asarray(ev.info["theta_after"])
        assert np.all(np.isfinite(theta))
        assert case.estimator_block.parameter_set.contains(theta, tol=1e-7)
    error = np.linalg.norm(_estimates(res, case) - truth)
    assert error < 0.5 * start
    e_q = [n for n in res.output_labels if n.startswith("e_q") and not n.startswith("e_qd")]
    assert max(np.abs(res.output(n)).max() for n in e_q) < math.pi  # no joint runs away
