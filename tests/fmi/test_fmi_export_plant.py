"""balsi fmu export-plant: a scenario's plant as FMUs, validated, simulated by fmpy against balsi's plant block."""

from __future__ import annotations

import shutil
import warnings
import zipfile

import numpy as np
import pytest
from fmpy import read_model_description, simulate_fmu
from fmpy.validation import validate_fmu

import balsi
from balsi.cli import main
from balsi.core import FMUError, InvalidArgumentError
from balsi.fmi import load
from balsi.fmi.build import WINDOWS_CC
from balsi.fmi.export_plant import export_plant
from balsi.models import Pendulum, TwoLinkArm
from balsi.scenario import load_scenario
from balsi.scenario.build import make_model

from support.fmi_masters import fmi2_callbacks
from support.model_cases import UserPendulum

pytestmark = pytest.mark.skipif(shutil.which("gcc") is None, reason="gcc is not installed")

SCENARIOS = {"three-link": "ThreeLinkPlant", "ur5-payload": "Ur5PayloadPlant"}
VERSIONS = ("2.0", "3.0")


@pytest.fixture(scope="module")
def exported(tmp_path_factory):
    """Both scenarios' plants exported through the CLI, FMI 2.0 and 3.0 (with Windows DLLs when mingw is here)."""
    out = tmp_path_factory.mktemp("plants")
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # a compiler warning fails the export here
        for scenario in SCENARIOS:
            assert main(["fmu", "export-plant", scenario, "--out", str(out), "--quiet"]) == 0
    return out


def _path(folder, scenario, v):
    return folder / f"{SCENARIOS[scenario]}-fmi{v[0]}.fmu"


def _plant(scenario):
    sc = load_scenario(scenario)
    return make_model(sc.plant, "plant"), np.array(sc.initial.q), np.array(sc.initial.qd)


@pytest.mark.slow  # the module's exports: about 30 s
def test_every_exported_plant_validates_with_both_interfaces_and_its_binaries(exported):
    for scenario in SCENARIOS:
        model, _, _ = _plant(scenario)
        for v in VERSIONS:
            path = _path(exported, scenario, v)
            assert validate_fmu(str(path)) == [], path.name
            md = read_model_description(str(path))
            assert md.modelExchange is not None and md.coSimulation is not None
            n = model.n_dof
            names = {sv.name: sv for sv in md.modelVariables}
            assert [names[f"tau{i + 1}"].causality for i in range(n)] == ["input"] * n
            for i in range(n):
                assert names[f"q{i + 1}"].causality == names[f"qd{i + 1}"].causality == "output"
                assert names[f"tau{i + 1}_applied"].causality == "output"
            for p, value in zip(model.parameter_names, model.base_parameters(), strict=True):
                assert names[p].causality == "parameter" and float(names[p].start) == value
            with zipfile.ZipFile(path) as zf:
                members = zf.namelist()
            assert "sources/rigid_body.c" in members and "sources/balsi_model.h" in members
            windows = "binaries/win64/" if v == "2.0" else "binaries/x86_64-windows/"
            if shutil.which(WINDOWS_CC):
                assert any(m.startswith(windows) and m.endswith(".dll") for m in members), members


@pytest.mark.slow  # the module's exports: about 30 s
def test_start_values_are_the_scenarios_initial_state(exported):
    model, q0, qd0 = _plant("ur5-payload")
    md = read_model_description(str(_path(exported, "ur5-payload", "3.0")))
    start = {sv.name: sv.start for sv in md.modelVariables}
    assert [float(start[f"q{i + 1}"]) for i in range(6)] == q0.tolist()
    assert [float(start[f"qd{i + 1}"]) for i in range(6)] == qd0.tolist()


def _balsi_reference(model, q0, qd0, tau, horizon, t_eval):
    res = balsi.simulate(model.plant(name="plant"), {"plant": np.concatenate([q0, qd0])}, horizon, inputs=tau,
                         t_eval=t_eval, rtol=1e-11, atol=1e-12)
    n = model.n_dof
    return np.column_stack([res.output(f"q{i + 1}") for i in range(n)] + [res.output(f"qd{i + 1}") for i in range(n)])


