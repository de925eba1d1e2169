"""balsi: regulation-triggered adaptive control with a Batch Least-Squares Identifier."""

from .core import (
    AlgebraicLoopError,
    BalsiError,
    DataError,
    FMUError,
    InfeasibleUpdateError,
    InvalidArgumentError,
    ParameterSetError,
    SimulationError,
    ZenoError,
)

__version__ = "0.1.0"

__all__ = [
    "BalsiError",
    "InvalidArgumentError",
    "ParameterSetError",
    "DataError",
    "InfeasibleUpdateError",
    "AlgebraicLoopError",
    "SimulationError",
    "ZenoError",
    "FMUError",
]
