"""balsi: regulation-triggered adaptive control with a Batch Least-Squares Identifier.

The layers are subpackages: :mod:`balsi.models`, :mod:`balsi.control`,
:mod:`balsi.identify`, :mod:`balsi.hybrid`, :mod:`balsi.scenario`, :mod:`balsi.cases`, and (imported on first
use, since they load heavier libraries) :mod:`balsi.fmi`, :mod:`balsi.analysis` and
:mod:`balsi.plotting`.
"""

import importlib
from typing import Any

# Imported so that `balsi.models` etc. work after `import balsi` (the `as` marks the re-export).
from . import cases as cases
from . import control as control
from . import core as core
from . import hybrid as hybrid
from . import identify as identify
from . import models as models
from . import scenario as scenario
from .core import (
    AlgebraicLoopError,
    BalsiError,
    CallbackError,
    DataError,
    FMUError,
    InfeasibleUpdateError,
    InvalidArgumentError,
    MissingDependencyError,
    ParameterSetError,
    ScenarioError,
    SimulationError,
    ZenoError,
)
from .core.version import __version__ as __version__
from .hybrid import initial_state, simulate
from .scenario import Case, Scenario, load_scenario

__all__ = [
    "simulate",
    "initial_state",
    "BalsiError",
    "InvalidArgumentError",
    "ParameterSetError",
    "DataError",
    "InfeasibleUpdateError",
    "AlgebraicLoopError",
    "SimulationError",
    "ZenoError",
    "CallbackError",
    "FMUError",
    "MissingDependencyError",
    "ScenarioError",
    "Scenario",
    "Case",
    "load_scenario",
]

_LAZY = ("fmi", "analysis", "plotting")


def __getattr__(name: str) -> Any:
    if name in _LAZY:
        return importlib.import_module(f"{__name__}.{name}")
    raise AttributeError(f"module 'balsi' has no attribute {name!r}")
