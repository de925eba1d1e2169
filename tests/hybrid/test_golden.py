"""Golden runs: today's results, stored before the simulator's refactor, reproduced on both backends.

``tests/golden/<case>.npz`` holds a run of the Python backend at the commit that wrote it
(``tests/golden/make_golden.py``): its settings, its events (time, name, block, kind, the
identifier's θ̂ before and after, rank, V, threshold; x⁻ and x⁺), and its trajectory every
0.05 s. Each case is rerun on the Python and on the compiled backend and held to it: event
times to 1e-9 s, the events' names and order exactly, each θ̂_j to 1e-10 relative to
max(1, |θ̂_j|), and states and outputs to 50·(rtol·max|x_i| + atol) of the run's own rtol and
atol (why 50: ``support/golden.py``; each case's settings and why: ``support/golden_cases.py``).
The independent check is the stored data itself: it came from the other backend (for the
compiled runs) and from the code before the change (for both).
"""

from __future__ import annotations

import copy
import json
from pathlib import Path

import numpy as np
import pytest

from support.golden import GOLDEN_DIR, T_TOL, THETA_RTOL, TRAJ_FACTOR, GoldenMismatch, compare, load
from support.golden_cases import CASES, fmu_folder, run_case


@pytest.fixture(scope="module")
def ball_fmus():  # type: ignore[no-untyped-def]
    """The bouncing-ball FMUs, built once for this module from fmus/."""
    with fmu_folder(None) as folder:
        yield folder


def _params():  # type: ignore[no-untyped-def]
    for name, case in CASES.items():
        for backend in ("python", "compiled"):
            marks = [pytest.mark.slow] if case.slow else []
            yield pytest.param(name, backend, marks=marks, id=f"{name}-{backend}")


def _rerun(name: str, backend: str, request: pytest.FixtureRequest):  # type: ignore[no-untyped-def]
    case = CASES[name]
    reason = case.available()
    if reason:
        pytest.skip(reason)
    fmus = request.getfixturevalue("ball_fmus") if case.scenario is None else None
    return run_case(case, backend, fmus)


@pytest.mark.parametrize(("name", "backend"), list(_params()))
def test_golden_run_is_reproduced(name, backend, request):  # type: ignore[no-untyped-def]
    golden = load(GOLDEN_DIR / f"{name}.npz")
    res, settings = _rerun(name, backend, request)
    stored = golden["settings"]
    # The settings the case resolves to are the stored ones (a changed default would move them).
    for key in ("horizon", "method", "rtol", "atol"):
        assert settings[key] == stored[key], f"{name}: {key} resolves to {settings[key]!r}, stored {stored[key]!r}"
    if backend == "compiled" and stored["compiled_backend_ran"] == "compiled":  # no fallback where it ran compiled
        assert settings["backend_ran"] == "compiled", (
            f"{name}: the compiled request ran {settings['backend_ran']!r} ({res.stats.get('backend_reason')}); "
            f"when stored it ran {stored['compiled_backend_ran']!r}")
    worst = compare(golden, res, f"{name} on the {backend} backend")
    assert worst and max(worst.values()) <= 1.0


def test_every_case_is_stored_and_small():
    files = sorted(p.stem for p in GOLDEN_DIR.glob("*.npz"))
    assert files == sorted(CASES)
    assert sum(p.stat().st_size for p in GOLDEN_DIR.iterdir()) < 2 * 1024**2
    for name in CASES:
        golden = load(GOLDEN_DIR / f"{name}.npz")
        assert golden["case"] == name
        # a case edited after its run was stored would hold the code to a run of other settings
        assert golden["settings"]["overrides"] == json.loads(json.dumps(dict(CASES[name].overrides))), name
        assert golden["settings"]["backend_ran"] == "python"  # stored from the reference path
        assert len(golden["source"]["src_commit"]) == 40 and golden["source"]["src_modified"] is False, name


# -- the comparison fails when behaviour changes -------------------------------------------------


@pytest.fixture(scope="module")
def paper_run():  # type: ignore[no-untyped-def]
    return load(GOLDEN_DIR / "paper.npz"), run_case(CASES["paper"], "python")[0]


