"""The Python path's accuracy where an event's reset reads the state: events stepped to, and
precise states (the identifier's moments) integrated at a fraction of the tolerance."""

import math

import numpy as np
import pytest

import balsi
from balsi.core.blocks import HybridIOSystem
from balsi.core.events import StateEvent
from balsi.hybrid import SimulationOptions
from balsi.hybrid.event_step import refine_crossing
from balsi.hybrid.routing import FlatDiagram
from balsi.hybrid.tolerances import MIN_RTOL, PRECISE_FACTOR, state_tolerances
from balsi.scenario import load_scenario

# y' = c^7 with the clock c' = 1: DOP853 (order 8) integrates it exactly at its step ends, its
# dense output (order 7) does not, so the state at an event inside a step shows which one the
# reset got. y(t) = t^8 / 8.
T_STAR = 0.7
Y_STAR = T_STAR**8 / 8


def septic(events):
    return HybridIOSystem(lambda t, x, u, p: np.array([1.0, x[0] ** 7]), lambda t, x, u, p: x[:1], inputs=[],
                          states=["c", "y"], outputs=["c"], name="septic", events=events)


def stop_at(guard):
    return StateEvent("stop", guard, lambda t, x, u, p: x, direction=1, terminal=True)


@pytest.mark.parametrize("guard", [lambda t, x, u, p: x[0] - T_STAR, lambda t, x, u, p: x[1] - Y_STAR],
                         ids=["clock-guard", "guard-on-the-integral"])
def test_an_event_inside_a_step_gets_a_step_ends_state(guard):
    # max_step 1: steps of about 0.1-0.2 s, the event falls inside one (the dense output's
    # value there was 2.4e-10 off, 3e-8 relative; its crossing of y = Y_STAR 2.9e-9 s late).
    res = balsi.simulate(septic([stop_at(guard)]), [0.0, 0.0], 2.0, rtol=1e-6, atol=1e-8, max_step=1.0)
    (ev,) = res.events
    assert ev.t == pytest.approx(T_STAR, abs=1e-15)
    assert ev.x_before[1] == pytest.approx(ev.t**8 / 8, rel=1e-14)
    assert guard(ev.t, ev.x_before, None, None) >= 0.0  # on the crossing side, as the reset requires


def oscillator_with_integral(precise=()):
    # x'' = -x, y' = x^2: y(t) = t/2 + sin(2t)/4 from x(0) = 1, x'(0) = 0.
    return HybridIOSystem(lambda t, x, u, p: np.array([x[1], -x[0], x[0] ** 2]), lambda t, x, u, p: x[:1],
                          inputs=[], states=["x", "v", "y"], outputs=["x"], name="osc", precise_states=precise)


@pytest.mark.parametrize("method", ["DOP853", "RK45"])
def test_precise_states_are_integrated_at_a_fraction_of_the_tolerance(method):
    t, rtol = 10.0, 1e-6
    exact = t / 2 + math.sin(2 * t) / 4
    errors = {}
    for precise in ((), ("y",)):
        res = balsi.simulate(oscillator_with_integral(precise), [1.0, 0.0, 0.0], t, rtol=rtol, atol=1e-8,
                             method=method, t_eval=[t])
        errors[precise] = abs(res.x[2, -1] - exact)
    assert errors[()] > 10 * PRECISE_FACTOR * rtol * exact  # the plain tolerance does not reach it
    assert errors[("y",)] <= 10 * PRECISE_FACTOR * rtol * exact


def test_an_implicit_method_integrates_precise_states_at_the_given_tolerance():
    # scipy's implicit solvers take one scalar rtol; the declaration is not an error there.
    t = 2.0
    res = balsi.simulate(oscillator_with_integral(("y",)), [1.0, 0.0, 0.0], t, rtol=1e-8, atol=1e-10,
                         method="Radau", t_eval=[t])
    assert res.x[2, -1] == pytest.approx(t / 2 + math.sin(2 * t) / 4, rel=1e-6)


def test_state_tolerances_tighten_only_the_precise_states_of_an_explicit_method():
    diagram = FlatDiagram(oscillator_with_integral(("y",)))
    rtol, atol = state_tolerances(diagram, SimulationOptions(rtol=1e-13, atol=(1e-8, 2e-8, 4e-8)))
    np.testing.assert_allclose(rtol, [1e-13, 1e-13, MIN_RTOL])  # scipy's floor, not 1e-16
    np.testing.assert_allclose(atol, [1e-8, 2e-8, 4e-8 * PRECISE_FACTOR])
    assert state_tolerances(diagram, SimulationOptions(method="BDF", rtol=1e-9, atol=1e-11)) == (1e-9, 1e-11)
    plain = FlatDiagram(oscillator_with_integral())
    assert state_tolerances(plain, SimulationOptions(rtol=1e-9, atol=1e-11)) == (1e-9, 1e-11)


