"""The controller FMU with hosts other than balsi's master: Jacobi, Gauss–Seidel both ways, libcosim.

The identifier integrates the torque the plant reports (``tau{1,2}_applied``) and
integrates Y_CG along the cubic Hermite interpolant of the samples, so the sampled
identification equations hold to O(h⁴) whatever the schedule. Measured (first update,
largest error of a1..a4 against the truth [3.34, 0.97, 1.2, 0]): 6.4e-9 at h = 1e-2,
4.1e-12 at h = 1e-3 (rounding and the arm's internal integrator below that); later
updates keep the estimate (the data test of the exact update). The bound checked is
``HOST_BOUND(h) = 2 h⁴ + 2e-11``, well inside the O(h²) the acceptance asks for.
"""

from __future__ import annotations

import numpy as np
import pytest
from fmi_masters import APPLIED, LOOP, SCHEDULES, THETA, estimate_history, paper_start, run

import balsi
from balsi.cases import paper

from fmi_fixtures import VERSIONS, fmus  # noqa: F401 - pytest fixture

TRUE = np.array([3.34, 0.97, 1.2, 0.0])


def host_bound(h: float) -> float:
    return 2.0 * h**4 + 2e-11


@pytest.fixture(scope="module")
def python_first_update():
    res = balsi.simulate(paper(horizon=2.5))
    return next(e.t for e in res.events if e.block == "identifier")


def check_identification(events, h, t_python, stop, max_steps=8):
    assert events, "no identifier event"
    t_first, kind, th_first = events[0]
    assert kind == 1  # the regulation trigger, as in the Python run
    assert abs(t_first - t_python) <= max_steps * h + 1e-12
    assert np.max(np.abs(th_first[:4] - TRUE)) <= host_bound(h)
    for _, _, th in events[1:]:  # later updates keep an estimate that explains the data
        assert np.max(np.abs(th - th_first)) <= 1e-13 * np.max(np.abs(th_first))
    if stop >= 20.0:
        assert [k for _, k, _ in events] == [1, 2, 2, 2]


def units(fmus, v):
    return {"controller": fmus.path("BaLSIController", v), "arm": fmus.path("TwoLinkArm", v)}


@pytest.mark.parametrize("v", VERSIONS)
@pytest.mark.parametrize("schedule", sorted(SCHEDULES))
def test_exact_under_every_schedule_at_h_1e_2(fmus, v, schedule, python_first_update):
    res = run(units(fmus, v), LOOP + APPLIED, SCHEDULES[schedule], 1e-2, 20.0, {"arm": paper_start()})
    check_identification(estimate_history(res), 1e-2, python_first_update, 20.0)
    assert np.all(res["controller.torque_source_used"][2:] == 3)  # detected the connected tau_applied
    assert np.max(np.abs(np.array([res[f"controller.{p}_hat"][-1] for p in THETA[:4]]) - TRUE)) <= 1e-6


@pytest.mark.slow
@pytest.mark.parametrize("schedule", sorted(SCHEDULES))
def test_exact_under_every_schedule_at_h_1e_3(fmus, schedule, python_first_update):
    res = run(units(fmus, "3.0"), LOOP + APPLIED, SCHEDULES[schedule], 1e-3, 20.0, {"arm": paper_start()})
    check_identification(estimate_history(res), 1e-3, python_first_update, 20.0)


@pytest.mark.slow
@pytest.mark.parametrize("schedule", sorted(SCHEDULES))
def test_exact_under_every_schedule_at_h_1e_4(fmus, schedule, python_first_update):
    """The first update only (20 s at 1e-4 is 200000 Python-driven steps; libcosim runs 20 s below)."""
    res = run(units(fmus, "2.0"), LOOP + APPLIED, SCHEDULES[schedule], 1e-4, 1.8, {"arm": paper_start()})
    check_identification(estimate_history(res), 1e-4, python_first_update, 1.8)


