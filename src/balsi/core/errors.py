"""The exception hierarchy of balsi.

Every error balsi raises on purpose derives from :class:`BalsiError`, and also from
the built-in class a caller would naturally catch (``ValueError`` for bad input,
``RuntimeError`` for a failure during a computation).
"""

from __future__ import annotations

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


class BalsiError(Exception):
    """Base class of every error raised by balsi."""


class InvalidArgumentError(BalsiError, ValueError):
    """An argument has the wrong shape, type or value; the message names it."""


class ParameterSetError(BalsiError, ValueError):
    """A parameter set Θ is empty, or an estimate lies outside it."""


class DataError(BalsiError, ValueError):
    """Measured data (or quantities computed from it) are not finite."""


class InfeasibleUpdateError(BalsiError, RuntimeError):
    """The exact update (21) has no solution in Θ; use the relaxed update (23)."""


class AlgebraicLoopError(BalsiError, ValueError):
    """A block diagram has a feedthrough loop that does not settle."""


class SimulationError(BalsiError, RuntimeError):
    """The ODE solver failed or produced non-finite states."""


class ZenoError(SimulationError):
    """More events happened at one instant than the simulator allows."""


class FMUError(BalsiError, ValueError):
    """An FMU cannot be built, loaded or used; the message says why."""
