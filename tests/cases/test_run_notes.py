"""A run says honestly what it ran: a changed scenario is marked, an identifier that never updated is warned about."""

from __future__ import annotations

import json

import numpy as np

from balsi.cases.notes import identifier_warnings
from balsi.cli.main import main
from balsi.scenario import load_scenario

FAST = ["--no-figures", "--set", "simulation.horizon=2"]


def _summary(out):
    return json.loads((out / "summary.json").read_text())


def test_a_run_whose_identifier_never_updates_warns_and_records_it(tmp_path, capsys):
    out = tmp_path / "r"
    assert main(["run", "pendulum", "--out", str(out), "--set", "identifier.period=none", *FAST]) == 0
    err = capsys.readouterr().err
    s = _summary(out)
    # Independent of the warning logic: the recorded run has no event and ends at θ̂0.
    assert s["events"] == [] and np.allclose(s["final"]["theta_hat"], s["theta_hat0"])
    assert "balsi run: warning: the identifier never updated θ̂: no identifier event in 2 s" in err
    assert "identifier.period is none" in err
    assert s["warnings"] and "never updated" in s["warnings"][0]


def test_a_run_that_updates_has_no_warning(tmp_path, capsys):
    out = tmp_path / "r"
    assert main(["run", "pendulum", "--out", str(out), "--no-figures"]) == 0
    s = _summary(out)
    assert any(ev["changed"] for ev in s["events"])
    assert s["warnings"] == [] and "warning" not in capsys.readouterr().err


def test_a_guess_within_the_data_resolution_is_not_a_never_updated_warning():
    sc = load_scenario("pendulum")
    case = sc.build()
    near = {n: float(v) * (1 + 1e-10) for n, v in zip(case.theta_names, case.theta_true)}
    case = sc.replace({"identifier.period": "none", "identifier.theta_hat0": near}).build()
    assert identifier_warnings(case, []) == []


def test_a_guess_equal_to_the_truth_is_said_with_or_without_the_identifier():
    sc = load_scenario("pendulum")
    truth = sc.build().theta_true  # the pendulum's J = I + m lc², mgl = m g lc, computed by the model
    assert truth.tolist() == [0.25 + 1.0 * 0.5**2, 1.0 * 9.81 * 0.5]
    exact = dict(zip(("J", "mgl"), map(float, truth)))
    for guess in (exact, "model"):
        for identify in (True, False):
            case = sc.replace("identifier.theta_hat0", guess).build(identify=identify)
            (text,) = identifier_warnings(case, [{"changed": True, "rank": 2}])
            assert text.startswith("the initial guess θ̂0 equals the true θ of the unknown parameters J, mgl")
    # One part in 1e11 off is a guess, not the truth.
    off = {"J": exact["J"] * (1 + 1e-11), "mgl": exact["mgl"]}
    assert identifier_warnings(sc.replace("identifier.theta_hat0", off).build(), [{"changed": True, "rank": 2}]) == []


def test_a_run_started_at_the_truth_says_so_in_its_summary(tmp_path, capsys):
    out = tmp_path / "r"
    assert main(["run", "pendulum", "--out", str(out), *FAST, "--set", 'identifier.theta_hat0="model"']) == 0
    s = _summary(out)
    assert s["theta_hat0"] == s["theta_true"]  # recorded by the run itself
    assert any("equals the true θ" in w for w in s["warnings"])
    assert "balsi run: warning: the initial guess θ̂0 equals the true θ" in capsys.readouterr().err


def test_events_that_never_change_the_estimate_are_explained_by_rank():
    case = load_scenario("pendulum").build()
    events = [{"changed": False, "rank": 1}, {"changed": False, "rank": 1}]
    (text,) = identifier_warnings(case, events)
    assert "2 identifier event(s), none changed it (the rank of G reached 1 of 2 unknowns" in text


def test_paper_warns_too(tmp_path, capsys):
    assert main(["paper", "--out", str(tmp_path), "--horizon", "1", "--period", "none", "--no-figures"]) == 0
    assert "balsi paper: warning: the identifier never updated θ̂" in capsys.readouterr().err
    assert _summary(tmp_path)["warnings"]


def test_the_header_says_a_scenario_was_changed_by_set(tmp_path, capsys):
    assert main(["run", "pendulum", "--out", str(tmp_path / "a"), *FAST, "--set", "controller.alpha=3"]) == 0
    header = capsys.readouterr().out.splitlines()[0]
    assert header.startswith("scenario 'pendulum' with the BaLSI identifier: One-link pendulum")
    note = "[changed by --set: simulation.horizon, controller.alpha; the description is the built-in's]"
    assert header.endswith(note)
    assert _summary(tmp_path / "a")["scenario_changes"]["differs"] == ["controller.alpha", "simulation.horizon"]


def test_the_header_says_an_edited_copy_differs_from_its_built_in(tmp_path, capsys):
    assert main(["scenarios", "show", "pendulum"]) == 0
    text = capsys.readouterr().out
    edited = tmp_path / "mine.toml"
    edited.write_text(text.replace("horizon = 10.0", "horizon = 2.0"))
    assert "horizon = 2.0" in edited.read_text()
    assert main(["run", str(edited), "--out", str(tmp_path / "b"), "--no-figures"]) == 0
    header = capsys.readouterr().out.splitlines()[0]
    note = "[edited from the built-in 'pendulum' in simulation.horizon; the description is the built-in's]"
    assert header.endswith(note)


def test_an_unchanged_built_in_shows_its_description_alone(tmp_path, capsys):
    assert main(["run", "pendulum", "--out", str(tmp_path), "--no-figures"]) == 0
    header = capsys.readouterr().out.splitlines()[0]
    assert header == f"scenario 'pendulum' with the BaLSI identifier: {load_scenario('pendulum').description}"
