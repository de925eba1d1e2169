"""Co-simulation FMUs on the compiled backend: communication points run in compiled code."""

from __future__ import annotations

import control as ct
import numpy as np
import pytest

import balsi
from balsi.core.errors import EventRateError
from balsi.fmi import load

from support.fmi_fixtures import fmus  # noqa: F401 - the session fixture
from support.kernel_blocks import watched_filter


def loop(path, h):  # type: ignore[no-untyped-def]
    ball = load(path, "cs", step=h, name="ball")
    filt = watched_filter("h", tau=0.05, level=0.5)
    return ball, ct.interconnect([ball, filt], inputs=[], outputs=["h", "x_filtered"], name="watch")


@pytest.mark.parametrize("v", ["2.0", "3.0"])
def test_co_simulation_points_run_compiled_with_the_python_paths_log_and_samples(fmus, v):  # noqa: F811
    ball, sys = loop(fmus.path("BouncingBall", v), 1e-2)
    with ball:
        grid = np.linspace(0.0, 2.0, 81)
        comp = balsi.simulate(sys, None, 2.0, t_eval=grid, backend="compiled")
        ref = balsi.simulate(sys, None, 2.0, t_eval=grid, backend="python")
    assert comp.stats["backend"] == "compiled"
    names = [(e.name, e.block) for e in ref.events]
    assert [(e.name, e.block) for e in comp.events] == names
    assert sum(n == "step" for n, _ in names) == 200  # 0.01 ... 2.0 (the initializer takes the one at 0)
    assert sum(n == "level" for n, _ in names) >= 1
    np.testing.assert_allclose([e.t for e in comp.events], [e.t for e in ref.events], rtol=0, atol=1e-9)
    np.testing.assert_allclose(comp.t, ref.t, rtol=0, atol=1e-9)
    np.testing.assert_allclose(comp.x, ref.x, rtol=0, atol=1e-7)
    np.testing.assert_allclose(comp.outputs, ref.outputs, rtol=0, atol=1e-7)
    for ec, er in zip(comp.events, ref.events):
        np.testing.assert_allclose(ec.x_after, er.x_after, rtol=0, atol=1e-7)
    # The filtered height obeys x' = (h - x)/tau with h held: x steps exactly between points.
    a = np.exp(-1e-2 / 0.05)
    k = [i for i, e in enumerate(comp.events) if e.name == "step"][5]
    e0, e1 = comp.events[k], comp.events[k + 2]
    h_held, x_start = e0.x_after[0], e0.x_after[-2]
    assert e1.t == pytest.approx(e0.t + 1e-2)
    assert e1.x_before[-2] == pytest.approx(h_held + (x_start - h_held) * a, abs=1e-8)


def test_every_step_recorded_without_t_eval(fmus):  # noqa: F811
    ball, sys = loop(fmus.path("BouncingBall", "2.0"), 5e-2)
    with ball:
        comp = balsi.simulate(sys, None, 1.0, backend="compiled")
        ref = balsi.simulate(sys, None, 1.0, backend="python")
    assert [e.name for e in comp.events] == [e.name for e in ref.events]
    # every communication point appears twice (x- and x+) on both paths
    for res in (comp, ref):
        points = [e.t for e in res.events if e.name == "step"]
        assert all(np.count_nonzero(res.t == tp) == 2 for tp in points)
    np.testing.assert_allclose(comp.x[:, -1], ref.x[:, -1], rtol=0, atol=1e-7)


def test_event_rate_limit_stops_both_paths_at_the_same_communication_point(fmus):  # noqa: F811
    # Two events (publish, step) per 10 ms point: 41 within 0.2 s break a limit of 40. The
    # compiled driver hands its points over in batches; the limit must still stop the run at
    # the same event as the Python path's one-by-one check, with the same partial log.
    ball, sys = loop(fmus.path("BouncingBall", "2.0"), 1e-2)
    stopped = {}
    with ball:
        for backend in ("python", "compiled"):
            with pytest.raises(EventRateError) as info:
                balsi.simulate(sys, None, 2.0, backend=backend, max_window_events=40, event_window=0.2)
            stopped[backend] = info.value
    ref, comp = stopped["python"], stopped["compiled"]
    assert str(comp) == str(ref)
    log_ref, log_comp = ref.partial.events, comp.partial.events
    assert len(log_comp) == len(log_ref) == 41
    assert [e.name for e in log_comp] == [e.name for e in log_ref]
    np.testing.assert_allclose([e.t for e in log_comp], [e.t for e in log_ref], rtol=0, atol=1e-12)
    for ec, er in zip(log_comp, log_ref):
        np.testing.assert_allclose(ec.x_before, er.x_before, rtol=0, atol=1e-7)
        np.testing.assert_allclose(ec.x_after, er.x_after, rtol=0, atol=1e-7)


