"""The URDF robot scenarios: built-in robots by name, a payload estimated apart, the consistent Θ."""

import math

import numpy as np
import pytest

pytest.importorskip("pinocchio")

import balsi
from balsi.cli.main import main
from balsi.core.errors import ScenarioError
from balsi.identify.consistent_set import PhysicallyConsistentSet
from balsi.models.friction import COULOMB_VELOCITY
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


def _known_loop(wrist_3_coulomb=0.0, horizon=4.5, noise=(0.0, 0.0)):
    """ur5-payload-friction without identification, the controller's θ̂ the truth but for the
    wrist 3 Coulomb coefficient, off by ``wrist_3_coulomb`` [N*m]."""
    guess = {"payload": {"mass": 2.0, "com": [0.01, 0.0, 0.05], "inertia": [4e-3, 5e-3, 2e-3]}, **_friction_truth()}
    guess["wrist_3_joint_fc"] += wrist_3_coulomb
    sc = load_scenario("ur5-payload-friction")
    for key, value in (("identifier.theta_hat0", guess), ("simulation.horizon", horizon), ("noise.angle", noise[0]),
                       ("noise.rate", noise[1])):
        sc = sc.replace(key, value)
    case = sc.build(identify=False)
    expected = np.array(case.theta_true)
    expected[case.theta_names.index("wrist_3_joint_fc")] += wrist_3_coulomb
    np.testing.assert_allclose(case.theta_hat0, expected, rtol=1e-12, atol=1e-12)  # the payload restated right
    return case, balsi.simulate(case)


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
def test_a_misestimated_wrist_coulomb_coefficient_holds_or_cycles_the_wrist_as_its_linearisation_says():
    """Why the noisy loop's wrist ends far from its set-point: the one-joint linearisation at rest.

    Near q̇ = 0 the Coulomb term fc·tanh(q̇/v_c) is a viscous one of fc/v_c (50 N*m*s/rad on wrist 3)
    and the law cancels f̂c/v_c of it, while its own stiffness and damping on that joint are
    k = M₆₆(1 + αβ) and d = M₆₆(α + β) with M₆₆ = 2.4e-3 kg m². An estimate Δ = f̂c − fc below
    the truth leaves the damping Δ/v_c + d: the wrist creeps at ė = −k e / (|Δ|/v_c + d) (a time
    constant of 420 s for 10 %); one above it by more than v_c·d (1e-4 N*m) makes the rest point
    unstable, and the wrist swings out to about Δ/k (4.2 rad for 10 %). The controller's θ̂ is the
    truth but for that coefficient, without noise or identification; the exact coefficient
    regulates the same joint within 4.5 s."""
    case, res = _known_loop(0.0)
    assert abs(res.output("e_q6")[-1]) < 1e-3
    m66 = case.model.mass_matrix(case.q_des, case.theta_true)[5, 5]
    alpha, beta = float(case.scenario.controller.alpha), float(case.scenario.controller.beta)
    k, d = m66 * (1.0 + alpha * beta), m66 * (alpha + beta)
    delta = 0.1 * UR5_FRICTION["wrist_3_joint"][1]
    case, res = _known_loop(-delta)
    t, e6 = res.time, res.output("e_q6")
    late = t >= 1.0
    slope = np.polyfit(t[late], e6[late], 1)[0]
    assert slope == pytest.approx(-k * e6[late].mean() / (delta / COULOMB_VELOCITY + d), rel=0.05)
    case, res = _known_loop(+delta)
    assert 0.8 * delta / k < np.abs(res.output("e_q6")).max() < 1.5 * delta / k


@pytest.mark.slow
def test_ur5_payload_friction_with_noise_and_the_relaxed_update_stays_bounded():
    """The documented noisy variant (0.1 mrad, 1 mrad/s RMS, relaxed update), 4.5 s.

    The estimate error falls from 3.4 to 0.99 inside the consistent set; the shoulder and elbow
    joints end within 0.1 rad of the set-point (measured 0.004, 0.010, 0.060 rad; below 0.03 on
    noise seeds 1 and 2). The wrists do not: wrist 3 ends 2.96 rad off (its largest error 3.0 rad;
    5.5 and 3.2 rad on seeds 1 and 2), wrist 1 0.33 rad. The cause is the loop, not the noise in
    the controller (with θ̂ = θ the same noise leaves every joint within 0.017 rad, checked here)
    nor the update rule (γ = 0.1, the exact law with its fallback, T = 0.5 s and 1 s all end
    with wrist 3 between 0.2 and 2.4 rad off; the relative-γ rule of before kept wrist 3 within
    0.76 rad by identifying less, 3.0 from the truth, with the elbow and wrist 1 held 0.41 and
    0.79 rad off by friction left near or below half the truth): wrist 3's inertia is 2.4e-3 kg m², so the law's
    own stiffness and damping there are 0.012 N*m/rad and 0.0095 N*m*s/rad, against friction of
    0.3 N*m*s/rad and 0.5 N*m. At the second trigger (0.35 s) f̂v exceeds fv by 0.14 (the
    consistent set's projection moves directions the batch does not resolve yet), the net
    damping is negative and the wrist spins up to 11.6 rad/s before the next trigger corrects it;
    f̂c then exceeds fc by 0.048 N*m until the 2.43 s period, which swings the wrist out, and
    below fc it creeps back at the rate of the linearisation (the test above). Regulating that
    joint needs its Coulomb coefficient to 1e-4 N*m, which noisy data do not give in seconds
    (docs/method.md, "Joint friction and rotor inertia")."""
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
    assert error < 0.35 * start
    final = np.abs([res.output(f"e_q{i}")[-1] for i in range(1, 7)])
    assert final[:3].max() < 0.1  # shoulder pan, shoulder lift, elbow
    # Bounded: no joint makes a full turn (wrist 3's swing is about f̂c's excess over the law's
    # stiffness there, 3.0 rad here and 5.5 rad on seed 1, not a runaway).
    assert max(np.abs(res.output(f"e_q{i}")).max() for i in range(1, 7)) < 2.0 * math.pi
    _, known = _known_loop(noise=(1e-4, 1e-3))
    assert max(abs(known.output(f"e_q{i}")[-1]) for i in range(1, 7)) < 0.03
