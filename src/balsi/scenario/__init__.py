"""Scenarios: one typed, frozen description of a closed loop, its TOML form and its build.

>>> from balsi.scenario import load_scenario, builtin_scenarios
>>> sorted(builtin_scenarios())
['paper', 'paper-fmu', 'pendulum', 'three-link', 'ur5-payload', 'ur5-payload-friction']
>>> sc = load_scenario("pendulum").replace("identifier.period", 3.0)
>>> sc.get("identifier.period"), sc.build().theta_names
(3.0, ('J', 'mgl'))
"""

from .build import build_case
from .case import Case
from .registry import builtin_models, builtin_scenarios, builtin_text
from .scenario import Scenario, load_scenario
from .spec import (
    ControllerSpec,
    FrozenDict,
    IdentifierSpec,
    InitialSpec,
    ModelSpec,
    NoiseSpec,
    PlantSpec,
    ReferenceSpec,
    ScenarioSpec,
    SimulationSpec,
)
from .validate import NO_PERIOD

__all__ = [
    "Scenario",
    "ScenarioSpec",
    "Case",
    "load_scenario",
    "builtin_scenarios",
    "builtin_text",
    "builtin_models",
    "build_case",
    "PlantSpec",
    "ModelSpec",
    "ReferenceSpec",
    "ControllerSpec",
    "IdentifierSpec",
    "InitialSpec",
    "SimulationSpec",
    "NoiseSpec",
    "FrozenDict",
    "NO_PERIOD",
]
