"""The paper's case study: what the method page (docs/method.md) says it must show and `balsi paper`."""

import json
import math

import control as ct
import numpy as np
import pytest

import balsi
from balsi.cases import PAPER_SEED_THETA_HAT0, paper, paper_theta_hat0
from balsi.cli.main import main
from balsi.models import TwoLinkArm
from balsi.scenario import Scenario


@pytest.fixture(scope="module")
def runs():
    case, fixed = paper(), paper(identify=False)
    return case, balsi.simulate(case), fixed, balsi.simulate(fixed)


def test_paper_defaults_are_those_of_the_paper(runs):
    case = runs[0]
    assert case.horizon == 20.0 and case.period == 5.0
    assert case.solver == balsi.hybrid.SimulationOptions(method="DOP853", rtol=1e-9, atol=1e-11)
    assert case.unknown == ("a1", "a2", "a3", "a4")
    np.testing.assert_allclose(case.x0[:4], [0.0, math.pi / 6, -0.4, -0.1])
    np.testing.assert_allclose(case.q_des, [-math.pi / 2, 0.0])
    np.testing.assert_allclose(TwoLinkArm.seed_theta(case.theta_hat0), [2.338, 0.291, 0.72, 0.2], rtol=1e-12)
    np.testing.assert_array_equal(case.theta_hat0, paper_theta_hat0())
    # The TOML holds the paper's guess to the bit: the base parameters of the printed seed values.
    np.testing.assert_array_equal(case.theta_hat0[:4], TwoLinkArm.from_seed_theta(PAPER_SEED_THETA_HAT0))
    np.testing.assert_allclose(case.theta_hat0[4:], TwoLinkArm().base_parameters()[4:])  # gravity known
    ctrl = case.controller_block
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
    true = case.theta_true
    assert np.linalg.norm(first.info["theta_after"] - true) <= 1e-6 * np.linalg.norm(true)
    # Every later update is a periodic one T after the previous, and leaves θ̂ where it is.
    assert sum(ev.info["changed"] for ev in updates) <= 4
    for prev, ev in zip(updates, updates[1:]):
        assert ev.kind == "period" and ev.t == pytest.approx(prev.t + 5.0, abs=1e-9)


def test_events_and_estimates_are_those_measured_before_the_scenario_layer(runs):
    """Pinned (to 1e-12) from `balsi paper` on main before the paper became a scenario, then
    re-pinned once when the Python path started integrating the moments at a thousandth of the
    tolerance and stepping to its triggers: the first trigger moved from 1.7454252928593 to
    1.7454252927134 s, towards the 1.7454252927137 s of a run at rtol 1e-13 before that change,
    and θ̂ from 2.6e-10 to 4e-13 away from θ."""
    updates = runs[1].events.filter(block="identifier")
    times = [1.7454252927133986, 6.745425292713398, 11.7454252927134, 16.7454252927134]
    np.testing.assert_allclose([ev.t for ev in updates], times, rtol=1e-12)
    np.testing.assert_allclose(updates[0].info["theta_after"][:4],
                               [3.3400000000001864, 0.9700000000001061, 1.200000000000444, 2.3647750424515834e-14],
                               rtol=1e-12, atol=1e-12)
    fixed = runs[3]
    e = np.array([fixed.output(n)[-1] for n in ("e_q1", "e_q2", "e_qd1", "e_qd2")])
    assert np.linalg.norm(e) == pytest.approx(0.8569725151430175, rel=1e-12)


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


def test_a_plant_block_stands_for_the_scenarios_arm():
    block = TwoLinkArm().plant(name="arm")
    case = paper(plant=block, horizon=1.0)
    assert case.plant_block is block and case.x0[:4].tolist() == [0.0, math.pi / 6, -0.4, -0.1]
    np.testing.assert_array_equal(case.theta_true, TwoLinkArm().base_parameters())
    with pytest.raises(balsi.ScenarioError, match="^plant: expected a python-control block, got str"):
        paper(plant="arm.fmu")


def test_paper_case_argument_errors():
    with pytest.raises(balsi.InvalidArgumentError, match="unknown: unknown name 'c1'"):
        paper(unknown=["a1", "c1"])
    with pytest.raises(balsi.ScenarioError, match="^simulation.horizon: expected a positive number"):
        paper(horizon=0.0)
    with pytest.raises(balsi.ScenarioError, match='^identifier.period: expected a positive number or "none", got 0'):
        paper(period=0)
    with pytest.raises(TypeError, match="unexpected keyword argument.*T"):
        paper(T=5.0)
    wrong = ct.nlsys(lambda t, x, u, p: -x, None, inputs=["tau1", "tau2"], states=["y"], outputs=["y"], name="wrong")
    lacks = r"plant: the plant block lacks the model's signals \['q1', 'q2', 'qd1', 'qd2'\]"
    with pytest.raises(balsi.InvalidArgumentError, match=lacks):
        paper(plant=wrong)


