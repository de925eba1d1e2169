"""Foundation shared by every layer: errors, argument checks, events and the block base."""

from .blocks import HybridIOSystem
from .errors import (
    AlgebraicLoopError,
    BalsiError,
    BudgetExceededError,
    CallbackError,
    DataError,
    DivergenceError,
    EventRateError,
    FMUError,
    InfeasibleUpdateError,
    InvalidArgumentError,
    MissingDependencyError,
    OutputError,
    ParameterSetError,
    ScenarioError,
    SimulationError,
    SizeLimitError,
    StiffnessError,
    WrongTypeError,
    ZenoError,
)
from .events import StateEvent, TimedEvent, periodic_event
from .files import atomic_write, atomic_write_bytes, atomic_write_text
from .kernels import BlockKernel, kernel_module
from .wiring import connect_by_name

__all__ = [
    "HybridIOSystem",
    "BlockKernel",
    "kernel_module",
    "connect_by_name",
    "StateEvent",
    "TimedEvent",
    "periodic_event",
    "BalsiError",
    "InvalidArgumentError",
    "WrongTypeError",
    "ParameterSetError",
    "DataError",
    "InfeasibleUpdateError",
    "AlgebraicLoopError",
    "SimulationError",
    "ZenoError",
    "CallbackError",
    "FMUError",
    "DivergenceError",
    "EventRateError",
    "StiffnessError",
    "BudgetExceededError",
    "OutputError",
    "SizeLimitError",
    "MissingDependencyError",
    "ScenarioError",
    "atomic_write",
    "atomic_write_text",
    "atomic_write_bytes",
]
