"""The compiled backend against the Python reference path on the scenarios users run.

Acceptance of the compiled path: the same events in the same order, event times to
1e-9 s, estimates after every update to 1e-10 relative, trajectories to the solver
tolerance; and the identification itself still right (estimates equal to the truth,
which neither path was told).
"""

from __future__ import annotations

import importlib.util

import numpy as np
import pytest

import balsi
from balsi.analysis.study import STUDY_BACKEND, RunSpec, ScenarioTask
from balsi.hybrid.compiled.cvode_integrator import TOLERANCE_FACTOR
from balsi.scenario import load_scenario


def both(case):  # type: ignore[no-untyped-def]
    comp = balsi.simulate(case, backend="compiled")
    ref = balsi.simulate(case, backend="python")
    assert comp.stats["backend"] == "compiled", comp.stats["backend_reason"]
    return comp, ref


def assert_same_run(comp, ref, *, traj_atol):  # type: ignore[no-untyped-def]
    assert [(e.name, e.block) for e in comp.events] == [(e.name, e.block) for e in ref.events]
    np.testing.assert_allclose([e.t for e in comp.events], [e.t for e in ref.events], rtol=0, atol=1e-9)
    updates = [(c, r) for c, r in zip(comp.events, ref.events) if "theta_after" in r.info]
    assert updates
    for c, r in updates:
        scale = np.linalg.norm(r.info["theta_after"])
        assert np.linalg.norm(c.info["theta_after"] - r.info["theta_after"]) <= 1e-10 * scale
        assert c.info["rank"] == r.info["rank"]
    assert comp.t.shape == ref.t.shape
    np.testing.assert_allclose(comp.t, ref.t, rtol=0, atol=1e-9)
    np.testing.assert_allclose(comp.x, ref.x, rtol=0, atol=traj_atol)
    np.testing.assert_allclose(comp.outputs, ref.outputs, rtol=0, atol=traj_atol * 10)


def test_paper_case():
    case = load_scenario("paper").build()
    comp, ref = both(case)
    assert_same_run(comp, ref, traj_atol=1e-7)
    first = comp.events[0]
    assert first.name == "trigger" and first.t == pytest.approx(1.7454252928593041, abs=1e-9)
    np.testing.assert_allclose(first.info["theta_after"], case.theta_true, rtol=0, atol=1e-9)


def test_pendulum():
    case = load_scenario("pendulum").build()
    comp, ref = both(case)
    assert_same_run(comp, ref, traj_atol=1e-7)
    np.testing.assert_allclose(comp.events[-1].info["theta_after"], case.theta_true, rtol=1e-9)


def test_noisy_pendulum():
    case = load_scenario("pendulum").replace({"noise.angle": 1e-3, "noise.rate": 1e-2,
                                              "identifier.update": "relaxed"}).build()
    comp, ref = both(case)
    assert_same_run(comp, ref, traj_atol=1e-7)


@pytest.mark.skipif(importlib.util.find_spec("pinocchio") is None, reason="needs pinocchio (balsi[robots])")
def test_urdf_robot():
    """The three-joint URDF arm. Its first update is rank-deficient (rank 7 of 12) and
    ill-conditioned, so sensitive to the integration error: there each path is held to a
    tight reference run (rtol 1e-12) instead of the other, and to its own bound. The Python
    path within 1e-8 (its first estimate was 2.5e-6 off before its moments were integrated
    at a thousandth of the tolerance and its events stepped to; now 3e-10). The compiled
    path runs every state at a thousandth of the tolerance and locates events on CVODE's
    interpolant, so its estimate is held to the perturbation bound cond(G) x that tolerance
    x |θ̂| (7e-7 at the first update): measured 1.2e-9, and 1.25e-8 once the compiled
    kernels' arithmetic was reordered (9.7e-10 at a tenth of the rtol, so integration error)."""
    case = load_scenario("three-link").replace("simulation.horizon", 6.0).build()
    comp, ref = both(case)
    tight = balsi.simulate(case, rtol=1e-12, atol=1e-14)
    assert [e.name for e in comp.events] == [e.name for e in ref.events] == [e.name for e in tight.events]
    np.testing.assert_allclose([e.t for e in comp.events], [e.t for e in ref.events], rtol=0, atol=1e-9)
    compiled_rtol = TOLERANCE_FACTOR * case.solver["rtol"]
    for c, r, t in zip(comp.events, ref.events, tight.events):
        theta = t.info["theta_after"]
        bounds = ((c, t.info["cond"] * compiled_rtol * np.linalg.norm(theta)), (r, 1e-8))
        for run, bound in bounds:
            err = np.linalg.norm(run.info["theta_after"] - theta)
            assert err <= bound and err <= run.info["sensitivity"]
    last = comp.events[-1]
    assert last.info["rank"] == case.theta_true.size
    np.testing.assert_allclose(last.info["theta_after"], case.theta_true, rtol=0, atol=1e-7)
    plant = slice(0, 2 * case.model.n_dof)
    err_c = np.max(np.abs(comp.x[plant, -1] - tight.x[plant, -1]))
    assert err_c <= max(np.max(np.abs(ref.x[plant, -1] - tight.x[plant, -1])), 1e-7)


def test_sweeps_and_tuning_take_the_fast_path_unless_the_scenario_says(monkeypatch):
    import balsi.hybrid.simulator as simulator

    seen = []
    real = simulator.simulate

    def spy(case, **kwargs):  # type: ignore[no-untyped-def]
        res = real(case, **kwargs)
        seen.append(res.stats["backend"])
        return res

    base = load_scenario("pendulum").replace("simulation.horizon", 2.0)
    real(base.build(), backend="compiled")  # auto runs a shape compiled once it is compiled on this machine
    monkeypatch.setattr(simulator, "simulate", spy)
    spec = RunSpec(0, (("controller.alpha", 2.0),))
    assert ScenarioTask.of(base)(spec)["status"] == "ok"
    assert ScenarioTask.of(base.replace("simulation.backend", "python"))(spec)["status"] == "ok"
    assert STUDY_BACKEND == "auto" and seen == ["compiled", "python"]
