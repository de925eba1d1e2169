"""The BaLSI identifier block: generic models, unknown subsets, Θ, and its error paths."""

import math

import control as ct
import numpy as np
import pytest

import balsi
from balsi.control import CertaintyEquivalenceController, ConstantReference, SinusoidalReference
from balsi.identify import (
    BaLSIIdentifier,
    MomentumRegression,
    RelaxedUpdate,
    StateSpaceRegression,
    TwoLinkConsistentSet,
    WholeSpace,
)
from balsi.models import EulerLagrangeModel, TwoLinkArm


class Pendulum(EulerLagrangeModel):
    """A pendulum, angle from the downward vertical: θ = [J, m g l]."""

    n_dof, parameter_names = 1, ("J", "mgl")

    def base_parameters(self):
        return np.array([0.5, 2.0])

    def _mass_matrix(self, q, th):
        return np.array([[th[0]]])

    def _coriolis_matrix(self, q, qd, th):
        return np.zeros((1, 1))

    def _gravity(self, q, th):
        return np.array([th[1] * math.sin(q[0])])

    def _momentum_regressor(self, q, qd):
        return np.array([[qd[0], 0.0]])

    def _momentum_rate_regressor(self, q, qd):
        return np.array([[0.0, -math.sin(q[0])]])

    def _potential_energy(self, q, th):
        return -th[1] * math.cos(q[0])


def adaptive_loop(model, reference, theta0, **ident_kwargs):
    ident = BaLSIIdentifier(MomentumRegression(model), theta0, **ident_kwargs)
    blocks = [model.plant(name="plant"), reference, CertaintyEquivalenceController(model), ident]
    sig = model.signals
    outputs = sig["q"] + sig["e_q"] + sig["e_qd"] + [f"{p}_hat" for p in model.parameter_names]
    return ct.interconnect(blocks, inputs=[], outputs=outputs, check_unused=False), ident


def test_one_link_pendulum_is_identified_exactly_in_closed_loop():
    model = Pendulum()
    loop, ident = adaptive_loop(model, ConstantReference([math.pi / 2]), [0.3, 1.0], period=2.0)
    res = balsi.simulate(loop, {"plant": [0.2, 0.0]}, 15.0)
    updates = res.events.filter(block="identifier")
    assert updates[0].info["rank"] == 2
    np.testing.assert_allclose(updates[0].info["theta_after"], model.base_parameters(), rtol=1e-6)
    np.testing.assert_allclose(res.output("J_hat")[-1], 0.5, rtol=1e-6)
    assert abs(res.output("e_q1")[-1]) < 1e-5


def test_pendulum_energy_balance_through_the_public_interface():
    model = Pendulum()
    tau = lambda t: np.array([0.3 * math.sin(2 * t)])  # noqa: E731
    res = balsi.simulate(
        model.plant(), [1.0, 0.0], 4.0, inputs=tau, t_eval=np.linspace(0, 4, 401), rtol=1e-11, atol=1e-12
    )
    E = np.array([model.energy(res.x[:1, k], res.x[1:, k]) for k in range(res.t.size)])
    power = res.x[1] * np.array([tau(t)[0] for t in res.t])
    work = np.concatenate([[0.0], np.cumsum(0.5 * (power[1:] + power[:-1]) * np.diff(res.t))])
    np.testing.assert_allclose(E - E[0], work, atol=1e-4)  # trapezoid on 0.01 s


def test_unknown_subset_moves_the_known_part_to_the_right_hand_side():
    arm = TwoLinkArm(delta_e=0.3)
    true = arm.base_parameters()
    theta0 = true.copy()
    theta0[[1, 3, 4]] *= [0.5, 0.0, 1.3]  # a2, a4, b1 wrong; the rest known and exact
    theta0[3] = 0.1
    ref = SinusoidalReference([0.3, 0.4], [1.0, 1.5], offset=[-1.0, 0.5])
    loop, _ = adaptive_loop(arm, ref, theta0, unknown=["a2", "a4", "b1"], period=3.0)
    res = balsi.simulate(loop, {"plant": [0.0, 0.5, 0.0, 0.0]}, 8.0)
    updates = res.events.filter(block="identifier")
    assert [ev.info["rank"] for ev in updates] == [3] * len(updates)
    # The first update (a trigger at t ≈ 0.07 s, a short data window) is already within
    # 1e-5; the next one, with more data, settles at the solver's accuracy.
    np.testing.assert_allclose(updates[0].info["theta_after"], true, rtol=1e-5)
    np.testing.assert_allclose(updates[-1].info["theta_after"], true, rtol=1e-8)
    # known entries never move
    for p in ("a1", "a3", "b2c", "b2s"):
        assert np.all(res.output(f"{p}_hat") == true[arm.parameter_names.index(p)])


