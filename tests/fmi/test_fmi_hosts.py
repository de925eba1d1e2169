"""The controller FMU with hosts other than balsi's master: Jacobi, Gauss–Seidel both ways, libcosim.

The identifier integrates the torque the plant reports (``tau{1,2}_applied``) and
integrates Y_CG along the cubic Hermite interpolant of the samples, so the sampled
identification equations hold to O(h⁴) whatever the schedule. Measured (first update,
largest error of a1..a4 against the truth [3.34, 0.97, 1.2, 0]): 5.5e-9 at h = 1e-2,
5e-12 at h = 1e-3 and 1e-4 (rounding and the arm's internal integrator below that);
later updates keep the estimate (the data test of the exact update). The bound checked
is ``host_bound(h) = 2 h⁴ + 2e-11``, well inside the O(h²) the acceptance asks for.

First update against the Python run's (continuous loop, t = 1.74543 s), in communication
steps: a zero-order hold of the law at the sample lags the continuous law by
(D + 1/2) h on average (D = 1 for a Jacobi host such as libcosim, 0 for Gauss–Seidel), and
in this scenario the trigger's crossing moves by about 7 times that lag: +3.45 steps (GS),
+10.9 (Jacobi, libcosim) whatever h, measured with ``hold_compensation = false`` (checked
below). The FMU evaluates the law at the state predicted to the middle of the held step
(and finds D from ``tau_applied``): the plant's crossing is then within 0.31 steps of the
Python run's (O(h²)), and the event is found at the first sample after it (up to one step
later; Gauss–Seidel plant first labels the data a step early): measured −0.54 … +0.57
steps for every master and h. ``MAX_STEPS = 1.5`` is the bound checked.
"""

from __future__ import annotations

import numpy as np
import pytest

import balsi
from balsi.cases import paper, paper_theta_hat0
from balsi.control import CertaintyEquivalenceController
from balsi.core import InvalidArgumentError
from balsi.fmi.export import controller_start_values
from balsi.models import TwoLinkArm

from support.fmi_fixtures import VERSIONS, fmus  # noqa: F401 - pytest fixture
from support.fmi_masters import (
    APPLIED,
    LOOP,
    SCHEDULES,
    THETA,
    Unit,
    estimate_history,
    libcosim_paper_loop,
    paper_start,
    run,
)

TRUE = np.array([3.34, 0.97, 1.2, 0.0])
#: |first update - the Python run's| / h: O(h^2) crossing, found at the next sample, +-1 label.
MAX_STEPS = 1.5
#: The host's loop delay (communication steps) the controller must find from tau_applied.
DELAY = {"jacobi": 1, "gs-controller-first": 0, "gs-plant-first": 0}
#: The torque hypotheses that are exact under each schedule (torque_source_used): 0 the plant's
#: tau_applied, 2 the FMU's own output after the event at the sample before, 4 the same a step later.
EXACT = {"jacobi": {0, 4}, "gs-controller-first": {0, 2}, "gs-plant-first": {0, 2}}


def host_bound(h: float) -> float:
    return 2.0 * h**4 + 2e-11


@pytest.fixture(scope="module")
def python_first_update():
    res = balsi.simulate(paper(horizon=2.5))
    return next(e.t for e in res.events if e.block == "identifier")


def check_identification(events, h, t_python, stop, max_steps=MAX_STEPS):
    assert events, "no identifier event"
    t_first, kind, th_first = events[0]
    assert kind == 1  # the regulation trigger, as in the Python run
    assert abs(t_first - t_python) <= max_steps * h + 1e-12
    assert np.max(np.abs(th_first[:4] - TRUE)) <= host_bound(h)
    for _, _, th in events[1:]:  # later updates keep an estimate that explains the data
        assert np.max(np.abs(th - th_first)) <= 1e-13 * np.max(np.abs(th_first))
    if stop >= 20.0:
        assert [k for _, k, _ in events] == [1, 2, 2, 2]
        assert np.max(np.abs(events[-1][2][:4] - TRUE)) <= host_bound(h)


def tracking_error(res) -> float:
    """Largest |q - q_des|, |qd| of the arm at the end (the set-point (-pi/2, 0))."""
    end = np.array([res[f"arm.{n}"][-1] for n in ("q1", "q2", "qd1", "qd2")])
    return float(np.max(np.abs(end - [-np.pi / 2, 0.0, 0.0, 0.0])))


def units(fmus, v):
    return {"controller": fmus.path("BaLSIController", v), "arm": fmus.path("TwoLinkArm", v)}


