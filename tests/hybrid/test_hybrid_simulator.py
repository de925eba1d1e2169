"""The simulator without events against python-control, and its inputs, outputs and errors."""

import math

import control as ct
import numpy as np
import pytest

import balsi
from balsi.core import HybridIOSystem, StateEvent
from balsi.hybrid import FlatDiagram, HybridResponse, initial_state


def diagram_with_everything():
    """Feedthrough chains, a StateSpace block, summing with gains, a nested diagram, inputs."""
    plant = ct.nlsys(lambda t, x, u, p: [x[1], -p.get("k", 2.0) * math.sin(x[0]) - 0.3 * x[1] + u[0]],
                     lambda t, x, u, p: [x[0], x[1]], inputs=["u"], states=["th", "w"], outputs=["th", "w"],
                     name="plant", params={"k": 2.0})
    filt = ct.ss([[-3.0]], [[3.0]], [[1.0]], [[0.5]], inputs=["th"], outputs=["thf"], states=["xf"], name="filt")
    gain = ct.nlsys(None, lambda t, x, u, p: [-4.0 * u[0] - 1.5 * u[1]], inputs=["e", "w"], outputs=["v"], name="gain")
    sat = ct.nlsys(None, lambda t, x, u, p: [math.tanh(u[0])], inputs=["v"], outputs=["usat"], name="sat")
    inner = ct.interconnect([gain, sat], inputs=["e", "w"], outputs=["usat"], name="inner")
    sys = ct.interconnect(
        [plant, filt, inner],
        connections=[["inner.e", "filt.thf"], ["inner.w", "plant.w"], ["plant.u", "inner.usat"]],
        inplist=[["inner.e"], ["plant.u"]],
        inputs=["r", "d"],
        outlist=["plant.th", "plant.w", "inner.usat"],
        outputs=["th", "w", "u"],
        check_unused=False,
    )
    return sys


@pytest.mark.slow
def test_matches_input_output_response_without_events():
    sys = diagram_with_everything()
    T = np.linspace(0.0, 8.0, 161)
    u = lambda t: np.array([-0.5 if t < 4 else 0.3, 0.2 * math.sin(3 * t)])  # noqa: E731
    U = np.array([u(t) for t in T]).T
    x0 = [0.8, 0.0, 0.0]
    ref = ct.input_output_response(sys, T, U, x0, solve_ivp_method="DOP853",
                                   solve_ivp_kwargs={"rtol": 1e-11, "atol": 1e-12, "max_step": 0.05})
    ours = balsi.simulate(sys, x0, 8.0, t_eval=T, inputs=lambda t: np.interp(t, T, U[0]) * np.array([1, 0])
                          + np.interp(t, T, U[1]) * np.array([0, 1]), rtol=1e-11, atol=1e-12, max_step=0.05)
    np.testing.assert_allclose(ours.x, ref.x, atol=1e-7)
    np.testing.assert_allclose(ours.y, ref.y, atol=1e-7)
    np.testing.assert_allclose(ours.u, ref.u, atol=1e-12)


def test_paper_loop_without_events_matches_input_output_response():
    case = balsi.cases.paper(identify=False, horizon=5.0)
    T = np.linspace(0, 5, 51)
    ref = ct.input_output_response(case.system, T, 0, case.x0, solve_ivp_method="DOP853",
                                   solve_ivp_kwargs={"rtol": 1e-10, "atol": 1e-12})
    ours = balsi.simulate(case, t_eval=T, rtol=1e-10, atol=1e-12)
    np.testing.assert_allclose(ours.y, ref.y, atol=1e-7)


def test_each_block_output_is_evaluated_once_per_derivative():
    calls = {"n": 0}

    def out(t, x, u, p):
        calls["n"] += 1
        return [2.0 * u[0]]

    plant = ct.nlsys(lambda t, x, u, p: [-x[0] + u[0]], None, inputs=["u"], states=["x"], outputs=["x"], name="p")
    k = ct.nlsys(None, out, inputs=["x"], outputs=["y"], name="k")
    k2 = ct.nlsys(None, lambda t, x, u, p: [-u[0]], inputs=["y"], outputs=["u"], name="k2")
    d = FlatDiagram(ct.interconnect([plant, k, k2], inputs=[], outputs=["x"]))
    calls["n"] = 0
    d.derivative(0.0, np.array([1.0]), np.zeros(0))
    assert calls["n"] == 1
    np.testing.assert_allclose(d.derivative(0.0, np.array([1.0]), np.zeros(0)), [-3.0])


