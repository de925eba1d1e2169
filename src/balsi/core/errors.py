"""The exception hierarchy of balsi.

Every error balsi raises on purpose derives from :class:`BalsiError`, and also from
the built-in class a caller would naturally catch (``ValueError`` for bad input,
``RuntimeError`` for a failure during a computation).
"""

from __future__ import annotations

from typing import Any

__all__ = [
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
]


class BalsiError(Exception):
    """Base class of every error raised by balsi.

    Examples
    --------
    >>> issubclass(ZenoError, BalsiError) and issubclass(ParameterSetError, BalsiError)
    True
    """


class InvalidArgumentError(BalsiError, ValueError):
    """An argument has the wrong shape, type or value; the message names it.

    Examples
    --------
    >>> from balsi.models import TwoLinkArm
    >>> try:
    ...     TwoLinkArm(gravity_sign=0)
    ... except InvalidArgumentError as exc:
    ...     print(exc)
    TwoLinkArm.gravity_sign must be -1 or 1, got 0
    """


class WrongTypeError(InvalidArgumentError, TypeError):
    """An argument is an object of the wrong kind (a number where a model is expected).

    It is an :class:`InvalidArgumentError` like every bad argument, and a ``TypeError``
    as Python's own type checks are.

    Examples
    --------
    >>> from balsi.identify import MomentumRegression
    >>> try:
    ...     MomentumRegression(3)
    ... except InvalidArgumentError as exc:
    ...     print(exc, isinstance(exc, TypeError))
    model must be an EulerLagrangeModel, got int True
    """


class ParameterSetError(BalsiError, ValueError):
    """A parameter set Θ is empty, or an estimate lies outside it.

    Examples
    --------
    >>> from balsi.identify import Box
    >>> try:
    ...     Box([0.0], [-1.0])
    ... except ParameterSetError as exc:
    ...     print(exc)
    Box is empty: lower > upper at indices [0]
    """


class DataError(BalsiError, ValueError):
    """Measured data (or quantities computed from it) are not finite.

    Examples
    --------
    >>> issubclass(DataError, ValueError)
    True
    """


class InfeasibleUpdateError(BalsiError, RuntimeError):
    """The exact update (21) has no solution in Θ; use the relaxed update (23).

    Examples
    --------
    >>> issubclass(InfeasibleUpdateError, RuntimeError)
    True
    """


class AlgebraicLoopError(BalsiError, ValueError):
    """A block diagram has a feedthrough loop that does not settle.

    Examples
    --------
    >>> issubclass(AlgebraicLoopError, ValueError)
    True
    """


class SimulationError(BalsiError, RuntimeError):
    """The ODE solver failed, produced non-finite states, or a run guard stopped the run.

    When :func:`balsi.simulate` raises it, ``partial`` is the
    :class:`~balsi.hybrid.HybridResponse` computed up to the stop (its ``status`` is
    ``"stopped"`` and its ``stop_reason`` this message); it is None when the error came
    before the first sample.

    Attributes
    ----------
    partial : HybridResponse or None
        What the run computed before it stopped.

    Examples
    --------
    >>> issubclass(SimulationError, RuntimeError), SimulationError("x").partial is None
    (True, True)
    """

    partial: Any = None


class ZenoError(SimulationError):
    """More events happened at one instant than the simulator allows.

    Examples
    --------
    >>> issubclass(ZenoError, SimulationError)
    True
    """


class CallbackError(SimulationError):
    """A block's or an event's callback raised, or returned a value the simulator cannot use
    (a guard returning NaN); the message names the block, the callback and the time, and
    the original exception is chained as ``__cause__``.

    Examples
    --------
    >>> issubclass(CallbackError, SimulationError)
    True
    """


class FMUError(BalsiError, ValueError):
    """An FMU cannot be built, loaded or used; the message says why.

    Examples
    --------
    >>> issubclass(FMUError, ValueError)
    True
    """


class DivergenceError(SimulationError):
    """A state became non-finite or exceeded the divergence bound ``max_state``.

    Examples
    --------
    >>> issubclass(DivergenceError, SimulationError)
    True
    """


class EventRateError(ZenoError):
    """Events came too fast across time: more than ``max_window_events`` within ``event_window``.

    Examples
    --------
    >>> issubclass(EventRateError, ZenoError)
    True
    """


class StiffnessError(SimulationError):
    """The solver's step stayed below the step floor for many steps in a row (stiff, or near a singularity).

    Examples
    --------
    >>> issubclass(StiffnessError, SimulationError)
    True
    """


class BudgetExceededError(SimulationError):
    """The run used up its wall-clock budget ``wall_time``.

    Examples
    --------
    >>> issubclass(BudgetExceededError, SimulationError)
    True
    """


class OutputError(BalsiError, ValueError):
    """An output folder cannot be used: not writable, a foreign folder, or in use by another run.

    Examples
    --------
    >>> issubclass(OutputError, ValueError)
    True
    """


class SizeLimitError(InvalidArgumentError):
    """A requested output (samples, figure pixels) would exceed a size limit; the message gives the size.

    Examples
    --------
    >>> issubclass(SizeLimitError, InvalidArgumentError)
    True
    """


class MissingDependencyError(BalsiError, ImportError):
    """An optional dependency is not installed; the message names the extra to install.

    Examples
    --------
    >>> issubclass(MissingDependencyError, ImportError)
    True
    """


class ScenarioError(InvalidArgumentError):
    """A scenario (TOML file, dotted-key override or built-in name) is invalid.

    The message starts with the dotted key path of the offending value, then says
    what was expected and what was found.

    Examples
    --------
    >>> from balsi.scenario import load_scenario
    >>> try:
    ...     load_scenario("paper").replace("identifier.period", -1)
    ... except ScenarioError as exc:
    ...     print(exc)
    identifier.period: expected a positive number or "none", got -1
    """
