"""FMI exchange: FMUs as diagram blocks, plant and controller FMUs built from C.

- :func:`load` turns any FMI 2.0/3.0 FMU with real inputs and outputs into a block
  (Model Exchange: continuous, with its events; Co-Simulation: sampled, ZOH inputs);
- :func:`build_fmus` / :func:`build_fmu` build the FMUs in ``fmus/`` (the two-link
  arm, the test models) with gcc or fmpy's CMake project;
- :mod:`balsi.fmi.export_plant` writes a model's plant (a built-in model or any URDF robot) as
  FMUs, its mathematics from :mod:`balsi.fmi.model_c`;
- :func:`export_controller` writes the adaptive controller (CE controller + BaLSI
  identifier + triggers) as a self-contained co-simulation FMU;
- :func:`cosimulate` is a plain fmpy master loop for connected co-simulation FMUs;
- :func:`export_loop` / :func:`load_ssp` write and read the closed loop as an SSP 1.0 archive;
- :func:`fmu_jacobian` linearises a Model Exchange FMU (directional derivatives or central
  differences); :func:`read_capabilities` reads the flags fmpy does not read for FMI 3.0;
- :func:`extract_fmu` is the safety layer every import goes through.
"""

from .blocks import CoSimulationBlock, FMUBlock, FMUImportWarning, ModelExchangeBlock, load
from .build import BuildResult, FMUBuildWarning, build_fmu, build_fmus, fmu_filename, sources_root
from .capabilities import Capabilities, read_capabilities
from .export import CONTROLLER_MODEL, controller_start_values, export_controller
from .jacobian import FMUJacobian, fmu_jacobian
from .master import CosimulationResult, connect_by_name, cosimulate
from .safety import ExtractedFMU, extract_fmu, opened_fmu
from .ssp import SSP_FILENAME, SSPLoop, export_loop, load_ssp

__all__ = [
    "load",
    "FMUBlock",
    "ModelExchangeBlock",
    "CoSimulationBlock",
    "FMUImportWarning",
    "build_fmu",
    "build_fmus",
    "fmu_filename",
    "sources_root",
    "BuildResult",
    "FMUBuildWarning",
    "export_controller",
    "controller_start_values",
    "CONTROLLER_MODEL",
    "cosimulate",
    "connect_by_name",
    "CosimulationResult",
    "extract_fmu",
    "opened_fmu",
    "ExtractedFMU",
    "read_capabilities",
    "Capabilities",
    "fmu_jacobian",
    "FMUJacobian",
    "export_loop",
    "load_ssp",
    "SSPLoop",
    "SSP_FILENAME",
]
