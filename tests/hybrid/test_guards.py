"""Run guards: every run ends, with a diagnosis and the partial result (issue: runs that never ended)."""

import dataclasses
import math
import time

import control as ct
import numpy as np
import pytest

import balsi
from balsi.cases import paper, paper_theta_hat0
from balsi.core import (
    BudgetExceededError,
    DivergenceError,
    EventRateError,
    InvalidArgumentError,
    SimulationError,
    StiffnessError,
    ZenoError,
)
from balsi.hybrid import OPTION_NAMES, SimulationOptions


def stiff_lag(lam=1e6):
    """x' = -lam (x - cos t): stiff for an explicit method, x ≈ cos t after a transient."""
    return ct.nlsys(lambda t, x, u, p: [-lam * (x[0] - math.cos(t))], None, states=["x"], outputs=["x"],
                    inputs=0, name="stiff")


def with_solver(case, **options):
    return dataclasses.replace(case, solver={**case.solver, **options})


def test_diverging_fixed_estimate_loop_ends_with_the_growing_state_named():
    # A sign-flipped estimate of the inertia parameters: M(θ̂) is indefinite, the loop spins up
    # ever faster and the solver's steps shrink like 1/q̇; before the guards this ran for hours.
    theta = paper_theta_hat0()
    theta[:4] *= -0.5
    case = paper(identify=False, theta_hat0=theta, horizon=1000.0)
    pattern = r"growing without bound near t=\d.*\|plant_(q|qd)[12]\|.*unstable"
    with pytest.raises(DivergenceError, match=pattern) as info:
        balsi.simulate(case)
    part = info.value.partial
    assert part.status == "stopped" and part.stop_reason == str(info.value)
    assert 1.0 < part.stop_time < 20.0 and part.t.size > 10
    # The partial result is the trajectory so far: the same loop over a 2 s horizon (the solver
    # takes the same steps up to there) gives the same samples.
    ref = balsi.simulate(paper(identify=False, theta_hat0=theta, horizon=2.0))
    assert ref.status == "complete"
    k = ref.t.size - 1
    np.testing.assert_allclose(part.t[:k], ref.t[:k], rtol=0, atol=1e-12)
    np.testing.assert_allclose(part.x[:, :k], ref.x[:, :k], rtol=1e-8, atol=1e-10)


def test_divergence_bound_names_the_state_and_the_time():
    # x' = x: |x| = e^t reaches 1e3 at t = ln 1000.
    grow = ct.nlsys(lambda t, x, u, p: [x[0], 0.0], lambda t, x, u, p: x[:1], states=["fast", "still"],
                    outputs=["fast"], inputs=0,
                    name="grow")
    with pytest.raises(DivergenceError, match=r"diverged at t=6\.90775527.*max_state=1000 \(fast = 1000\)") as info:
        balsi.simulate(grow, [1.0, 0.0], 100.0, max_state=1e3)
    part = info.value.partial  # ends at the exceedance, located on the solver's dense output
    assert part.stop_time == pytest.approx(math.log(1e3), rel=1e-8)
    assert part.x[0, -1] == pytest.approx(1e3, rel=1e-7) and np.all(np.abs(part.x[0, :-1]) <= 1e3)


def test_period_far_below_the_solver_step_ends_with_an_event_rate_report():
    case = paper(period=1e-7, horizon=20.0)
    with pytest.raises(EventRateError, match=r"1001 events within .* max_window_events=1000 .*period") as info:
        balsi.simulate(case)
    assert isinstance(info.value, ZenoError)
    part = info.value.partial
    assert part.status == "stopped" and len(part.events) == 1001
    assert np.all(np.diff(part.events.times) > 0)  # across time, not at one instant


def test_event_rate_guard_window_is_a_setting():
    ticks = balsi.hybrid.periodic_event("tick", 0.01)
    sys = ct.nlsys(lambda t, x, u, p: [0.0], None, states=["x"], outputs=["x"], inputs=0, name="clock")
    res = balsi.simulate(sys, [0.0], 1.0, events=[ticks], max_window_events=10, event_window=0.05)
    assert len(res.events) == 100  # t = 0.01 .. 1.0, 5 per window: allowed
    with pytest.raises(EventRateError, match=r"11 events within 0.1 s .*\(t = 0.01 to 0.11\)"):
        balsi.simulate(sys, [0.0], 1.0, events=[ticks], max_window_events=10, event_window=0.2)