@pytest.mark.slow
@pytest.mark.parametrize("scenario", list(SCENARIOS))
@pytest.mark.parametrize("v", VERSIONS)
def test_fmpy_simulates_the_exported_plant_as_balsis_plant_block(exported, scenario, v):
    model, q0, qd0 = _plant(scenario)
    n = model.n_dof
    # gravity compensation plus a push of about 1 rad/s² per joint: a smooth swing
    tau = model.gravity(q0) + model.mass_matrix(q0) @ np.linspace(1.0, -1.0, n)
    horizon, dt = 1.0, 0.05
    t_eval = np.linspace(0.0, horizon, 21)
    ref = _balsi_reference(model, q0, qd0, tau, horizon, t_eval)
    assert np.ptp(ref[:, :n], axis=0).max() > 0.05  # it moved
    start = {f"tau{i + 1}": float(tau[i]) for i in range(n)}
    names = [f"q{i + 1}" for i in range(n)] + [f"qd{i + 1}" for i in range(n)]
    path = str(_path(exported, scenario, v))
    me = simulate_fmu(path, fmi_type="ModelExchange", start_values=start, stop_time=horizon, output_interval=dt,
                      relative_tolerance=1e-11, solver="CVode")
    cs = simulate_fmu(path, fmi_type="CoSimulation", start_values=start, stop_time=horizon, output_interval=dt)
    # fmpy's CVODE at rtol 1e-11 (its error dominates); the FMU's RK4 at h = 1 ms (error ~ h^4)
    for res, tol in ((me, 1e-6), (cs, 1e-7)):
        assert np.allclose(res["time"], t_eval)
        got = np.column_stack([res[nm] for nm in names])
        assert np.max(np.abs(got - ref)) <= tol
        for i in range(n):
            assert np.all(res[f"tau{i + 1}_applied"] == tau[i])
    # the same Model Exchange FMU under balsi's integrator and tolerances: the right-hand sides agree
    with load(path, "me", name="plant") as block:
        res = balsi.simulate(block, None, horizon, inputs=tau, t_eval=t_eval, rtol=1e-11, atol=1e-12)
    got = np.column_stack([res.output(nm) for nm in names])
    assert np.max(np.abs(got - ref)) <= 1e-10


def test_the_two_link_export_matches_the_hand_written_arm_fmu(tmp_path):
    """Two C sources of the same arm: the generic plant with the translated equations, and TwoLinkArm/model.c."""
    from balsi.fmi import build_fmu

    start = {"q1": 0.1, "q2": 0.5, "qd1": -0.4, "qd2": 0.2}
    [generic] = export_plant(TwoLinkArm(), tmp_path, q0=[0.1, 0.5], qd0=[-0.4, 0.2], fmi_versions=["2.0"],
                             windows=False)
    hand = build_fmu("TwoLinkArm", tmp_path, "2.0", start_values=start, windows=False)
    inputs = {"tau1": 3.0, "tau2": -1.0}
    runs = [simulate_fmu(str(p), fmi_type="ModelExchange", start_values=inputs, stop_time=2.0, output_interval=0.1,
                         relative_tolerance=1e-11) for p in (generic.path, hand.path)]
    for name in start:
        assert np.max(np.abs(runs[0][name] - runs[1][name])) <= 1e-7
    assert np.ptp(runs[0]["q1"]) > 0.1


def test_a_mass_matrix_that_is_not_positive_definite_is_refused_at_initialisation(tmp_path):
    [res] = export_plant(Pendulum(), tmp_path, q0=[0.3], fmi_versions=["3.0"], windows=False)
    assert simulate_fmu(str(res.path), stop_time=0.1)["q1"][0] == 0.3
    with pytest.raises(Exception, match="(?i)error|failed"):
        simulate_fmu(str(res.path), start_values={"J": -1.0}, stop_time=0.1)


