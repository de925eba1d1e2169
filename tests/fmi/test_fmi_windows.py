"""Windows binaries (cross-compiled with Debian's mingw-w64) and rebuilding from the shipped sources.

The DLLs cannot run here; their PE headers and export tables are read (tests/fmi_pe.py)
and every FMI function the model description promises must be exported. macOS cannot be
tested on this machine either: what can be is that an archive's ``sources/`` build with
a plain C compiler outside balsi, using only the file lists in the archive, and that the
result behaves as the shipped binary.
"""

from __future__ import annotations

import os
import shutil
import subprocess
import xml.etree.ElementTree as ET
import zipfile
from pathlib import Path

import numpy as np
import pytest
from fmpy import read_model_description, simulate_fmu

from balsi.fmi.build import WINDOWS_CC, fmi_include_dir, windows_platform_dir

from support.fmi_fixtures import VERSIONS, fmus  # noqa: F401 - pytest fixture
from support.fmi_pe import IMAGE_FILE_MACHINE_AMD64, PEFile, promised_functions

IN_CI = os.environ.get("CI", "").lower() == "true"
needs_cross = pytest.mark.skipif(
    shutil.which(WINDOWS_CC) is None and not IN_CI,
    reason=f"{WINDOWS_CC} not installed (Debian package gcc-mingw-w64-x86-64); required in CI",
)
HEADER = {"2.0": "fmi2Functions.h", "3.0": "fmi3Functions.h"}


@needs_cross
@pytest.mark.parametrize("v", VERSIONS)
@pytest.mark.parametrize("model", ["TwoLinkArm", "BaLSIController", "BouncingBall"])
def test_windows_dll_exports_every_promised_function(fmus, model, v):
    path = fmus.path(model, v)
    md = read_model_description(str(path))
    ident = (md.coSimulation or md.modelExchange).modelIdentifier
    with zipfile.ZipFile(path) as zf:
        member = f"binaries/{windows_platform_dir(v)}/{ident}.dll"
        assert member in zf.namelist(), f"{path.name} has no {member}"
        pe = PEFile(zf.read(member))
    assert pe.machine == IMAGE_FILE_MACHINE_AMD64 and pe.is_dll
    assert pe.timestamp == 0  # reproducible: no link time stamp
    promised = promised_functions(fmi_include_dir() / HEADER[v], md.modelExchange is not None,
                                  md.coSimulation is not None)
    assert len(promised) >= (30 if v == "2.0" else 55)  # the header was parsed
    missing = promised - set(pe.exports())
    assert not missing, f"{member} does not export {sorted(missing)}"
    # nothing but the system DLLs: no libgcc or winpthread to ship alongside
    assert {d.lower() for d in pe.imported_dlls()} <= {"kernel32.dll", "msvcrt.dll"}


@needs_cross
def test_pe_reader_agrees_with_objdump(fmus):
    objdump = shutil.which("x86_64-w64-mingw32-objdump")
    if objdump is None:
        pytest.skip("x86_64-w64-mingw32-objdump not installed")
    with zipfile.ZipFile(fmus.path("TwoLinkArm", "3.0")) as zf:
        data = zf.read("binaries/x86_64-windows/TwoLinkArm.dll")
    tmp = Path(fmus.folder) / "TwoLinkArm-check.dll"
    tmp.write_bytes(data)
    text = subprocess.run([objdump, "-p", str(tmp)], capture_output=True, text=True, check=True).stdout
    table = text.split("[Ordinal/Name Pointer] Table")[1].split("\n\n")[0]
    names = [line.split()[-1] for line in table.strip().splitlines()]
    assert sorted(names) == sorted(PEFile(data).exports())


def _source_files(unzipped: Path, v: str) -> list[str]:
    """The C files an importer compiles, from the archive's own description of them."""
    if v == "3.0":
        root = ET.parse(unzipped / "sources" / "buildDescription.xml").getroot()
        return [f.get("name") for f in root.iter("SourceFile")]
    root = ET.parse(unzipped / "modelDescription.xml").getroot()
    return sorted({f.get("name") for f in root.iter("File")})


@pytest.mark.parametrize("v", VERSIONS)
def test_shipped_sources_build_with_a_plain_compiler_outside_balsi(fmus, tmp_path, v):
    """What a macOS user does: unzip, compile sources/ with cc against the standard's headers."""
    cc = shutil.which("cc") or shutil.which("gcc")
    if cc is None:
        pytest.skip("no C compiler")
    original = fmus.path("TwoLinkArm", v)
    tree = tmp_path / "fmu"
    with zipfile.ZipFile(original) as zf:
        zf.extractall(tree)
    md = read_model_description(str(original))
    ident = md.modelExchange.modelIdentifier
    lib = next((tree / "binaries").glob(f"*linux*/{ident}.so"))
    lib.unlink()
    work = tmp_path / "build"  # only the sources and the standard's headers, no balsi on the path
    shutil.copytree(tree / "sources", work)
    for h in Path(fmi_include_dir()).glob("fmi*.h"):
        shutil.copy(h, work)
    files = _source_files(tree, v)
    assert files and all((work / f).is_file() for f in files)
    subprocess.run([cc, "-shared", "-fPIC", "-O2", "-I.", *files, "-o", str(lib), "-lm"], cwd=work, check=True,
                   env={"PATH": os.environ.get("PATH", "")})
    rebuilt = tmp_path / f"rebuilt-{original.name}"
    with zipfile.ZipFile(rebuilt, "w") as zf:
        for p in sorted(tree.rglob("*")):
            if p.is_file():
                zf.write(p, p.relative_to(tree).as_posix())
    opts = dict(fmi_type="ModelExchange", stop_time=1.0, output_interval=0.01, start_values={"tau1": 0.5, "q2": 0.3})
    a, b = simulate_fmu(str(original), **opts), simulate_fmu(str(rebuilt), **opts)
    for name in ("q1", "q2", "qd1", "qd2"):
        assert np.array_equal(a[name], b[name])


def test_build_without_the_cross_compiler_skips_windows_with_a_note(tmp_path, monkeypatch):
    import balsi.fmi.build as build

    real = shutil.which
    monkeypatch.setattr(build.shutil, "which", lambda name: None if name == WINDOWS_CC else real(name))
    res = build.build_fmu("LinearSystem", tmp_path, "2.0")
    assert res.platforms == ("linux64",) and "Windows binary skipped" in res.notes and WINDOWS_CC in res.notes
    with zipfile.ZipFile(res.path) as zf:
        assert not [n for n in zf.namelist() if n.startswith("binaries/win64")]
    with pytest.raises(build.FMUError, match="windows=True needs the cross compiler"):
        build.build_fmu("LinearSystem", tmp_path, "2.0", windows=True)


@needs_cross
def test_a_robots_controller_fmu_has_its_windows_dll(tmp_path):
    """The controller FMU of a URDF robot (the C rigid-body engine inside) cross-compiles too."""
    import balsi
    from balsi.fmi import export_controller

    (res,) = export_controller(tmp_path, balsi.load_scenario("three-link"), fmi_versions=["2.0"], windows=True)
    assert res.compiler_output == "" and windows_platform_dir("2.0") in res.platforms
    with zipfile.ZipFile(res.path) as zf:
        pe = PEFile(zf.read("binaries/win64/BaLSIController.dll"))
    md = read_model_description(str(res.path))
    promised = promised_functions(fmi_include_dir() / "fmi2Functions.h", False, md.coSimulation is not None)
    assert pe.machine == IMAGE_FILE_MACHINE_AMD64 and not promised - set(pe.exports())
