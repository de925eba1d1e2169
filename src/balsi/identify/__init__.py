"""Identify: regression forms, running moments, update laws, parameter sets and the identifier."""

from .consistent_set import PhysicallyConsistentSet
from .fixed import FixedEstimate
from .identifier import BaLSIIdentifier
from .moments import RunningMoments
from .parameter_sets import Box, ParameterSet, Polytope, Split, TwoLinkConsistentSet, WholeSpace
from .regression import MomentumRegression, RegressionModel, StateSpaceRegression
from .resolution import IntegrationError, MomentError, Resolution, run_resolution
from .trigger import RegulationTrigger, TriggerRule
from .update import ExactUpdate, RelaxedUpdate, UpdateResult, UpdateSolver, numerical_rank

__all__ = [
    "BaLSIIdentifier",
    "FixedEstimate",
    "RegressionModel",
    "MomentumRegression",
    "StateSpaceRegression",
    "RunningMoments",
    "ParameterSet",
    "Split",
    "WholeSpace",
    "Box",
    "Polytope",
    "TwoLinkConsistentSet",
    "PhysicallyConsistentSet",
    "ExactUpdate",
    "RelaxedUpdate",
    "UpdateResult",
    "UpdateSolver",
    "numerical_rank",
    "Resolution",
    "MomentError",
    "IntegrationError",
    "run_resolution",
    "TriggerRule",
    "RegulationTrigger",
]
