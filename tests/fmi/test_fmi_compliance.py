"""Every FMU balsi builds or exports passes a third party's FMI compliance checks.

The Modelica Association's FMU Compliance Checker (fmuCheck) and the reference simulator
(fmusim) are not distributed through PyPI, Debian or npm, the registries this project installs
from, so they cannot be part of the test setup. The FMU Manipulation Toolbox (the ``fmi-hosts``
extra) has checks of its own, written independently of fmpy's ``validate_fmu``:

- ``OperationGenericCheck``: ``modelDescription.xml`` against the standard's XSD schema (FMI
  2.0 or 3.0), every violation reported, with the ``xmlschema`` library;
- ``OperationSemanticCheck``: the rules the schema cannot express (FMI 2.0.5 §2.2.7–2.2.8,
  FMI 3.0.2 §2.4): unique names and value references, allowed causality / variability /
  initial combinations, start values, the model structure's references and dependencies, the
  outputs list.

fmuCheck's other half, running the FMU, is what the simulation tests of this folder do.
"""

from __future__ import annotations

import logging

import pytest

import balsi
from balsi.fmi import export_controller
from balsi.fmi.export_plant import export_plant

from support.fmi_fixtures import fmus  # noqa: F401 - pytest fixture

pytest.importorskip("fmu_manipulation_toolbox")


def problems(path) -> list[str]:
    """The toolbox's schema and semantic findings for one FMU (empty: compliant)."""
    from fmu_manipulation_toolbox.checker import OperationGenericCheck, OperationSemanticCheck
    from fmu_manipulation_toolbox.operations import FMU

    schema, semantic = OperationGenericCheck(), OperationSemanticCheck()
    records: list[str] = []

    class Keep(logging.Handler):
        def emit(self, record: logging.LogRecord) -> None:
            if record.levelno >= logging.ERROR:
                records.append(record.getMessage())

    log = logging.getLogger("fmu_manipulation_toolbox")
    handler = Keep()
    log.addHandler(handler)
    try:
        with FMU(str(path)) as fmu:
            fmu.apply_operation(schema)
            fmu.apply_operation(semantic)
    finally:
        log.removeHandler(handler)
    if schema.compliant_with_version is None:
        records.append("does not validate against the FMI schema")
    return records + list(semantic.errors)


def test_a_bad_model_description_is_found(tmp_path, fmus):
    """The checks can fail: a second variable with an existing name, and one that breaks the schema."""
    import zipfile

    src = fmus.path("TwoLinkArm", "2.0")
    bad = tmp_path / "Bad.fmu"
    with zipfile.ZipFile(src) as zin, zipfile.ZipFile(bad, "w") as zout:
        for item in zin.infolist():
            data = zin.read(item.filename)
            if item.filename == "modelDescription.xml":
                text = data.decode()
                first = text.index("<ScalarVariable")
                end = text.index("</ScalarVariable>", first) + len("</ScalarVariable>")
                text = text[:end] + text[first:end] + text[end:]  # the first variable twice
                text = text.replace("<ModelVariables>", "<ModelVariables><Bogus/>", 1)
                data = text.encode()
            zout.writestr(item, data)
    found = problems(bad)
    assert any("schema" in p for p in found) and len(found) >= 2, found


@pytest.mark.parametrize("name", ["TwoLinkArm", "BaLSIController", "BouncingBall", "LinearSystem", "Terminator"])
@pytest.mark.parametrize("version", ["2.0", "3.0"])
def test_the_built_fmus_pass_the_toolboxs_checks(fmus, name, version):
    assert problems(fmus.path(name, version)) == []


@pytest.mark.slow
@pytest.mark.parametrize("scenario", ["three-link", "pendulum"])
def test_exported_plants_and_controllers_pass_the_toolboxs_checks(tmp_path, scenario):
    """A URDF robot (the C rigid-body engine) and a described model (its equations), FMI 2.0 and
    3.0, the plant with Model Exchange and Co-Simulation, the controller Co-Simulation."""
    sc = balsi.load_scenario(scenario)
    case = sc.build()
    built = export_plant(case.model, tmp_path, q0=sc.initial.q or None, qd0=sc.initial.qd or None, windows=False)
    built += export_controller(tmp_path, case, windows=False)
    assert len(built) == 4
    for result in built:
        assert problems(result.path) == [], result.path.name
