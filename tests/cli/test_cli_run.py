"""``balsi run`` on every built-in and on a scenario written from scratch; ``balsi scenarios``."""

import csv
import json
import re
import textwrap

import pytest

from balsi.cli.main import main
from balsi.scenario import Scenario, builtin_scenarios, load_scenario

FIGURES = {"errors.png", "torques.png", "estimates.png", "lyapunov.png"}


def strict_json(path):
    def refuse(token):
        raise AssertionError(f"{path} is not strict JSON: {token}")

    return json.loads(path.read_text(), parse_constant=refuse)


def read_csv(path):
    with open(path, newline="") as fh:
        rows = list(csv.reader(fh))
    return rows[0], rows[1:]


def check_run_folder(out, name):
    names = {p.name for p in out.iterdir()}
    assert names == FIGURES | {"summary.json", "trajectory.csv", "scenario.toml", ".balsi-manifest.json"}, names
    for fig in FIGURES:
        assert (out / fig).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    summary = strict_json(out / "summary.json")
    assert summary["scenario"] == name and sorted(summary["figures"]) == sorted(FIGURES)
    prov = summary["provenance"]
    assert prov["scenario_toml"] == (out / "scenario.toml").read_text()
    assert Scenario.from_toml(out / "scenario.toml").digest == prov["scenario_digest"]
    assert {"out", "scenario", "set", "dpi", "no_figures", "no_identifier", "quiet"} <= set(prov["options"])
    header, rows = read_csv(out / "trajectory.csv")
    assert header[0] == "t [s]" and "q1 [rad]" in header and "tau1 [N*m]" in header
    assert "V [mixed: rad^2 and (rad/s)^2]" in header  # V adds squared angles and squared rates
    assert header[-1] == "event_row"
    marks = [r[-1] for r in rows]
    t = [float(r[0]) for r in rows]
    for ev in summary["events"]:
        if ev["t"] < t[-1]:
            k = t.index(min(t, key=lambda s: abs(s - ev["t"])))
            assert marks[k] == "before" and marks[k + 1] == "after" and t[k] == t[k + 1]
    assert set(marks) <= {"", "before", "after"} and marks.count("before") == marks.count("after")
    return summary


def test_run_pendulum_writes_summary_csv_and_figures(tmp_path, capsys):
    out = tmp_path / "pend"
    assert main(["run", "pendulum", "--out", str(out), "--dpi", "40"]) == 0
    printed = capsys.readouterr().out
    assert "period" in printed and "true" in printed
    summary = check_run_folder(out, "pendulum")
    assert summary["theta_names"] == ["J", "mgl"] and summary["identify"] is True
    assert summary["final"]["theta_error_norm"] < 1e-8 and summary["final"]["error_norm"] < 2e-3
    assert summary["settings"]["period"] == 2.0 and summary["events"][0]["rank"] == 2
    header, _ = read_csv(out / "trajectory.csv")
    assert "J_hat [kg*m^2]" in header and "mgl_hat [N*m]" in header


def test_run_paper_and_its_rerun_from_the_written_scenario(tmp_path):
    out, again = tmp_path / "paper", tmp_path / "again"
    assert main(["run", "paper", "--out", str(out), "--dpi", "40", "--quiet", "--set", "simulation.horizon=6",
                 "--set", "identifier.period=2.5", "--set", "controller.alpha=1.5,1.2"]) == 0
    first = check_run_folder(out, "paper")
    assert first["settings"]["horizon"] == 6.0 and first["settings"]["period"] == 2.5
    assert first["settings"]["alpha"] == [[1.5, 0.0], [0.0, 1.2]]
    assert [ev["kind"] for ev in first["events"]] == ["trigger", "period"]
    assert first["events"][1]["t"] == pytest.approx(first["events"][0]["t"] + 2.5, abs=1e-9)
    # Rerun from the resolved scenario.toml: the same numbers.
    assert main(["run", str(out / "scenario.toml"), "--out", str(again), "--no-figures", "--quiet"]) == 0
    second = strict_json(again / "summary.json")
    for key in ("events", "final", "settings", "theta_true", "theta_hat0", "stats"):
        assert second[key] == first[key], key
    assert second["provenance"]["scenario_digest"] == first["provenance"]["scenario_digest"]