def test_bad_arguments_are_typed_errors(tmp_path):
    with pytest.raises(FMUError, match="UserPendulum has no C form"):
        export_plant(UserPendulum(), tmp_path)
    with pytest.raises(InvalidArgumentError, match="q0"):
        export_plant(Pendulum(), tmp_path, q0=[0.1, 0.2])
    with pytest.raises(InvalidArgumentError, match="qd0 must be finite"):
        export_plant(Pendulum(), tmp_path, qd0=[float("nan")])
    with pytest.raises(InvalidArgumentError, match="name: expected a C identifier"):
        export_plant(Pendulum(), tmp_path, name="1 plant")
    with pytest.raises(InvalidArgumentError, match="cs_step"):
        export_plant(Pendulum(), tmp_path, cs_step=0.0)
    with pytest.raises(InvalidArgumentError, match="model: expected an EulerLagrangeModel"):
        export_plant("pendulum", tmp_path)
    assert not list(tmp_path.iterdir())  # nothing half-written


def test_cli_exports_a_scenario_and_refuses_an_fmu_plant(tmp_path, capsys):
    assert main(["fmu", "export-plant", "pendulum", "--out", str(tmp_path), "--fmi-version", "2",
                 "--set", "initial.q=[0.4]", "--cs-step", "0.002"]) == 0
    assert "PendulumPlant-fmi2.fmu" in capsys.readouterr().out
    md = read_model_description(str(tmp_path / "PendulumPlant-fmi2.fmu"))
    start = {v.name: v.start for v in md.modelVariables}
    assert float(start["q1"]) == 0.4 and float(start["cs_step"]) == 0.002
    assert main(["fmu", "export-plant", "pendulum", "--out", str(tmp_path), "--fmi-version", "2"]) == 2
    assert "already holds PendulumPlant-fmi2.fmu" in capsys.readouterr().err  # no silent overwrite
    assert main(["fmu", "export-plant", "paper-fmu", "--out", str(tmp_path / "x")]) == 2
    err = capsys.readouterr().err
    assert "balsi fmu export-plant: error: plant: expected a model or a URDF robot" in err


def _friction_model(label):
    from balsi.models import robots

    if label == "arm":
        return TwoLinkArm(friction={"joint2": {"viscous": 0.3, "coulomb": 0.2}}, armature={"joint2": 0.02})
    if label == "three-link":
        return robots.load_robot("three_link_spatial", friction={"waist": {"viscous": 0.4, "coulomb": 0.2}},
                                 armature={"shoulder": 0.05})
    return _plant(label)[0]  # a built-in scenario's plant


@pytest.mark.parametrize("label", ["arm", "three-link",
                                   pytest.param("ur5-payload-friction", marks=pytest.mark.slow)])
def test_exported_plant_carries_friction_and_armature(label, tmp_path):
    model = _friction_model(label)
    n = model.n_dof
    q0, qd0 = np.linspace(0.1, 0.3, n), np.zeros(n)
    [res] = export_plant(model, tmp_path, q0=q0, qd0=qd0, fmi_versions=["2.0"], windows=False)
    tau = model.gravity(q0) + model.mass_matrix(q0) @ np.linspace(1.0, -1.0, n)
    t_eval = np.linspace(0.0, 1.0, 11)
    ref = _balsi_reference(model, q0, qd0, tau, 1.0, t_eval)
    frictionless = type(model)() if label == "arm" else None
    with load(res.path, "me", name="plant") as block:
        out = balsi.simulate(block, None, 1.0, inputs=tau, t_eval=t_eval, rtol=1e-11, atol=1e-12)
    got = np.column_stack([out.output(f"q{i + 1}") for i in range(n)] + [out.output(f"qd{i + 1}") for i in range(n)])
    assert np.max(np.abs(got - ref)) <= 1e-9
    units = {sv.name: sv.unit for sv in read_model_description(str(res.path)).modelVariables}
    if label == "three-link":
        assert (units["waist_fv"], units["waist_fc"], units["shoulder_ia"]) == ("N.m.s/rad", "N.m", "kg.m2")
    if frictionless is not None:  # the terms matter: without them the run differs
        plain = _balsi_reference(frictionless, q0, qd0, tau, 1.0, t_eval)
        assert np.max(np.abs(plain - ref)) > 1e-3


