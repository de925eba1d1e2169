"""FMUs that are broken as archives: not a zip, truncated, empty, no or malformed model
description, FMI 1.0 or an unknown version, no binary for this platform, a binary that is not a
shared library. Each is refused by ``balsi.fmi.load`` (both interfaces), by ``balsi fmu check``
and by ``balsi paper --plant fmu:PATH`` with an ``FMUError`` naming the file and what is wrong,
before anything native is loaded, and nothing is left behind.
"""

from __future__ import annotations

import zipfile
from pathlib import Path

import fmpy
import pytest

import balsi
from balsi.cli.main import main
from balsi.core.errors import FMUError

_DESCRIPTION = """<?xml version="1.0" encoding="UTF-8"?>
<fmiModelDescription fmiVersion="{version}" modelName="M" guid="{{0}}" numberOfEventIndicators="0">
  <ModelExchange modelIdentifier="M"/>
  <CoSimulation modelIdentifier="M"/>
  <ModelVariables>
    <ScalarVariable name="x" valueReference="0" causality="output" variability="continuous"><Real/></ScalarVariable>
  </ModelVariables>
  <ModelStructure><Outputs><Unknown index="1"/></Outputs><InitialUnknowns><Unknown index="1"/></InitialUnknowns>
  </ModelStructure>
</fmiModelDescription>"""


def _zip(path: Path, files: dict[str, str | bytes]) -> Path:
    with zipfile.ZipFile(path, "w") as z:
        for name, content in files.items():
            z.writestr(name, content)
    return path


def _archive(folder: Path, fault: str) -> Path:
    path = folder / f"{fault.replace(' ', '_')}.fmu"
    good = _DESCRIPTION.format(version="2.0")
    if fault == "not a zip":
        path.write_bytes(b"PK\x03\x04 this is not really a zip archive")
    elif fault == "truncated":
        _zip(folder / "whole.fmu", {"modelDescription.xml": good})
        path.write_bytes((folder / "whole.fmu").read_bytes()[:60])
        (folder / "whole.fmu").unlink()
    elif fault == "empty archive":
        _zip(path, {})
    elif fault == "no model description":
        _zip(path, {"documentation/index.html": "<p>hello</p>"})
    elif fault == "malformed model description":
        _zip(path, {"modelDescription.xml": "<<<not xml"})
    elif fault == "FMI 1.0":
        _zip(path, {"modelDescription.xml": _DESCRIPTION.format(version="1.0")})
    elif fault == "FMI 4.0":
        _zip(path, {"modelDescription.xml": _DESCRIPTION.format(version="4.0")})
    elif fault == "no binaries":
        _zip(path, {"modelDescription.xml": good})
    elif fault == "Windows binary only":
        _zip(path, {"modelDescription.xml": good, "binaries/win64/M.dll": b"MZ\x90\x00"})
    elif fault == "binary that is not a library":
        _zip(path, {"modelDescription.xml": good, "binaries/linux64/M.so": b"#!/bin/sh\necho hello\n"})
    return path


FAULTS = {
    "not a zip": "is not an FMU: not a zip archive",
    "truncated": "is not an FMU: not a zip archive",
    "empty archive": "is not an FMU: it has no modelDescription.xml at the top level",
    "no model description": "is not an FMU: it has no modelDescription.xml at the top level",
    "malformed model description": "modelDescription.xml is not well-formed XML",
    "FMI 1.0": "FMI 1.0 is not supported; balsi imports FMI 2.0 and 3.0 FMUs",
    "FMI 4.0": "unsupported FMI version '4.0'; balsi imports FMI 2.0 and 3.0 FMUs",
    "no binaries": "has no binary for this platform: binaries/linux64/M.so is missing; binaries present for: none",
    "Windows binary only": "has no binary for this platform: binaries/linux64/M.so is missing; "
                           "binaries present for: ['win64']",
    "binary that is not a library": "binaries/linux64/M.so is not a shared library: it does not begin as one",
}

pytestmark = pytest.mark.skipif(not fmpy.platform.startswith("linux"),
                                reason="the archives carry Linux binary names")


def _leftovers() -> set[str]:
    import tempfile

    return {p.name for p in Path(tempfile.gettempdir()).glob("balsi-fmu-*")}


@pytest.mark.parametrize("interface", ["me", "cs"])
@pytest.mark.parametrize("fault", list(FAULTS))
def test_load_refuses_a_broken_archive(tmp_path, fault, interface):
    path = _archive(tmp_path, fault)
    before = _leftovers()
    with pytest.raises(FMUError) as info:
        balsi.fmi.load(path, interface, step=0.1 if interface == "cs" else None)
    assert str(path) in str(info.value) and FAULTS[fault] in str(info.value), str(info.value)
    assert _leftovers() <= before  # the extraction folder is removed


@pytest.mark.parametrize("fault", list(FAULTS))
def test_fmu_check_refuses_a_broken_archive_in_one_line(tmp_path, capsys, fault):
    path = _archive(tmp_path, fault)
    assert main(["fmu", "check", str(path)]) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("balsi fmu check: error: ") and FAULTS[fault] in err and len(err.splitlines()) == 1, err


@pytest.mark.parametrize("fault", ["not a zip", "FMI 1.0", "no binaries", "binary that is not a library"])
def test_paper_on_a_broken_fmu_names_the_option_and_writes_nothing(tmp_path, capsys, fault):
    path = _archive(tmp_path, fault)
    assert main(["paper", "--out", str(tmp_path / "out"), "--plant", f"fmu:{path}", "--quiet"]) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("balsi paper: error: --plant (plant.fmu): ") and FAULTS[fault] in err, err
    assert not (tmp_path / "out").exists()