def test_estimates_stay_in_the_physically_consistent_set():
    arm = TwoLinkArm()
    theta0 = arm.base_parameters() * np.r_[0.7, 0.7, 0.6, 1, 1, 1, 1]
    theta0[3] = 0.05
    assert TwoLinkConsistentSet(margin=1e-3).contains(theta0)
    loop, _ = adaptive_loop(arm, ConstantReference([-math.pi / 2, 0.0]), theta0, unknown=["a1", "a2", "a3", "a4"],
                            parameter_set=TwoLinkConsistentSet(margin=1e-3), update=RelaxedUpdate())
    res = balsi.simulate(loop, {"plant": [0.0, math.pi / 6, -0.4, -0.1]}, 10.0)
    events = res.events.filter(block="identifier")
    assert len(events) >= 2
    for ev in events:
        assert TwoLinkConsistentSet(margin=1e-3).contains(ev.info["theta_after"], tol=1e-6)
    np.testing.assert_allclose(events[-1].info["theta_after"][:4], arm.base_parameters()[:4], rtol=1e-3, atol=1e-3)


def test_state_space_regression_closed_loop():
    """ẋ = a x + b u under u = −(â + 2) x / b̂ + r: the identifier finds a and b."""
    a_true, b_true = 1.5, 0.8
    reg = StateSpaceRegression(lambda t, x, u: np.zeros(1), lambda t, x, u: np.array([[x[0], u[0]]]),
                               ["x"], ["u"], ["a", "b"], trigger_signals=["x"])
    plant = ct.nlsys(lambda t, x, u, p: [a_true * x[0] + b_true * u[0]], None,
                     inputs=["u"], states=["x"], outputs=["x"], name="plant")
    ctrl = ct.nlsys(None, lambda t, x, u, p: [-(u[1] + 2.0) * u[0] / u[2] + 0.5 * math.sin(t)],
                    inputs=["x", "a_hat", "b_hat"], outputs=["u"], name="ctrl")
    ident = BaLSIIdentifier(reg, [0.5, 1.5], period=1.0,
                            lyapunov=lambda th, e: 0.5 * e @ e, margin=lambda e: 0.5 * e @ e)
    loop = ct.interconnect([plant, ctrl, ident], inputs=[], outputs=["x", "a_hat", "b_hat"])
    res = balsi.simulate(loop, {"plant": [1.0]}, 6.0)
    np.testing.assert_allclose([res.output("a_hat")[-1], res.output("b_hat")[-1]], [a_true, b_true], rtol=1e-6)


def test_identifier_error_paths():
    arm = TwoLinkArm()
    reg = MomentumRegression(arm)
    th = arm.base_parameters()
    with pytest.raises(balsi.ParameterSetError, match="theta0 .* lies outside the parameter set TwoLinkConsistentSet"):
        BaLSIIdentifier(reg, balsi.cases.paper_theta_hat0(), parameter_set=TwoLinkConsistentSet())
    with pytest.raises(balsi.InvalidArgumentError, match="theta0 must have length 7"):
        BaLSIIdentifier(reg, th[:4])
    with pytest.raises(balsi.InvalidArgumentError, match="unknown: unknown name 'a9'"):
        BaLSIIdentifier(reg, th, unknown=["a1", "a9"])
    with pytest.raises(balsi.InvalidArgumentError, match="unknown must name at least one"):
        BaLSIIdentifier(reg, th, unknown=[])
    with pytest.raises(balsi.InvalidArgumentError, match="period must be positive"):
        BaLSIIdentifier(reg, th, period=-1.0)
    with pytest.raises(balsi.InvalidArgumentError, match="lyapunov and margin must be callables"):
        BaLSIIdentifier(reg, th, lyapunov=3.0)
    with pytest.raises(balsi.InvalidArgumentError, match="needs trigger_signals"):
        BaLSIIdentifier(reg, th, trigger_signals=[])
    with pytest.raises(balsi.ParameterSetError, match="R\\^3, but theta has length 7"):
        BaLSIIdentifier(reg, th, parameter_set=balsi.identify.Box([0] * 3, [1] * 3))
    with pytest.raises(TypeError, match="unexpected keyword argument.*gain"):
        BaLSIIdentifier(reg, th, gain=2.0)
    with pytest.raises(TypeError, match="RegressionModel"):
        BaLSIIdentifier(arm, th)