def test_run_without_identifier(tmp_path):
    out = tmp_path / "fixed"
    assert main(["run", "pendulum", "--out", str(out), "--no-identifier", "--no-figures", "--quiet"]) == 0
    summary = strict_json(out / "summary.json")
    assert summary["identify"] is False and summary["events"] == []
    header, _ = read_csv(out / "trajectory.csv")
    assert not any(h.startswith("threshold") for h in header)


@pytest.mark.slow
def test_run_paper_fmu(tmp_path, monkeypatch):
    monkeypatch.setenv("BALSI_CACHE_DIR", str(tmp_path / "cache"))
    out = tmp_path / "fmu"
    assert main(["run", "paper-fmu", "--out", str(out), "--dpi", "40", "--quiet", "--set", "simulation.horizon=3"]) == 0
    summary = check_run_folder(out, "paper-fmu")
    assert summary["theta_true"] == load_scenario("paper").build().theta_true.tolist()  # declared "model"
    assert summary["final"]["theta_error_norm"] < 1e-6
    # An FMU plant of undeclared parameters: no truth, no parameter error.
    other = tmp_path / "fmu2"
    assert main(["run", "paper-fmu", "--out", str(other), "--no-figures", "--quiet", "--set", "simulation.horizon=2",
                 "--set", 'plant={fmu = "builtin:TwoLinkArm-fmi2"}']) == 0
    bare = strict_json(other / "summary.json")
    assert bare["theta_true"] is None and bare["final"]["theta_error_norm"] is None
    first = summary["events"][0]
    assert first["kind"] == "trigger" and first["t"] == pytest.approx(1.74542529, abs=1e-6)


def test_every_builtin_is_covered_by_a_run_test():
    # paper, paper-fmu and pendulum here; the robots in test_scenario_robots.py.
    assert set(builtin_scenarios()) == {"paper", "paper-fmu", "pendulum", "three-link", "ur5-payload",
                                         "ur5-payload-friction"}


FACTORY = '''
import numpy as np
from balsi.models import EulerLagrangeModel


class Spring(EulerLagrangeModel):
    """m x'' + k x = f, theta = [m, k]."""

    n_dof, parameter_names = 1, ("m", "k")
    parameter_units = {"m": "kg", "k": "N/m"}

    def __init__(self, m, k):
        self.m, self.k = m, k

    def base_parameters(self):
        return np.array([self.m, self.k])

    def _mass_matrix(self, q, th):
        return np.array([[th[0]]])

    def _coriolis_matrix(self, q, qd, th):
        return np.zeros((1, 1))

    def _gravity(self, q, th):
        return np.array([th[1] * q[0]])

    def _momentum_regressor(self, q, qd):
        return np.array([[qd[0], 0.0]])

    def _momentum_rate_regressor(self, q, qd):
        return np.array([[0.0, -q[0]]])


def make(m=1.0, k=1.0):
    return Spring(m, k)
'''


def test_run_a_scenario_written_from_scratch_with_a_factory_plant(tmp_path, monkeypatch):
    (tmp_path / "my_spring.py").write_text(textwrap.dedent(FACTORY))
    monkeypatch.syspath_prepend(str(tmp_path))
    path = tmp_path / "spring.toml"
    path.write_text(textwrap.dedent('''
        name = "spring"
        description = "a mass on a spring"

        [plant]
        factory = "my_spring:make"
        m = 0.8
        k = 5.0

        [reference]
        q_des = [0.3]

        [controller]
        alpha = 2.0
        beta = 2.0

        [identifier]
        theta_hat0 = { m = 0.5, k = 1.0 }
        period = 1.0

        [simulation]
        horizon = 4.0
    '''))
    out = tmp_path / "out"
    assert main(["run", str(path), "--out", str(out), "--dpi", "40", "--quiet", "--allow-code"]) == 0
    summary = check_run_folder(out, "spring")
    assert summary["theta_true"] == [0.8, 5.0]
    assert summary["events"][0]["theta_after"] == pytest.approx([0.8, 5.0], rel=1e-7)
    header, _ = read_csv(out / "trajectory.csv")
    assert "m_hat [kg]" in header and "k_hat [N/m]" in header


