"""The paper's case study: the acceptance criteria of DESIGN.md §7 and `balsi paper`."""

import json
import math

import control as ct
import numpy as np
import pytest

import balsi
from balsi.cases import paper, paper_theta_hat0
from balsi.cli.main import main
from balsi.models import TwoLinkArm


@pytest.fixture(scope="module")
def runs():
    case, fixed = paper(), paper(identify=False)
    return case, balsi.simulate(case), fixed, balsi.simulate(fixed)


def test_paper_defaults_are_those_of_design_md(runs):
    case = runs[0]
    assert case.horizon == 20.0 and case.meta["period"] == 5.0
    assert case.solver == {"method": "DOP853", "rtol": 1e-9, "atol": 1e-11}
    assert case.meta["unknown"] == ("a1", "a2", "a3", "a4")
    np.testing.assert_allclose(case.x0[:4], [0.0, math.pi / 6, -0.4, -0.1])
    np.testing.assert_allclose(case.meta["q_des"], [-math.pi / 2, 0.0])
    np.testing.assert_allclose(TwoLinkArm.seed_theta(case.meta["theta_hat0"]), [2.338, 0.291, 0.72, 0.2], rtol=1e-12)
    np.testing.assert_allclose(case.meta["theta_hat0"][4:], TwoLinkArm().base_parameters()[4:])  # gravity known
    ctrl = case.blocks["controller"]
    np.testing.assert_array_equal(ctrl.alpha, np.eye(2))
    np.testing.assert_array_equal(ctrl.beta, np.eye(2))


def test_first_update_is_a_regulation_trigger_before_T_and_recovers_theta(runs):
    case, res = runs[0], runs[1]
    updates = res.events.filter(block="identifier")
    first = updates[0]
    assert first.kind == "trigger" and first.t < 5.0
    assert first.info["rank"] == 4
    # The trigger fired where V reached the threshold V(τ0) + a(e(τ0)).
    assert first.info["V"] == pytest.approx(first.info["threshold"], rel=1e-9)
    true = case.meta["theta_true"]
    assert np.linalg.norm(first.info["theta_after"] - true) <= 1e-6 * np.linalg.norm(true)
    # Every later update is a periodic one T after the previous, and leaves θ̂ where it is.
    assert sum(ev.info["changed"] for ev in updates) <= 4
    for prev, ev in zip(updates, updates[1:]):
        assert ev.kind == "period" and ev.t == pytest.approx(prev.t + 5.0, abs=1e-9)


def test_errors_and_torques_converge_with_the_identifier(runs):
    res = runs[1]
    e = np.array([res.output(n)[-1] for n in ("e_q1", "e_q2", "e_qd1", "e_qd2")])
    assert res.t[-1] == 20.0
    assert np.linalg.norm(e) < 1e-5
    assert np.hypot(res.output("tau1")[-1], res.output("tau2")[-1]) < 1e-4


def test_errors_do_not_converge_without_the_identifier(runs):
    res = runs[3]
    e = np.array([res.output(n)[-1] for n in ("e_q1", "e_q2", "e_qd1", "e_qd2")])
    assert np.linalg.norm(e) > 0.1
    assert len(res.events) == 0
    np.testing.assert_allclose(res.output("a1_hat"), paper_theta_hat0()[0])


def test_paper_case_argument_errors():
    with pytest.raises(balsi.InvalidArgumentError, match="unknown: unknown name 'c1'"):
        paper(unknown=["a1", "c1"])
    with pytest.raises(balsi.InvalidArgumentError, match="horizon must be a positive"):
        paper(horizon=0.0)
    with pytest.raises(TypeError, match="unexpected keyword argument.*T"):
        paper(T=5.0)
    wrong = ct.nlsys(lambda t, x, u, p: -x, None, inputs=["tau1", "tau2"], states=["y"], outputs=["y"], name="wrong")
    with pytest.raises(balsi.InvalidArgumentError, match=r"plant lacks the arm's signals \['q1', 'q2', 'qd1', 'qd2'\]"):
        paper(plant=wrong)


