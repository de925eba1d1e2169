"""The event loop of a hybrid simulation, written once for every integrator.

:class:`EventLoop` runs the initializers, then segment after segment: arm the state
events and find the next timed event, let the :class:`~balsi.hybrid.integrator.Integrator`
integrate to the first crossing or the segment's bound, and run the event iteration of
that instant (resets in priority order, re-triggered guards, the Zeno and event-rate
guards, the event log and the x⁻/x⁺ samples). See :func:`balsi.simulate` for the rules.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping, Sequence
from typing import Any

import numpy as np

from ..core.blocks import HybridIOSystem
from ..core.errors import SimulationError, ZenoError
from ..core.events import StateEvent, TimedEvent
from .bound import BoundEvent, Watch, bind_events
from .guards import RunGuards
from .integrator import Integrator
from .results import EventLog, EventRecord, HybridResponse, Recorder
from .routing import FlatDiagram
from .timing import orientation, time_tol

__all__ = ["EventLoop", "Segment"]

Segment = tuple[float, np.ndarray, list[BoundEvent]]


class EventLoop:
    """One simulation: segments by the integrator, instants by the event iteration.

    Parameters
    ----------
    diagram : FlatDiagram
        The flattened diagram.
    ufun : callable
        The external inputs ``u(t)``.
    events : sequence of StateEvent or TimedEvent
        Diagram-level events (the blocks' own come from the diagram).
    params : dict
        Parameters of the diagram-level events.
    t_eval : ndarray or None
        Times to record (None: every step).
    integrator : Integrator
        The integrator of the segments.
    max_events_per_instant : int
        The Zeno guard at one instant.
    guards : RunGuards
        The run guards.

    Examples
    --------
    >>> EventLoop.__name__
    'EventLoop'
    """

    def __init__(
        self, diagram: FlatDiagram, ufun: Callable[[float], np.ndarray], events: Sequence[StateEvent | TimedEvent],
        params: Mapping[str, Any], t_eval: np.ndarray | None, integrator: Integrator, *,
        max_events_per_instant: int, guards: RunGuards,
    ) -> None:
        self.diagram, self.ufun, self.t_eval = diagram, ufun, t_eval
        self.max_per_instant, self.guards = max_events_per_instant, guards
        self.status: str = "complete"
        self.stop_reason: str | None = None
        bound = bind_events(diagram.leaves, events, params)
        self.state_events = [e for e in bound if isinstance(e.decl, StateEvent)]
        self.timed_events = [e for e in bound if isinstance(e.decl, TimedEvent)]
        self.watch = Watch(self.state_events)
        self.log = EventLog()
        self.stats: dict[str, Any] = {"n_steps": 0, "n_rhs": 0, "n_segments": 0}
        capacity = 256 if t_eval is None else t_eval.size + 256  # slack for event samples
        self.rec = Recorder(diagram.nx, len(diagram.output_labels), diagram.nu, capacity)
        self.k_eval = 0
        self.instant_t, self.instant_count = -math.inf, 0
        self.integrator = integrator
        self.finished = False
        integrator.attach(self)

    # -- recording --------------------------------------------------------------------

    def record(self, t: float, x: np.ndarray) -> None:
        """Record one sample (t, x)."""
        self.record_many(np.array([t]), np.reshape(x, (-1, 1)))

    def record_many(self, times: np.ndarray, xs: np.ndarray) -> None:
        """Record samples at ``times`` with states ``xs`` (one column each)."""
        rec, ufun = self.rec, self.ufun
        sl = rec.rows(times)
        rec.x[sl] = xs.T
        us = rec.u[sl]
        if self.diagram.nu:
            for i, t in enumerate(times.tolist()):
                us[i] = ufun(t)
        self.integrator.sample_outputs(times, xs, us, rec.y[sl])

    def record_grid(self, sol: Callable[[np.ndarray], np.ndarray], t_hi: float, inclusive: bool) -> None:
        """Record the t_eval points up to t_hi (the dense output ``sol`` gives the states)."""
        te = self.t_eval
        if te is None:
            return
        j = self.k_eval
        while j < te.size and (te[j] < t_hi or (inclusive and te[j] == t_hi)):
            j += 1
        if j > self.k_eval:
            pts = te[self.k_eval : j]
            self.record_many(pts, sol(pts))
        self.k_eval = j

    # -- the run ----------------------------------------------------------------------

    def run(self, t0: float, X: np.ndarray, t_end: float, params: Mapping[str, Any] | None) -> HybridResponse:
        """Simulate from (t0, X) to t_end; a stop raises with ``exc.partial`` set."""
        try:
            self.execute(t0, X, t_end)
        except SimulationError as exc:
            self.finish()  # the partial response carries the step counts too
            if exc.partial is None and self.rec.n:
                if isinstance(exc, ZenoError) and self.watch.zeno_time is not None:
                    self.rec.truncate_after(self.watch.zeno_time)  # nothing past the guard
                exc.partial = self.response(params, status="stopped", stop_reason=str(exc))
            raise
        finally:
            self.finish()
        return self.response(params, status=self.status, stop_reason=self.stop_reason)

    def finish(self) -> None:
        """Take the integrator's statistics and let it free its resources (once)."""
        if not self.finished:
            self.finished = True
            self.stats.update(self.integrator.finish())

    def initialize(self, t0: float, X: np.ndarray) -> None:
        """Apply every block initializer at t0 (diagram order), as in an FMU's initialisation mode."""
        diagram, ufun = self.diagram, self.ufun
        for lf in diagram.leaves:
            init = getattr(lf.sys, "initializer", None)
            if isinstance(lf.sys, HybridIOSystem) and init is not None:
                diagram.evaluate(t0, X, ufun(t0))
                X[lf.x0 : lf.x1] = np.asarray(init(t0, X[lf.x0 : lf.x1].copy(), lf.u, lf.params), dtype=np.float64)

    def execute(self, t0: float, X: np.ndarray, t_end: float) -> None:
        """Initialise, then integrate segment after segment and run their instants."""
        self.initialize(t0, X)
        if self.t_eval is None or (self.t_eval.size and self.t_eval[0] == t0):
            self.record(t0, X)
            self.k_eval = 0 if self.t_eval is None else 1
        guards = self.guards
        guards.begin(t0, X, self.diagram.state_labels)
        guards.state(t0, X)
        t = t0
        while t < t_end:
            hit = self.segment(t, X, t_end)
            if hit is None:
                t = t_end
                break
            t, X, pending = hit
            X, stop = self.instant(t, X, pending)
            if stop or self.status == "terminated":
                self.status = "terminated"
                self.stop_reason = self.stop_reason or f"terminal event at t={t:.12g}"
                break
        guards.finish(t)

    def next_timed(self, t: float, X: np.ndarray, U: np.ndarray) -> tuple[float, list[BoundEvent]]:
        """The next timed-event time after t and the events due then.

        A time at or before t never fires; a time after t but within the simultaneity
        tolerance cannot advance the clock, so it stops the run (a period of 1e-20 s),
        unless the event fired at this very instant (its own time again: it is done).
        """
        timed = [(e.next_time(t, X, U), e) for e in self.timed_events]
        for tn, e in timed:
            # (one that fired at this instant and names its own time again is done, as documented)
            if t < tn <= t + time_tol(t) and id(e) not in self.watch.fired:
                raise ZenoError(
                    f"timed {e.where}: its next time {tn!r} does not advance past t={t:.12g} by more than the "
                    f"simultaneity tolerance {time_tol(t):.3g} s (is its period far too small?)"
                )
        timed = [(tn, e) for tn, e in timed if tn > t + time_tol(t)]
        t_timed = min((tn for tn, _ in timed), default=math.inf)
        return t_timed, [e for tn, e in timed if abs(tn - t_timed) <= time_tol(t_timed)]

    def segment(self, t: float, X: np.ndarray, t_end: float) -> Segment | None:
        """Integrate from (t, X) to the first event or t_end; return (t_e, x-, events) or None."""
        integ = self.integrator
        t, X, hit = integ.fast_forward(t, X, t_end)
        if hit is not None:
            return t, X, hit
        if t >= t_end or self.status == "terminated":
            return None
        U = self.ufun(t)
        self.diagram.evaluate(t, X, U)
        self.watch.arm(t, X, U)
        t_timed, due = self.next_timed(t, X, U)
        t_bound = min(t_end, t_timed)
        integ.restart(t, X, t_bound)
        self.stats["n_segments"] += 1
        found = integ.advance()
        if found is not None:
            events = list(found.events)
            if abs(found.t - t_timed) <= time_tol(found.t):
                events += due
            return found.t, found.X, events
        if t_bound == t_timed:
            return t_bound, integ.state(), due
        return None

    def crossings(self, t: float, X: np.ndarray) -> list[BoundEvent]:
        """Armed state events whose guard reached its crossing side at (t, X); arm the others."""
        if not self.state_events:
            return []
        U = self.ufun(t)
        self.diagram.evaluate(t, X, U)
        return self.watch.crossed(t, X, U)

    def begin_instant(self, t_e: float, X: np.ndarray) -> None:
        """Record x⁻ at t_e (once) and count the events of this instant from here."""
        if self.rec.last_time == t_e:  # a step ended exactly here: keep one x- sample
            self.rec.drop_last()
        if self.t_eval is not None:
            while self.k_eval < self.t_eval.size and self.t_eval[self.k_eval] <= t_e:
                self.k_eval += 1
        self.record(t_e, X)
        if t_e > self.instant_t + time_tol(t_e):
            self.instant_t, self.instant_count = t_e, 0

    def instant(self, t_e: float, X: np.ndarray, pending: list[BoundEvent]) -> tuple[np.ndarray, bool]:
        """Apply the resets of one instant in order (the event iteration); return (x+, stop)."""
        diagram, ufun, signs = self.diagram, self.ufun, self.watch.signs
        self.begin_instant(t_e, X)
        order = lambda e: (e.decl.priority, e.order)  # noqa: E731
        pending = sorted(pending, key=order)
        U = ufun(t_e)
        diagram.evaluate(t_e, X, U)
        guards_before = [e.guard(t_e, X, U) for e in self.state_events]
        stop = False
        fired: list[str] = []
        fired_ids: set[int] = set()
        # Whether the diagram holds (t_e, X, U) for the current X: evaluating it again would
        # recompute the same signals (it is a pure function of them), so it is skipped.
        fresh = True
        while pending:
            e = pending.pop(0)
            due = self.still_due(e, t_e, X, U, fresh=fresh)
            fresh = isinstance(e.decl, StateEvent)  # a timed event is checked at the segment start
            if not due:
                continue
            self.instant_count += 1
            if self.instant_count > self.max_per_instant:
                raise ZenoError(
                    f"more than {self.max_per_instant} events at t={t_e:.12g} (last: {fired[-5:]}); "
                    "the resets keep re-triggering guards"
                )
            if not fresh:
                diagram.evaluate(t_e, X, U)
            armed = [(o, orientation(o.decl.direction, o.guard(t_e, X, U)))
                     for o in self.state_events if o is not e and o not in pending]
            X_new, info = e.reset(t_e, X, U)
            self.log.append(EventRecord(float(t_e), e.name, e.block, e.decl.kind, X.copy(), X_new.copy(), info))
            fired.append(e.name)
            fired_ids.add(id(e))
            X = X_new
            self.guards.event(t_e)
            diagram.evaluate(t_e, X, U)
            fresh = True
            for o, s in armed:  # crossings caused by this reset fire at the same instant
                if s != 0.0 and s * o.guard(t_e, X, U) >= 0.0:
                    signs[id(o)] = s
                    pending.append(o)
            pending.sort(key=order)
            stop = stop or e.decl.terminal
        if not fresh:
            diagram.evaluate(t_e, X, U)
        self.watch.touched = {
            id(e) for e, g in zip(self.state_events, guards_before) if e.guard(t_e, X, U) != g
        }
        self.watch.note_fired(t_e, fired_ids)
        self.record(t_e, X)
        self.guards.state(t_e, X)
        self.guards.clock(t_e)
        return X, stop

    def still_due(self, e: BoundEvent, t_e: float, X: np.ndarray, U: np.ndarray, *, fresh: bool = False) -> bool:
        """Whether a pending event still holds after the resets before it (``fresh``: the
        diagram already holds (t_e, X, U)); a timed event leaves it at the segment start."""
        if isinstance(e.decl, StateEvent):
            s = self.watch.signs.get(id(e), 0.0)
            if not fresh:
                self.diagram.evaluate(t_e, X, U)
            return s != 0.0 and s * e.guard(t_e, X, U) >= 0.0
        t_seg = self.watch.t_seg
        u_seg = self.ufun(t_seg)
        self.diagram.evaluate(t_seg, X, u_seg)
        return abs(e.next_time(t_seg, X, u_seg) - t_e) <= time_tol(t_e)

    def response(
        self, params: Mapping[str, Any] | None, status: str = "complete", stop_reason: str | None = None
    ) -> HybridResponse:
        """The recorded run as a :class:`HybridResponse`."""
        diagram = self.diagram
        return HybridResponse.from_recorder(
            self.rec,
            output_labels=diagram.output_labels,
            state_labels=diagram.state_labels,
            input_labels=diagram.input_labels if diagram.nu else None,
            sysname=diagram.system.name,
            params=params,
            plot_inputs=diagram.nu > 0,
            issiso=diagram.nu == 1 and len(diagram.output_labels) == 1,
            events=self.log,
            stats=dict(self.stats),
            status=status,
            stop_reason=stop_reason,
        )