def test_stiff_system_with_an_explicit_method_suggests_an_implicit_one():
    with pytest.raises(StiffnessError, match=r"stayed below 0.0002 s for 500 steps.*stiff\? try method='Radau' or "
                                             r"method='BDF' \(the DOP853 method is explicit\)") as info:
        balsi.simulate(stiff_lag(), [1.0], 20.0)
    assert info.value.partial.status == "stopped"
    np.testing.assert_allclose(info.value.partial.x[0, -1], math.cos(info.value.partial.t[-1]), atol=1e-5)
    res = balsi.simulate(stiff_lag(), [1.0], 20.0, method="Radau", rtol=1e-8, atol=1e-10)
    assert res.status == "complete"
    # Analytic: x = cos t + O(1/lam) after the transient.
    np.testing.assert_allclose(res.x[0, -1], math.cos(20.0) + math.sin(20.0) / 1e6, atol=1e-7)


def test_very_stiff_gains_on_the_paper_loop_end_with_a_diagnosis():
    # High gains: the torque peaks at ~1e9 N·m and the explicit solver's steps collapse; the run
    # ends after a few hundred steps with the growing state named and the implicit methods suggested.
    case = paper(alpha=3e4, beta=3e4, horizon=20.0)
    with pytest.raises((StiffnessError, DivergenceError), match="stiff.*try method='Radau'") as info:
        balsi.simulate(case, max_small_steps=100)
    assert info.value.partial.stop_time < 1.0


def test_wall_clock_budget_stops_and_keeps_the_partial_result():
    with pytest.raises(BudgetExceededError, match=r"wall_time=0.3 s ran out at t=") as info:
        balsi.simulate(stiff_lag(1e4), [1.0], 1e4, wall_time=0.3, max_small_steps=math.inf)
    part = info.value.partial
    assert part.status == "stopped" and 0 < part.stop_time < 1e4


def test_progress_is_called_at_start_end_and_throttled():
    calls = []
    start = time.monotonic()
    res = balsi.simulate(stiff_lag(1e4), [1.0], 2.0, progress=lambda t, te: calls.append((t, te)),
                         max_small_steps=math.inf)
    elapsed = time.monotonic() - start
    assert calls[0] == (0.0, 2.0) and calls[-1] == (2.0, 2.0)
    ts = [c[0] for c in calls]
    assert ts == sorted(ts) and res.stats["n_steps"] > 1000
    # Throttled: at most one call per PROGRESS_INTERVAL of wall-clock time, plus start and end.
    assert len(calls) <= 3 + elapsed / balsi.hybrid.simulator.PROGRESS_INTERVAL


def test_zeno_error_at_one_instant_carries_the_partial_response():
    # Each reset makes the other guard cross at the same instant, forever (as in test_hybrid_events).
    evs = [
        balsi.core.StateEvent("up", lambda t, x, u, p: x[1] - 0.5, lambda t, x, u, p: [x[0], x[1] - 1.0], direction=1),
        balsi.core.StateEvent("down", lambda t, x, u, p: x[1] + 0.25, lambda t, x, u, p: [x[0], x[1] + 1.0],
                              direction=-1),
    ]
    blk = balsi.core.HybridIOSystem(lambda t, x, u, p: np.array([0.0, 1.0]), None, inputs=[], states=["x", "y"],
                                    outputs=["x", "y"], name="blk", events=evs)
    with pytest.raises(ZenoError) as info:
        balsi.simulate(blk, [0.0, 0.0], 2.0, max_events_per_instant=20)
    part = info.value.partial
    assert part.status == "stopped" and len(part.events) == 20
    assert part.stop_time == pytest.approx(0.5, rel=1e-12)


