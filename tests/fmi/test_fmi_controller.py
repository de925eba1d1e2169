"""The adaptive controller as an FMU: its torque, its identifier, and the FMU-to-FMU loop."""

from __future__ import annotations

import math

import numpy as np
import pytest
from fmpy import read_model_description
from fmpy.validation import validate_fmu

import balsi
from balsi.cases import paper, paper_theta_hat0
from balsi.control import CertaintyEquivalenceController
from balsi.core import FMUError, InvalidArgumentError
from balsi.fmi import cosimulate, export_controller
from balsi.fmi.export import controller_start_values
from balsi.fmi.instance import FMUInstance
from balsi.fmi.safety import extract_fmu
from balsi.models import TwoLinkArm

from support.fmi_fixtures import PAPER_START, VERSIONS, fmus  # noqa: F401 - pytest fixture

THETA = ["a1", "a2", "a3", "a4", "b1", "b2c", "b2s"]


@pytest.fixture(scope="module")
def python_run():
    return balsi.simulate(paper())


def loop(fmus, v, h, horizon=20.0, controller=None, start=None):
    units = {"controller": controller or fmus.path("BaLSIController", v), "arm": fmus.path("TwoLinkArm", v)}
    return cosimulate(units, horizon, h, start_values={"arm": PAPER_START, **(start or {})})


def fmu_events(res):
    """(time, kind, estimate after) of each identifier event of a co-simulation."""
    n = res["controller.n_updates"]
    idx = np.flatnonzero(np.diff(n)) + 1
    kinds = {1: "trigger", 2: "period"}
    return [(res.time[k], kinds[int(res["controller.last_kind"][k])],
             np.array([res[f"controller.{p}_hat"][k] for p in THETA])) for k in idx]


@pytest.mark.slow
def test_exported_controller_validates_and_carries_the_options(tmp_path):
    results = export_controller(tmp_path, theta_hat0=paper_theta_hat0(), period=2.0, alpha=[1.0, 2.0], beta=3.0,
                                unknown=["a1", "a2"], q_des=[0.1, 0.2], margin=0.5, trigger=False)
    assert [r.path.name for r in results] == ["BaLSIController-fmi2.fmu", "BaLSIController-fmi3.fmu"]
    for r in results:
        assert validate_fmu(str(r.path)) == []
        md = read_model_description(str(r.path))
        assert md.coSimulation is not None and md.modelExchange is None
        start = {v.name: v.start for v in md.modelVariables}
        assert float(start["T"]) == 2.0 and float(start["alpha_22"]) == 2.0 and float(start["beta_11"]) == 3.0
        assert float(start["q2_des"]) == 0.2 and float(start["margin_gain"]) == 0.5
        assert start["estimate_a2"] in ("true", True) and start["estimate_a3"] in ("false", False)
        assert start["trigger_enabled"] in ("false", False)
        names = {v.name for v in md.modelVariables if v.causality == "input"}
        assert {"q1", "q2", "qd1", "qd2", "q1_des", "qdd2_des"} <= names
        outs = {v.name for v in md.modelVariables if v.causality == "output"}
        assert {"tau1", "tau2", "a1_hat", "b2s_hat", "V", "threshold", "n_updates"} <= outs


@pytest.mark.parametrize("v", VERSIONS)
def test_controller_torque_equals_the_python_controller(fmus, v):
    """eq. (42) in C against balsi.control.CertaintyEquivalenceController, at random points."""
    arm = TwoLinkArm()
    alpha, beta = np.array([[1.5, 0.2], [0.1, 0.8]]), np.array([[2.0, 0.0], [0.3, 1.2]])
    ctrl = CertaintyEquivalenceController(arm, alpha, beta)
    theta0 = paper_theta_hat0()
    start = controller_start_values(theta_hat0=theta0, alpha=alpha, beta=beta)
    fmu = extract_fmu(fmus.path("BaLSIController", v), "cs")
    inst = FMUInstance(fmu, "controller")
    try:
        inst.initialize(0.0, start, None, None)
        inputs = inst.channel(["q1", "q2", "qd1", "qd2", "q1_des", "q2_des", "qd1_des", "qd2_des", "qdd1_des",
                               "qdd2_des"])
        tau = inst.channel(["tau1", "tau2"])
        rng = np.random.default_rng(7)
        for _ in range(20):
            u = rng.uniform(-2.0, 2.0, 10)
            inputs.set(u)
            expected = ctrl.torque(u[0:2], u[2:4], u[4:6], u[6:8], u[8:10], theta0)
            assert np.allclose(tau.get(), expected, rtol=1e-12, atol=1e-12)
    finally:
        inst.free()
        fmu.cleanup()