@pytest.mark.parametrize(
    "argv, message",
    [
        (["pendulum", "--set", "identifier.perod=2"], "identifier.perod: unknown key"),
        (["pendulum", "--set", "identifier.period=-1"],
         'identifier.period: expected a positive number or "none", got -1'),
        (["pendulum", "--set", "controller.alpha=fast"], 'controller.alpha: expected a positive number'),
        (["pendulum", "--set", "initial.q=[1, 2]"], "initial.q: expected 1 value (one per joint), got 2"),
        (["nosuch"], "scenario: no built-in scenario 'nosuch'"),
        (["missing.toml"], "scenario: no such file 'missing.toml'"),
        (["pendulum", "--dpi", "0"], "--dpi must be positive"),
    ],
)
def test_run_errors_are_one_line_and_write_nothing(tmp_path, capsys, argv, message):
    out = tmp_path / "x"
    assert main(["run", *argv, "--out", str(out), "--no-figures"]) == 2
    err = capsys.readouterr().err
    assert err.startswith("balsi run: error: ") and message in err and "Traceback" not in err
    assert not out.exists() or not list(out.iterdir())


def test_set_needs_key_equals_value(capsys):
    with pytest.raises(SystemExit):
        main(["run", "pendulum", "--out", "x", "--set", "identifier.period"])
    assert "expected KEY=VALUE" in capsys.readouterr().err


def test_no_periodic_update_from_the_command_line(tmp_path):
    out = tmp_path / "np"
    assert main(["run", "pendulum", "--out", str(out), "--no-figures", "--quiet",
                 "--set", "identifier.period=none"]) == 0
    summary = strict_json(out / "summary.json")
    assert summary["settings"]["period"] is None and all(ev["kind"] != "period" for ev in summary["events"])
    assert 'period = "none"' in (out / "scenario.toml").read_text()


def test_scenarios_lists_and_shows(capsys):
    assert main(["scenarios"]) == 0
    lines = capsys.readouterr().out.splitlines()
    assert [line.split()[0] for line in lines] == list(builtin_scenarios())
    for name in builtin_scenarios():
        assert main(["scenarios", "show", name]) == 0
        text = capsys.readouterr().out
        assert Scenario.from_toml_text(text) == load_scenario(name)
    assert main(["scenarios", "show", "pendulum", "--resolved"]) == 0
    assert capsys.readouterr().out == load_scenario("pendulum").to_toml()
    assert main(["scenarios", "show", "nope"]) == 2
    assert "no built-in scenario 'nope'" in capsys.readouterr().err
    assert main(["scenarios", "show"]) == 2
    assert "needs NAME" in capsys.readouterr().err


def test_run_help_shows_defaults_only_where_there_are_some(capsys):
    with pytest.raises(SystemExit):
        main(["run", "--help"])
    text = capsys.readouterr().out
    assert "SCENARIO" in text and "--set KEY=VALUE" in text and "default: 120" in text and "None" not in text


def test_period_values_are_refused_alike_everywhere(tmp_path, capsys):
    """One meaning of 'no periodic update' and one check of a period, in every entry point."""
    for period in ("-1", "nan", "0"):
        for command in (["run", "pendulum", "--set", f"identifier.period={period}"],
                        ["paper", "--set", f"identifier.period={period}"], ["paper", "--period", period]):
            assert main([*command, "--out", str(tmp_path / "p"), "--no-figures", "--quiet"]) == 2
            err = capsys.readouterr().err
            # the same check and words; paper's shorthand also names itself: "--period (identifier.period): …"
            assert re.search(r'identifier\.period\)?: expected a positive number or "none", got', err), (command, err)