def test_initial_estimate_outside_the_set_is_rejected_at_simulation_start():
    arm = TwoLinkArm()
    loop, ident = adaptive_loop(
        arm, ConstantReference([0.0, 0.0]), arm.base_parameters(), parameter_set=TwoLinkConsistentSet()
    )
    x_ident = ident.default_state.copy()
    x_ident[ident._theta_slice] = balsi.cases.paper_theta_hat0()
    with pytest.raises(balsi.ParameterSetError, match="initial estimate .* lies outside the parameter set"):
        balsi.simulate(loop, {"plant": [0, 0, 0, 0], "identifier": x_ident}, 1.0)


def test_the_initial_estimate_is_checked_at_construction_and_again_only_when_the_run_starts_elsewhere(monkeypatch):
    arm = TwoLinkArm()
    theta_set = TwoLinkConsistentSet()
    asked = []
    monkeypatch.setattr(theta_set, "contains", lambda theta, tol=1e-9: asked.append(np.array(theta)) or True)
    loop, ident = adaptive_loop(arm, ConstantReference([0.0, 0.0]), arm.base_parameters(), parameter_set=theta_set)
    assert len(asked) == 1 and np.array_equal(asked[0], arm.base_parameters())  # the constructor's check
    balsi.simulate(loop, {"plant": [0, 0, 0, 0]}, 0.1)
    assert len(asked) == 1  # θ̂(t0) = θ̂0: the same question, not asked again
    x_ident = ident.default_state.copy()
    x_ident[ident._theta_slice] = 1.1 * arm.base_parameters()
    balsi.simulate(loop, {"plant": [0, 0, 0, 0], "identifier": x_ident}, 0.1)
    # The start's check of the new θ̂(t0), once; what follows are the updates' results (the wrong
    # estimate moves the arm off its rest at the set-point, and the trigger fires from its floor,
    # which the run's tolerances set: 76 triggers in the first 16 ms, 3 of them changing θ̂).
    assert len(asked) >= 2 and np.array_equal(asked[1], 1.1 * arm.base_parameters())
    assert not any(np.array_equal(a, 1.1 * arm.base_parameters()) for a in asked[2:])


def test_non_finite_measurements_are_reported():
    arm = TwoLinkArm()
    ident = BaLSIIdentifier(MomentumRegression(arm), arm.base_parameters(), trigger=False, period=0.5)
    sig = arm.signals
    bad = balsi.core.HybridIOSystem(
        None, lambda t, x, u, p: np.full(10, np.nan if t > 0.2 else 0.1), inputs=[],
        outputs=sig["q"] + sig["qd"] + sig["tau"] + sig["e_q"] + sig["e_qd"], name="sensor", feedthrough=False,
    )
    loop = ct.interconnect([bad, ident], inputs=[], outputs=["a1_hat"], check_unused=False)
    message = "block .sensor. outputs non-finite .*non-finite derivatives of .*identifier_"
    with pytest.raises(balsi.SimulationError, match=message):
        balsi.simulate(loop, None, 1.0)
    state = ident.default_state.copy()
    state[0] = np.nan
    with pytest.raises(balsi.DataError, match="moments are not finite"):
        ident.gram(state, 1.0)


def test_identifier_declares_its_events_and_held_states():
    arm = TwoLinkArm()
    ident = BaLSIIdentifier(MomentumRegression(arm), arm.base_parameters(), period=None)
    assert [e.kind for e in ident.events] == ["trigger"]
    assert "threshold" in ident.held_states and "theta[a1]" in ident.held_states
    assert not ident.feedthrough
    assert isinstance(ident.parameter_set, WholeSpace)


