"""Event declarations: what the hybrid simulator watches for and what it does then.

Events are plain data. A block declares them in terms of its *own* state and input
vectors; the simulator maps them onto the diagram's state vector by the block's name.
Every callback has python-control's signature ``(t, x, u, params)``.

A reset returns the new state, or a pair ``(new_state, info)`` where ``info`` is a
mapping recorded in the event log (the identifier reports the rank of G there).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np

from .errors import InvalidArgumentError

__all__ = [
    "Guard",
    "Reset",
    "StateEvent",
    "TimedEvent",
    "periodic_event",
    "Event",
]

Guard = Callable[[float, np.ndarray, np.ndarray, Mapping[str, Any]], float]
Reset = Callable[[float, np.ndarray, np.ndarray, Mapping[str, Any]], Any]


def _check_common(name: str, reset: Reset | None, priority: int) -> None:
    if not isinstance(name, str) or not name:
        raise InvalidArgumentError(f"event name must be a non-empty string, got {name!r}")
    if reset is not None and not callable(reset):
        raise InvalidArgumentError(f"event {name!r}: reset must be callable or None")
    if not isinstance(priority, int) or isinstance(priority, bool):
        raise InvalidArgumentError(f"event {name!r}: priority must be an int, got {priority!r}")


@dataclass(frozen=True)
class StateEvent:
    """An event located where a guard function crosses zero.

    Parameters
    ----------
    name : str
        Name used in the event log.
    guard : callable
        ``guard(t, x, u, params) -> float``.
    reset : callable, optional
        ``reset(t, x, u, params) -> x_new`` or ``(x_new, info)``; None leaves the state.
    direction : {1, -1, 0}
        1 fires when the guard rises through zero (from < 0 to >= 0), -1 when it falls
        (from > 0 to <= 0), 0 on either.
    priority : int
        Order among events at the same instant: lower first, then declaration order.
    terminal : bool
        Stop the simulation after this event.
    kind : str
        A label copied into the event log (for example ``"trigger"``).

    Examples
    --------
    >>> ball_hits_floor = StateEvent("impact", guard=lambda t, x, u, p: -x[0],
    ...                              reset=lambda t, x, u, p: [x[0], -0.8 * x[1]], direction=1)
    >>> ball_hits_floor.direction
    1
    """

    name: str
    guard: Guard
    reset: Reset | None = None
    direction: int = 0
    priority: int = 0
    terminal: bool = False
    kind: str = "state"

    def __post_init__(self) -> None:
        _check_common(self.name, self.reset, self.priority)
        if not callable(self.guard):
            raise InvalidArgumentError(f"event {self.name!r}: guard must be callable")
        if self.direction not in (-1, 0, 1):
            raise InvalidArgumentError(
                f"event {self.name!r}: direction must be 1, -1 or 0, got {self.direction!r}"
            )


@dataclass(frozen=True)
class TimedEvent:
    """An event at a time given by a function of the current state.

    ``time(t, x, u, params)`` returns the next event time; it is re-evaluated at the
    start of every segment and after every reset, so it may depend on held states
    (the identifier's period event returns ``tau_i + T``). A time at or before the
    current time never fires; ``inf`` means no further event.

    Parameters
    ----------
    name : str
        Name used in the event log.
    time : callable
        ``time(t, x, u, params) -> float``.
    reset : callable, optional
        As for :class:`StateEvent`.
    priority : int
        Order among events at the same instant.
    terminal : bool
        Stop the simulation after this event.
    kind : str
        A label copied into the event log.

    Examples
    --------
    >>> once = TimedEvent("kick", time=lambda t, x, u, p: 2.0, reset=lambda t, x, u, p: x + 1.0)
    >>> once.kind
    'timed'
    """

    name: str
    time: Callable[[float, np.ndarray, np.ndarray, Mapping[str, Any]], float]
    reset: Reset | None = None
    priority: int = 0
    terminal: bool = False
    kind: str = "timed"

    def __post_init__(self) -> None:
        _check_common(self.name, self.reset, self.priority)
        if not callable(self.time):
            raise InvalidArgumentError(f"event {self.name!r}: time must be callable")


def periodic_event(
    name: str,
    period: float,
    reset: Reset | None = None,
    *,
    phase: float = 0.0,
    priority: int = 0,
    kind: str = "periodic",
) -> TimedEvent:
    """A :class:`TimedEvent` at ``phase + k * period`` for integers k.

    Parameters
    ----------
    name : str
        Name used in the event log.
    period : float
        Positive period.
    reset : callable, optional
        As for :class:`StateEvent`.
    phase : float
        Time of one of the events.
    priority : int
        Order among events at the same instant.
    kind : str
        A label copied into the event log.

    Examples
    --------
    >>> tick = periodic_event("sample", 0.5)
    >>> tick.time(1.0, None, None, {})
    1.5
    """
    period = float(period)
    if not (period > 0.0 and math.isfinite(period)):
        raise InvalidArgumentError(f"event {name!r}: period must be positive and finite, got {period!r}")
    phase = float(phase)

    def next_time(t: float, x: Any, u: Any, params: Any) -> float:
        k = math.floor((t - phase) / period)
        candidate = phase + (k + 1) * period
        # Floating point: never return a time that is not strictly in the future.
        while candidate <= t + 1e-12 * max(1.0, abs(t)):
            k += 1
            candidate = phase + (k + 1) * period
        return candidate

    return TimedEvent(name, next_time, reset, priority=priority, kind=kind)


Event = StateEvent | TimedEvent