def test_complete_and_terminated_status():
    ball = ct.nlsys(lambda t, x, u, p: [x[1], -9.81], None, states=["h", "v"], outputs=["h", "v"], inputs=0,
                    name="b")
    res = balsi.simulate(ball, [1.0, 0.0], 2.0)
    assert res.status == "complete" and res.stop_reason is None and res.complete
    land = balsi.core.StateEvent("land", lambda t, x, u, p: -x[0], None, direction=1, terminal=True)
    res = balsi.simulate(ball, [1.0, 0.0], 2.0, events=[land])
    assert res.status == "terminated" and "terminal event" in str(res.stop_reason)
    assert res.stop_time == pytest.approx(math.sqrt(2 / 9.81), rel=1e-9)


@pytest.mark.parametrize(
    "kwargs, match",
    [
        ({"max_state": 0.0}, "max_state must be a positive number"),
        ({"max_state": "big"}, "max_state must be a positive number"),
        ({"max_window_events": 2.5}, "max_window_events must be a positive int or math.inf"),
        ({"max_window_events": True}, "max_window_events must be a positive int"),
        ({"event_window": -1.0}, "event_window must be a positive number, finite"),
        ({"min_step_ratio": math.nan}, "min_step_ratio must be a finite number >= 0"),
        ({"max_small_steps": 0}, "max_small_steps must be a positive"),
        ({"wall_time": 0.0}, "wall_time must be a positive number"),
        ({"progress": 3}, "progress must be a callable"),
        ({"max_step": -1.0}, "max_step must be a positive number"),
        ({"first_step": 0.0}, "first_step must be a positive number, finite"),
    ],
)
def test_guard_option_errors(kwargs, match):
    with pytest.raises(InvalidArgumentError, match=match):
        balsi.simulate(stiff_lag(1.0), [1.0], 1.0, **kwargs)


# -- every solver option of a case is applied or refused ------------------------------------


def test_every_option_is_a_simulate_keyword():
    import inspect

    params = inspect.signature(balsi.simulate).parameters
    assert OPTION_NAMES == SimulationOptions.names()
    assert params["progress"].kind is inspect.Parameter.KEYWORD_ONLY and "options" in params
    assert all(name in params and params[name].kind is inspect.Parameter.KEYWORD_ONLY for name in OPTION_NAMES)


def test_case_max_step_and_first_step_are_applied():
    case = paper(horizon=1.0)
    free = balsi.simulate(dataclasses.replace(case, t_eval=None))
    capped = balsi.simulate(with_solver(dataclasses.replace(case, t_eval=None), max_step=0.01))
    assert np.max(np.diff(free.t)) > 0.05
    assert np.max(np.diff(capped.t)) <= 0.01 * (1 + 1e-12)
    first = balsi.simulate(with_solver(dataclasses.replace(case, t_eval=None), first_step=1e-3))
    assert first.t[1] == pytest.approx(1e-3, rel=1e-12)
    # A keyword wins over the case's value.
    wide = balsi.simulate(with_solver(dataclasses.replace(case, t_eval=None), max_step=0.01), max_step=math.inf)
    assert np.max(np.diff(wide.t)) > 0.05


def test_case_guard_options_are_applied():
    grow = ct.nlsys(lambda t, x, u, p: [x[0]], None, states=["x"], outputs=["x"], inputs=0, name="grow")

    @dataclasses.dataclass
    class Options:
        method: str = "RK45"
        max_state: float = 10.0

    @dataclasses.dataclass
    class GrowCase:
        system: object
        x0: object
        horizon: float
        solver: object
        events: tuple = ()
        t_eval: object = None

    with pytest.raises(DivergenceError, match="max_state=10 "):
        balsi.simulate(GrowCase(grow, np.array([1.0]), 10.0, Options()))
    with pytest.raises(DivergenceError, match="max_state=10 "):
        balsi.simulate(GrowCase(grow, np.array([1.0]), 10.0, {"max_state": 10.0}))