def test_block_level_cycle_without_a_signal_loop_is_resolved():
    # A's output a2 depends on B, B depends on A's a1 (a function of A's state only).
    a = ct.nlsys(lambda t, x, u, p: [-x[0] + u[0]], lambda t, x, u, p: [x[0], 3.0 * u[0]],
                 inputs=["b"], states=["xa"], outputs=["a1", "a2"], name="A")
    b = ct.nlsys(None, lambda t, x, u, p: [-2.0 * u[0]], inputs=["a1"], outputs=["b"], name="B")
    sys = ct.interconnect([a, b], inputs=[], outputs=["a1", "a2"])
    ours = balsi.simulate(sys, [1.0], 2.0, t_eval=[0, 1, 2])
    np.testing.assert_allclose(ours.y[0], np.exp(-3 * np.array([0, 1, 2])), rtol=1e-8)
    np.testing.assert_allclose(ours.y[1], -6 * ours.y[0], rtol=1e-8)


def test_algebraic_loop_is_an_error():
    a = ct.nlsys(None, lambda t, x, u, p: [0.5 * u[0] + 1.0], inputs=["b"], outputs=["a"], name="A")
    b = ct.nlsys(None, lambda t, x, u, p: [math.sin(u[0])], inputs=["a"], outputs=["b"], name="B")
    x = ct.nlsys(lambda t, x, u, p: [u[0]], None, inputs=["a"], states=["x"], outputs=["x"], name="X")
    sys = ct.interconnect([a, b, x], inputs=[], outputs=["x"], check_unused=False)
    with pytest.raises(balsi.AlgebraicLoopError, match="does not settle"):
        balsi.simulate(sys, [0.0], 1.0)


def test_params_reach_the_blocks():
    blk = ct.nlsys(lambda t, x, u, p: [-p["rate"] * x[0]], None, inputs=[], states=["x"], outputs=["x"],
                   name="decay", params={"rate": 1.0})
    res = balsi.simulate(blk, [1.0], 1.0, t_eval=[0.0, 1.0], params={"rate": 3.0})
    assert res.x[0, -1] == pytest.approx(math.exp(-3.0), rel=1e-8)


def test_result_is_a_time_response_with_pandas_and_plot():
    res = balsi.simulate(balsi.cases.paper(horizon=3.0))
    assert isinstance(res, ct.TimeResponseData) and isinstance(res, HybridResponse)
    df = res.to_pandas()
    assert {"time", "q1", "tau1", "a1_hat"} <= set(df.columns)
    assert len(df) == res.t.size
    res.plot()
    ev = res.events.to_pandas()
    assert list(ev["kind"]) == ["trigger"]
    assert {"rank", "theta_before", "theta_after", "V", "threshold"} <= set(ev.columns)
    assert res.stats["n_rhs"] > res.stats["n_steps"] > 0


def test_solver_steps_are_recorded_without_t_eval():
    res = balsi.simulate(ct.nlsys(lambda t, x, u, p: [-x[0]], None, states=["x"], outputs=["x"], inputs=0), [1.0], 2.0)
    assert res.t[0] == 0.0 and res.t[-1] == 2.0 and np.all(np.diff(res.t) > 0)
    np.testing.assert_allclose(res.x[0], np.exp(-res.t), rtol=1e-8)


def test_initial_state_from_block_defaults_and_overrides():
    case = balsi.cases.paper()
    x0 = initial_state(case.system, {"plant": [0.0, math.pi / 6, -0.4, -0.1]})
    np.testing.assert_allclose(x0, case.x0)
    with pytest.raises(balsi.InvalidArgumentError, match="unknown blocks \\['robot'\\]"):
        initial_state(case.system, {"robot": [0, 0, 0, 0]})
    with pytest.raises(balsi.InvalidArgumentError, match="initial state of plant must have length 4"):
        initial_state(case.system, {"plant": [0, 0]})


