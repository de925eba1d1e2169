"""``balsi fmu describe`` and ``balsi robot describe``: what a scenario needs, read without running code."""

from __future__ import annotations

import json
import shutil
import subprocess
import warnings
import xml.etree.ElementTree as ET
import zipfile
from pathlib import Path

import pytest

from balsi.cli import main
from balsi.fmi import build_fmu
from balsi.models.robots import robot_path

DRIVE_SOURCES = Path(__file__).resolve().parents[1] / "fmu_sources" / "Drive"
DRIVE_URDF = Path(__file__).resolve().parents[1] / "fmi" / "data" / "drive.urdf"


@pytest.fixture(scope="module")
def drive(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Path]:
    folder = tmp_path_factory.mktemp("drive")
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        return {v: build_fmu(DRIVE_SOURCES, folder, v, windows=False).path for v in ("2.0", "3.0")}


def _xml_variables(fmu: Path) -> dict[str, dict[str, str | None]]:
    """The variables of an FMU's modelDescription.xml read with ElementTree (FMI 2.0 and 3.0 layouts)."""
    with zipfile.ZipFile(fmu) as zf:
        root = ET.fromstring(zf.read("modelDescription.xml"))
    out = {}
    for el in root.find("ModelVariables"):
        typed = el[0] if el.tag == "ScalarVariable" else el  # FMI 2.0: <ScalarVariable><Real start=.../>
        out[el.get("name")] = {"causality": el.get("causality", "local"), "start": typed.get("start"),
                               "unit": typed.get("unit"), "variability": el.get("variability")}
    return out


@pytest.mark.parametrize("version", ["2.0", "3.0"])
def test_fmu_describe_json_lists_every_variable_of_the_model_description(drive, version, capsys):
    assert main(["fmu", "describe", str(drive[version]), "--json"]) == 0
    d = json.loads(capsys.readouterr().out)
    xml = _xml_variables(drive[version])
    assert sorted(v["name"] for v in d["variables"]) == sorted(xml)
    for v in d["variables"]:
        ref = xml[v["name"]]
        assert v["causality"] == ref["causality"] and v["unit"] == ref["unit"]
        assert v["start"] == (None if ref["start"] is None else float(ref["start"]))
    assert [v["name"] for v in d["variables"][:6]] == ["M_A", "M_B", "phiA", "wA", "phiB", "wB"]  # what connects
    assert d["fmi_version"] == version and d["interfaces"] == {"me": "Drive", "cs": "Drive"}
    assert d["default_experiment"] == {"start": 0.0, "stop": 10.0, "step": 0.001, "tolerance": 1e-8}
    assert d["states"] == ["phiA", "wA"] and d["problems"] == []


def test_fmu_describe_prints_a_table(drive, capsys):
    assert main(["fmu", "describe", str(drive["2.0"])]) == 0
    out = capsys.readouterr().out.splitlines()
    assert out[0].startswith(f"{drive['2.0']}: FMI 2.0, model Drive (made by balsi ")
    assert "interfaces: Model Exchange (Drive), Co-Simulation (Drive)" in out
    assert "default experiment: start 0.0, stop 10.0, step 0.001, tolerance 1e-08" in out
    row = next(line for line in out if line.startswith("M_A "))
    assert row.split()[:6] == ["M_A", "input", "continuous", "Real", "N.m", "0.0"]


def _with_constructor(src: Path, dst: Path, mark: Path, work: Path) -> Path:
    """A copy of ``src`` whose linux64 library writes ``mark`` when it is loaded (a C constructor)."""
    code = work / "ctor.c"
    code.write_text('#include <stdio.h>\n__attribute__((constructor)) static void mark(void) {\n'
                    f'    FILE *f = fopen("{mark}", "w"); if (f) {{ fputs("ran", f); fclose(f); }}\n}}\n')
    lib = work / "ctor.so"
    subprocess.run([shutil.which("gcc") or "gcc", "-shared", "-fPIC", "-o", str(lib), str(code)], check=True)
    with zipfile.ZipFile(src) as zin, zipfile.ZipFile(dst, "w") as zout:
        for info in zin.infolist():
            data = zin.read(info)
            if info.filename.startswith("binaries/linux64/") and info.filename.endswith(".so"):
                data = lib.read_bytes()
            zout.writestr(info, data)
    return dst


def test_fmu_describe_loads_no_native_code(drive, tmp_path, capsys):
    import ctypes

    mark = tmp_path / "constructor-ran"
    fmu = _with_constructor(drive["2.0"], tmp_path / "ctor.fmu", mark, tmp_path)
    assert main(["fmu", "describe", str(fmu)]) == 0
    assert "phiA" in capsys.readouterr().out
    assert not mark.exists(), "fmu describe ran the FMU's library"
    ctypes.CDLL(str(tmp_path / "ctor.so"))  # the library does run when loaded: the check above can fail
    assert mark.read_text() == "ran"


