"""The controller FMU's relaxed update follows :class:`balsi.identify.RelaxedUpdate`'s trust rule.

The paper's loop with ``identifier.update = "relaxed"`` is exported with ``balsi fmu export-loop``
and run by the lean Gauss–Seidel master (plant first, h = 1 ms, ``tau_applied`` connected); the
reference is the Python path's run of the same scenario. At the default γ the trust of every
direction is at its cap, and the FMU's estimate after each update equals Python's (measured
3e-12 relative). At γ = 1e-12 the trust t_k = γ (λ_k w / r_k)² is of order one, so the estimate
moves only part of the way; it depends on the resolution r_k, which the FMU computes from its
samples and Python from its solver's tolerances, so the two moves differ (measured: lengths 0.21 and
0.26, at an angle with cosine 0.97) — but an FMU that weighed the data by the old gain γ/‖G‖²
would not move at all, and one that fitted exactly would go all the way to the true θ.
"""

from __future__ import annotations

import zipfile

import numpy as np
import pytest

import balsi
from balsi.fmi import export_loop
from balsi.fmi.ssp import loop_connections

from support.fmi_masters import run

H, STOP = 1e-3, 4.0


def _estimates(gamma: float | None, tmp_path):
    sc = balsi.load_scenario("paper").replace("simulation.horizon", STOP).replace("identifier.update", "relaxed")
    if gamma is not None:
        sc = sc.replace("identifier.gamma", gamma)
    case = sc.build()
    archive = export_loop(tmp_path, case, q0=sc.initial.q or None, qd0=sc.initial.qd or None, step=H, applied=True)
    with zipfile.ZipFile(archive) as zf:
        zf.extractall(tmp_path)
        members = [m for m in zf.namelist() if m.startswith("resources/")]
    ctrl = tmp_path / next(m for m in members if "BaLSIController" in m)
    plant = tmp_path / next(m for m in members if "BaLSIController" not in m)
    schedule = ("gauss-seidel", ["plant", "controller"])
    res = run({"controller": ctrl, "plant": plant}, loop_connections(2, True), schedule, H, STOP)
    names = case.model.parameter_names
    fmu = [np.array([res[f"controller.{p}_hat"][k] for p in names])
           for k in np.flatnonzero(np.diff(res["controller.n_updates"])) + 1]
    py = balsi.simulate(case)
    after = [np.searchsorted(py.t, e.t + 1e-9) for e in py.events if e.block == "identifier" and e.info["changed"]]
    python = [np.array([py.output(f"{p}_hat")[k] for p in names]) for k in after]
    return np.array([py.output(f"{p}_hat")[0] for p in names]), fmu, python


@pytest.mark.slow
def test_relaxed_update_in_the_fmu_matches_python_at_the_default_gamma(tmp_path):
    _, fmu, python = _estimates(None, tmp_path)
    assert len(fmu) == len(python) >= 1
    for a, b in zip(fmu, python, strict=True):
        assert np.max(np.abs(a - b)) <= 1e-9 * np.max(np.abs(b))


@pytest.mark.slow
def test_relaxed_update_in_the_fmu_weighs_directions_by_their_trust(tmp_path):
    start, fmu, python = _estimates(1e-12, tmp_path)
    _, exact, _ = _estimates(None, tmp_path / "exact")
    moved, reference, full = fmu[0] - start, python[0] - start, exact[0] - start
    assert np.linalg.norm(moved) > 0.25 * np.linalg.norm(reference)  # it moved, by the trust of the data
    assert np.linalg.norm(moved) < 0.5 * np.linalg.norm(full)  # but not all the way
    assert moved @ reference > 0.9 * np.linalg.norm(moved) * np.linalg.norm(reference)
