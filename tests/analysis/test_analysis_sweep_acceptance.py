"""Acceptance: 200 noise-free runs with random under-estimation identify θ (2 local workers)."""

import json

import numpy as np
import pytest

from balsi.analysis import LocalExecutor, SweepDesign, run_sweep
from balsi.scenario import load_scenario

UNKNOWN = ("a1", "a2", "a3", "a4")


@pytest.mark.slow
def test_200_underestimated_runs_identify_theta(tmp_path):
    # Each unknown's initial guess is its true value times U[0.3, 1.0]: the base scenario's
    # θ̂0 is set to the truth and scaled element by element. 8 s covers the period update
    # at T = 5 s and, after an early rank-deficient trigger, the next one.
    paper = load_scenario("paper")
    case = paper.build()
    truth = dict(zip(case.theta_names, case.theta_true))
    # The backend is the default one: whether this machine has compiled the shape yet must not
    # matter. Run 88's first full-rank batch is ill-conditioned (cond 1e6); both backends end
    # within 3e-9 of θ on it (tests/hybrid/test_event_accuracy.py).
    base = paper.replace({"simulation.horizon": 8.0,
                          "identifier.theta_hat0": {p: float(truth[p]) for p in UNKNOWN}})
    design = SweepDesign.for_scenario(base, 200, {"identifier.theta_hat0": "scale(uniform(0.3, 1.0))"}, seed=2024)
    with LocalExecutor(2) as ex:
        res = run_sweep(base, design, tmp_path / "sweep", executor=ex, progress=False, figures=False)
    t = res.table
    assert len(t) == 200 and (t["status"] == "ok").all(), t[t["status"] != "ok"]["error"].tolist()
    guesses = [json.loads(v) for v in t["identifier.theta_hat0"]]
    scales = np.array([[g[p] / truth[p] if truth[p] else 0.5 for p in UNKNOWN] for g in guesses])[:, :3]
    assert scales.min() >= 0.3 and scales.max() <= 1.0 and np.ptp(scales) > 0.6
    assert all(g["a4"] == 0.0 for g in guesses)  # a scaled zero stays zero
    assert t["final_param_error"].max() < 1e-6
    assert (t["final_rank"] == 4).all() and (t["last_update_time"] < 8.0).all()
    assert res.summary["overall"]["all_below_tolerance"]
    est = t[[f"theta_{p}" for p in UNKNOWN]].to_numpy()
    assert np.abs(est - np.array([3.34, 0.97, 1.2, 0.0])).max() < 1e-5
