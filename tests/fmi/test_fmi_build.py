"""Building the FMUs: validation, model structure, warnings, reproducibility, FMI calls."""

from __future__ import annotations

import shutil
import subprocess
import zipfile

import numpy as np
import pytest
from fmpy import read_model_description, simulate_fmu
from fmpy.validation import validate_fmu

import balsi
from balsi.core import FMUError, InvalidArgumentError
from balsi.fmi import build_fmu, export_controller
from balsi.fmi.build import C_FLAGS, WINDOWS_CC, fmi_include_dir, sources_root
from balsi.fmi.spec import read_spec

from support.fmi_fixtures import MODELS, VERSIONS, fmus  # noqa: F401 - pytest fixture


def test_every_built_fmu_validates_and_compiled_cleanly(fmus):
    paths = fmus.all_paths()
    assert len(paths) == 14  # 5 models, the controller, Counter: FMI 2.0 and 3.0 each
    for path in paths:
        assert path.is_file()
        assert validate_fmu(str(path)) == [], path.name
        assert fmus.compiler_outputs[path.name] == "", fmus.compiler_outputs[path.name]


PEDANTIC = ("-Werror", "-Wpedantic", "-Wshadow", "-Wconversion")


@pytest.mark.parametrize("model", ["TwoLinkArm", "BouncingBall", "LinearSystem"])
def test_c_sources_compile_without_warnings_even_pedantic(model, tmp_path):
    res = build_fmu(model, tmp_path, "3.0", cflags=PEDANTIC)
    assert res.compiler_output == ""
    assert "-Wall" in res.command and "-Wextra" in res.command


@pytest.mark.parametrize("scenario", ["paper", "pendulum", "three-link"])
def test_controller_sources_compile_without_warnings_even_pedantic(scenario, tmp_path):
    """The controller's C for 2, 1 and 3 joints (a described model and a rigid body)."""
    (res,) = export_controller(tmp_path, balsi.load_scenario(scenario), fmi_versions=["3.0"], cflags=PEDANTIC,
                               windows=False)
    assert res.compiler_output == ""


def test_fmpy_simulates_every_fmu_in_both_interfaces(fmus):
    for model in MODELS:
        for v in VERSIONS:
            path = str(fmus.path(model, v))
            me = simulate_fmu(path, fmi_type="ModelExchange", stop_time=1.0, relative_tolerance=1e-9,
                              output_interval=0.01)
            cs = simulate_fmu(path, fmi_type="CoSimulation", stop_time=1.0, output_interval=0.01)
            names = [n for n in me.dtype.names if n != "time" and me[n].dtype.kind == "f"]
            assert names
            for n in names:  # the two interfaces agree (CS: ZOH of constant inputs, RK4)
                assert np.allclose(me[n][-1], cs[n][-1], rtol=1e-6, atol=1e-6), (model, v, n)
    for v in VERSIONS:
        ctrl = simulate_fmu(str(fmus.path("BaLSIController", v)), stop_time=0.1, output_interval=0.01)
        assert np.isfinite(ctrl["tau1"]).all()


def test_arm_model_description_declares_the_interface(fmus):
    for v in VERSIONS:
        md = read_model_description(str(fmus.path("TwoLinkArm", v)))
        assert md.modelExchange is not None and md.coSimulation is not None
        assert md.modelExchange.canGetAndSetFMUstate and md.coSimulation.canGetAndSetFMUstate
        with zipfile.ZipFile(fmus.path("TwoLinkArm", v)) as zf:
            xml = zf.read("modelDescription.xml").decode()
        plural = "s" if v == "3.0" else ""  # fmpy 0.3.32 does not read the FMI 3.0 attribute
        assert xml.count(f'providesDirectionalDerivative{plural}="true"') == 2
        var = {x.name: x for x in md.modelVariables}
        for name in ("tau1", "tau2"):
            assert (var[name].causality, var[name].variability, float(var[name].start), var[name].unit) == (
                "input", "continuous", 0.0, "N.m")
        for name, unit in (("q1", "rad"), ("q2", "rad"), ("qd1", "rad/s"), ("qd2", "rad/s")):
            assert (var[name].causality, var[name].initial, var[name].unit) == ("output", "exact", unit)
        for name in ("m1", "l1", "lc1", "I1", "me", "lce", "Ie", "delta_e", "g", "gravity_sign", "cs_step"):
            assert (var[name].causality, var[name].variability) == ("parameter", "tunable"), name
        units = {u.name for u in md.unitDefinitions}
        assert all(x.unit in units for x in md.modelVariables if x.unit)
        states = [d.variable.derivative.name for d in md.derivatives]
        assert states == ["q1", "q2", "qd1", "qd2"]
        deps = {d.variable.name: sorted(x.name for x in d.dependencies) for d in md.derivatives}
        assert deps["der(q1)"] == ["qd1"]
        assert deps["der(qd2)"] == sorted(["q1", "q2", "qd1", "qd2", "tau1", "tau2"])
        outs = {o.variable.name: [x.name for x in o.dependencies] for o in md.outputs}
        assert outs == {"q1": ["q1"], "q2": ["q2"], "qd1": ["qd1"], "qd2": ["qd2"], "tau1_applied": [],
                        "tau2_applied": []}
        if v == "3.0":
            assert [x.name for x in md.modelVariables if x.causality == "independent"] == ["time"]