def run_loop(fmus, v, schedule, h, stop, controller=None):
    start = {"arm": paper_start(), "controller": controller or {}}
    return run(units(fmus, v), LOOP + APPLIED, SCHEDULES[schedule], h, stop, start)


def check_run(res, schedule, h, t_python):
    check_identification(estimate_history(res), h, t_python, 20.0)
    assert set(res["controller.torque_source_used"][-10:]) <= EXACT[schedule]  # the data chose an exact torque
    assert np.all(res["controller.loop_delay_steps"][3:] == DELAY[schedule])  # and the host's delay
    assert tracking_error(res) < 1e-6


@pytest.mark.parametrize("v", VERSIONS)
@pytest.mark.parametrize("schedule", sorted(SCHEDULES))
def test_exact_under_every_schedule_at_h_1e_2(fmus, v, schedule, python_first_update):
    check_run(run_loop(fmus, v, schedule, 1e-2, 20.0), schedule, 1e-2, python_first_update)


@pytest.mark.slow
@pytest.mark.parametrize("schedule", sorted(SCHEDULES))
def test_exact_under_every_schedule_at_h_1e_3(fmus, schedule, python_first_update):
    check_run(run_loop(fmus, "3.0", schedule, 1e-3, 20.0), schedule, 1e-3, python_first_update)


@pytest.mark.slow
@pytest.mark.parametrize("schedule", sorted(SCHEDULES))
def test_exact_under_every_schedule_at_h_1e_4(fmus, schedule, python_first_update):
    """20 s at h = 1e-4: 200 000 steps of the lean master (about 30 s each on this machine)."""
    check_run(run_loop(fmus, "2.0", schedule, 1e-4, 20.0), schedule, 1e-4, python_first_update)


@pytest.mark.parametrize("schedule, lag, low, high", [
    ("gs-controller-first", 0.5, 3.0, 4.0),  # measured +3.46 steps
    ("jacobi", 1.5, 10.0, 12.0),  # measured +11.46 steps
])
def test_without_hold_compensation_the_trigger_fires_late_by_the_hold(fmus, schedule, lag, low, high,
                                                                      python_first_update):
    """The cause of a late first update: the loop itself. With the law at the sampled state the
    plant holds a torque lagging the continuous law by ``lag`` steps on average, and the arm's
    own V(e) (from its outputs, independent of the controller's detection) crosses the threshold
    about 7 lags late, at any h; the estimate stays exact (the identifier is not the cause)."""
    h = 1e-2
    res = run_loop(fmus, "2.0", schedule, h, 2.5, {"hold_compensation": False})
    (t_first, kind, th), *_ = estimate_history(res)
    assert kind == 1 and low * h <= t_first - python_first_update <= high * h
    assert np.max(np.abs(th[:4] - TRUE)) <= host_bound(h)
    q = np.array([res["arm.q1"] + np.pi / 2, res["arm.q2"]])
    V = 0.5 * (np.sum(q**2, axis=0) + 2.5 * (res["arm.qd1"] ** 2 + res["arm.qd2"] ** 2))  # the scenario's V
    g = V - res["controller.threshold"][1]
    k = np.flatnonzero((g[1:] >= 0.0) & (g[:-1] < 0.0) & (res.time[1:] > 1.0))[0]
    t_cross = res.time[k] + h * g[k] / (g[k] - g[k + 1])
    assert 7.0 * lag - 1.0 <= (t_cross - python_first_update) / h <= 7.0 * lag + 1.0


@pytest.mark.parametrize("source, schedule, error", [
    (1, "jacobi", 0.2),  # own torque held: wrong by a step under Jacobi
    (1, "gs-plant-first", 5e-3),  # ... and at the steps after an event under Gauss-Seidel
    (4, "gs-controller-first", 0.2),  # own torque one step late: wrong under Gauss-Seidel
])
def test_the_fmus_own_torque_is_only_right_for_one_schedule(fmus, source, schedule, error):
    """Why the controller must find the torque the plant held: a wrong hypothesis forced by
    torque_source, measured at h = 1e-2 (see fmus/README.md)."""
    res = run_loop(fmus, "2.0", schedule, 1e-2, 8.0, {"torque_source": source})  # past the first period
    final = np.array([res[f"controller.{p}_hat"][-1] for p in THETA[:4]])
    assert np.max(np.abs(final - TRUE)) >= error


