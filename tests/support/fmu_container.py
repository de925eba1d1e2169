"""fmpy's FMU Container (FMI 3.0): co-simulation FMUs connected inside one FMU, run by fmpy.

A second host for the controller FMU besides the lean masters and libcosim: the container's
own C code sets the inputs and steps the units (with ``parallelDoStep`` false it steps them
in the order given; it passes outputs on after the steps, a one-step loop delay as in a
Jacobi host, and it does not pass the initial outputs on before the first step).
"""

from __future__ import annotations

import shutil
import tempfile
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np
from fmpy import read_model_description, simulate_fmu
from fmpy.container_fmu import Configuration
from fmpy.container_fmu.cli import create_container_fmu
from fmpy.container_fmu.config import Component, Connection
from fmpy.model_description import CoSimulation, DefaultExperiment, ModelDescription, ModelVariable


def _variable(name: str, type_: str, causality: str, variability: str) -> ModelVariable:
    v = ModelVariable(name=name, valueReference=0)
    v.type, v.causality, v.variability = type_, causality, variability
    return v


def container(units: Mapping[str, Any], connections: Sequence[tuple[str, str]], exposed: Sequence[str],
              step: float, target: Path) -> Path:
    """Write a container FMU of FMI 3.0 co-simulation ``units`` ({name: path}) with the ``connections``
    (``"unit.output"``, ``"unit.input"``); ``exposed`` outputs appear as ``unit_output``."""
    comps = {name: Component(name=name, filename=Path(path), modelDescription=read_model_description(str(path)))
             for name, path in units.items()}
    var = {name: {v.name: v for v in c.modelDescription.modelVariables} for name, c in comps.items()}
    md = ModelDescription()
    md.fmiVersion, md.modelName = "3.0", "Loop"
    md.instantiationToken = "{6f3c2a0e-0000-4000-8000-000000000001}"
    md.coSimulation = CoSimulation()
    md.coSimulation.modelIdentifier = "container_fmu"
    md.coSimulation.fixedInternalStepSize = step
    md.defaultExperiment = DefaultExperiment()
    md.defaultExperiment.stepSize = str(step)
    md.modelVariables.append(_variable("time", "Float64", "independent", "continuous"))
    mappings = {}
    for full in exposed:
        unit, name = full.split(".", 1)
        src = var[unit][name]
        v = _variable(full.replace(".", "_"), "Float64" if src.type in ("Real", "Float64") else "Int32", "output",
                      src.variability)
        md.modelVariables.append(v)
        mappings[v] = [(comps[unit], src)]
    conns = []
    for s, d in connections:
        (su, sn), (du, dn) = s.split(".", 1), d.split(".", 1)
        conns.append(Connection(startElement=comps[su], startConnectors=[var[su][sn]], endElement=comps[du],
                                endConnectors=[var[du][dn]]))
    cfg = Configuration(parallelDoStep=False, modelDescription=md, components=list(comps.values()),
                        connections=conns, variableMappings=mappings)
    work = Path(tempfile.mkdtemp(prefix="balsi-container-"))
    try:
        create_container_fmu(cfg, work, Path(target))
    finally:
        shutil.rmtree(work, ignore_errors=True)
    return Path(target)


def run_container(path: Path, stop: float, step: float) -> np.ndarray:
    """Simulate the container with fmpy at its step; the recorded outputs."""
    return simulate_fmu(str(path), stop_time=stop, step_size=step, output_interval=step)