def test_archive_holds_sources_and_its_binaries(fmus):
    with zipfile.ZipFile(fmus.path("TwoLinkArm", "3.0")) as zf:
        names = set(zf.namelist())
    assert {"modelDescription.xml", "sources/buildDescription.xml", "sources/model.c", "sources/fmi3_glue.c",
            "sources/instance.c", "sources/model.h", "sources/model_config.h"} <= names
    binaries = sorted(n for n in names if n.startswith("binaries/"))
    windows = ["binaries/x86_64-windows/TwoLinkArm.dll"] if shutil.which(WINDOWS_CC) else []
    assert binaries == sorted(["binaries/x86_64-linux/TwoLinkArm.so", *windows])


def test_builds_are_reproducible_and_tokens_follow_the_content(tmp_path):
    a = build_fmu("LinearSystem", tmp_path / "a", "2.0")
    b = build_fmu("LinearSystem", tmp_path / "b", "2.0")
    assert a.path.read_bytes() == b.path.read_bytes()
    c = build_fmu("LinearSystem", tmp_path / "c", "2.0", start_values={"d": 0.25})
    md_a, md_c = read_model_description(str(a.path)), read_model_description(str(c.path))
    assert md_a.guid != md_c.guid
    assert float({x.name: x for x in md_c.modelVariables}["d"].start) == 0.25


@pytest.mark.skipif(shutil.which("cmake") is None, reason="the fmpy back end needs cmake")
def test_fmpy_build_backend_gives_the_same_model(tmp_path, fmus):
    res = build_fmu("LinearSystem", tmp_path, "3.0", backend="fmpy")
    assert res.compiler_output == ""
    assert validate_fmu(str(res.path)) == []
    kw = dict(stop_time=3.0, output_interval=0.05, start_values={"x1": 0.3})
    a = simulate_fmu(str(res.path), fmi_type="CoSimulation", **kw)
    b = simulate_fmu(str(fmus.path("LinearSystem", "3.0")), fmi_type="CoSimulation", **kw)
    assert np.allclose(a["y"], b["y"], rtol=0, atol=1e-12)


def _instantiate(path, kind, v):
    from fmpy import extract
    from fmpy.fmi2 import FMU2Model, FMU2Slave
    from fmpy.fmi3 import FMU3Model, FMU3Slave

    md = read_model_description(str(path))
    unzipdir = extract(str(path))
    cls = {("2", "me"): FMU2Model, ("2", "cs"): FMU2Slave, ("3", "me"): FMU3Model, ("3", "cs"): FMU3Slave}[(v[0], kind)]
    fmu = cls(guid=md.guid, unzipDirectory=unzipdir, modelIdentifier=md.coSimulation.modelIdentifier
              if md.coSimulation else md.modelExchange.modelIdentifier, instanceName="t")
    fmu.instantiate()
    if v == "2.0":
        fmu.setupExperiment(startTime=0.0)
        fmu.enterInitializationMode()
    else:
        fmu.enterInitializationMode(startTime=0.0)
    return md, fmu, unzipdir