@pytest.mark.slow
def test_cli_writes_figures_csv_and_summary(tmp_path, capsys):
    out = tmp_path / "paper"
    assert main(["paper", "--out", str(out), "--dpi", "50"]) == 0
    printed = capsys.readouterr().out
    assert "trigger" in printed and "without identifier" in printed
    summary = json.loads((out / "summary.json").read_text())
    assert set(summary) >= {"scenario", "theta_names", "theta_true", "theta_hat0", "unknown", "events", "final",
                            "no_identifier", "figures"}
    assert summary["scenario"] == "paper" and len(summary["theta_true"]) == 7
    ev = summary["events"][0]
    assert ev["kind"] == "trigger" and ev["t"] < 5 and ev["rank"] == 4
    assert len(ev["theta_before"]) == len(ev["theta_after"]) == 7
    assert summary["final"]["error_norm"] < 1e-5 and summary["no_identifier"]["final_error_norm"] > 0.1
    assert {f"fig{k}" for k in range(2, 9)} == {name.split("_")[0] for name in summary["figures"]}
    for name in summary["figures"]:
        assert (out / name).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    header = (out / "trajectory.csv").read_text().splitlines()[0].split(",")
    assert header[0] == "time" and {"q1", "tau2", "a4_hat", "V", "threshold"} <= set(header)
    assert [p.name for p in out.iterdir() if p.name.startswith(".")] == [".balsi-manifest.json"]  # no staging left


def test_cli_leaves_nothing_half_written_on_error(tmp_path, monkeypatch):
    out = tmp_path / "paper"
    from balsi.core.files import atomic_write_text, staged_output

    with staged_output(out) as stage:  # a previous run, with its manifest
        atomic_write_text(stage / "summary.json", "previous run\n")

    def broken(*args, **kwargs):
        raise KeyboardInterrupt

    monkeypatch.setattr("balsi.cases.report.trajectory_table", broken)
    assert main(["paper", "--out", str(out), "--no-figures", "--quiet"]) == 130
    assert sorted(p.name for p in out.iterdir()) == [".balsi-manifest.json", "summary.json"]
    assert (out / "summary.json").read_text() == "previous run\n"


def test_cli_options(tmp_path):
    out = tmp_path / "p"
    assert main(["paper", "--out", str(out), "--no-figures", "--quiet", "--horizon", "8", "--period", "2",
                 "--alpha", "2", "--beta", "1.5,0.5", "--unknown", "a1,a2", "--rtol", "1e-10", "--atol", "1e-12"]) == 0
    summary = json.loads((out / "summary.json").read_text())
    assert summary["unknown"] == ["a1", "a2"] and summary["final"]["t"] == 8.0
    assert summary["settings"]["alpha"] == [[2.0, 0.0], [0.0, 2.0]]
    assert summary["settings"]["beta"] == [[1.5, 0.0], [0.0, 0.5]]
    assert summary["figures"] == []


@pytest.mark.parametrize(
    "argv, message",
    [
        (["--alpha", "1,2,3"], "--alpha takes 1, 2 or 4 values"),
        (["--unknown", "a1,x9"], "unknown name 'x9'"),
        (["--plant", "matlab"], "--plant must be 'python' or 'fmu:PATH'"),
        (["--beta", "-1"], "beta must be positive definite"),
    ],
)
def test_cli_errors_are_one_line(tmp_path, capsys, argv, message):
    assert main(["paper", "--out", str(tmp_path / "x"), "--no-figures", *argv]) == 2
    err = capsys.readouterr().err
    assert message in err and "Traceback" not in err
    assert not (tmp_path / "x").exists() or not list((tmp_path / "x").iterdir())


def test_cli_help_documents_every_option(capsys):
    with pytest.raises(SystemExit):
        main(["paper", "--help"])
    text = capsys.readouterr().out
    for option in ("--out", "--horizon", "--period", "--alpha", "--beta", "--unknown", "--rtol", "--atol", "--plant", "--method"):
        assert option in text
