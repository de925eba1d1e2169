"""Acceptance: 200 noise-free runs with random under-estimation identify θ (2 local workers)."""

import numpy as np
import pytest

from balsi.analysis import LocalExecutor, RunSpec, SweepDesign, run_sweep


@pytest.mark.slow
def test_200_underestimated_runs_identify_theta(tmp_path):
    # Each unknown's initial guess is its true value times U[0.3, 1.0]. 8 s covers the
    # period update at T = 5 s and, after an early rank-deficient trigger, the next one.
    design = SweepDesign(n=200, seed=2024, scale_range=(0.3, 1.0), base=RunSpec(horizon=8.0))
    with LocalExecutor(2) as ex:
        res = run_sweep(design, tmp_path / "sweep", executor=ex, progress=False, figures=False)
    t = res.table
    assert len(t) == 200 and (t["status"] == "ok").all(), t[t["status"] != "ok"]["error"].tolist()
    scales = t[["scale_a1", "scale_a2", "scale_a3", "scale_a4"]].to_numpy()
    assert scales.min() >= 0.3 and scales.max() <= 1.0 and np.ptp(scales) > 0.6
    assert t["final_param_error"].max() < 1e-6
    assert (t["final_rank"] == 4).all() and (t["last_update_time"] < 8.0).all()
    assert res.summary["overall"]["all_below_tolerance"]
    theta = np.array([3.34, 0.97, 1.2, 0.0])
    est = t[["theta_a1", "theta_a2", "theta_a3", "theta_a4"]].to_numpy()
    assert np.abs(est - theta).max() < 1e-5