@pytest.mark.slow
@pytest.mark.skipif(shutil.which(WINDOWS_CC) is None, reason=f"{WINDOWS_CC} not installed")
@pytest.mark.parametrize("v", VERSIONS)
def test_windows_dll_of_an_exported_robot_exports_every_promised_function(exported, v):
    from balsi.fmi.build import fmi_include_dir, windows_platform_dir

    from support.fmi_pe import IMAGE_FILE_MACHINE_AMD64, PEFile, promised_functions

    path = _path(exported, "ur5-payload", v)
    md = read_model_description(str(path))
    with zipfile.ZipFile(path) as zf:
        pe = PEFile(zf.read(f"binaries/{windows_platform_dir(v)}/{md.modelExchange.modelIdentifier}.dll"))
    assert pe.machine == IMAGE_FILE_MACHINE_AMD64 and pe.is_dll
    header = fmi_include_dir() / ("fmi2Functions.h" if v == "2.0" else "fmi3Functions.h")
    assert not promised_functions(header, True, True) - set(pe.exports())
    assert {d.lower() for d in pe.imported_dlls()} <= {"kernel32.dll", "msvcrt.dll"}


@pytest.mark.slow  # the module's exports: about 30 s
def test_an_exported_robots_sources_rebuild_outside_balsi(exported, tmp_path):
    """The archive's sources/ and the standard's headers are all a plain compiler needs (macOS users)."""
    import os
    import subprocess

    from balsi.fmi.build import fmi_include_dir

    original = _path(exported, "three-link", "2.0")
    tree = tmp_path / "fmu"
    with zipfile.ZipFile(original) as zf:
        zf.extractall(tree)
    lib = next((tree / "binaries").glob("linux64/*.so"))
    lib.unlink()
    work = tmp_path / "build"
    shutil.copytree(tree / "sources", work)
    for h in fmi_include_dir().glob("fmi2*.h"):
        shutil.copy(h, work)
    files = sorted(p.name for p in work.glob("*.c"))  # FMI 2.0: the glue, instance.c, the model and its engine
    subprocess.run(["gcc", "-shared", "-fPIC", "-O2", "-I.", *files, "-o", str(lib), "-lm"], cwd=work, check=True,
                   env={"PATH": os.environ.get("PATH", "")})
    rebuilt = tmp_path / original.name
    with zipfile.ZipFile(rebuilt, "w") as zf:
        for p in sorted(tree.rglob("*")):
            if p.is_file():
                zf.write(p, p.relative_to(tree).as_posix())
    opts = dict(fmi_type="ModelExchange", stop_time=0.5, output_interval=0.05, start_values={"tau1": 0.5})
    a, b = simulate_fmu(str(original), **opts), simulate_fmu(str(rebuilt), **opts)
    for name in ("q1", "q2", "q3", "qd3"):
        assert np.allclose(a[name], b[name], rtol=1e-12, atol=1e-14)


@pytest.mark.parametrize("model", ["three-link", "arm-friction"])
def test_exported_plant_sources_compile_without_warnings_even_pedantic(model, tmp_path):
    from balsi.models import robots

    plant = robots.load_robot("three_link_spatial") if model == "three-link" else _friction_model("arm")
    [res] = export_plant(plant, tmp_path, fmi_versions=["3.0"], windows=False,
                         cflags=("-Werror", "-Wpedantic", "-Wshadow", "-Wconversion"))
    assert res.compiler_output == "" and "-Wpedantic" in res.command
    assert validate_fmu(str(res.path)) == []


