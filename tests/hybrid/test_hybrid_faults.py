"""Faults inside a run: Zeno accumulation, NaN guards, callbacks that raise, timed events that cannot advance."""

from __future__ import annotations

import math

import control as ct
import numpy as np
import pytest

import balsi
from balsi.core import CallbackError, StateEvent, TimedEvent, ZenoError
from balsi.scenario import load_scenario

G = 9.81


def _ball():  # type: ignore[no-untyped-def]
    return ct.nlsys(lambda t, x, u, p: [x[1], -G], None, states=["h", "v"], outputs=["h", "v"], inputs=0,
                    name="ball")


def _bounce(e: float) -> StateEvent:
    return StateEvent("impact", lambda t, x, u, p: -x[0], lambda t, x, u, p: [x[0], -e * x[1]], direction=1)


def _accumulation_time(h0: float, e: float) -> float:
    # First impact at t1 = sqrt(2 h0 / g) with speed v1 = g t1; the k-th flight after it lasts
    # 2 e^k v1 / g, so t* = t1 + 2 v1 e / (g (1 - e)) = t1 (1 + e) / (1 - e).
    t1 = math.sqrt(2.0 * h0 / G)
    return t1 + 2.0 * (G * t1) * e / (G * (1.0 - e))


@pytest.mark.parametrize(("h0", "e"), [(1.0, 0.5), (2.0, 0.7)])
def test_a_bouncing_ball_stops_at_its_analytic_accumulation_time(h0, e):
    t_star = _accumulation_time(h0, e)
    with pytest.raises(ZenoError, match="Zeno accumulation of event 'impact'") as info:
        balsi.simulate(_ball(), [h0, 0.0], 5.0, events=[_bounce(e)])
    partial = info.value.partial
    assert partial.status == "stopped"
    assert partial.t[-1] == pytest.approx(t_star, abs=1e-7)
    assert f"at t={partial.t[-1]:.12g}:" in str(info.value)
    assert partial.x[0].min() > -1e-9  # never a state past the floor
    assert len(partial.events) > 20
    # the bounces before it are the analytic ones: t_k = t1 + sum of the flights
    t1 = math.sqrt(2.0 * h0 / G)
    flights = 2.0 * G * t1 * e ** np.arange(1, 5) / G
    expected = t1 + np.concatenate(([0.0], np.cumsum(flights)))
    np.testing.assert_allclose(partial.events.times[:5], expected, rtol=0, atol=1e-9)


@pytest.mark.parametrize("backend", ["python", "compiled"])
def test_the_kernel_ball_stops_at_the_accumulation_time_on_both_backends(backend):
    from support.kernel_blocks import bouncing_ball

    t_star = _accumulation_time(1.0, 0.5)
    with pytest.raises(ZenoError, match="Zeno accumulation of event 'impact' of block 'ball'") as info:
        balsi.simulate(bouncing_ball(0.5), [1.0, 0.0], 5.0, backend=backend)
    partial = info.value.partial
    assert partial.stats["backend"] == backend
    # CVODE's root finding stops resolving the bounces once they last under about 1e-7 s
    assert partial.t[-1] == pytest.approx(t_star, abs=1e-6) and partial.t[-1] <= t_star + 1e-9
    assert partial.x[0].min() > -1e-9


def test_a_ball_stopped_before_the_accumulation_time_completes():
    t_star = _accumulation_time(1.0, 0.5)
    res = balsi.simulate(_ball(), [1.0, 0.0], 0.9 * t_star, events=[_bounce(0.5)])
    assert res.status == "complete" and res.x[0].min() > -1e-9


def test_events_whose_resets_leave_the_guard_crossed_are_not_zeno():
    # x = 0.5 + t: -sin(pi x) crosses upwards at x = 1, 3, 5, 7; each reset counts (the guard
    # stays on its crossing side after it, and moves on): equal intervals, no accumulation.
    clock = ct.nlsys(lambda t, x, u, p: [1.0, 0.0], None, states=["x", "n"], outputs=["x", "n"], inputs=0,
                     name="clock")
    tick = StateEvent("tick", lambda t, x, u, p: -math.sin(math.pi * x[0]), lambda t, x, u, p: [x[0], x[1] + 1],
                      direction=1)
    res = balsi.simulate(clock, [0.5, 0.0], 7.0, events=[tick], max_step=0.1)
    assert res.status == "complete" and res.x[1, -1] == 4.0
    np.testing.assert_allclose(res.events.times, [0.5, 2.5, 4.5, 6.5], atol=1e-9)


def _ticks(rate):  # type: ignore[no-untyped-def]
    """A clock x' = rate(t) and a counter n; -sin(pi x) crosses upwards at x = 1, 3, 5, ... and
    each crossing counts (the reset leaves the guard on its crossing side and it moves on)."""
    clock = ct.nlsys(lambda t, x, u, p: [rate(t), 0.0], None, states=["x", "n"], outputs=["x", "n"], inputs=0,
                     name="clock")
    tick = StateEvent("tick", lambda t, x, u, p: -math.sin(math.pi * x[0]), lambda t, x, u, p: [x[0], x[1] + 1],
                      direction=1)
    return clock, tick


