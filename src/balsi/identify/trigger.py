"""Trigger rules: when the identifier updates between its periodic events.

A rule is one object with three parts, which the identifier takes as they are:

- the *guard* :meth:`TriggerRule.level`: the quantity that fires the event when it rises
  through the held threshold (the identifier's guard is ``level(θ̂, e) − threshold``);
- the *threshold* :meth:`TriggerRule.threshold`: the value the reset holds until the next
  event, never below the lowest level the data can resolve (:meth:`TriggerRule.floor`);
- the *compiled twin* :meth:`TriggerRule.kernel` of the guard, for the compiled backend.

Resets run in Python on both backends, so a new rule is one subclass: its ``level`` and
``threshold`` (and, for the compiled backend, a numba ``level`` named by ``kernel``).
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from collections.abc import Callable
from typing import Any

import numpy as np

from ..control.lyapunov import QuadraticMargin, TrackingLyapunov
from ..core.errors import InvalidArgumentError

__all__ = ["TriggerRule", "RegulationTrigger"]


class TriggerRule(ABC):
    """Interface of a trigger rule (see the module docstring).

    Examples
    --------
    >>> class Energy(TriggerRule):
    ...     def level(self, theta, e): return float(e @ e)
    ...     def threshold(self, theta, e, floor): return max(2.0 * float(e @ e), floor)
    >>> Energy().floor(None, np.array([2.0, 0.0]))
    4.0
    """

    @abstractmethod
    def level(self, theta: np.ndarray, e: np.ndarray) -> float:
        """The guarded quantity; the event fires when it rises through the threshold."""

    @abstractmethod
    def threshold(self, theta: np.ndarray, e: np.ndarray, floor: float) -> float:
        """The threshold held after an event at estimate ``theta`` and error ``e``; ≥ ``floor``."""

    def floor(self, theta: np.ndarray, resolution: np.ndarray) -> float:
        """The lowest threshold worth holding: the level at an error of the signals' resolution.

        Below it, the level's rise is integration error or noise, not the plant's motion.
        """
        return float(self.level(theta, np.asarray(resolution, dtype=float)))

    def kernel(self) -> tuple[str, np.ndarray] | None:
        """``("module:function", p)`` of a numba ``level(theta, e, p)``; None: Python only."""
        return None


class RegulationTrigger(TriggerRule):
    """The paper's regulation trigger (11): V(θ̂, e) ≥ V(θ̂(τ_i), e(τ_i)) + a(e(τ_i)).

    The threshold is ``max(V(θ̂⁺, e) + a(e), floor)`` with the floor of
    :meth:`TriggerRule.floor`: V at an error the size of the signals' resolution. As the
    resolution goes to 0 this is the paper's threshold.

    Parameters
    ----------
    lyapunov : callable, optional
        V(θ̂, e) (default :class:`~balsi.control.TrackingLyapunov`, the paper's).
    margin : callable, optional
        a(e) (default :class:`~balsi.control.QuadraticMargin`, the paper's).

    Examples
    --------
    >>> rule = RegulationTrigger()
    >>> e = np.array([1.0, 0.0, 0.0, 0.0])
    >>> rule.threshold(None, e, 0.0), rule.threshold(None, 0.0 * e, 1e-16)
    (1.3, 1e-16)
    """

    def __init__(
        self,
        lyapunov: Callable[[Any, np.ndarray], float] | None = None,
        margin: Callable[[np.ndarray], float] | None = None,
    ) -> None:
        self.lyapunov = TrackingLyapunov() if lyapunov is None else lyapunov
        self.margin = QuadraticMargin() if margin is None else margin
        if not callable(self.lyapunov) or not callable(self.margin):
            raise InvalidArgumentError("lyapunov and margin must be callables V(theta_hat, e) and a(e)")

    def level(self, theta: np.ndarray, e: np.ndarray) -> float:
        return float(self.lyapunov(theta, e))

    def threshold(self, theta: np.ndarray, e: np.ndarray, floor: float) -> float:
        return max(float(self.lyapunov(theta, e)) + float(self.margin(e)), float(floor))

    def kernel(self) -> tuple[str, np.ndarray] | None:
        make = getattr(self.lyapunov, "kernel", None)
        return None if make is None else make()

    def __repr__(self) -> str:
        return f"RegulationTrigger(lyapunov={self.lyapunov!r}, margin={self.margin!r})"