def test_a_mass_matrix_that_loses_definiteness_on_the_way_stops_the_run(tmp_path):
    """a3 = 2 gives a two-link M(q) positive definite at q2 = π/2 but not at q2 = 0, where the arm swings to."""
    [res] = export_plant(TwoLinkArm(), tmp_path, q0=[0.0, np.pi / 2], qd0=[0.0, 3.0], fmi_versions=["2.0"],
                         windows=False)
    messages = []

    def logger(component, instance, status, category, message):
        messages.append(message.decode())

    try:
        with pytest.raises(Exception, match="fmi2DoStep failed"):
            simulate_fmu(str(res.path), fmi_type="CoSimulation", start_values={"a3": 2.0}, stop_time=1.0,
                         logger=logger)
    finally:
        fmi2_callbacks()  # fmpy's proxy would call the freed logger next (support.fmi_masters)
    assert any("M(q) is not positive definite at t = " in m for m in messages), messages


@pytest.mark.slow
@pytest.mark.parametrize("v", VERSIONS)
def test_co_simulation_under_a_varying_torque_holds_it_over_each_step_and_reports_it(exported, v):
    """fmpy holds each communication point's torque over the step (ZOH); balsi integrates the same
    piecewise-constant torque interval by interval. tau_applied at t_k is the torque held over [t_{k-1}, t_k]."""
    model, q0, qd0 = _plant("ur5-payload")
    n, h, steps = model.n_dof, 0.02, 25
    t = h * np.arange(steps + 1)
    push = model.mass_matrix(q0) @ np.linspace(1.0, -1.0, n)
    taus = model.gravity(q0) + np.sin(2 * np.pi * t / 0.5)[:, None] * push
    signal = np.zeros(steps + 1, dtype=[("time", float)] + [(f"tau{i + 1}", float) for i in range(n)])
    signal["time"] = t
    for i in range(n):
        signal[f"tau{i + 1}"] = taus[:, i]
    res = simulate_fmu(str(_path(exported, "ur5-payload", v)), fmi_type="CoSimulation", input=signal,
                       stop_time=t[-1], output_interval=h)
    assert np.allclose(res["time"], t)
    x, states = np.concatenate([q0, qd0]), [np.concatenate([q0, qd0])]
    for k in range(steps):
        seg = balsi.simulate(model.plant(name="plant"), {"plant": x}, h, inputs=taus[k], rtol=1e-11, atol=1e-12)
        x = np.array([seg.output(f"q{i + 1}")[-1] for i in range(n)] + [seg.output(f"qd{i + 1}")[-1] for i in range(n)])
        states.append(x)
    got = np.column_stack([res[f"q{i + 1}"] for i in range(n)] + [res[f"qd{i + 1}"] for i in range(n)])
    assert np.max(np.abs(got - np.array(states))) <= 1e-7
    assert np.ptp(got[:, :n], axis=0).max() > 0.01
    applied = np.column_stack([res[f"tau{i + 1}_applied"] for i in range(n)])
    assert np.array_equal(applied[1:], taus[:-1])  # the torque held over the step that ended there


@pytest.mark.slow
def test_the_exported_plant_in_a_scenario_identifies_as_the_native_plant(exported, tmp_path):
    """ur5-payload for 3 s, its plant replaced by the exported Model Exchange FMU: the same events and estimate."""
    native = load_scenario("ur5-payload").replace({"simulation.horizon": 3.0, "identifier.period": 2.0})
    text = native.to_toml().replace('[plant]\nurdf = "builtin:ur5_like"', '[model]\nurdf = "builtin:ur5_like"', 1)
    path = tmp_path / "fmu-plant.toml"
    path.write_text(text + f'\n[plant]\nfmu = "{_path(exported, "ur5-payload", "2.0")}"\ninterface = "me"\n')
    with_fmu = load_scenario(path, trust=True)
    assert with_fmu.plant.kind == "fmu" and with_fmu.model is not None
    runs = [balsi.simulate(sc.build()) for sc in (native, with_fmu)]
    updates = [[e for e in r.events if "theta_after" in e.info] for r in runs]
    assert len(updates[0]) >= 2 and [e.kind for e in updates[0]] == [e.kind for e in updates[1]]
    assert np.allclose([e.t for e in updates[0]], [e.t for e in updates[1]], rtol=0, atol=1e-9)
    after = [np.asarray(u[-1].info["theta_after"]) for u in updates]
    assert np.linalg.norm(after[1] - after[0]) <= 1e-9 * np.linalg.norm(after[0])