def test_fmu_describe_lists_the_problems_of_a_nonconforming_fmu(drive, tmp_path, capsys):
    bad = tmp_path / "bad.fmu"
    with zipfile.ZipFile(drive["2.0"]) as zin, zipfile.ZipFile(bad, "w") as zout:
        for info in zin.infolist():
            data = zin.read(info)
            if info.filename == "modelDescription.xml":  # an input without its required start value
                data = data.replace(b'<Real unit="N.m" start="0.0"/>', b'<Real unit="N.m"/>', 1)
            zout.writestr(info, data)
    assert main(["fmu", "describe", str(bad)]) == 0
    out = capsys.readouterr().out
    assert "the model description does not conform (1 problems" in out and "M_A" in out.split("conform")[1]


def test_fmu_describe_of_a_bad_file_is_one_error_line(tmp_path, capsys):
    (tmp_path / "x.fmu").write_text("not a zip")
    assert main(["fmu", "describe", str(tmp_path / "x.fmu")]) == 2
    err = capsys.readouterr().err
    assert err == f"balsi fmu describe: error: {tmp_path / 'x.fmu'} is not an FMU: not a zip archive\n"
    assert main(["fmu", "describe", str(tmp_path / "missing.fmu")]) == 2
    assert "does not exist" in capsys.readouterr().err


def _urdf_joints(path: Path) -> dict[str, ET.Element]:
    return {j.get("name"): j for j in ET.parse(path).getroot().iter("joint")}


def test_robot_describe_json_gives_the_urdfs_joints_and_the_models_names(capsys):
    assert main(["robot", "describe", str(DRIVE_URDF), "--json"]) == 0
    d = json.loads(capsys.readouterr().out)
    (joint,) = d["joints"]
    assert joint == {"name": "drive", "type": "continuous", "parent": "base", "child": "shaft", "axis": [0.0, 0.0, 1.0],
                     "limits": None, "dynamics": {"damping": 0.05, "friction": 0.0}, "moves": True}
    assert {"name": "shaft", "mass": 1.0} in d["links"]
    assert "drive.fv" in d["standard_parameters"] and d["joint_terms"] == ["drive.fv"]
    # J q'' + d q' = tau: the shaft's inertia about the axis and the joint's viscous friction are what is identifiable
    assert [(b["name"], b["combines"]) for b in d["base_parameters"]] == [("shaft_Izz", "shaft.Izz"),
                                                                         ("drive_fv", "drive.fv")]


def test_robot_describe_takes_a_builtin_name_as_a_scenario_does(capsys):
    """``builtin:NAME`` (the form of a scenario's ``urdf`` key) names the same file as its path."""
    assert main(["robot", "describe", "builtin:three_link_spatial", "--json"]) == 0
    by_name = json.loads(capsys.readouterr().out)
    assert main(["robot", "describe", str(robot_path("three_link_spatial")), "--json"]) == 0
    assert by_name == json.loads(capsys.readouterr().out)
    joints = [j.get("name") for j in ET.parse(robot_path("three_link_spatial")).getroot().iter("joint")]
    assert [j["name"] for j in by_name["joints"]] == joints
    with pytest.raises(SystemExit):
        main(["robot", "describe", "builtin:nosuch"])
    assert "argument urdf: no robot 'nosuch'; expected one of" in capsys.readouterr().err


def test_robot_describe_prints_the_ur5s_joints_frames_and_36_base_parameters(capsys):
    path = robot_path("ur5_like")
    assert main(["robot", "describe", str(path)]) == 0
    out = capsys.readouterr().out
    joints = _urdf_joints(path)
    # name, type, parent, "->", child, the axis (3 numbers), lower, upper, ...
    rows = {line.split()[0]: line.split() for line in out.splitlines() if line.startswith("  ") and "->" in line}
    for name, el in joints.items():
        assert rows[name][1] == el.get("type")
        if el.get("type") != "fixed":
            lim = el.find("limit")
            assert float(rows[name][8]) == pytest.approx(float(lim.get("lower")), abs=1e-4)
    assert "tool0 (" in out.split("frames: ")[1]  # a payload's link
    assert "base parameters (36;" in out and "\n  wrist_3_link_Iyz" in out


def test_robot_describe_errors_are_one_line(tmp_path, capsys):
    assert main(["robot", "describe", str(tmp_path / "none.urdf")]) == 2
    assert "balsi robot describe: error: path: no URDF file at" in capsys.readouterr().err
    assert main(["robot", "describe", str(DRIVE_URDF), "--gravity", "0,0"]) == 2
    assert capsys.readouterr().err == "balsi robot describe: error: --gravity: expected 3 numbers gx,gy,gz, got 2\n"