@pytest.mark.slow
def test_cli_writes_figures_csv_and_summary(tmp_path, capsys):
    out = tmp_path / "paper"
    assert main(["paper", "--out", str(out), "--dpi", "50"]) == 0
    printed = capsys.readouterr().out
    assert "trigger" in printed and "without identifier" in printed
    summary = json.loads((out / "summary.json").read_text())
    assert set(summary) >= {"scenario", "theta_names", "theta_true", "theta_hat0", "unknown", "events", "final",
                            "no_identifier", "figures", "provenance"}
    assert summary["scenario"] == "paper" and len(summary["theta_true"]) == 7
    ev = summary["events"][0]
    assert ev["kind"] == "trigger" and ev["t"] < 5 and ev["rank"] == 4
    assert len(ev["theta_before"]) == len(ev["theta_after"]) == 7
    assert summary["final"]["error_norm"] < 1e-5 and summary["no_identifier"]["final_error_norm"] > 0.1
    assert {f"fig{k}" for k in range(2, 9)} == {name.split("_")[0] for name in summary["figures"]}
    for name in summary["figures"]:
        assert (out / name).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    header = (out / "trajectory.csv").read_text().splitlines()[0].split(",")
    assert header[0] == "t [s]"
    expected = {"q1 [rad]", "qd2 [rad/s]", "tau2 [N*m]", "a4_hat [kg*m^2]", "V [mixed: rad^2 and (rad/s)^2]",
                "threshold [mixed: rad^2 and (rad/s)^2]",
                "event_row"}
    assert expected <= set(header)
    # The resolved scenario reruns the result: same digest, same TOML.
    prov = summary["provenance"]
    assert (out / "scenario.toml").read_text() == prov["scenario_toml"]
    assert Scenario.from_toml(out / "scenario.toml").digest == prov["scenario_digest"]
    assert [p.name for p in out.iterdir() if p.name.startswith(".")] == [".balsi-manifest.json"]  # no staging left


def test_cli_leaves_nothing_half_written_on_error(tmp_path, monkeypatch):
    out = tmp_path / "paper"
    from balsi.core.files import atomic_write_text, staged_output

    with staged_output(out, kind="paper") as stage:  # a previous paper run, with its manifest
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
        (["--alpha", "1,2,3"], "controller.alpha as a diagonal must have length 2, got 3"),
        (["--period", "0"], '--period (identifier.period): expected a positive number or "none", got 0'),
        (["--set", "identifier.perod=2"], "identifier.perod: unknown key"),
        (["--fmu-step", "0.01"], "--fmu-interface and --fmu-step apply to --plant fmu:PATH only"),
        (["--unknown", "a1,x9"], "unknown name 'x9'"),
        (["--plant", "matlab"], "--plant must be 'python' or 'fmu:PATH'"),
        (["--beta", "-1"], "--beta (controller.beta): expected a positive number"),
        (["--beta", "[[1, 3], [-3, -1]]"], "controller.beta must be positive definite"),
    ],
)
def test_cli_errors_are_one_line(tmp_path, capsys, argv, message):
    assert main(["paper", "--out", str(tmp_path / "x"), "--no-figures", *argv]) == 2
    err = capsys.readouterr().err
    assert message in err and "Traceback" not in err
    assert not (tmp_path / "x").exists() or not list((tmp_path / "x").iterdir())


def test_cli_refuses_figures_it_cannot_draw(tmp_path, capsys, monkeypatch):
    assert main(["paper", "pendulum", "--out", str(tmp_path / "p")]) == 2
    err = capsys.readouterr().err
    assert "balsi paper draws the paper's two-link figures; scenario 'pendulum' identifies a Pendulum" in err
    argv = ["paper", "paper-fmu", "--out", str(tmp_path / "f"), "--set", 'plant={fmu = "/x.fmu"}']
    assert main(argv) == 2
    assert "plant.fmu: no such file" in capsys.readouterr().err
    # A plant block of undeclared parameters: no true values to draw.
    (tmp_path / "arm_block.py").write_text(
        "from balsi.models import TwoLinkArm\n\ndef make():\n    return TwoLinkArm().plant(name='arm')\n")
    monkeypatch.syspath_prepend(str(tmp_path))
    argv = ["paper", "--out", str(tmp_path / "b"), "--set", 'plant={factory = "arm_block:make"}',
            "--set", 'model={model = "two_link"}', "--allow-code"]
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert "which this plant does not give (an FMU plant declares them with plant.theta_true)" in err
    # Without figures any scenario's summary is written.
    assert main(["paper", "pendulum", "--out", str(tmp_path / "p"), "--no-figures", "--quiet",
                 "--set", "simulation.horizon=2"]) == 0
    assert json.loads((tmp_path / "p" / "summary.json").read_text())["theta_names"] == ["J", "mgl"]


def test_cli_help_documents_every_option(capsys):
    with pytest.raises(SystemExit):
        main(["paper", "--help"])
    text = capsys.readouterr().out
    for option in ("--out", "--horizon", "--period", "--alpha", "--beta", "--unknown", "--rtol", "--atol", "--plant",
                   "--method", "--set", "SCENARIO"):
        assert option in text
    # Defaults only where there are defaults, and in CLI terms.
    assert "None" not in text and "default: 120" in text and "default: paper" in text