@pytest.mark.parametrize("v", VERSIONS)
@pytest.mark.slow
def test_fmu_to_fmu_loop_reproduces_the_python_results(fmus, v, python_run):
    """Controller FMU + plant FMU in a plain fmpy master loop, h = 1 ms.

    The controller samples q, q' at the communication points and the arm holds the
    torque over each step: event times deviate by O(h) (measured 0.57 h with the hold compensation, 4.6 h without); the
    estimates agree to 1.5e-11 (relative): the identifier reads the torque the arm
    applied and integrates Y_CG along the Hermite interpolant (O(h^4))."""
    h = 1e-3
    res = loop(fmus, v, h)
    ref = [(e.t, e.info["kind"], e.info["theta_after"]) for e in python_run.events if e.block == "identifier"]
    got = fmu_events(res)
    assert [k for _, k, _ in got] == [k for _, k, _ in ref] == ["trigger", "period", "period", "period"]
    for (t, _, th), (tr, _, thr) in zip(got, ref):
        assert abs(t - tr) <= 8 * h
        assert np.linalg.norm(th - thr) / np.linalg.norm(thr) <= 1e-5
    q = np.array([res["arm.q1"], res["arm.q2"]])
    q_ref = np.array([np.interp(res.time, python_run.t, python_run.output(n)) for n in ("q1", "q2")])
    assert np.max(np.abs(q - q_ref)) <= 20 * h  # trajectories within O(h)
    assert abs(res["arm.q1"][-1] + math.pi / 2) <= 1e-6 and abs(res["arm.q2"][-1]) <= 1e-6  # converged
    assert np.max(np.abs(res["controller.tau1"][-10:])) <= 1e-4


def test_fmu_to_fmu_deviation_shrinks_with_the_step(fmus, python_run):
    ref = next(e for e in python_run.events if e.block == "identifier")
    dev = {}
    for h in (0.01, 0.005):
        t, kind, th = fmu_events(loop(fmus, "2.0", h, horizon=3.0))[0]
        assert kind == "trigger"
        dev[h] = (abs(t - ref.t), np.linalg.norm(th - ref.info["theta_after"]))
    assert dev[0.005][0] < 0.7 * dev[0.01][0]
    assert dev[0.005][1] < 0.4 * dev[0.01][1]  # O(h^4) in h since the Hermite quadrature


def test_fmu_loop_follows_the_options_like_the_python_case(fmus, tmp_path):
    """Two unknowns, no periodic update: only trigger events; a3, a4 are known (true values)."""
    (ctrl,) = export_controller(tmp_path, fmi_versions=["2.0"], theta_hat0=paper_theta_hat0(), unknown=["a1", "a2"],
                                period=None)
    starts = {v.name: v.start for v in read_model_description(str(ctrl.path)).modelVariables}
    assert abs(float(starts["a3_hat0"]) - 1.2) < 1e-15
    py = balsi.simulate(paper(unknown=("a1", "a2"), period=None, horizon=8.0))
    ref = [(e.t, e.info["kind"]) for e in py.events if e.block == "identifier"]
    got = fmu_events(loop(fmus, "2.0", 2e-3, horizon=8.0, controller=ctrl.path))
    assert [k for _, k, _ in got] == [k for _, k in ref] and ref and all(k == "trigger" for _, k in ref)
    for (t, _, th), (tr, _) in zip(got, ref):
        assert abs(t - tr) <= 0.05
        assert np.array_equal(th[2:], TwoLinkArm().base_parameters()[2:])


def test_controller_parameters_are_checked_by_the_fmu(fmus):
    with pytest.raises(FMUError, match="alpha and beta must be positive definite"):
        loop(fmus, "2.0", 0.01, horizon=0.1, start={"controller": {"alpha_11": -1.0}})
    with pytest.raises(FMUError, match="at least one estimate_"):
        loop(fmus, "3.0", 0.01, horizon=0.1, start={"controller": {f"estimate_{p}": False for p in THETA}})


def test_export_options_are_checked(tmp_path):
    cases = [
        (dict(alpha=[[1.0, 0.0], [0.0, -1.0]]), InvalidArgumentError, "alpha must be positive definite"),
        (dict(theta_hat0=[1.0, 2.0]), InvalidArgumentError, "theta_hat0 must have length 7"),
        (dict(unknown=["a9"]), InvalidArgumentError, "unknown name 'a9'"),
        (dict(period=-1.0), InvalidArgumentError, "period must be a positive"),
        (dict(q_des=[0.0]), InvalidArgumentError, "q_des must have length 2"),
        (dict(data_tol=2.0), InvalidArgumentError, "data_tol"),
        (dict(colour="red"), TypeError, "colour"),
    ]
    for kwargs, exc, message in cases:
        with pytest.raises(exc, match=message):
            export_controller(tmp_path, **{"theta_hat0": paper_theta_hat0(), **kwargs})
    # the initial guess is the caller's: the general layer has no worked example to take it from
    with pytest.raises(InvalidArgumentError, match=r"theta_hat0: expected the initial estimate of the 7 base"):
        export_controller(tmp_path)
    with pytest.raises(InvalidArgumentError, match=r"theta_hat0: expected .*, got None"):
        controller_start_values(theta_hat0=None)
    assert not list(tmp_path.iterdir())


