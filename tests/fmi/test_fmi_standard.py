"""The standard's behaviours as the reference importers show them: termination, completedIntegratorStep.

Test FMUs (``fmus/testing``): ``Terminator`` (falls from h0 and asks to terminate on
landing, t* = sqrt(2 h0 / g)); ``StepWatchdog`` (x' = -a x only while the last
completedIntegratorStep is at most ``window`` old, else x' = 0).
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from fmpy import simulate_fmu

import balsi
from balsi.fmi import cosimulate, load
from balsi.fmi.capabilities import read_capabilities

from support.fmi_fixtures import VERSIONS, fmus  # noqa: F401 - pytest fixture

T_LAND = math.sqrt(2.0 * 1.0 / 9.81)


def terminate_record(res):
    recs = [e for e in res.events if e.kind == "fmu_terminate"]
    assert len(recs) == 1
    return recs[0]


@pytest.mark.parametrize("v", VERSIONS)
def test_model_exchange_termination_ends_the_run_with_the_result_so_far(fmus, v):
    with load(fmus.path("Terminator", v), "me", name="body") as body:
        res = balsi.simulate(body, horizon=2.0, rtol=1e-10, atol=1e-12)
    rec = terminate_record(res)
    assert abs(rec.t - T_LAND) <= 1e-9 and abs(res.t[-1] - T_LAND) <= 1e-9  # ended there, not at 2 s
    assert "Terminator" in rec.info["reason"] and "terminate" in rec.info["reason"]
    h = res.output("h")
    assert np.allclose(h, 1.0 - 0.5 * 9.81 * res.t**2, atol=1e-8)  # the result so far is right


@pytest.mark.parametrize("v", VERSIONS)
def test_co_simulation_termination_ends_at_the_last_communication_point(fmus, v):
    h = 0.01
    with load(fmus.path("Terminator", v), "cs", name="body", step=h) as body:
        res = balsi.simulate(body, horizon=2.0)
    rec = terminate_record(res)
    t_k = math.floor(T_LAND / h) * h  # doStep(t_k, h) contains the landing
    assert abs(rec.t - t_k) <= 1e-9 and res.t[-1] <= t_k + 1e-9
    assert "t=" in rec.info["reason"]
    # fmpy's own master agrees on where the FMU stopped
    ref = simulate_fmu(str(fmus.path("Terminator", v)), fmi_type="CoSimulation", stop_time=2.0, output_interval=h)
    assert ref["time"][-1] <= t_k + h + 1e-9


def test_balsi_master_returns_the_result_so_far_on_termination(fmus):
    res = cosimulate({"body": fmus.path("Terminator", "3.0")}, 2.0, 0.01)
    assert res.stop_reason is not None and "body" in res.stop_reason
    assert res.time[-1] <= T_LAND + 0.01 and res.time.size == res["body.h"].size


@pytest.mark.parametrize("v", VERSIONS)
def test_completed_integrator_step_after_every_accepted_step(fmus, v):
    path = fmus.path("StepWatchdog", v)
    with load(path, "me", name="w") as block:
        assert block.instance.needs_completed_step
        res = balsi.simulate(block, horizon=5.0, rtol=1e-9, atol=1e-12, max_step=0.05)
        vr = block.instance.variables["n_completed"].valueReference
        n_completed = int((block.instance._fmu.getInteger if v == "2.0" else block.instance._fmu.getInt32)([vr])[0])
    x = res.output("x")
    assert np.max(np.abs(x - np.exp(-res.t))) <= 1e-7  # without the calls x freezes after 0.5 s: error 0.6
    # one call per accepted step except the last (nothing evaluates past the end)
    assert res.stats["n_steps"] - 1 <= n_completed <= res.stats["n_steps"]
    # the FMU really needs them: with the calls swallowed, x freezes after `window`
    with load(path, "me", name="w") as block:
        block.instance.completed_step = lambda: (False, False)
        res = balsi.simulate(block, horizon=5.0, rtol=1e-9, atol=1e-12, max_step=0.05)
    assert np.max(np.abs(res.output("x") - np.exp(-res.t))) >= 0.5


def test_capabilities_are_read_for_both_standards(fmus, tmp_path):
    """fmpy leaves FMI 3.0's flags at False; balsi reads them from the XML."""
    from balsi.fmi.safety import extract_fmu

    for v in VERSIONS:
        for model, needs, dd in (("StepWatchdog", True, False), ("TwoLinkArm", False, True)):
            fmu = extract_fmu(fmus.path(model, v), "me")
            try:
                caps = read_capabilities(fmu.directory / "modelDescription.xml", "me")
            finally:
                fmu.cleanup()
            assert (caps.needs_completed_integrator_step, caps.provides_directional_derivatives) == (needs, dd)


def test_a_step_that_does_not_fit_the_horizon_is_refused(fmus):
    from balsi.core import InvalidArgumentError

    with pytest.raises(InvalidArgumentError, match=r"the communication step 0.3 does not fit the horizon \[0, 1\]"):
        cosimulate({"body": fmus.path("Terminator", "2.0")}, 1.0, 0.3)