@pytest.mark.parametrize("v", VERSIONS)
def test_fmu_state_get_set_and_serialize_round_trip(fmus, v):
    md, fmu, unzipdir = _instantiate(fmus.path("BouncingBall", v), "cs", v)
    try:
        fmu.exitInitializationMode()
        var = {x.name: x.valueReference for x in md.modelVariables}
        for k in range(50):
            fmu.doStep(k * 0.01, 0.01)
        state = fmu.getFMUState()
        blob = fmu.serializeFMUState(state)
        for k in range(50, 120):
            fmu.doStep(k * 0.01, 0.01)
        later = fmu.getReal([var["h"], var["v"], var["t_impact"]]) if v == "2.0" else fmu.getFloat64(
            [var["h"], var["v"], var["t_impact"]])
        fmu.setFMUState(fmu.deserializeFMUState(blob))
        for k in range(50, 120):
            fmu.doStep(k * 0.01, 0.01)
        again = fmu.getReal([var["h"], var["v"], var["t_impact"]]) if v == "2.0" else fmu.getFloat64(
            [var["h"], var["v"], var["t_impact"]])
        assert again == later
        assert later[2] > 0.45  # it bounced in between
        fmu.freeFMUState(state)
    finally:
        fmu.terminate()
        fmu.freeInstance()
        shutil.rmtree(unzipdir, ignore_errors=True)


@pytest.mark.parametrize("v", VERSIONS)
@pytest.mark.parametrize("model", ["TwoLinkArm", "LinearSystem", "BouncingBall"])
def test_directional_derivatives_match_finite_differences(fmus, v, model):
    md, fmu, unzipdir = _instantiate(fmus.path(model, v), "me", v)
    try:
        fmu.exitInitializationMode()
        fmu.enterContinuousTimeMode() if v == "3.0" else None
        if v == "2.0":
            fmu.newDiscreteStates()
            fmu.enterContinuousTimeMode()
        states = [d.variable.derivative for d in md.derivatives]
        ders = [d.variable for d in md.derivatives]
        inputs = [x for x in md.modelVariables if x.causality == "input"]
        knowns = states + inputs
        nx = len(states)
        rng = np.random.default_rng(3)
        x = rng.uniform(0.2, 1.0, nx)
        u = rng.uniform(-1.0, 1.0, len(inputs))
        set_real = fmu.setReal if v == "2.0" else fmu.setFloat64

        def derivs(xx, uu):
            fmu.setContinuousStates((np.ctypeslib.as_ctypes(np.array(xx, dtype=float))), nx)
            if inputs:
                set_real([i.valueReference for i in inputs], list(uu))
            out = np.zeros(nx)
            (fmu.getContinuousStateDerivatives if v == "3.0" else fmu.getDerivatives)(np.ctypeslib.as_ctypes(out), nx)
            return out

        base = derivs(x, u)
        assert np.all(np.isfinite(base))
        seed = rng.standard_normal(len(knowns))
        eps = 1e-6
        plus = derivs(x + eps * seed[:nx], u + eps * seed[nx:])
        fd = (plus - derivs(x - eps * seed[:nx], u - eps * seed[nx:])) / (2 * eps)
        derivs(x, u)
        dd = np.array(fmu.getDirectionalDerivative([d.valueReference for d in ders], [k.valueReference for k in knowns],
                                                   list(seed)))
        assert np.allclose(dd, fd, rtol=1e-6, atol=1e-7), (dd, fd)
    finally:
        fmu.freeInstance()
        shutil.rmtree(unzipdir, ignore_errors=True)


def test_invalid_parameters_and_wrong_calls_are_reported_by_the_fmu(fmus, tmp_path):
    from balsi.fmi.instance import FMUInstance
    from balsi.fmi.safety import extract_fmu

    for v in VERSIONS:
        fmu = extract_fmu(fmus.path("TwoLinkArm", v), "me")
        inst = FMUInstance(fmu, "arm")
        try:
            with pytest.raises(FMUError, match="m1, l1 and me must be positive"):
                inst.initialize(0.0, {"m1": -1.0}, None, None)
            inst.initialize(0.0, {}, None, None)  # after a reset it works again
            ch = inst.channel(["der(q1)"])
            with pytest.raises(FMUError, match="der\\(q1\\) cannot be set"):
                ch.set([1.0])
            with pytest.raises(FMUError, match="must not be called in Continuous-Time Mode"):
                with inst.calling("enterContinuousTimeMode"):
                    inst.raw.enterContinuousTimeMode()
        finally:
            inst.free()
            fmu.cleanup()