def test_cli_export_controller(tmp_path, capsys):
    """The two-link options of the older command are --set overrides of the paper scenario."""
    from balsi.cli import main

    assert main(["fmu", "export-controller", "--out", str(tmp_path), "--fmi-version", "2",
                 "--set", "identifier.period=2.5", "--set", "controller.alpha=2", "--set", "controller.beta=[1, 3]",
                 "--set", "reference.q_des=[-1.5, 0.1]", "--set", "identifier.lyapunov=[1.0, 2.0]",
                 "--host-delay", "1"]) == 0
    path = tmp_path / "BaLSIController-fmi2.fmu"
    assert f"wrote {path}" in capsys.readouterr().out
    start = {v.name: v.start for v in read_model_description(str(path)).modelVariables}
    assert float(start["T"]) == 2.5 and float(start["alpha_11"]) == 2.0 and float(start["beta_22"]) == 3.0
    assert float(start["q1_des"]) == -1.5 and float(start["velocity_weight"]) == 2.0
    assert start["estimate_a4"] in ("true", True) and start["estimate_b1"] in ("false", False)
    assert int(start["host_delay"]) == 1
    assert main(["fmu", "export-controller", "--out", str(tmp_path / "x"), "--set", "controller.alpha=[1, 2, 3]"]) == 2
    assert "controller.alpha" in capsys.readouterr().err
    assert not (tmp_path / "x").exists()


def test_controller_refuses_non_finite_measurements(fmus):
    fmu = extract_fmu(fmus.path("BaLSIController", "2.0"), "cs")
    inst = FMUInstance(fmu, "controller")
    try:
        inst.initialize(0.0, {}, None, None)
        inst.channel(["q1"]).set([float("nan")])
        with pytest.raises(FMUError, match="inputs are not finite"):
            inst.do_step(0.0, 0.01)
    finally:
        inst.free()
        fmu.cleanup()


def test_initial_estimate_outside_theta_is_refused(tmp_path):
    """Θ given at export must contain θ̂0 (with the known parameters' true values), as for the Python case."""
    from balsi.core import ParameterSetError
    from balsi.identify.parameter_sets import Box, TwoLinkConsistentSet

    theta0 = paper_theta_hat0()
    a1, a2, a3, a4 = theta0[:4]
    assert a2 * (a1 - a2) < a3**2 + a4**2  # the paper's guess is not physically consistent
    with pytest.raises(ParameterSetError, match="in the parameter set TwoLinkConsistentSet, got"):
        export_controller(tmp_path, theta_hat0=theta0, parameter_set=TwoLinkConsistentSet())
    with pytest.raises(ParameterSetError, match="in the parameter set Box, got"):
        controller_start_values(theta_hat0=theta0, parameter_set=Box(np.full(7, 3.0), np.full(7, 100.0)))
    with pytest.raises(InvalidArgumentError, match="parameter_set: expected a balsi.identify.ParameterSet"):
        controller_start_values(theta_hat0=theta0, parameter_set="consistent")
    ok = controller_start_values(theta_hat0=TwoLinkArm().base_parameters() * 1.1, parameter_set=TwoLinkConsistentSet())
    assert ok["a1_hat0"] == pytest.approx(3.34 * 1.1)
    assert not list(tmp_path.iterdir())


@pytest.mark.parametrize("scenario", ["pendulum", "three-link"])
def test_a_robots_controller_torque_equals_the_python_controller(tmp_path, scenario):
    """eq. (42) in the generated FMU against the Python block of the scenario's own model, at random
    points (one joint: a described model; three joints: the C rigid-body engine)."""
    case = balsi.load_scenario(scenario).replace("controller.alpha", 1.5).build()
    (res,) = export_controller(tmp_path, case, fmi_versions=["2.0"], windows=False)
    assert validate_fmu(str(res.path)) == []
    model, ctrl = case.model, case.controller_block
    n, names = model.n_dof, model.parameter_names
    theta = case.theta_hat0 * np.linspace(0.7, 1.3, len(names))
    fmu = extract_fmu(res.path, "cs")
    inst = FMUInstance(fmu, "controller")
    try:
        inst.initialize(0.0, {f"{p}_hat0": float(x) for p, x in zip(names, theta)}, None, None)
        labels = [f"{s}{i}{t}" for s, t in (("q", ""), ("qd", ""), ("q", "_des"), ("qd", "_des"), ("qdd", "_des"))
                  for i in range(1, n + 1)]
        inputs, tau = inst.channel(labels), inst.channel([f"tau{i}" for i in range(1, n + 1)])
        rng = np.random.default_rng(11)
        for _ in range(10):
            u = rng.uniform(-1.0, 1.0, 5 * n)
            inputs.set(u)
            expected = ctrl.torque(*np.split(u, 5), theta)
            assert np.allclose(tau.get(), expected, rtol=1e-11, atol=1e-11)
    finally:
        inst.free()
        fmu.cleanup()
