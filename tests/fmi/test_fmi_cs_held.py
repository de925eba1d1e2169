"""A co-simulation block's held inputs and Hermite signals, and the exact identifier they give."""

from __future__ import annotations

import numpy as np
import pytest

import balsi
from balsi.core.errors import InvalidArgumentError
from balsi.fmi import load
from balsi.identify import BaLSIIdentifier, MomentumRegression
from balsi.models import TwoLinkArm
from balsi.scenario import load_scenario
from balsi.scenario.build import sampled_signals

from support.fmi_fixtures import comm_samples, fmus  # noqa: F401 - pytest fixture

NAMES = ["q1", "q2", "qd1", "qd2"]
PAIRS = {"q1": "qd1", "q2": "qd2"}
X0 = [np.pi / 2 + 0.2, 0.3, 0.0, 0.0]  # near the hanging equilibrium


def torque(t):
    return np.array([np.sin(3.0 * t), 0.5 * np.cos(2.0 * t)])


def _interior(h, horizon):
    """Two instants inside every step (never on a communication point)."""
    k = np.arange(int(round(horizon / h)))
    return np.sort(np.concatenate([(k + 0.3) * h, (k + 0.8) * h]))


def _cs(path, h, horizon, t_eval):
    with load(path, "cs", step=h, start_values=dict(zip(NAMES, X0)), derivatives=PAIRS, name="arm") as block:
        res = balsi.simulate(block, None, horizon, inputs=torque, t_eval=t_eval)
    return block, res


def _zoh_truth(h, horizon, t_eval):
    """The Python arm driven by the same held torque, solved tightly (an independent plant)."""
    hold = lambda t: torque(np.floor(t / h + 1e-9) * h)  # noqa: E731
    res = balsi.simulate(TwoLinkArm().plant(), X0, horizon, inputs=hold, t_eval=t_eval,
                         events=[balsi.core.periodic_event("sample", h)], rtol=1e-12, atol=1e-13)
    return comm_samples(res, t_eval, NAMES)


@pytest.mark.parametrize("v", ["2.0", "3.0"])
def test_held_inputs_are_what_the_fmu_reports_it_applied(fmus, v):  # noqa: F811
    """tau_held inside a step is the input at the step's start; the FMU's own tau_applied,
    published at the step's end, says the same (the FMU's C, not balsi's bookkeeping)."""
    h, horizon = 0.02, 0.4
    t = _interior(h, horizon)
    block, res = _cs(fmus.path("TwoLinkArm", v), h, horizon, t)
    assert block.held_inputs == {"tau1": "tau1_held", "tau2": "tau2_held"}
    held = comm_samples(res, t, ["tau1_held", "tau2_held"])
    np.testing.assert_array_equal(held, torque(np.floor(t / h + 1e-9) * h))
    ends = h * np.arange(1, int(round(horizon / h)) + 1)
    with load(fmus.path("TwoLinkArm", v), "cs", step=h, start_values=dict(zip(NAMES, X0))) as plain:
        ref = balsi.simulate(plain, None, horizon, inputs=torque, t_eval=ends)
    applied = comm_samples(ref, ends, ["tau1_applied", "tau2_applied"])
    np.testing.assert_array_equal(applied, held[:, ::2])
    assert np.ptp(held[0]) > 0.5  # the torque really varies


def test_hermite_signals_follow_the_plant_between_points_to_fourth_order(fmus):  # noqa: F811
    horizon = 1.0
    err = {}
    for h in (0.04, 0.02):
        t = _interior(h, horizon)
        _, res = _cs(fmus.path("TwoLinkArm", "2.0"), h, horizon, t)
        truth = _zoh_truth(h, horizon, t)
        smooth = comm_samples(res, t, [f"{n}_hermite" for n in NAMES])
        held = comm_samples(res, t, NAMES)
        err[h] = np.abs(smooth - truth).max(axis=1)
        assert np.abs(held - truth).max() > 1e3 * err[h].max()  # the sampled outputs are far off
    assert err[0.02][:2].max() <= 1e-6 and err[0.02][2:].max() <= 1e-4  # q to O(h⁴), q̇ to O(h³)
    assert err[0.04][:2].max() / err[0.02][:2].max() >= 12.0  # 16 per halving (FMU's RK4 aside)
    assert err[0.04][2:].max() / err[0.02][2:].max() >= 6.0  # 8 per halving


def test_derivatives_and_signals_are_checked(fmus):  # noqa: F811
    path = fmus.path("TwoLinkArm", "2.0")
    with pytest.raises(InvalidArgumentError, match="derivatives: expected output signal names"):
        load(path, "cs", step=1e-3, derivatives={"q1": "nope"})
    with pytest.raises(InvalidArgumentError, match="each output in one pair only"):
        load(path, "cs", step=1e-3, derivatives={"q1": "qd1", "qd1": "q2"})
    with pytest.raises(InvalidArgumentError, match="derivatives: expected None for interface='me'"):
        load(path, "me", derivatives=PAIRS)
    with pytest.raises(InvalidArgumentError, match="derivatives: expected a mapping"):
        load(path, "cs", step=1e-3, derivatives=["q1"])
    with pytest.raises(InvalidArgumentError, match="would be named twice"):
        load(path, "cs", step=1e-3, rename={"tau1_applied": "tau1_held"})
    arm = TwoLinkArm()
    reg = MomentumRegression(arm)
    with pytest.raises(InvalidArgumentError, match="signals: expected keys among the measured signals"):
        BaLSIIdentifier(reg, arm.base_parameters(), signals={"e_q1": "x"})
    with pytest.raises(InvalidArgumentError, match="signals: expected distinct input names"):
        BaLSIIdentifier(reg, arm.base_parameters(), signals={"tau1": "tau2"})
    with pytest.raises(InvalidArgumentError, match="signals.tau1: expected a non-empty signal name"):
        BaLSIIdentifier(reg, arm.base_parameters(), signals={"tau1": 3})
    with load(path, "me") as me:
        assert sampled_signals(me, arm) == {}


def _paper_cs(backend, horizon):
    sc = load_scenario("paper-fmu").replace("plant.interface", "cs").replace("plant.step", 1e-3)
    return sc.replace("simulation.horizon", horizon).replace("simulation.backend", backend).build()


@pytest.mark.slow
@pytest.mark.parametrize("backend", ["python", "compiled"])
def test_co_simulation_paper_case_identifies_exactly(fmus, backend):  # noqa: F811
    """The acceptance of the exact loop: |θ̂ − θ| ≤ 1e-6 at h = 1e-3 at every update (it was 1.7e-2)."""
    case = _paper_cs(backend, 7.0)  # the trigger (1.749 s) and the first period (6.749 s)
    assert case.estimator_block.input_labels[:6] == [
        "q1_hermite", "q2_hermite", "qd1_hermite", "qd2_hermite", "tau1_held", "tau2_held"]
    res = balsi.simulate(case.system, case.x0, case.horizon, t_eval=case.t_eval, options=case.solver)
    assert res.stats["backend"] == backend
    updates = [e for e in res.events if e.kind in ("trigger", "period")]
    assert [e.kind for e in updates] == ["trigger", "period"]
    for e in updates:
        assert np.abs(np.asarray(e.info["theta_after"]) - case.theta_true).max() <= 1e-6
    assert updates[0].info["changed"]