@pytest.mark.parametrize("solver", [{"method": "RK45", "max_stepp": 0.1}, {"dense": True}])
def test_unknown_case_solver_keys_are_refused_by_name(solver):
    case = dataclasses.replace(paper(horizon=1.0), solver=solver)
    bad = sorted(k for k in solver if k not in OPTION_NAMES)
    with pytest.raises(InvalidArgumentError, match=rf"unknown option\(s\) \['{bad[0]}'\]"):
        balsi.simulate(case)


def test_case_solver_of_the_wrong_type_is_refused():
    case = dataclasses.replace(paper(horizon=1.0), solver=["DOP853"])  # type: ignore[arg-type]
    with pytest.raises(InvalidArgumentError, match="case.solver must be a mapping or a dataclass"):
        balsi.simulate(case)


def test_solver_failure_is_a_simulation_error_with_partial():
    # Derivative becomes NaN at t >= 0.5: the solver cannot step past it.
    bad = ct.nlsys(lambda t, x, u, p: [math.nan if t >= 0.5 else 1.0], None, states=["x"], outputs=["x"],
                   inputs=0, name="bad")
    with pytest.raises(SimulationError) as info:
        balsi.simulate(bad, [0.0], 1.0)
    assert info.value.partial is not None and info.value.partial.stop_time <= 0.5


def test_guards_accept_a_diagram_without_states():
    clock = ct.nlsys(lambda t, x, u, p: np.zeros(0), lambda t, x, u, p: [t], states=0, outputs=["t"], inputs=0,
                     name="clock")
    res = balsi.simulate(clock, None, 1.0, events=[balsi.hybrid.periodic_event("tick", 0.25)], max_state=1.0)
    assert res.status == "complete" and len(res.events) == 4


def test_event_log_keeps_batches_in_order_with_single_records():
    from balsi.hybrid.results import EventLog, EventRecord

    log = EventLog([EventRecord(0.0, "start", None, "timed", np.zeros(1), np.zeros(1))])
    log.append_batch(np.array([0.1, 0.1, 0.2]), np.array([0, 1, 0]), ("publish", "step"), "plant",
                     "communication", np.arange(3.0).reshape(3, 1), np.arange(3.0).reshape(3, 1) + 10)
    log.append(EventRecord(0.25, "trigger", "identifier", "trigger", np.zeros(1), np.ones(1)))
    log.append_batch(np.zeros(0), np.zeros(0, dtype=int), ("publish",), "plant", "communication",
                     np.zeros((0, 1)), np.zeros((0, 1)))
    assert len(log) == 5  # counted without building the records
    assert [(r.t, r.name) for r in log] == [(0.0, "start"), (0.1, "publish"), (0.1, "step"), (0.2, "publish"),
                                            (0.25, "trigger")]
    assert log[2].x_before.tolist() == [1.0] and log[2].x_after.tolist() == [11.0]
    log.append(EventRecord(0.3, "trigger", "identifier", "trigger", np.zeros(1), np.ones(1)))
    assert len(log) == 6 and log[-1].t == 0.3 and log.filter(block="plant").times.tolist() == [0.1, 0.1, 0.2]


def test_batched_rate_check_finds_the_event_the_one_by_one_check_raises_at():
    from balsi.hybrid.guards import RunGuards

    def guards():
        return RunGuards(max_state=1e9, max_window_events=3, event_window=1.0, min_step_ratio=1e-12,
                       max_small_steps=10, wall_time=1e9, progress=None, horizon=10.0, t_end=10.0,
                       explicit=True, method="RK45")

    times = np.array([0.0, 2.0, 2.1, 2.2, 2.3, 2.4])
    one_by_one = guards()
    raised_at = None
    for k, t in enumerate(times):
        try:
            one_by_one.event(float(t))
        except EventRateError:
            raised_at = k
            break
    assert raised_at == 4
    batched = guards()
    batched.recent.extend([-5.0])
    assert batched.too_fast(times) == 4
    assert guards().too_fast(times[:4]) is None
    carried = guards()
    carried.recent.extend([1.9, 2.0, 2.05])  # the window spans the previous batch
    assert carried.too_fast(np.array([2.1, 5.0])) == 0