@pytest.mark.parametrize("schedule", sorted(SCHEDULES))
def test_without_tau_applied_the_data_find_the_torque_the_plant_held(fmus, schedule, python_first_update):
    """A plain plant (no tau_applied): the identifier keeps its own outputs under every hypothesis of
    the host's schedule and the data pick the exact one, so the estimate is exact as with the report."""
    h = 1e-2
    res = run(units(fmus, "3.0"), LOOP, SCHEDULES[schedule], h, 20.0, {"arm": paper_start()})
    # The samples show a Jacobi host's delay within a few steps (test_fmi_host_delay.py), so the
    # hold compensation leads by it and the trigger is on time under every schedule.
    check_identification(estimate_history(res), h, python_first_update, 20.0)
    assert res["controller.torque_source_used"][-1] in EXACT[schedule] - {0}
    assert res["controller.loop_delay_steps"][-1] == DELAY[schedule]  # found from the data
    assert tracking_error(res) < 1e-6


def test_a_jacobi_host_told_its_delay_triggers_on_time_without_tau_applied(fmus, python_first_update):
    h = 1e-2
    res = run(units(fmus, "3.0"), LOOP, SCHEDULES["jacobi"], h, 2.5, {"arm": paper_start(),
                                                                      "controller": {"host_delay": 1}})
    (t_first, kind, th), *_ = estimate_history(res)
    assert kind == 1 and abs(t_first - python_first_update) <= MAX_STEPS * h
    assert np.max(np.abs(th[:4] - TRUE)) <= host_bound(h)


@pytest.mark.parametrize("v", VERSIONS)
def test_hold_compensation_is_the_python_law_at_the_predicted_state(fmus, v):
    """The torque after two samples against balsi.control.CertaintyEquivalenceController at
    q + l qd + l^2/2 a, qd + l a (a from the sampled qd), the reference likewise, with
    l = h/2 (no delay found), then l = 3h/2 once tau_applied shows the previous-but-one output."""
    alpha, beta = np.array([[1.5, 0.2], [0.1, 0.8]]), np.array([[2.0, 0.0], [0.3, 1.2]])
    ctrl = CertaintyEquivalenceController(TwoLinkArm(), alpha, beta)
    theta = paper_theta_hat0()
    rng = np.random.default_rng(3)
    h = 0.01
    ref = rng.uniform(-1.0, 1.0, 6)  # q_des, qd_des, qdd_des (held inputs)
    xs = [rng.uniform(-1.0, 1.0, 4) for _ in range(3)]  # q1, q2, qd1, qd2 at t = 0, h, 2h
    names = ["q1", "q2", "qd1", "qd2"]
    ref_names = ["q1_des", "q2_des", "qd1_des", "qd2_des", "qdd1_des", "qdd2_des"]

    def law(x, lead, rate):
        a = rate[2:]
        q, qd = x[:2] + lead * x[2:] + 0.5 * lead**2 * a, x[2:] + lead * a
        q_des = ref[:2] + lead * ref[2:4] + 0.5 * lead**2 * ref[4:]
        return ctrl.torque(q, qd, q_des, ref[2:4] + lead * ref[4:], ref[4:], theta)

    def check(unit, expected):
        got = np.array(unit.get(["tau1", "tau2"]))
        assert np.allclose(got, expected, rtol=1e-13, atol=1e-12), (got, expected)

    unit = Unit(fmus.path("BaLSIController", v), "controller")
    try:
        start = controller_start_values(theta_hat0=theta, alpha=alpha, beta=beta, trigger=False, period=None)
        unit.initialize(0.0, 1.0, {**start, **dict(zip(names + ref_names, [*xs[0], *ref]))})
        check(unit, law(xs[0], 0.0, np.zeros(4)))  # no sample yet: the law at the inputs
        unit.step(0.0, h)
        check(unit, law(xs[0], 0.0, np.zeros(4)))  # one sample: no rate yet
        tau_after_0 = unit.get(["tau1", "tau2"])
        unit.set_inputs(dict(zip(names, xs[1])))  # fresh inputs, before doStep: lead h/2
        check(unit, law(xs[1], 0.5 * h, (xs[1] - xs[0]) / h))
        unit.step(h, h)  # sampled: the same value, from the sample before
        check(unit, law(xs[1], 0.5 * h, (xs[1] - xs[0]) / h))
        assert unit.get(["loop_delay_steps"]) == [0.0]
        # a Jacobi host: the plant held over [h, 2h] the output read after doStep(0)
        unit.set_inputs({**dict(zip(names, xs[2])), "tau1_applied": tau_after_0[0], "tau2_applied": tau_after_0[1]})
        unit.step(2 * h, h)
        assert unit.get(["loop_delay_steps"]) == [1.0]
        check(unit, law(xs[2], 1.5 * h, (xs[2] - xs[1]) / h))
    finally:
        unit.close()