def test_run_leaves_nothing_half_written_when_interrupted(tmp_path, monkeypatch):
    out = tmp_path / "run"
    args = ["run", "pendulum", "--out", str(out), "--no-figures", "--quiet", "--set", "simulation.horizon=1"]
    assert main(args) == 0
    before = {p.name: p.read_bytes() for p in out.iterdir()}

    def broken(*args, **kwargs):
        raise KeyboardInterrupt

    monkeypatch.setattr("balsi.cases.report.trajectory_table", broken)
    assert main([*args[:-1], "simulation.horizon=2"]) == 130
    assert {p.name: p.read_bytes() for p in out.iterdir()} == before  # the previous run, whole


def test_run_refuses_a_file_as_out_before_simulating(tmp_path, capsys, monkeypatch):
    target = tmp_path / "file"
    target.write_text("x")

    def no_simulation(*args, **kwargs):
        raise AssertionError("simulated before checking --out")

    monkeypatch.setattr("balsi.hybrid.simulator.simulate", no_simulation)
    assert main(["run", "pendulum", "--out", str(target)]) == 2
    assert "exists and is not a folder" in capsys.readouterr().err


FLIPPED = "identifier.theta_hat0={a1=-2.338, a2=-0.291, a3=-0.8785, a4=-0.2277}"  # M(θ̂) indefinite


def test_a_run_stopped_by_a_guard_writes_what_it_computed_marked_stopped(tmp_path, capsys):
    out = tmp_path / "diverged"
    args = ["run", "paper", "--no-identifier", "--out", str(out), "--no-figures", "--quiet",
            "--set", "simulation.horizon=1000", "--set", FLIPPED]
    assert main(args) == 2
    err = capsys.readouterr().err
    assert "growing without bound" in err or "step stayed below" in err
    assert f"is in {out}" in err and "Traceback" not in err
    summary = strict_json(out / "summary.json")
    assert summary["status"] == "stopped" and summary["stop_reason"] in err
    _, rows = read_csv(out / "trajectory.csv")
    assert 0.5 < float(rows[-1][0]) < 1000.0  # the trajectory up to the stop


def test_paper_companion_loop_may_stop_without_failing_the_command(tmp_path, capsys):
    out = tmp_path / "paper"
    assert main(["paper", "--out", str(out), "--no-figures", "--quiet", "--set", "simulation.horizon=40",
                 "--set", FLIPPED]) == 0
    summary = strict_json(out / "summary.json")
    assert summary["status"] == "complete" and summary["stop_reason"] is None
    assert summary["final"]["error_norm"] < 1e-6  # identification rescues the loop ...
    fixed = summary["no_identifier"]
    assert fixed["status"] == "stopped" and fixed["stop_reason"]  # ... the fixed guess does not


def test_dpi_and_grids_that_cannot_fit_are_refused_before_simulating(tmp_path, capsys, monkeypatch):
    def no_simulation(*args, **kwargs):
        raise AssertionError("simulated before the checks")

    monkeypatch.setattr("balsi.cli.run.simulate_reporting", no_simulation)
    assert main(["run", "pendulum", "--out", str(tmp_path / "a"), "--dpi", "100000"]) == 2
    assert "pixels" in capsys.readouterr().err
    # 1e6 s on a 0.1 s grid is allowed by the scenario; the recorded states and signals would not fit.
    assert main(["run", "ur5-payload", "--out", str(tmp_path / "b"), "--no-figures",
                 "--set", "simulation.horizon=1e6", "--set", "simulation.output_step=0.1"]) == 2
    err = capsys.readouterr().err
    assert "simulation.output_step" in err and "GiB" in err
