"""Gain tuning maps, the Pareto front and the recommendation."""

import numpy as np
import pandas as pd
import pytest
from hypothesis import given
from hypothesis import strategies as st

from balsi.analysis import (
    Executor,
    Recommendation,
    backstepping_error_matrix,
    gain_map,
    pareto_mask,
    recommend,
    recommend_trigger,
    spectral_abscissa,
    trigger_map,
    tune,
)
from balsi.core import InvalidArgumentError
from balsi.scenario import load_scenario

PAPER = load_scenario("paper")


def _front_by_sorting(s, e):
    """Independent method: sweep by increasing speed, keep strictly improving effort."""
    order = np.lexsort((e, s))
    best, out = np.inf, np.zeros(len(s), dtype=bool)
    for i in order:
        if e[i] < best:
            out[i], best = True, e[i]
    # equal points are all optimal
    for i in range(len(s)):
        if not out[i]:
            out[i] = any(out[j] and s[j] == s[i] and e[j] == e[i] for j in range(len(s)))
    return out


@given(st.lists(st.tuples(st.integers(0, 20), st.integers(0, 20)), min_size=1, max_size=30))
def test_pareto_mask_matches_sorting_method(points):
    s = np.array([p[0] for p in points], dtype=float)
    e = np.array([p[1] for p in points], dtype=float)
    np.testing.assert_array_equal(pareto_mask(s, e), _front_by_sorting(s, e))


def test_gain_map_linearisation_and_symmetry():
    table = gain_map(PAPER.replace("simulation.horizon", 10.0), [0.5, 2.0], [0.5, 2.0], executor="serial",
                     progress=False)
    for _, r in table.iterrows():
        A = backstepping_error_matrix(r["alpha"] * np.eye(2), r["beta"] * np.eye(2))
        assert r["lin_abscissa"] == pytest.approx(spectral_abscissa(np.linalg.eigvals(A)), abs=1e-6)
        assert r["status"] == "ok"
    # Scalar gains enter the control law only as α + β and 1 + αβ: (α, β) and (β, α) are the same loop.
    a = table[(table.alpha == 0.5) & (table.beta == 2.0)].iloc[0]
    b = table[(table.alpha == 2.0) & (table.beta == 0.5)].iloc[0]
    for col in ("settling_time", "peak_torque", "rms_torque", "iae", "first_trigger_time", "n_updates"):
        assert a[col] == b[col]
    assert a["run_id"] != b["run_id"]


def test_trigger_map_margin_delays_first_trigger():
    t = trigger_map(PAPER.replace("simulation.horizon", 6.0), [5.0], [0.05, 0.2, 0.8, 1.6], executor="serial",
                    progress=False)
    ft = t.sort_values("margin")["first_trigger_time"].to_numpy()
    assert np.all(np.diff(ft) > 0) and ft[-1] < 5.0


def _table(**cols):
    n = len(next(iter(cols.values())))
    base = {"status": ["ok"] * n, "final_param_error": [0.0] * n, "lin_damping": [0.8] * n,
            "lin_abscissa": [-1.0] * n, "period": [5.0] * n, "margin": [0.8] * n, "n_updates": [1] * n,
            "first_update_time": [1.0] * n, "n_events": [4] * n}
    base.update(cols)
    return pd.DataFrame(base)


def test_recommend_picks_the_knee_and_explains():
    g = _table(alpha=[1.0, 2.0, 3.0, 4.0, 1.0], beta=[1.0, 1.0, 1.0, 1.0, 4.0],
               settling_time=[8.0, 4.0, 3.8, 3.7, 2.0], peak_torque=[40.0, 42.0, 60.0, 90.0, 300.0],
               lin_damping=[0.8, 0.8, 0.8, 0.8, 0.3])
    rec = recommend(g)
    assert (rec.alpha, rec.beta) == (2.0, 1.0)  # (1, 4) is fastest but under-damped
    assert any("Pareto front" in r for r in rec.reasons) and any("default" in r for r in rec.reasons)
    with pytest.raises(InvalidArgumentError, match="no \\(α, β\\) in the map"):
        recommend(g.assign(final_param_error=1.0))


def test_recommend_trigger_breaks_ties_by_fewer_events():
    t = _table(period=[1.0, 5.0, 8.0], margin=[0.8, 0.8, 0.1], settling_time=[3.00, 3.02, 2.5],
               n_events=[20, 4, 9], final_param_error=[0.0, 0.0, 1.0])
    rec = recommend_trigger(t, Recommendation(1.0, 1.0, 5.0, 0.8))
    assert (rec.period, rec.margin) == (5.0, 0.8)  # (8, 0.1) is fastest but does not identify θ
    with pytest.raises(InvalidArgumentError, match="alphas must be positive numbers"):
        gain_map(PAPER, [-1.0], [1.0])


class NoRuns(Executor):
    """An executor that must not be used: every check happens before the first run."""

    def map_unordered(self, fn, items):
        raise AssertionError("a run started before the options were checked")


@pytest.mark.parametrize("kwargs,message", [
    ({"margins": [0.0]}, "margins must be positive numbers"),
    ({"periods": [float("nan")]}, "periods must be finite"),
    ({"betas": []}, "betas must be positive numbers"),
    ({"min_damping": 2.0}, "min_damping must be a damping ratio"),
    ({"tolerance": 0.0}, "tolerance must be a positive number"),
])
def test_tune_checks_everything_before_the_first_run(kwargs, message):
    args = {"alphas": [1.0], "betas": [1.0], "periods": [5.0], "margins": [0.8], **kwargs}
    with pytest.raises(InvalidArgumentError, match=message):
        tune(PAPER, executor=NoRuns(), **args)


def test_tune_on_a_one_joint_scenario():
    """The maps and the recommendation on the pendulum (two unknowns J, mgl, one joint)."""
    sc = load_scenario("pendulum").replace("simulation.horizon", 6.0)
    r = tune(sc, [1.0, 2.0], [1.0], [1.0, 2.0], [0.8], executor="serial", progress=False)
    assert (r.gains["status"] == "ok").all() and (r.trigger["status"] == "ok").all()
    for _, row in r.gains.iterrows():  # θ̂ = θ: the backstepping spectrum of the one-joint loop
        A = backstepping_error_matrix([[row["alpha"]]], [[row["beta"]]])
        assert row["lin_abscissa"] == pytest.approx(spectral_abscissa(np.linalg.eigvals(A)), abs=1e-6)
    assert r.recommendation.alpha in (1.0, 2.0) and r.recommendation.period in (1.0, 2.0)
    assert r.scenario == sc