def test_a_changed_gain_fails_with_the_case_and_what_moved(paper_run):
    import dataclasses

    golden, _ = paper_run
    case = CASES["paper"]
    changed = dataclasses.replace(case, overrides={**case.overrides, "controller.alpha": 1.05})
    res, _ = run_case(changed, "python")
    with pytest.raises(GoldenMismatch, match=r"paper \(alpha 1.05\) differs from the golden run") as info:
        compare(golden, res, "paper (alpha 1.05)")
    assert "event #0 (trigger)" in str(info.value) and "off by" in str(info.value)


def _shifted(golden, change):  # type: ignore[no-untyped-def]
    """A copy of the stored run with `change` applied to it."""
    g = copy.deepcopy(golden)
    change(g)
    return g


def test_an_event_time_beyond_1e_9_fails_and_within_passes(paper_run):
    golden, res = paper_run
    assert compare(_shifted(golden, lambda g: g["events"][0].update(t=g["events"][0]["t"] + 0.5 * T_TOL)),
                   res, "paper")["event_t"] <= 1.0
    bad = _shifted(golden, lambda g: g["events"][1].update(t=g["events"][1]["t"] + 3 * T_TOL))
    with pytest.raises(GoldenMismatch, match=r"event #1 \(period\): t = .* off by 3e-09 s > 1e-09"):
        compare(bad, res, "paper")


def test_theta_beyond_its_tolerance_fails(paper_run):
    golden, res = paper_run

    def nudge(factor):  # type: ignore[no-untyped-def]
        def apply(g):  # type: ignore[no-untyped-def]
            theta = np.asarray(g["events"][0]["info"]["theta_after"])
            theta[2] += factor * THETA_RTOL * max(1.0, abs(theta[2]))
            g["events"][0]["info"]["theta_after"] = theta.tolist()
        return apply

    assert compare(_shifted(golden, nudge(0.5)), res, "paper")["theta"] <= 1.0
    with pytest.raises(GoldenMismatch, match=r"event #0 \(trigger at t = 1.74542529\d*\): theta_after\[2\] = .* off"):
        compare(_shifted(golden, nudge(5.0)), res, "paper")


def test_a_missing_or_renamed_event_fails(paper_run):
    golden, res = paper_run
    with pytest.raises(GoldenMismatch, match=r"2 events where 1 were stored"):
        compare(_shifted(golden, lambda g: g["events"].pop()), res, "paper")  # the stored one has fewer
    with pytest.raises(GoldenMismatch, match=r"first difference at event #0"):
        compare(_shifted(golden, lambda g: g["events"][0].update(kind="period")), res, "paper")


def test_a_trajectory_beyond_its_tolerance_fails(paper_run):
    golden, res = paper_run
    rtol, atol = golden["settings"]["rtol"], golden["settings"]["atol"]
    row = golden["state_labels"].index("plant_q2")
    unit = rtol * np.max(np.abs(golden["x"][row])) + atol

    def bump(factor):  # type: ignore[no-untyped-def]
        def apply(g):  # type: ignore[no-untyped-def]
            g["x"] = g["x"].copy()
            g["x"][row, 40] += factor * unit
        return apply

    assert compare(_shifted(golden, bump(0.5 * TRAJ_FACTOR)), res, "paper")["state"] <= 1.0
    with pytest.raises(GoldenMismatch, match=r"state plant_q2 at t = 2: .* off by"):
        compare(_shifted(golden, bump(2 * TRAJ_FACTOR)), res, "paper")


def test_a_run_without_a_stored_signal_fails(paper_run):
    golden, res = paper_run
    g = _shifted(golden, lambda g: g.update(state_labels=["plant_q9"] + g["state_labels"][1:]))
    with pytest.raises(GoldenMismatch, match=r"states: the run has no \['plant_q9'\]"):
        compare(g, res, "paper")


def test_the_generator_names_an_unknown_case(capsys):
    import importlib.util

    spec = importlib.util.spec_from_file_location("make_golden", Path(GOLDEN_DIR) / "make_golden.py")
    assert spec and spec.loader
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    with pytest.raises(SystemExit) as info:
        module.main(["paper", "nope"])
    assert info.value.code == 2
    assert "CASE: expected one of" in capsys.readouterr().err


def test_a_stored_sample_time_the_run_lacks_fails(paper_run):
    golden, res = paper_run

    def move(g):  # type: ignore[no-untyped-def]
        g["t"] = g["t"].copy()
        g["t"][3] += 1e-3  # between two of the run's output times

    with pytest.raises(GoldenMismatch, match=r"trajectory: the run has no output sample at t = 0.151"):
        compare(_shifted(golden, move), res, "paper")