# -- the numerical floor, the trigger rule as an object, the event record ------------------

def _init_state(ident, u):
    return ident.initializer(0.0, ident.default_state.copy(), np.asarray(u, dtype=float), {})


def test_the_threshold_never_falls_below_what_the_integration_resolves():
    # At e = 0 the paper's threshold V + a is 0; with rtol, atol the floor is V at
    # δ_i = (safety·rtol + u)·|x_i| + safety·atol (x the state behind e), written out here.
    arm = TwoLinkArm()
    res = balsi.identify.Resolution(rtol=1e-9, atol=1e-11)
    ident = BaLSIIdentifier(MomentumRegression(arm), arm.base_parameters(), resolution=res)
    q, qd = np.array([-math.pi / 2, 0.3]), np.array([0.0, -2.0])
    u = np.concatenate([q, qd, [0.0, 0.0], np.zeros(4)])  # q, qd, tau, e_q = e_qd = 0
    delta = (10 * 1e-9 + 2.0**-53) * np.abs(np.concatenate([q, qd])) + 10 * 1e-11
    expected = 0.5 * (delta[:2] @ delta[:2] + 2.5 * delta[2:] @ delta[2:])
    assert ident.threshold(_init_state(ident, u)) == pytest.approx(expected, rel=1e-12)
    # Above the floor the threshold is the paper's V(e) + a(e).
    e = np.array([0.1, -0.2, 0.05, 0.3])
    u[6:] = e
    paper = 0.5 * (e[:2] @ e[:2] + 2.5 * e[2:] @ e[2:]) + 0.8 * e @ e
    assert ident.threshold(_init_state(ident, u)) == pytest.approx(paper, rel=1e-14)


def test_the_floor_grows_with_the_noise_of_the_trigger_signals():
    arm = TwoLinkArm()
    noise = {"e_q1": 1e-4, "e_q2": 1e-4, "e_qd1": 1e-3, "e_qd2": 1e-3}
    ident = BaLSIIdentifier(MomentumRegression(arm), arm.base_parameters(),
                            resolution=balsi.identify.Resolution(noise=noise))
    u = np.zeros(10)
    d = 4.0 * np.array([1e-4, 1e-4, 1e-3, 1e-3])  # noise_peak · RMS (the state itself is 0)
    assert ident.threshold(_init_state(ident, u)) == pytest.approx(0.5 * (d[:2] @ d[:2] + 2.5 * d[2:] @ d[2:]))


class _Energy(balsi.identify.TriggerRule):
    """A different rule: fire when the rate error's square grows by 0.01 (at least the floor)."""

    def level(self, theta, e):
        return float(e[1] ** 2)

    def threshold(self, theta, e, floor):
        return max(float(e[1] ** 2) + 0.01, floor)


def test_a_new_trigger_rule_is_one_class():
    model = Pendulum()
    ident_kwargs = dict(trigger=_Energy(), period=None)
    loop, ident = adaptive_loop(model, ConstantReference([math.pi / 2]), [0.3, 1.0], **ident_kwargs)
    res = balsi.simulate(loop, {"plant": [0.2, 0.0]}, 6.0)
    events = res.events.filter(block="identifier")
    assert events and all(ev.info["kind"] == "trigger" for ev in events)
    thresholds = [0.01]  # at t0 the rate error is 0
    for ev in events:  # each fires where e_qd² reached the threshold the rule set before
        assert ev.info["threshold"] == pytest.approx(thresholds[-1], rel=1e-12)
        assert ev.info["V"] == pytest.approx(ev.info["threshold"], rel=1e-6)
        k = np.flatnonzero(res.time == ev.t)[-1]  # the sample after the reset
        thresholds.append(res.output("e_qd1")[k] ** 2 + 0.01)
    with pytest.raises(balsi.InvalidArgumentError, match="belong to the trigger rule"):
        BaLSIIdentifier(MomentumRegression(model), [0.3, 1.0], trigger=_Energy(), margin=lambda e: 0.0)
    with pytest.raises(balsi.InvalidArgumentError, match="trigger: expected True, False or a TriggerRule"):
        BaLSIIdentifier(MomentumRegression(model), [0.3, 1.0], trigger="yes")