@pytest.mark.parametrize("source, schedule, error", [
    (1, "jacobi", 0.2),  # own torque held: wrong by a step under Jacobi
    (1, "gs-plant-first", 5e-3),  # ... and at the steps after an event under Gauss-Seidel
    (2, "gs-controller-first", 0.2),  # own torque one step late: wrong under Gauss-Seidel
])
def test_the_fmus_own_torque_is_only_right_for_one_schedule(fmus, source, schedule, error):
    """Why the plant must report the torque: the alternatives measured at h = 1e-2 (see fmus/README.md)."""
    res = run(units(fmus, "2.0"), LOOP + APPLIED, SCHEDULES[schedule], 1e-2, 8.0,
              {"arm": paper_start(), "controller": {"torque_source": source}})  # past the first period
    final = np.array([res[f"controller.{p}_hat"][-1] for p in THETA[:4]])
    assert np.max(np.abs(final - TRUE)) >= error


def test_unconnected_tau_applied_falls_back_to_the_own_torque(fmus):
    """Without the plant's report the controller uses the torque it gave (exact for balsi's master order)."""
    res = run(units(fmus, "3.0"), LOOP, SCHEDULES["gs-controller-first"], 1e-2, 2.5, {"arm": paper_start()})
    assert np.all(res["controller.torque_source_used"][2:] == 1)
    (_, _, th), *_ = estimate_history(res)
    assert np.max(np.abs(th[:4] - TRUE)) <= host_bound(1e-2)


# -- libcosim (the Open Simulation Platform's engine, FMI 2.0) --------------------------

def libcosim_loop(fmus, h, stop):
    cosim = pytest.importorskip("libcosimpy.CosimExecution")
    from libcosimpy.CosimEnums import CosimVariableType
    from libcosimpy.CosimLogging import CosimLogLevel, log_output_level
    from libcosimpy.CosimObserver import CosimObserver
    from libcosimpy.CosimSlave import CosimLocalSlave

    log_output_level(CosimLogLevel.ERROR)
    ex = cosim.CosimExecution.from_step_size(int(round(h * 1e9)))
    c = ex.add_local_slave(
        CosimLocalSlave(fmu_path=str(fmus.path("BaLSIController", "2.0")), instance_name="controller")
    )
    a = ex.add_local_slave(CosimLocalSlave(fmu_path=str(fmus.path("TwoLinkArm", "2.0")), instance_name="arm"))
    vr = {i: {v.name.decode(): v.reference for v in ex.slave_variables(i)} for i in (c, a)}
    for src, dst in LOOP + APPLIED:
        (su, sn), (du, dn) = src.split("."), dst.split(".")
        si, di = (c if su == "controller" else a), (c if du == "controller" else a)
        ex.connect_real_variables(si, vr[si][sn], di, vr[di][dn])
    for n, x in paper_start().items():
        ex.real_initial_value(a, vr[a][n], x)
    n_steps = int(round(stop / h))
    obs = CosimObserver.create_time_series(buffer_size=n_steps + 2)
    ex.add_observer(obs)
    reals = ["last_update_time"] + [f"{p}_hat" for p in THETA]
    ints = ["n_updates", "last_kind"]
    for n in reals:
        obs.start_time_series(c, vr[c][n], CosimVariableType.REAL)
    for n in ints:
        obs.start_time_series(c, vr[c][n], CosimVariableType.INTEGER)
    assert ex.simulate_until(int(round(stop * 1e9)))
    series = {n: np.array(obs.time_series_real_samples(c, vr[c][n], 1, n_steps)[2]) for n in reals}
    series.update({n: np.array(obs.time_series_integer_samples(c, vr[c][n], 1, n_steps)[2]) for n in ints})
    count = series["n_updates"]
    idx = np.flatnonzero(np.diff(count)) + 1
    return [(float(series["last_update_time"][k]), int(series["last_kind"][k]),
             np.array([series[f"{p}_hat"][k] for p in THETA])) for k in idx], count


@pytest.mark.parametrize("h", [1e-2, 1e-3, pytest.param(1e-4, marks=pytest.mark.slow)])
def test_exact_under_libcosim(fmus, h, python_first_update):
    """libcosim steps all FMUs, then passes the outputs on: a one-step delay in the loop, so
    its first update comes about 11 steps after the Python run's (measured 11.5 h at h = 1e-2)."""
    events, count = libcosim_loop(fmus, h, 20.0)
    assert len(count) == int(round(20.0 / h)) and count[-1] == 4
    check_identification(events, h, python_first_update, 20.0, max_steps=14)
