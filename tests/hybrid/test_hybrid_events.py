"""The hybrid simulator's event semantics, one rule per test (docs/method.md, "Events and the hybrid semantics")."""

import math

import control as ct
import numpy as np
import pytest

import balsi
from balsi.core import HybridIOSystem, StateEvent, TimedEvent, periodic_event

G = 9.81


def ball(restitution=0.8, name="ball"):
    bounce = StateEvent("impact", lambda t, x, u, p: -x[0], lambda t, x, u, p: [x[0], -restitution * x[1]], direction=1)
    return HybridIOSystem(lambda t, x, u, p: np.array([x[1], -G]), None, inputs=[], states=["h", "v"],
                          outputs=["h", "v"], name=name, events=[bounce])


def clock(events, name="clock", n=1):
    """x' = 1 (n copies): guards are simple functions of time."""
    return HybridIOSystem(lambda t, x, u, p: np.ones(n), None, inputs=[], states=[f"x{i}" for i in range(n)],
                          outputs=[f"x{i}" for i in range(n)], name=name, events=events)


def test_bouncing_ball_matches_analytic_impact_times():
    e, h0 = 0.8, 1.0
    res = balsi.simulate(ball(e), [h0, 0.0], 3.5, rtol=1e-12, atol=1e-14)
    t1 = math.sqrt(2 * h0 / G)
    v, impacts = G * t1, [t1]
    while impacts[-1] < 3.5:
        v *= e
        impacts.append(impacts[-1] + 2 * v / G)
    expected = np.array([t for t in impacts if t < 3.5])
    assert len(res.events) == expected.size >= 8
    np.testing.assert_allclose(res.events.times, expected, rtol=0, atol=1e-9)
    # velocity after each impact: e times the velocity before, sign flipped
    for k, ev in enumerate(res.events):
        assert ev.x_after[1] == pytest.approx(-e * ev.x_before[1], rel=1e-12)
        assert ev.x_before[1] == pytest.approx(-G * t1 * e**k, rel=1e-8)


def test_both_states_at_an_event_are_recorded_at_the_same_time_stamp():
    res = balsi.simulate(ball(), [1.0, 0.0], 1.0, t_eval=np.linspace(0, 1, 11))
    ev = res.events[0]
    k = np.flatnonzero(res.t == ev.t)
    assert k.size == 2
    np.testing.assert_allclose(res.x[:, k[0]], ev.x_before)
    np.testing.assert_allclose(res.x[:, k[1]], ev.x_after)
    assert res.x[1, k[0]] < 0 < res.x[1, k[1]]
    # the grid points are kept too
    assert {float(v) for v in np.linspace(0, 1, 11).round(12)} <= {float(v) for v in res.t.round(12)}


@pytest.mark.parametrize("direction, expected", [(1, [0.5, 2.5]), (-1, [1.5]), (0, [0.5, 1.5, 2.5])])
def test_direction(direction, expected):
    # g = −cos(π t) starts at −1, rises through zero at 0.5 and 2.5, falls at 1.5.
    ev = StateEvent("cross", lambda t, x, u, p: -math.cos(math.pi * x[0]), direction=direction)
    # A constant derivative lets the solver take huge steps; a guard that crosses twice
    # within one step is not seen (as in other simulators), so bound the step.
    res = balsi.simulate(clock([ev]), [0.0], 3.2, max_step=0.1)
    np.testing.assert_allclose(res.events.times, expected, atol=1e-10)


def test_no_trigger_on_a_zero_at_the_start_of_a_segment():
    # g2 = x is exactly zero at t0 and rises: not a crossing. g1 = x − 1 resets x := x − 1,
    # which puts g2 at zero, up to rounding (x⁺ may be −2e-16), at the start of each new
    # segment: still no crossing.
    wrap = StateEvent("wrap", lambda t, x, u, p: x[0] - 1.0, lambda t, x, u, p: [x[0] - 1.0 - 1e-15], direction=1)
    leave_zero = StateEvent("leave_zero", lambda t, x, u, p: x[0], direction=1)
    res = balsi.simulate(clock([wrap, leave_zero]), [0.0], 3.5)
    assert [ev.name for ev in res.events] == ["wrap", "wrap", "wrap"]
    np.testing.assert_allclose(res.events.times, [1.0, 2.0, 3.0], atol=1e-12)
    assert all(ev.x_after[0] < 0 for ev in res.events)  # the guard did start just below zero


