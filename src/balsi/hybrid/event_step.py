"""The state at a state event from a step that ends there, not from the dense output.

An explicit Runge–Kutta solver controls the error of its step ends only; its dense output
between them is an interpolant of lower order whose error no test sees. A state event
located inside a step and read from that interpolant carries it into the reset: the
identifier's moment matrix at a regulation trigger is then less accurate than at any step
end, which an ill-conditioned first batch amplifies (on one paper draw the estimate ended
15 times further from θ at the default tolerances). So the crossing is located once more,
on states that are each the end of a fresh, error-controlled step from the located step's
start: :class:`EventStep` gives those states and :func:`refine_crossing` settles the
crossing on them, starting from the dense output's estimate. Each call costs a step, so
the search is bounded: a guard at round-off level (a trigger on numerical noise) has no
crossing to settle, and ends on the earliest try past it.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np

from .timing import locate_crossing

__all__ = ["EventStep", "refine_crossing"]

#: Newton steps tried before a bracket is searched.
_NEWTON_TRIES = 3
#: Calls of the level (each one a fresh step) before the search stops.
_MAX_CALLS = 4
#: The widening of the bracket at each try.
_GROWTH = 4.0


class EventStep:
    """States at times within one step, each the end of error-controlled steps from its start.

    Parameters
    ----------
    solver_cls : type
        The scipy solver class of the run (an explicit Runge–Kutta method: a fresh one
        starts at full order, one step from the start reaching the asked time).
    fun : callable
        The right-hand side ``fun(t, x)``.
    t0, y0 : float, ndarray
        The start of the located step.
    options : mapping
        ``rtol``, ``atol`` and ``max_step`` of the run.

    Examples
    --------
    >>> from scipy.integrate import DOP853
    >>> opts = {"rtol": 1e-10, "atol": 1e-12, "max_step": np.inf}
    >>> step = EventStep(DOP853, lambda t, y: -y, 0.0, np.ones(1), opts)
    >>> bool(abs(step.state(0.5)[0] - np.exp(-0.5)) < 1e-10)
    True
    """

    def __init__(self, solver_cls: Any, fun: Callable[[float, np.ndarray], np.ndarray], t0: float,
                 y0: np.ndarray, options: Any) -> None:
        self.solver_cls, self.fun = solver_cls, fun
        self.t0, self.y0 = float(t0), np.array(y0, dtype=float)
        self.rtol, self.atol, self.max_step = options["rtol"], options["atol"], options["max_step"]
        self.cache: dict[float, np.ndarray] = {}

    def state(self, t: float) -> np.ndarray:
        """The state at t (t0 <= t): the end of steps from (t0, y0), the first one reaching t."""
        if t in self.cache:
            return self.cache[t]
        if t <= self.t0:
            return self.y0.copy()
        solver = self.solver_cls(self.fun, self.t0, self.y0, t, rtol=self.rtol, atol=self.atol,
                                 max_step=self.max_step, first_step=t - self.t0)
        while solver.status == "running":
            solver.step()
        # A failure here leaves the dense output's state in charge (the caller's fallback).
        y = np.array(solver.y, dtype=float) if solver.status == "finished" else np.full(self.y0.shape, np.nan)
        self.cache[t] = y
        return y


def refine_crossing(level: Callable[[float], float], t_est: float, lo: float, hi: float, slope: float,
                    xtol: float) -> float | None:
    """The crossing of ``level`` near ``t_est``: a time with level >= 0 within xtol/4 of the root.

    Newton steps come first, with the dense output's slope and then the secant's, aimed a
    little past the root: the estimate is usually off by the interpolant's error only, and
    two or three calls settle it. Failing that, a bracket widened from the last try is closed by
    :func:`~balsi.hybrid.timing.locate_crossing`.

    Parameters
    ----------
    level : callable
        ``level(t)``: negative before the crossing, >= 0 from it on (each call costs steps).
    t_est : float
        The dense output's estimate of the crossing.
    lo, hi : float
        The located step's ends: ``level(lo) < 0 <= level(hi)`` on the step's own states.
    slope : float
        An estimate of level's rate of change near ``t_est`` (from the dense output); a
        non-positive or non-finite one skips the Newton steps.
    xtol : float
        The location tolerance; the crossing is settled to a quarter of it, since the states
        differ from the interpolant by up to its error.

    Returns
    -------
    float or None
        The crossing, or None when ``level`` is not finite on the way. A level that does not
        settle within :data:`_MAX_CALLS` calls sits at round-off (a trigger on numerical
        noise): then the earliest try on the crossing side, or None if there is none.

    Examples
    --------
    >>> t = refine_crossing(lambda t: t - 0.3, 0.2999, 0.0, 1.0, 1.0, 1e-15)
    >>> bool(0.0 <= t - 0.3 < 0.25e-15)
    True
    """
    tol = 0.25 * xtol
    calls = [0]
    crossed: list[float] = []  # the tries on the crossing side

    def budgeted(tt: float) -> float:
        calls[0] += 1
        if calls[0] > _MAX_CALLS:  # a level at round-off (a trigger on noise) never settles
            raise _OverBudget
        f = level(tt)
        if f >= 0.0:
            crossed.append(tt)
        return f

    try:
        return _settle(budgeted, t_est, lo, hi, slope, tol)
    except _OverBudget:
        return min(crossed, default=None)


class _OverBudget(Exception):
    """More calls of the level than :data:`_MAX_CALLS`."""


def _settle(level: Callable[[float], float], t_est: float, lo: float, hi: float, slope: float,
            tol: float) -> float | None:
    """Newton steps from t_est, then a bracket (see :func:`refine_crossing`)."""
    t, f = t_est, level(t_est)
    newton = slope > 0.0 and np.isfinite(slope)
    for k in range(_NEWTON_TRIES + 1 if newton else 0):
        if not np.isfinite(f):
            return None
        if 0.0 <= f <= slope * tol:
            return t
        if k == _NEWTON_TRIES:
            break
        t_next = min(max(t - f / slope + 0.5 * tol, lo), hi)
        f_next = level(t_next)
        # The secant through the last two tries replaces the dense output's slope.
        secant = (f_next - f) / (t_next - t) if t_next != t else 0.0
        if secant > 0.0 and np.isfinite(secant):
            slope = secant
        t, f = t_next, f_next
    if not np.isfinite(f):
        return None
    return _bracketed(level, t, f, lo, hi, slope if newton else 0.0, tol)


def _bracketed(level: Callable[[float], float], t: float, f: float, lo: float, hi: float, slope: float,
               tol: float) -> float | None:
    """Widen a bracket from (t, f) towards the other side until the sign changes (the step's
    ends always close it), then locate the crossing in it to tol."""
    width = max(abs(f) / slope if slope > 0.0 else 0.0, tol) / _GROWTH
    a, fa, b, fb = (lo, -1.0, t, f) if f >= 0.0 else (t, f, hi, 1.0)
    while True:
        width *= _GROWTH
        t_try = t - width if f >= 0.0 else t + width
        if t_try <= lo or t_try >= hi:
            break
        f_try = level(t_try)
        if not np.isfinite(f_try):
            return None
        if (f_try < 0.0) == (f >= 0.0):  # the other side
            a, fa, b, fb = (t_try, f_try, b, fb) if f >= 0.0 else (a, fa, t_try, f_try)
            break
    if a == lo:
        fa = level(lo)
    if b == hi:
        fb = level(hi)
    if not (np.isfinite(fa) and np.isfinite(fb)) or fa >= 0.0 or fb < 0.0:
        return None
    return locate_crossing(level, a, b, fa, fb, tol)
