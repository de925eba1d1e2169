"""Declared events bound to their place in a flattened diagram, and the arming of state events.

:class:`BoundEvent` calls a declaration's callbacks on the block's own slice of the
state and names the block and the event when a callback raises or a guard returns NaN.
:class:`Watch` holds what the event loop and every integrator share about state events:
which are armed, which the last instant's resets left at zero, and the rule that stops a
run whose state passes a guard without it firing (Zeno accumulation).
"""

from __future__ import annotations

import collections
import math
from collections.abc import Callable, Mapping, Sequence
from typing import Any

import numpy as np

from ..core.errors import BalsiError, CallbackError, SimulationError, ZenoError
from ..core.events import StateEvent, TimedEvent
from .routing import Leaf
from .timing import orientation, time_tol

__all__ = ["BoundEvent", "Watch", "bind_events", "OVERRUN_RATIO", "SHRINK"]

#: A guard the last instant's resets left at zero (and so masked) that moves further than
#: this fraction of its scale (its largest |value| at a segment start, at least 1) onto its
#: crossing side has been passed without firing: the events accumulated (Zeno).
OVERRUN_RATIO = 1e-12
#: An event's firings accumulate when each interval between them is below this fraction of
#: the one before (clearly shrinking, not equal up to rounding), or below the simultaneity
#: tolerance.
SHRINK = 1.0 - 1e-6