def test_a_diagram_of_held_states_only_runs_compiled(fmus):  # noqa: F811
    """A co-simulation FMU and a static block: nothing for CVODE to integrate (a dummy state)."""
    from balsi.core import BlockKernel, HybridIOSystem

    ball = load(fmus.path("BouncingBall", "2.0"), "cs", step=1e-2, name="ball")
    gain = HybridIOSystem(
        None, lambda t, x, u, p: np.array([3.0 * (2.0 - u[0])]), inputs=["h"], outputs=["g"], name="gain",
        feedthrough=True, kernel=BlockKernel(output="support.kernel_blocks:gain_output", params=[3.0, 2.0]),
    )
    sys = ct.interconnect([ball, gain], inputs=[], outputs=["h", "g"], name="held_only")
    with ball:
        comp = balsi.simulate(sys, None, 1.0, t_eval=np.linspace(0.0, 1.0, 11), backend="compiled")
        ref = balsi.simulate(sys, None, 1.0, t_eval=np.linspace(0.0, 1.0, 11), backend="python")
    assert comp.stats["backend"] == "compiled"
    assert [(e.t, e.name) for e in comp.events] == [(e.t, e.name) for e in ref.events]
    np.testing.assert_array_equal(comp.x, ref.x)  # held values: copied, never integrated
    np.testing.assert_allclose(comp.outputs[1], 3.0 * (2.0 - comp.outputs[0]), rtol=0, atol=1e-15)



def test_the_paper_loop_with_a_co_simulation_arm_runs_its_points_compiled_as_the_python_path():
    """The compiled driver steps the arm FMU itself (every output real): 2500 points, the
    first 1745 of them in one batch that the event log takes over without a copy."""
    from balsi.hybrid.compiled.cvode_integrator import CS_CHUNK
    from balsi.scenario import load_scenario

    case = load_scenario("paper-fmu").replace(
        {"plant.interface": "cs", "plant.step": 1e-3, "simulation.horizon": 2.5}).build()
    comp = balsi.simulate(case, backend="compiled")
    ref = balsi.simulate(case, backend="python")
    assert "compiled code" in comp.stats["backend_reason"]  # the points did not go through Python
    # DOPRI5 carries its step across the points: about one step per 1 ms interval, where
    # CVODE restarted at first order and took about five
    assert "DOPRI5" in comp.stats["backend_reason"]
    assert comp.stats["n_steps"] <= 1.1 * 2500
    assert [(e.name, e.block) for e in comp.events] == [(e.name, e.block) for e in ref.events]
    points = [e for e in comp.events if e.name == "step"]
    assert len(points) == 2500 and 2 * 1745 > CS_CHUNK // 4
    np.testing.assert_allclose([e.t for e in comp.events], [e.t for e in ref.events], rtol=0, atol=1e-9)
    updates = [(c, r) for c, r in zip(comp.events, ref.events) if "theta_after" in r.info]
    assert [c.name for c, _ in updates] == ["trigger"]
    for c, r in updates:
        scale = np.linalg.norm(r.info["theta_after"])
        assert np.linalg.norm(c.info["theta_after"] - r.info["theta_after"]) <= 1e-10 * scale
    for ec, er in zip(comp.events, ref.events):  # every point's x- and x+, the batches' included
        np.testing.assert_allclose(ec.x_before, er.x_before, rtol=0, atol=1e-7)
        np.testing.assert_allclose(ec.x_after, er.x_after, rtol=0, atol=1e-7)
    np.testing.assert_allclose(comp.t, ref.t, rtol=0, atol=1e-9)
    np.testing.assert_allclose(comp.x, ref.x, rtol=0, atol=1e-7)
    # the outputs of every sample, x- at each point included (the driver takes those from the
    # last stage's evaluation)
    scale = np.maximum(np.abs(ref.outputs).max(axis=0, keepdims=True), 1.0)
    np.testing.assert_allclose(comp.outputs / scale, ref.outputs / scale, rtol=0, atol=1e-7)


def test_the_event_rate_limit_cuts_a_compiled_batch_where_the_python_path_stops():
    """The arm's points run in compiled code and reach Python as a batch: the limit must stop
    the run at the same event, with the same partial log, as the one-by-one check."""
    from balsi.scenario import load_scenario

    case = load_scenario("paper-fmu").replace(
        {"plant.interface": "cs", "plant.step": 1e-3, "simulation.horizon": 1.0}).build()
    stopped = {}
    for backend in ("python", "compiled"):
        with pytest.raises(EventRateError) as info:
            balsi.simulate(case, backend=backend, max_window_events=40, event_window=0.0201)
        stopped[backend] = info.value
    ref, comp = stopped["python"], stopped["compiled"]
    assert str(comp) == str(ref)
    log_ref, log_comp = ref.partial.events, comp.partial.events
    assert len(log_comp) == len(log_ref) == 41
    for ec, er in zip(log_comp, log_ref):
        assert (ec.name, ec.t) == (er.name, pytest.approx(er.t, abs=1e-12))
        np.testing.assert_allclose(ec.x_after, er.x_after, rtol=0, atol=1e-7)


def test_an_implicit_method_keeps_the_points_of_a_co_simulation_plant_in_the_event_loop():
    """DOPRI5 is explicit: with BDF the points are Python events and CVODE BDF integrates."""
    from balsi.scenario import load_scenario

    case = load_scenario("paper-fmu").replace(
        {"plant.interface": "cs", "plant.step": 1e-3, "simulation.horizon": 0.2}).build()
    comp = balsi.simulate(case, backend="compiled", method="BDF")
    assert comp.stats["backend"] == "compiled"
    assert "DOPRI5" not in comp.stats["backend_reason"]
    assert "CVODE BDF" in comp.stats["backend_reason"]
    fast = balsi.simulate(case, backend="compiled")
    assert [(e.name, e.t) for e in comp.events] == [(e.name, e.t) for e in fast.events]
    np.testing.assert_allclose(comp.x[:, -1], fast.x[:, -1], rtol=0, atol=1e-6)