def test_initializer_runs_at_each_simulation_start():
    case = balsi.cases.paper(horizon=2.5)
    r1, r2 = balsi.simulate(case), balsi.simulate(case)
    np.testing.assert_array_equal(r1.x, r2.x)
    assert r1.events[0].t == r2.events[0].t


def test_non_finite_state_is_reported():
    # x' = x^2, x(0) = 1 blows up at t = 1; x = 1e10 is reached at t = 1 - 1e-10.
    blow = ct.nlsys(lambda t, x, u, p: [x[0] ** 2], None, states=["x"], outputs=["x"], inputs=0, name="blow")
    match = r"diverged at t=(0\.9999|1\.0000).*max_state=1e\+10 \(x = "
    with pytest.raises(balsi.core.DivergenceError, match=match) as info:
        balsi.simulate(blow, [1.0], 2.0)
    assert info.value.partial.status == "stopped" and info.value.partial.t[-1] < 1.0
    with pytest.raises(balsi.SimulationError, match="non-finite|failed"):
        balsi.simulate(blow, [1.0], 2.0, max_state=math.inf)


@pytest.mark.parametrize(
    "kwargs, error, match",
    [
        ({"horizon": None}, balsi.InvalidArgumentError, "horizon is required"),
        ({"horizon": -1.0}, balsi.InvalidArgumentError, "horizon must be positive"),
        ({"method": "Euler"}, balsi.InvalidArgumentError, "method must be one of"),
        ({"t_eval": [0.0, 5.0]}, balsi.InvalidArgumentError, "t_eval must be increasing and within"),
        ({"x0": [1.0, 2.0]}, balsi.InvalidArgumentError, "x0 must have length 1"),
        ({"inputs": [1.0, 2.0]}, balsi.InvalidArgumentError, "inputs must have length 0"),
        ({"max_events_per_instant": 0}, balsi.InvalidArgumentError, "max_events_per_instant must be a positive int"),
        ({"rtol": -1.0}, balsi.InvalidArgumentError, "rtol must be positive and finite"),
        ({"atol": float("nan")}, balsi.InvalidArgumentError, "atol must be positive and finite"),
        ({"solver": "DOP853"}, TypeError, "unexpected keyword argument.*solver"),
    ],
)
def test_simulate_argument_errors(kwargs, error, match):
    sys = ct.nlsys(lambda t, x, u, p: [-x[0]], None, states=["x"], outputs=["x"], inputs=0, name="lag")
    args = {"x0": [1.0], "horizon": 1.0} | kwargs
    with pytest.raises(error, match=match):
        balsi.simulate(sys, args.pop("x0"), args.pop("horizon"), **args)


def test_not_a_system():
    with pytest.raises(balsi.InvalidArgumentError, match="python-control I/O system or a case"):
        balsi.simulate("loop", [0.0], 1.0)


def test_hybrid_block_rejects_bad_declarations():
    with pytest.raises(balsi.InvalidArgumentError, match=r"held_states \['z'\] are not states"):
        HybridIOSystem(lambda t, x, u, p: x, None, states=["x"], outputs=["x"], inputs=0, held_states=["z"])
    with pytest.raises(balsi.InvalidArgumentError, match="default_state has length 2, expected 1"):
        HybridIOSystem(lambda t, x, u, p: x, None, states=["x"], outputs=["x"], inputs=0, default_state=[0, 0])
    with pytest.raises(balsi.InvalidArgumentError, match="events must be StateEvent or TimedEvent"):
        HybridIOSystem(lambda t, x, u, p: x, None, states=["x"], outputs=["x"], inputs=0, events=[1])  # type: ignore[list-item]


def test_duplicated_blocks_keep_their_events():
    ev = StateEvent("hit", lambda t, x, u, p: x[0] - 0.5, direction=1)
    blk = HybridIOSystem(lambda t, x, u, p: np.ones(1), None, states=["x"], outputs=["x"], inputs=[], name="c",
                         events=[ev])
    sys = ct.interconnect([blk, blk], inputs=[], outputs=["x"], check_unused=False, warn_duplicate=False)
    res = balsi.simulate(sys, [0.0, 0.25], 1.0)
    assert sorted((e.block, round(e.t, 9)) for e in res.events) == [("c", 0.5), ("c$copy", 0.25)]