def test_a_timed_event_at_the_start_time_does_not_fire():
    kick = TimedEvent("kick", lambda t, x, u, p: 0.0 if t < 1e-9 else math.inf, lambda t, x, u, p: x + 1.0)
    res = balsi.simulate(clock([kick]), [0.0], 1.0)
    assert len(res.events) == 0


def test_timed_and_periodic_events_fire_exactly():
    at = TimedEvent("at", lambda t, x, u, p: 2.5, lambda t, x, u, p: [x[0] + 100.0])
    tick = periodic_event("tick", 0.3, lambda t, x, u, p: x, kind="sample")
    res = balsi.simulate(clock([at, tick]), [0.0], 1.95 + 1.0)
    ticks = res.events.filter(name="tick").times
    np.testing.assert_allclose(ticks, 0.3 * np.arange(1, ticks.size + 1), rtol=0, atol=1e-12)
    assert ticks.size == 9
    assert res.events.filter(name="at").times.tolist() == [2.5]
    assert res.events.filter(name="tick")[0].kind == "sample"
    k = np.flatnonzero(res.t == 2.5)
    assert res.x[0, k[1]] - res.x[0, k[0]] == pytest.approx(100.0)


def test_simultaneous_events_run_in_priority_then_declaration_order():
    # Three guards cross at t = 1; each reset appends a digit to x1: the final value spells the order.
    def appender(d):
        return lambda t, x, u, p: [x[0], 10.0 * x[1] + d]

    evs = [
        StateEvent("a", lambda t, x, u, p: x[0] - 1.0, appender(1), direction=1, priority=1),
        StateEvent("b", lambda t, x, u, p: 2.0 * (x[0] - 1.0), appender(2), direction=1, priority=0),
        StateEvent("c", lambda t, x, u, p: 3.0 * (x[0] - 1.0), appender(3), direction=1, priority=1),
    ]
    blk = HybridIOSystem(lambda t, x, u, p: np.array([1.0, 0.0]), None, inputs=[], states=["x", "log"],
                         outputs=["x", "log"], name="blk", events=evs)
    extra = TimedEvent("d", lambda t, x, u, p: 1.0, lambda t, x, u, p: [x[0], 10.0 * x[1] + 4], priority=1)
    res = balsi.simulate(blk, [0.0, 0.0], 1.5, events=[extra])
    assert [ev.name for ev in res.events] == ["b", "a", "c", "d"]
    assert res.x[1, -1] == 2134.0


def test_a_pending_event_that_no_longer_holds_is_skipped():
    # "first" (priority 0) moves y below the guard of "second": "second" must not fire.
    evs = [
        StateEvent("first", lambda t, x, u, p: x[0] - 1.0, lambda t, x, u, p: [x[0], -5.0], direction=1, priority=0),
        StateEvent("second", lambda t, x, u, p: x[1] + x[0] - 1.0, lambda t, x, u, p: [x[0], 99.0], direction=1,
                   priority=1),
    ]
    blk = HybridIOSystem(lambda t, x, u, p: np.array([1.0, 0.0]), None, inputs=[], states=["x", "y"],
                         outputs=["x", "y"], name="blk", events=evs)
    res = balsi.simulate(blk, [0.0, 0.0], 1.5)
    assert [ev.name for ev in res.events] == ["first"]
    assert res.x[1, -1] == -5.0


def test_a_crossing_caused_by_a_reset_fires_at_the_same_instant():
    evs = [
        StateEvent("push", lambda t, x, u, p: x[0] - 1.0, lambda t, x, u, p: [x[0], 2.0], direction=1),
        StateEvent("react", lambda t, x, u, p: x[1] - 1.0, lambda t, x, u, p: [x[0], x[1] + 10.0], direction=1),
    ]
    blk = HybridIOSystem(lambda t, x, u, p: np.array([1.0, 0.0]), None, inputs=[], states=["x", "y"],
                         outputs=["x", "y"], name="blk", events=evs)
    res = balsi.simulate(blk, [0.0, 0.0], 1.5)
    assert [ev.name for ev in res.events] == ["push", "react"]
    assert res.events[0].t == res.events[1].t
    assert res.x[1, -1] == 12.0


