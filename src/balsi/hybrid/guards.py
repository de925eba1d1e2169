"""The run guards of a simulation: divergence, event rate, step collapse, wall clock, progress.

Every integrator reports its accepted steps and every event to one :class:`RunGuards`,
so the bounds mean the same on every backend.
"""

from __future__ import annotations

import collections
import math
import time
from collections.abc import Callable, Sequence
from typing import Any

import numpy as np

from ..core.errors import BudgetExceededError, DivergenceError, EventRateError, InvalidArgumentError, StiffnessError

__all__ = ["RunGuards", "PROGRESS_INTERVAL"]

#: Shortest wall-clock interval between two progress calls (s).
PROGRESS_INTERVAL = 0.1
# A collapsed step while a state is this many times its initial size (at least 1), and
# still grew by _STREAK_GROWTH over the small steps, is read as divergence, not stiffness.
_GROWTH = 10.0
_STREAK_GROWTH = 1.5


class RunGuards:
    """The run guards (divergence, event rate, step collapse, wall clock) and progress calls.

    Parameters
    ----------
    max_state, max_window_events, event_window, min_step_ratio, max_small_steps, wall_time
        The bounds (see :class:`~balsi.hybrid.options.SimulationOptions`).
    progress : callable or None
        ``progress(t, t_end)``.
    horizon, t_end : float
        The run's length and end.
    explicit : bool
        Whether the method is explicit (named in the stiffness hints).
    method : str
        The method's name.

    Examples
    --------
    >>> g = RunGuards(max_state=1.0, max_window_events=10, event_window=1.0, min_step_ratio=0.0,
    ...               max_small_steps=math.inf, wall_time=math.inf, progress=None, horizon=1.0, t_end=1.0,
    ...               explicit=True, method="DOP853")
    >>> g.state(0.0, np.array([0.5]))
    """

    def __init__(
        self, *, max_state: float, max_window_events: float, event_window: float, min_step_ratio: float,
        max_small_steps: float, wall_time: float, progress: Callable[[float, float], Any] | None,
        horizon: float, t_end: float, explicit: bool, method: str,
    ) -> None:
        if progress is not None and not callable(progress):
            raise InvalidArgumentError(f"progress must be a callable progress(t, t_end), got {progress!r}")
        self.max_state, self.window, self.max_window = max_state, event_window, max_window_events
        self.ratio, self.max_small, self.wall_time = min_step_ratio, max_small_steps, wall_time
        self.progress, self.horizon, self.t_end = progress, horizon, t_end
        self.explicit, self.method = explicit, method
        keep = int(max_window_events) + 1 if math.isfinite(max_window_events) else 1
        self.recent: collections.deque[float] = collections.deque(maxlen=keep)
        self.small = 0
        self.labels: Sequence[str] = ()
        self.start = self.last_call = time.monotonic()
        self.next_check = self.start + PROGRESS_INTERVAL

    @classmethod
    def from_options(
        cls, options: Any, *, horizon: float, t_end: float, progress: Callable[[float, float], Any] | None
    ) -> RunGuards:
        """The guards of one run with these :class:`~balsi.hybrid.options.SimulationOptions`."""
        return cls(
            max_state=options.max_state, max_window_events=options.max_window_events,
            event_window=options.window(horizon), min_step_ratio=options.min_step_ratio,
            max_small_steps=options.max_small_steps, wall_time=options.wall_time, progress=progress,
            horizon=horizon, t_end=t_end, explicit=options.explicit, method=options.solver.__name__,
        )

    def step_floor(self, t: float) -> float:
        """The step below which a step at t counts as collapsed (s)."""
        return self.ratio * max(abs(t), self.horizon)

    def begin(self, t: float, X: np.ndarray, labels: Sequence[str]) -> None:
        self.labels = labels
        self.x0abs = np.abs(X)
        self.scale0 = np.maximum(1.0, self.x0abs)
        self.x_streak = X.copy()
        self.start = self.last_call = time.monotonic()
        self.next_check = self.start + PROGRESS_INTERVAL
        if self.progress is not None:
            self.progress(t, self.t_end)

    def finish(self, t: float) -> None:
        if self.progress is not None:
            self.progress(t, self.t_end)

    def first_exceedance(self, ta: float, tb: float, sol: Any) -> tuple[float, np.ndarray]:
        """The first time in (ta, tb] at which the dense output ``sol`` exceeds max_state (bisection)."""
        lo, hi = ta, tb
        for _ in range(80):
            mid = 0.5 * (lo + hi)
            if mid <= lo or mid >= hi:
                break
            if np.max(np.abs(sol(mid))) > self.max_state:
                hi = mid
            else:
                lo = mid
        return hi, sol(hi)

    def state(self, t: float, X: np.ndarray) -> None:
        """Divergence: non-finite or beyond max_state."""
        top = float(np.max(np.abs(X))) if X.size else 0.0
        if top <= self.max_state and math.isfinite(top):
            return
        labels = self.labels
        bad = np.flatnonzero(~np.isfinite(X))
        if bad.size:
            names = [labels[i] for i in bad[:5]]
            raise DivergenceError(f"the state became non-finite near t={t:.12g} (states {names})")
        order = np.argsort(-np.abs(X))
        over = [i for i in order if abs(X[i]) > self.max_state][:5]
        listed = ", ".join(f"{labels[i]} = {X[i]:.4g}" for i in over)
        raise DivergenceError(
            f"the state diverged at t={t:.12g}: |x| exceeded max_state={self.max_state:g} ({listed}); "
            "the loop is unstable for these settings (raise max_state if such values are legitimate)"
        )

    def step(self, ta: float, tb: float, X: np.ndarray, at_bound: bool) -> None:
        """Step-size collapse over many accepted steps in a row: divergence if the state grew, else stiffness."""
        floor = self.step_floor(tb)
        if at_bound or tb - ta >= floor:
            self.small = 0
            return
        if self.small == 0:
            self.x_streak = X.copy()
        self.small += 1
        if self.small >= self.max_small:
            remaining = (
                f"the remaining {self.t_end - tb:.4g} s would need about {(self.t_end - tb) / (tb - ta):.3g} more steps"
            )
            ax = np.abs(X)
            # Growing: well above its start value and still growing over the streak of small steps.
            growing = (ax > _GROWTH * self.scale0) & (ax > _STREAK_GROWTH * np.abs(self.x_streak))
            if growing.any():
                top = int(np.argmax(np.where(growing, ax / self.scale0, 0.0)))
                raise DivergenceError(
                    f"the state is growing without bound near t={tb:.12g}: |{self.labels[top]}| = {ax[top]:.4g} "
                    f"(it was {self.x0abs[top]:.4g} at the start and {abs(self.x_streak[top]):.4g} "
                    f"{self.small} steps ago), and the solver's step has shrunk below {floor:.3g} s "
                    f"({remaining}); the loop is unstable for these settings"
                    + (f" (or stiff: try method='Radau' or method='BDF'; the {self.method} method is explicit)"
                       if self.explicit else "")
                )
            hint = (
                f"stiff? try method='Radau' or method='BDF' (the {self.method} method is explicit)"
                if self.explicit else "the dynamics are very stiff or near a singularity; check the gains and the model"
            )
            raise StiffnessError(
                f"the solver's step stayed below {floor:.3g} s for {self.small} steps in a row near t={tb:.12g} "
                f"(last step {tb - ta:.3g} s; {remaining}): {hint}"
            )

    def event(self, t: float) -> None:
        """Event rate across time."""
        recent = self.recent
        recent.append(t)
        if len(recent) > self.max_window and t - recent[0] < self.window:
            raise EventRateError(
                f"{len(recent)} events within {t - recent[0]:.3g} s of simulated time (t = {recent[0]:.12g} "
                f"to {t:.12g}), more than max_window_events={int(self.max_window)} within "
                f"event_window={self.window:.3g} s; at this rate the remaining {self.t_end - t:.4g} s would "
                f"hold about {(self.t_end - t) * len(recent) / max(t - recent[0], 1e-300):.3g} events "
                "(is a period or a trigger margin far too small?)"
            )

    def too_fast(self, times: np.ndarray) -> int | None:
        """The index of the first of ``times`` at which :meth:`event` would raise, or None.

        The window test of :meth:`event` vectorised, for a batch of events; nothing is recorded.
        """
        recent = self.recent
        k = int(self.max_window) if math.isfinite(self.max_window) else 0
        if not k:
            return None
        span = np.concatenate((np.fromiter(recent, dtype=float, count=len(recent)), times))
        new = np.arange(len(recent), span.size)
        new = new[new >= k]
        fast = np.flatnonzero(span[new] - span[new - k] < self.window)
        return int(new[fast[0]]) - len(recent) if fast.size else None

    def clock(self, t: float) -> None:
        """Wall-clock budget and throttled progress calls."""
        now = time.monotonic()
        if now < self.next_check:
            return
        self.next_check = now + PROGRESS_INTERVAL
        if now - self.start > self.wall_time:
            raise BudgetExceededError(
                f"the wall-clock budget wall_time={self.wall_time:g} s ran out at t={t:.12g} "
                f"({(t - (self.t_end - self.horizon)) / self.horizon:.1%} of the horizon)"
            )
        if self.progress is not None:
            self.progress(t, self.t_end)
            self.last_call = now
