"""The controller FMU finds its host's loop delay from the samples (a plain plant, not told).

Without ``tau_applied`` and with ``host_delay = -1`` the FMU compares, from the second
sample of its window on, how well its own torque records explain the motion when the plant
held them at once (Gauss–Seidel, delay 0) or one step later (Jacobi, delay 1), and names the
delay once one fits 100 times better than the other for 5 samples in a row. The hold
compensation uses it from then on, so the first trigger is on time under a Jacobi host too
(it came about 7 steps late at h = 1e-2 when the delay was only found at the first update).

The independent reference is the Python run of the paper's loop (the continuous loop,
integrated by SciPy): its first trigger at 1.74543 s and the true a1..a4. Measured (first
trigger − Python's, in steps; where the delay was found): Jacobi +0.46 (0.08 s) at h = 1e-2,
+0.57 (0.009 s) at 1e-3, +0.66 (0.17 s) at 1e-4; Gauss–Seidel as before (+0.46 … +0.66
controller first, −0.34 … −0.54 plant first), never taken for a Jacobi host.

Supported: delays of 0 and 1 step (the two schedules fixed-step hosts use). The parameter
``host_delay`` takes -1 (found), 0 or 1 and the FMU refuses any other value at initialisation.
"""

from __future__ import annotations

import numpy as np
import pytest
from fmpy.fmi1 import FMICallException
from test_fmi_hosts import DELAY, MAX_STEPS, TRUE, host_bound, python_first_update  # noqa: F401 - fixture

from balsi.cases import paper_theta_hat0
from balsi.core import InvalidArgumentError
from balsi.fmi.controller_config import two_link_config
from balsi.fmi.export import controller_start_values
from balsi.models import TwoLinkArm

from support.fmi_fixtures import fmus  # noqa: F401 - pytest fixture
from support.fmi_masters import LOOP, SCHEDULES, Unit, estimate_history, paper_start, run

#: By when (s) the delay must be found, per step: the measured times with a margin.
FOUND_BY = {1e-2: 0.15, 1e-4: 0.3}


def plain_plant_run(fmus, schedule, h):
    units = {"controller": fmus.path("BaLSIController", "3.0"), "arm": fmus.path("TwoLinkArm", "3.0")}
    return run(units, LOOP, SCHEDULES[schedule], h, 2.5, {"arm": paper_start()})


def check_found(res, schedule, h, t_python):
    delay = res["controller.loop_delay_steps"]
    wrong = np.flatnonzero(delay != DELAY[schedule])
    if DELAY[schedule] == 0:  # a Gauss-Seidel host is never taken for a Jacobi one
        assert wrong.size == 0, res.time[wrong[0]]
    else:  # a Jacobi host's delay is found early (D = 0 is assumed until then)
        assert res.time[wrong[-1]] < FOUND_BY[h], res.time[wrong[-1]]
    (t_first, kind, th), *_ = estimate_history(res)
    assert kind == 1 and abs(t_first - t_python) <= MAX_STEPS * h + 1e-12, (t_first - t_python) / h
    assert np.max(np.abs(th[:4] - TRUE)) <= host_bound(h)


@pytest.mark.parametrize("schedule", sorted(SCHEDULES))
def test_the_samples_show_the_hosts_delay_before_the_first_trigger(fmus, schedule, python_first_update):
    check_found(plain_plant_run(fmus, schedule, 1e-2), schedule, 1e-2, python_first_update)


@pytest.mark.parametrize("schedule", sorted(SCHEDULES))
def test_the_samples_show_the_hosts_delay_at_h_1e_4(fmus, schedule, python_first_update):
    """25 000 steps each (about 2 s): where the misfits sit near round-off for longest."""
    check_found(plain_plant_run(fmus, schedule, 1e-4), schedule, 1e-4, python_first_update)


def test_a_delay_the_data_cannot_show_is_not_guessed(fmus):
    """Started at the set-point with the true estimate, the arm rests and the FMU's torque is
    constant (gravity), so its records held at once or a step later are equal: under a Jacobi
    host no delay is named (the hold compensation keeps D = 0, which is exact at rest)."""
    units = {"controller": fmus.path("BaLSIController", "3.0"), "arm": fmus.path("TwoLinkArm", "3.0")}
    rest = {"q1": -np.pi / 2, "q2": 0.0, "qd1": 0.0, "qd2": 0.0}
    truth = controller_start_values(theta_hat0=TwoLinkArm().base_parameters())
    res = run(units, LOOP, "jacobi", 1e-2, 1.0, {"arm": rest, "controller": truth})
    assert np.all(res["controller.loop_delay_steps"] == 0)
    assert np.max(np.abs([res[f"arm.{n}"] - rest[n] for n in rest])) < 1e-12


@pytest.mark.parametrize("value", [2, -2])
def test_an_unsupported_host_delay_is_refused(fmus, value):
    with pytest.raises(InvalidArgumentError, match=r"host_delay: expected one of \[-1, 0, 1\]"):
        two_link_config(theta_hat0=paper_theta_hat0(), host_delay=value)
    unit = Unit(fmus.path("BaLSIController", "2.0"), "controller")
    try:
        start = {**controller_start_values(theta_hat0=paper_theta_hat0()), "host_delay": value}
        with pytest.raises(FMICallException):  # fmi2ExitInitializationMode: the parameter check
            unit.initialize(0.0, 1.0, start)
    finally:
        unit.close()