def test_ever_faster_events_that_do_not_accumulate_are_not_zeno():
    # x = t²: crossings at t_k = sqrt(2k - 1), every interval shorter than the one before,
    # but they never accumulate (the sum of the intervals diverges).
    clock, tick = _ticks(lambda t: 2.0 * t)
    res = balsi.simulate(clock, [0.0, 0.0], 6.0, events=[tick], max_step=0.01)
    expected = np.sqrt(2.0 * np.arange(1, 19) - 1.0)  # 2k - 1 <= 36
    assert res.status == "complete" and res.x[1, -1] == len(expected)
    np.testing.assert_allclose(res.events.times, expected, rtol=0, atol=1e-8)


@pytest.mark.parametrize("backend", ["python", pytest.param("compiled", marks=pytest.mark.slow)])
def test_ever_faster_kernel_events_are_counted_on_both_backends(backend):
    from support.kernel_blocks import accelerating_ticks

    res = balsi.simulate(accelerating_ticks(), [0.0, 0.0, 0.0], 6.0, max_step=0.01, backend=backend)
    expected = np.sqrt(2.0 * np.arange(1, 19) - 1.0)
    assert res.stats["backend"] == backend
    assert res.status == "complete" and res.x[2, -1] == len(expected)
    np.testing.assert_allclose(res.events.times, expected, rtol=0, atol=1e-6)


def test_events_accumulating_beyond_the_horizon_run_to_the_horizon():
    # x = -log2(1 - t/2): crossings at t_k = 2 (1 - 2^-(2k-1)), intervals shrinking by 1/4
    # towards an accumulation at t = 2, after the horizon 1.999 (x(1.999) ≈ 10.97: 5 crossings).
    clock, tick = _ticks(lambda t: 1.0 / ((2.0 - t) * math.log(2.0)))
    res = balsi.simulate(clock, [0.0, 0.0], 1.999, events=[tick], max_step=0.01)
    expected = 2.0 * (1.0 - 2.0 ** -(2.0 * np.arange(1, 6) - 1.0))
    assert res.status == "complete" and res.x[1, -1] == 5.0
    np.testing.assert_allclose(res.events.times, expected, rtol=0, atol=1e-8)


def test_a_nan_guard_is_an_error_naming_the_block_and_the_event():
    ev = StateEvent("level", lambda t, x, u, p: math.nan if t > 0.3 else x[0] - 10.0, direction=1)
    blk = balsi.core.HybridIOSystem(lambda t, x, u, p: np.ones(1), None, states=["x"], outputs=["x"], inputs=[],
                                    name="tank", events=[ev])
    # (seen at the end of the first step past t = 0.3, where the simulator evaluates guards)
    with pytest.raises(CallbackError, match=r"guard of event 'level' of block 'tank' returned NaN at t=0\.\d+") as info:
        balsi.simulate(blk, [0.0], 1.0)
    partial = info.value.partial
    assert partial is not None and partial.status == "stopped" and partial.t[-1] < 1.0


@pytest.mark.parametrize("where", ["update", "output"])
def test_a_block_that_raises_names_itself_with_the_partial_result(where):
    def boom(t, x, u, p):  # type: ignore[no-untyped-def]
        if t > 0.5:
            return 1.0 / 0.0
        return -x if where == "update" else x

    upd = boom if where == "update" else (lambda t, x, u, p: -x)
    out = boom if where == "output" else None
    bad = ct.nlsys(upd, out, states=["x"], outputs=["y"], inputs=0, name="bad")
    with pytest.raises(CallbackError, match=rf"block 'bad': its {where} function raised ZeroDivisionError at t=0\.5") \
            as info:
        balsi.simulate(bad, [1.0], 1.0)
    assert isinstance(info.value.__cause__, ZeroDivisionError)
    partial = info.value.partial
    assert partial.status == "stopped" and 0.0 < partial.t[-1] <= 0.5 + 1e-12
    np.testing.assert_allclose(partial.x[0], np.exp(-partial.t), rtol=1e-6)  # what was computed is right


@pytest.mark.parametrize("part", ["guard", "reset"])
def test_an_event_callback_that_raises_names_the_event(part):
    def boom(t, x, u, p):  # type: ignore[no-untyped-def]
        raise KeyError("gain")

    guard = boom if part == "guard" else (lambda t, x, u, p: x[0] - 0.5)
    reset = boom if part == "reset" else None
    clock = ct.nlsys(lambda t, x, u, p: [1.0], None, states=["x"], outputs=["x"], inputs=0, name="clock")
    with pytest.raises(CallbackError, match=rf"the {part} of event 'e' \(diagram level\) raised KeyError") as info:
        balsi.simulate(clock, [0.0], 1.0, events=[StateEvent("e", guard, reset, direction=1)])
    assert isinstance(info.value.__cause__, KeyError) and info.value.partial is not None


def test_a_timed_event_that_cannot_advance_is_an_error():
    clock = ct.nlsys(lambda t, x, u, p: [1.0], None, states=["x"], outputs=["x"], inputs=0, name="clock")
    tiny = TimedEvent("tiny", lambda t, x, u, p: t + 1e-20 if t + 1e-20 > t else math.nextafter(t, math.inf))
    with pytest.raises(ZenoError, match="timed event 'tiny' .* does not advance past t=0"):
        balsi.simulate(clock, [0.0], 1.0, events=[tiny])


def test_an_identifier_period_far_too_small_is_an_error_not_a_silent_run():
    case = load_scenario("pendulum").replace({"identifier.period": 1e-20, "simulation.horizon": 1.0}).build()
    with pytest.raises(ZenoError, match="timed event 'period' of block 'identifier'"):
        balsi.simulate(case)