def test_read_spec_reports_the_file_and_field(tmp_path):
    (tmp_path / "model.c").write_text("")
    bad = {
        'name = "x"\ncausality = "input"\nvariability = "continuous"\n': "a start value is required",
        'name = "x"\ncausality = "output"\nstart = 1.0\ninitial = "calculated"\n': "take no start value",
        'name = "x"\ncausality = "input"\nstart = 0.0\nunit = "furlong"\n': "unit 'furlong' is not in",
        'name = "x y"\ncausality = "input"\nstart = 0.0\n': "name must be an identifier",
    }
    for body, message in bad.items():
        (tmp_path / "model.toml").write_text('[model]\nname = "M"\n\n[[variable]]\n' + body)
        with pytest.raises(FMUError, match=message) as info:
            read_spec(tmp_path)
        assert "model.toml" in str(info.value)
    with pytest.raises(FMUError, match="no model specification"):
        read_spec(tmp_path / "missing")


def test_build_arguments_are_checked(tmp_path):
    with pytest.raises(InvalidArgumentError, match="fmi_version"):
        build_fmu("LinearSystem", tmp_path, "1.0")
    with pytest.raises(InvalidArgumentError, match="model must be one of"):
        build_fmu("NoSuchModel", tmp_path)
    with pytest.raises(InvalidArgumentError, match="backend"):
        build_fmu("LinearSystem", tmp_path, backend="msvc")
    with pytest.raises(FMUError, match="has no variables"):
        build_fmu("LinearSystem", tmp_path, start_values={"nope": 1.0})
    with pytest.raises(FMUError, match="C compiler 'no-such-cc' not found"):
        build_fmu("LinearSystem", tmp_path, compiler="no-such-cc")
    with pytest.raises(FMUError, match="FMU sources not found"):
        build_fmu("LinearSystem", tmp_path, sources=tmp_path)
    with pytest.raises(TypeError, match="colour"):
        build_fmu("LinearSystem", tmp_path, colour="red")
    assert not list(tmp_path.glob("*.fmu"))  # nothing half-written


def test_cli_build_writes_the_plant_fmus(tmp_path, capsys):
    from balsi.cli import main

    assert main(["fmu", "build", "--out", str(tmp_path), "--fmi-version", "2"]) == 0
    assert (tmp_path / "TwoLinkArm-fmi2.fmu").is_file() and not (tmp_path / "TwoLinkArm-fmi3.fmu").exists()
    assert "wrote" in capsys.readouterr().out
    assert main(["fmu", "build", "--out", str(tmp_path), "--model", "Nope"]) == 2
    assert "model must be one of" in capsys.readouterr().err


def test_cli_help_documents_every_option(capsys):
    from balsi.cli import main

    for action, options in (
        ("build", ["--out", "--fmi-version", "--sources", "--backend", "--cc", "--model"]),
        ("export-controller", ["SCENARIO", "--set", "--allow-code", "--step", "--host-delay",
                               "--no-hold-compensation", "--fmi-version", "--reference"]),
        ("export-loop", ["SCENARIO", "--set", "--step", "--stop-time", "--no-tau-applied", "--host-delay",
                         "--reference"]),
        ("check", ["--interface"]),
    ):
        with pytest.raises(SystemExit):
            main(["fmu", action, "--help"])
        text = capsys.readouterr().out
        for opt in options:
            assert opt in text, (action, opt)


def test_shared_glue_is_one_file_per_standard():
    root = sources_root()
    assert sorted(p.name for p in (root / "common").glob("*.c")) == ["fmi2_glue.c", "fmi3_glue.c", "instance.c"]
    for model in ("TwoLinkArm", "BouncingBall", "LinearSystem"):
        d = read_spec(root / ("models" if model == "TwoLinkArm" else "testing") / model).directory
        assert not any("fmi2" in p.name or "fmi3" in p.name for p in d.iterdir())
    assert not any("fmi2" in p.name or "fmi3" in p.name for p in (root / "models" / "BaLSIController").iterdir())
    # the shared headers are found offline in fmpy
    assert (fmi_include_dir() / "fmi2FunctionTypes.h").is_file()
    assert "-Wextra" in C_FLAGS
    assert subprocess.run(["gcc", "--version"], capture_output=True).returncode == 0


def test_an_fmu_extracted_without_an_interface_cannot_be_instantiated(fmus):
    from balsi.fmi.instance import FMUInstance
    from balsi.fmi.safety import extract_fmu

    fmu = extract_fmu(fmus.path("TwoLinkArm", "2.0"), None)  # reads the description only: no library
    try:
        with pytest.raises(InvalidArgumentError, match=r"fmu must be extracted for one interface .*interface=None"):
            FMUInstance(fmu, "arm")
    finally:
        fmu.cleanup()