def test_each_update_records_its_conditioning_and_a_bound_that_holds():
    # Noise-free data: the exact answer is the true θ, so |θ̂⁺ − θ| must be within the bound.
    arm = TwoLinkArm()
    loop, ident = adaptive_loop(arm, ConstantReference([-math.pi / 2, 0.0]), balsi.cases.paper_theta_hat0(),
                                unknown=["a1", "a2", "a3", "a4"],
                                resolution=balsi.identify.Resolution(rtol=1e-9, atol=1e-11))
    res = balsi.simulate(loop, {"plant": [0.0, math.pi / 6, -0.4, -0.1]}, 12.0)
    events = res.events.filter(block="identifier")
    assert [ev.info["changed"] for ev in events] == [True, False, False]
    for ev in events:
        info = ev.info
        assert info["cond"] >= 1.0 and info["lambda_min"] > 0.0 and info["deferred"] == 0
        assert info["fallback"] is None
        err = np.linalg.norm(info["theta_after"][:4] - arm.base_parameters()[:4])
        assert err <= info["sensitivity"]


def test_an_infeasible_exact_update_falls_back_to_the_relaxed_law_and_says_so():
    # Θ excludes the true a1 = 3.34: G θ = Z has no solution in it.
    arm = TwoLinkArm()
    box = balsi.identify.Box([0.0, 0.0, 0.0, -1.0, -100, -100, -100], [3.0, 2.0, 2.0, 1.0, 100, 100, 100])
    theta0 = arm.base_parameters().copy()
    theta0[0] = 2.5
    loop, ident = adaptive_loop(arm, ConstantReference([-math.pi / 2, 0.0]), theta0,
                                unknown=["a1", "a2", "a3", "a4"], parameter_set=box)
    res = balsi.simulate(loop, {"plant": [0.0, math.pi / 6, -0.4, -0.1]}, 8.0)
    first = res.events.filter(block="identifier")[0]
    assert first.info["fallback"] == "relaxed" and first.info["changed"]
    assert box.contains(first.info["theta_after"], tol=1e-6)
    loop, ident = adaptive_loop(arm, ConstantReference([-math.pi / 2, 0.0]), theta0,
                                unknown=["a1", "a2", "a3", "a4"], parameter_set=box,
                                update=balsi.identify.ExactUpdate(fallback="error"))
    with pytest.raises(balsi.InfeasibleUpdateError, match='identifier.update = "relaxed"'):
        balsi.simulate(loop, {"plant": [0.0, math.pi / 6, -0.4, -0.1]}, 8.0)


def test_bad_resolution_settings_are_refused():
    R = balsi.identify.Resolution
    for kwargs, match in [
        (dict(rtol=-1.0), "rtol: expected a finite non-negative number"),
        (dict(atol="x"), "atol: expected a non-negative number"),
        (dict(noise={"q1": float("nan")}), r"noise\['q1'\]: expected a finite non-negative"),
        (dict(noise=[1.0]), "noise: expected a mapping"),
        (dict(safety=0.5), "safety: expected a number >= 1"),
        (dict(noise_time=0.0), "noise_time"),
    ]:
        with pytest.raises(balsi.InvalidArgumentError, match=match):
            R(**kwargs)
    with pytest.raises(balsi.InvalidArgumentError, match="resolution: expected a Resolution"):
        BaLSIIdentifier(MomentumRegression(TwoLinkArm()), TwoLinkArm().base_parameters(), resolution=1e-9)


def test_a_period_that_time_cannot_resolve_is_an_error_not_a_silent_run():
    """τ + T == τ in floating point (a tiny T late in a run): the periodic update could never fire."""
    from balsi.scenario import load_scenario

    case = load_scenario("pendulum").replace("identifier.period", 1e-20).build()
    with pytest.raises(balsi.InvalidArgumentError, match=r"identifier: period: expected a positive number that time "
                                                   r"can resolve at t = 5 s \(at least 8\.88e-16 s there\), got 1e-20"):
        balsi.simulate(case, t0=5.0, t_eval=np.linspace(5.0, 6.0, 11), horizon=1.0)