class BoundEvent:
    """A declared event bound to its place in the diagram.

    Parameters
    ----------
    decl : StateEvent or TimedEvent
        The declaration.
    leaf : Leaf or None
        The block that declares it (None: a diagram-level event on the full state).
    order : int
        Its place in the declaration order (ties between equal priorities).
    params : mapping
        Parameters of a diagram-level event (a block's event reads its block's).

    Examples
    --------
    >>> from balsi.core import TimedEvent
    >>> e = BoundEvent(TimedEvent("kick", lambda t, x, u, p: 2.0), None, 0, {})
    >>> e.next_time(0.0, np.zeros(1), np.zeros(0))
    2.0
    """

    __slots__ = ("decl", "leaf", "order", "params", "name", "block", "where")

    def __init__(self, decl: StateEvent | TimedEvent, leaf: Leaf | None, order: int, params: Mapping[str, Any]) -> None:
        self.decl: Any = decl  # a StateEvent or a TimedEvent; the callers know which
        self.leaf, self.order = leaf, order
        self.params = leaf.params if leaf is not None else params
        self.name = decl.name
        self.block = leaf.path if leaf is not None else None
        self.where = f"event {self.name!r}" + (f" of block {self.block!r}" if self.block else " (diagram level)")

    def _args(self, X: np.ndarray, U: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        lf = self.leaf
        if lf is None:
            return X, U
        return X[lf.x0 : lf.x1], lf.u

    def _call(self, what: str, fn: Callable[..., Any], t: float, *args: Any) -> Any:
        try:
            return fn(t, *args)
        except BalsiError:
            raise
        except Exception as exc:
            raise CallbackError(f"the {what} of {self.where} raised {type(exc).__name__} at t={t:.12g}: {exc}") from exc

    def guard(self, t: float, X: np.ndarray, U: np.ndarray) -> float:
        """The guard's value at (t, X, U) (the diagram must hold them); NaN is an error."""
        x, u = self._args(X, U)
        try:
            g = float(self.decl.guard(t, x, u, self.params))
        except BalsiError:
            raise
        except Exception as exc:
            raise CallbackError(f"the guard of {self.where} raised {type(exc).__name__} at t={t:.12g}: {exc}") from exc
        if g != g:
            raise CallbackError(
                f"the guard of {self.where} returned NaN at t={t:.12g}: a NaN guard can never fire, "
                "so the event would be missed silently"
            )
        return g

    def next_time(self, t: float, X: np.ndarray, U: np.ndarray) -> float:
        """The timed event's next time at (t, X, U); NaN is an error."""
        x, u = self._args(X, U)
        tn = float(self._call("time function", self.decl.time, t, x, u, self.params))
        if tn != tn:
            raise CallbackError(f"the time function of {self.where} returned NaN at t={t:.12g}")
        return tn

    def reset(self, t: float, X: np.ndarray, U: np.ndarray) -> tuple[np.ndarray, dict]:
        """The full state after this event's reset at t, and the reset's info."""
        if self.decl.reset is None:
            return X.copy(), {}
        x, u = self._args(X, U)
        out = self._call("reset", self.decl.reset, t, x.copy(), u, self.params)
        info: Mapping[str, Any] = {}
        if isinstance(out, tuple):
            out, info = out
        n = x.size
        new_local = np.asarray(out, dtype=float).reshape(-1)
        if new_local.size != n:
            raise SimulationError(f"reset of event {self.name!r} returned {new_local.size} states, expected {n}")
        if not np.all(np.isfinite(new_local)):
            raise SimulationError(f"reset of event {self.name!r} at t={t:.12g} returned non-finite states")
        Xn = X.copy()
        if self.leaf is None:
            Xn[:] = new_local
        else:
            Xn[self.leaf.x0 : self.leaf.x1] = new_local
        return Xn, dict(info)


def bind_events(
    leaves: Sequence[Leaf], events: Sequence[StateEvent | TimedEvent], params: Mapping[str, Any]
) -> list[BoundEvent]:
    """Every event of the diagram: the blocks' in diagram order, then the diagram-level ones.

    Examples
    --------
    >>> bind_events([], [], {})
    []
    """
    bound: list[BoundEvent] = []
    for lf in leaves:
        for ev in getattr(lf.sys, "events", ()):
            bound.append(BoundEvent(ev, lf, len(bound), params))
    for ev in events:
        bound.append(BoundEvent(ev, None, len(bound), params))
    return bound


class Watch:
    """The arming state of a run's state events, shared by the event loop and its integrator.

    ``signs[id(e)]`` is the orientation s of event e in the current segment (armed when
    ``s * g < 0``; 0: not armed); ``touched`` the events whose guard the last instant's
    resets moved; ``masked`` the one-sided events that sit on their surface at the segment
    start (a guard the resets moved that crosses again at once, or one that just fired and
    whose reset left it on its crossing side), with their crossing sign, the time and the
    guard's scale; ``fired`` the state events of the last instant.

    Parameters
    ----------
    state_events : sequence of BoundEvent
        The run's state events, in declaration order.

    Examples
    --------
    >>> Watch([]).signs
    {}
    """

    def __init__(self, state_events: Sequence[BoundEvent]) -> None:
        self.events = list(state_events)
        self.signs: dict[int, float] = {}
        self.touched: set[int] = set()
        self.masked: dict[int, tuple[float, float, float]] = {}
        self.fired: set[int] = set()  # the events the last instant fired
        self.history: dict[int, collections.deque[float]] = {}  # their last firing times
        self.scale = {id(e): 1.0 for e in self.events}
        self.t_seg = -math.inf
        self.zeno_time: float | None = None  # set when check_overrun stops the run

    def arm(self, t: float, X: np.ndarray, U: np.ndarray) -> None:
        """Orient every state event at a segment start (the diagram holds (t, X, U))."""
        self.t_seg = t
        signs, scale = self.signs, self.scale
        kept = {}
        for e in self.events:
            g = e.guard(t, X, U)
            s = signs[id(e)] = orientation(e.decl.direction, g)
            scale[id(e)] = max(scale[id(e)], abs(g))
            if s != 0.0:
                continue
            if id(e) in self.fired and e.decl.direction != 0 and self.accumulating(e):
                # Its firings come faster and faster, and its last reset left it on its crossing
                # side: it must leave that side before it can fire again.
                kept[id(e)] = (float(e.decl.direction), t, scale[id(e)])
            elif id(e) in self.masked:
                kept[id(e)] = self.masked[id(e)]  # still on its crossing side: still watched
        self.masked = kept

    def note_fired(self, t: float, fired: set[int]) -> None:
        """Remember the state events an instant at t fired (for :meth:`accumulating`)."""
        self.fired = fired
        for k in fired:
            if k not in self.scale:
                continue  # a timed event: no surface to watch
            self.history.setdefault(k, collections.deque(maxlen=3)).append(t)

    def accumulating(self, e: BoundEvent) -> bool:
        """Whether e's last three firings came closer and closer (by :data:`SHRINK`, or closer
        than the simultaneity tolerance): the signature of events accumulating at a Zeno point."""
        times = self.history.get(id(e))
        if times is None or len(times) < 3:
            return False
        t1, t2, t3 = times
        return t3 - t2 <= time_tol(t3) or t3 - t2 < SHRINK * (t2 - t1)

    def accumulation_time(self, e: BoundEvent) -> float:
        """Where e's last three firings extrapolate to, as a geometric series of intervals
        (Aitken's estimate of the accumulation point); +inf when they do not shrink."""
        t1, t2, t3 = self.history[id(e)]
        d1, d2 = t2 - t1, t3 - t2
        if d2 <= time_tol(t3):
            return t3  # already simultaneous: accumulated
        if not d2 < SHRINK * d1:
            return math.inf
        ratio = d2 / d1
        return t3 + d2 * ratio / (1.0 - ratio)

    def crossed(self, t: float, X: np.ndarray, U: np.ndarray) -> list[BoundEvent]:
        """Armed events whose guard reached its crossing side at (t, X, U); arm the others.

        Raises ZenoError when a masked guard went on past its crossing side (see :meth:`mask`).
        """
        hits = []
        signs = self.signs
        for e in self.events:
            g = e.guard(t, X, U)
            s = signs[id(e)]
            if s != 0.0:
                if s * g >= 0.0:
                    hits.append(e)
                continue
            s = signs[id(e)] = orientation(e.decl.direction, g)
            if s == 0.0 and id(e) in self.masked:
                self.check_overrun(e, t, g)
            elif s != 0.0:
                self.masked.pop(id(e), None)
        return hits

    def at_start(self, e: BoundEvent, t_c: float) -> bool:
        """Whether a crossing at t_c is one the last instant's resets left at zero: a guard
        they moved that crosses within the simultaneity tolerance of the segment start."""
        return id(e) in self.touched and t_c <= self.t_seg + time_tol(self.t_seg)

    def mask(self, e: BoundEvent, s: float) -> None:
        """Disarm an event that sat at zero at the segment start (crossing sign s); it is
        armed again when its guard leaves its crossing side."""
        self.signs[id(e)] = 0.0
        # Watched for Zeno accumulation only when its firings come ever faster (a guard a reset
        # left at -2e-16 that then rises through zero is an ordinary start on the surface).
        if s != 0.0 and e.decl.direction != 0 and self.accumulating(e):
            self.masked[id(e)] = (s, self.t_seg, self.scale[id(e)])

    def check_overrun(self, e: BoundEvent, t: float, g: float) -> None:
        """Stop the run if a masked guard has gone past its crossing side (Zeno).

        A guard that sat at zero after an instant's resets and then, instead of leaving
        its crossing side, moves on across it, means the state has passed the guard's
        surface without the event firing: the events came closer than the simultaneity
        tolerance, i.e. they accumulate (a bouncing ball at rest on the floor). The run
        stops at the instant the guard was masked, the accumulation time. A guard whose
        firings shrink but extrapolate (:meth:`accumulation_time`) to a point beyond ``t``
        has not accumulated: it is left to leave its crossing side and fire again.
        """
        s, t_mask, scale = self.masked[id(e)]
        if s * g > OVERRUN_RATIO * scale:
            if self.accumulation_time(e) > t + time_tol(t):
                # Its firings come faster but their extrapolated accumulation point lies beyond
                # this step: a guard the reset left crossed that moves on (a counter of ever
                # faster crossings, t_k = sqrt(k)); it is armed again when it leaves that side.
                del self.masked[id(e)]
                return
            self.zeno_time = t_mask
            raise ZenoError(
                f"Zeno accumulation of {e.where} at t={t_mask:.12g}: its events accumulate there (the "
                "state is left on the guard's surface, its next crossing closer than "
                f"{time_tol(t_mask):.3g} s), and the state then crossed the guard without it firing "
                f"(guard {g:.3g} at t={t:.12g}); the run stops at the accumulation time "
                "(model the resting mode, e.g. a terminal event or a state that stops the motion)"
            )