def test_hold_compensation_keeps_a_coarse_jacobi_loop_converging(fmus):
    """h = 0.05 under Jacobi (K2 (D + 1/2) h = 0.15): the law at the sample ends 1.7 from the
    set-point after 20 s, the compensated law converges (fmus/README.md, the stability table)."""
    plain = run_loop(fmus, "2.0", "jacobi", 0.05, 20.0, {"hold_compensation": False})
    assert tracking_error(plain) > 0.1
    assert tracking_error(run_loop(fmus, "2.0", "jacobi", 0.05, 20.0)) < 1e-6


def test_hold_compensation_option_is_checked():
    assert controller_start_values(theta_hat0=paper_theta_hat0())["hold_compensation"] is True
    with pytest.raises(InvalidArgumentError, match="hold_compensation: expected True or False"):
        controller_start_values(theta_hat0=paper_theta_hat0(), hold_compensation="no")


def test_without_hold_compensation_the_torque_is_the_law_at_the_inputs(fmus):
    ctrl = CertaintyEquivalenceController(TwoLinkArm(), np.eye(2), np.eye(2))
    unit = Unit(fmus.path("BaLSIController", "3.0"), "controller")
    rng = np.random.default_rng(5)
    try:
        start = controller_start_values(theta_hat0=paper_theta_hat0(), trigger=False, period=None,
                                        hold_compensation=False)
        unit.initialize(0.0, 1.0, start)
        for k in range(3):
            x = rng.uniform(-1.0, 1.0, 4)
            unit.set_inputs(dict(zip(["q1", "q2", "qd1", "qd2"], x)))
            expected = ctrl.torque(x[:2], x[2:], [-np.pi / 2, 0.0], [0.0, 0.0], [0.0, 0.0], paper_theta_hat0())
            unit.step(k * 0.01, 0.01)
            assert np.allclose(unit.get(["tau1", "tau2"]), expected, rtol=1e-13, atol=1e-12)
    finally:
        unit.close()


# -- libcosim (the Open Simulation Platform's engine, FMI 2.0) --------------------------

def libcosim_loop(fmus, h, stop):
    pytest.importorskip("libcosimpy.CosimExecution")
    from libcosimpy.CosimEnums import CosimVariableType
    from libcosimpy.CosimObserver import CosimObserver

    ex, c, a, vr = libcosim_paper_loop(fmus.path("BaLSIController", "2.0"), fmus.path("TwoLinkArm", "2.0"), h)
    n_steps = int(round(stop / h))
    obs = CosimObserver.create_time_series(buffer_size=n_steps + 2)
    ex.add_observer(obs)
    reals = ["last_update_time"] + [f"{p}_hat" for p in THETA]
    ints = ["n_updates", "last_kind", "loop_delay_steps"]
    arm = ["q1", "q2", "qd1", "qd2"]
    for n in reals:
        obs.start_time_series(c, vr[c][n], CosimVariableType.REAL)
    for n in ints:
        obs.start_time_series(c, vr[c][n], CosimVariableType.INTEGER)
    for n in arm:
        obs.start_time_series(a, vr[a][n], CosimVariableType.REAL)
    assert ex.simulate_until(int(round(stop * 1e9)))
    series = {n: np.array(obs.time_series_real_samples(c, vr[c][n], 1, n_steps)[2]) for n in reals}
    series.update({n: np.array(obs.time_series_integer_samples(c, vr[c][n], 1, n_steps)[2]) for n in ints})
    series.update({f"arm.{n}": np.array(obs.time_series_real_samples(a, vr[a][n], 1, n_steps)[2]) for n in arm})
    idx = np.flatnonzero(np.diff(series["n_updates"])) + 1
    return [(float(series["last_update_time"][k]), int(series["last_kind"][k]),
             np.array([series[f"{p}_hat"][k] for p in THETA])) for k in idx], series


@pytest.mark.parametrize("h", [1e-2, 1e-3, pytest.param(1e-4, marks=pytest.mark.slow)])
def test_exact_under_libcosim(fmus, h, python_first_update):
    """libcosim steps all FMUs, then passes the outputs on: a one-step delay in the loop, which the
    controller finds from tau_applied and compensates (without: 11.5 steps late at h = 1e-2)."""
    events, series = libcosim_loop(fmus, h, 20.0)
    count = series["n_updates"]
    assert len(count) == int(round(20.0 / h)) and count[-1] == 4
    check_identification(events, h, python_first_update, 20.0)
    assert np.all(series["loop_delay_steps"][3:] == 1)
    assert tracking_error(series) < 1e-6