def test_zeno_guard():
    # Each reset makes the other guard cross at the same instant, forever.
    evs = [
        StateEvent("up", lambda t, x, u, p: x[1] - 0.5, lambda t, x, u, p: [x[0], x[1] - 1.0], direction=1),
        StateEvent("down", lambda t, x, u, p: x[1] + 0.25, lambda t, x, u, p: [x[0], x[1] + 1.0], direction=-1),
    ]
    blk = HybridIOSystem(lambda t, x, u, p: np.array([0.0, 1.0]), None, inputs=[], states=["x", "y"],
                         outputs=["x", "y"], name="blk", events=evs)
    with pytest.raises(balsi.ZenoError, match="more than 20 events at t=0.5.*re-triggering"):
        balsi.simulate(blk, [0.0, 0.0], 2.0, max_events_per_instant=20)


def test_terminal_event_stops_the_simulation():
    stop = StateEvent("stop", lambda t, x, u, p: x[0] - 0.7, direction=1, terminal=True)
    res = balsi.simulate(clock([stop]), [0.0], 5.0)
    assert res.t[-1] == pytest.approx(0.7, abs=1e-12)
    assert len(res.events) == 1


def test_block_events_are_mapped_onto_the_diagram_state_by_name():
    # Two balls in one diagram, dropped from different heights: each bounce resets its own ball.
    b1, b2 = ball(0.5, name="low"), ball(0.5, name="high")
    sys = ct.interconnect([b1, b2], inputs=[], outlist=["low.h", "high.h"], outputs=["h_low", "h_high"],
                          check_unused=False)
    res = balsi.simulate(sys, {"low": [1.0, 0.0], "high": [4.0, 0.0]}, 1.0)
    first = res.events[0]
    assert first.block == "low" and first.t == pytest.approx(math.sqrt(2 / G), abs=1e-9)
    high = res.events.filter(block="high")
    assert high[0].t == pytest.approx(math.sqrt(8 / G), abs=1e-9)
    # The low ball's second impact is at 2 sqrt(2/g) = sqrt(8/g) too: one instant, both fire.
    assert res.events.filter(block="low")[1].t == high[0].t
    assert high[0].x_after[1] == high[0].x_before[1] and high[0].x_after[3] == pytest.approx(-0.5 * high[0].x_before[3])


def test_events_of_blocks_inside_a_nested_diagram():
    inner = ct.interconnect([ball(0.5, name="b")], inputs=[], outputs=["h"], name="inner", check_unused=False)
    observer = ct.nlsys(lambda t, x, u, p: [u[0]], None, inputs=["h"], states=["area"], outputs=["area"], name="obs")
    outer = ct.interconnect([inner, observer], inputs=[], outputs=["area"], check_unused=False)
    res = balsi.simulate(outer, [1.0, 0.0, 0.0], 1.0)
    assert res.events[0].block == "inner.b"
    assert res.events[0].t == pytest.approx(math.sqrt(2 / G), abs=1e-9)


def test_reset_returning_the_wrong_size_is_an_error():
    bad = StateEvent("bad", lambda t, x, u, p: x[0] - 0.5, lambda t, x, u, p: [1.0, 2.0], direction=1)
    with pytest.raises(balsi.SimulationError, match="reset of event 'bad' returned 2 states, expected 1"):
        balsi.simulate(clock([bad]), [0.0], 1.0)


def test_event_declaration_errors():
    with pytest.raises(balsi.InvalidArgumentError, match="direction must be 1, -1 or 0"):
        StateEvent("e", lambda *a: 0.0, direction=2)
    with pytest.raises(balsi.InvalidArgumentError, match="guard must be callable"):
        StateEvent("e", 3.0)  # type: ignore[arg-type]
    with pytest.raises(balsi.InvalidArgumentError, match="period must be positive"):
        periodic_event("e", 0.0)
    with pytest.raises(balsi.InvalidArgumentError, match="event names must be unique"):
        clock([StateEvent("e", lambda *a: 0.0), StateEvent("e", lambda *a: 1.0)])
    with pytest.raises(balsi.InvalidArgumentError, match="events must be StateEvent or TimedEvent"):
        balsi.simulate(clock([]), [0.0], 1.0, events=["not an event"])  # type: ignore[list-item]