def test_precise_states_must_be_states_of_the_block():
    with pytest.raises(balsi.InvalidArgumentError, match=r"precise_states \['z'\] are not states"):
        HybridIOSystem(lambda t, x, u, p: x, None, states=["x"], outputs=["x"], inputs=0, precise_states=["z"])


# Run 88 of the 200-draw paper sweep (tests/analysis/test_analysis_sweep_acceptance.py, seed
# 2024): its first update, a trigger at t = 0.32 s, solves an ill-conditioned batch (cond 1e6).
# The Python path ended 5.5e-6 from θ there (the dense output's state at the trigger: 15×;
# the moments' tolerance: the rest), the compiled one 2.3e-10.
RUN_88_GUESS = {"a1": 1.5683275335147777, "a2": 0.8772809303603026, "a3": 0.5751928541730471, "a4": 0.0}


@pytest.mark.parametrize("backend", ["python", "compiled"])
def test_an_ill_conditioned_first_batch_identifies_theta_on_both_backends(backend):
    case = load_scenario("paper").replace({"simulation.horizon": 1.0, "simulation.backend": backend,
                                           "identifier.theta_hat0": RUN_88_GUESS}).build()
    res = balsi.simulate(case)
    first = res.events[0]
    assert first.kind == "trigger" and first.t == pytest.approx(0.3211982820, abs=1e-9)
    assert first.info["rank"] == 4 and first.info["cond"] > 1e5
    unknown = [case.theta_names.index(p) for p in RUN_88_GUESS]
    # The truth is the independent reference: the loop is noise-free, so exact data give θ.
    # Measured: 6.8e-10 (Python), 2.3e-10 (compiled); it moves with the trigger's last ulps.
    err = np.abs(first.info["theta_after"][unknown] - case.theta_true[unknown]).max()
    assert err < 3e-9


# -- refine_crossing on its own --------------------------------------------------------------


def rising(calls):
    def level(t):
        calls.append(t)
        return math.expm1(t - 0.3)  # rises through zero at 0.3, not linearly

    return level


@pytest.mark.parametrize("t_est", [0.3 - 1e-9, 0.3 + 1e-9, 0.3])
@pytest.mark.parametrize("slope", [1.0, 0.8])  # the level's slope, and one 20 % off
def test_refine_crossing_settles_on_the_crossing_side_within_a_quarter_of_xtol(t_est, slope):
    calls = []
    xtol = 4e-16
    t = refine_crossing(rising(calls), t_est, 0.0, 1.0, slope, xtol)
    assert t is not None and math.expm1(t - 0.3) >= 0.0 and t - 0.3 <= 0.25 * xtol + 1e-16
    assert len(calls) <= 4  # a few Newton steps, not a bisection


@pytest.mark.parametrize("slope", [0.0, math.nan])
def test_refine_crossing_without_a_slope_stays_on_the_crossing_side_or_gives_up(slope):
    calls = []
    t = refine_crossing(rising(calls), 0.3 - 1e-9, 0.0, 1.0, slope, 4e-16)
    assert t is None or math.expm1(t - 0.3) >= 0.0
    assert len(calls) <= 4  # each call is a step: the search is bounded


def test_a_level_at_round_off_ends_on_the_earliest_try_past_it():
    # A trigger on numerical noise: the level's sign flips at random within 1e-14 s.
    rng = np.random.default_rng(1)
    tries = []

    def noisy(t):
        f = (t - 0.3) + 1e-14 * rng.standard_normal()
        tries.append((t, f))
        return f

    t = refine_crossing(noisy, 0.3, 0.0, 1.0, 1.0, 4e-16)
    assert len(tries) <= 4
    crossed = [tt for tt, f in tries if f >= 0.0]
    assert t == (min(crossed) if crossed else None)


def test_refine_crossing_gives_up_on_a_non_finite_level():
    assert refine_crossing(lambda t: math.nan, 0.3, 0.0, 1.0, 1.0, 1e-15) is None
    assert refine_crossing(lambda t: t - 0.3 if t < 0.31 else math.inf, 0.4, 0.0, 1.0, 0.0, 1e-15) is None
