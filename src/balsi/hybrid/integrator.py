"""The integrator interface: what the event loop asks of any ODE integrator.

The event loop (:mod:`balsi.hybrid.loop`) owns the hybrid semantics: the arming of
guards, timed events, the event iteration at an instant, resets, the event log and the
run guards. An :class:`Integrator` owns the continuous part of one segment: it is
*restarted* at the segment's start (after an instant's resets), *advances* towards
the segment's bound, reports the first guard crossing it finds (located, with the
state there) and records the samples it passes; :meth:`Integrator.interpolate` is its
dense output over the last step. The SciPy integrator
(:class:`~balsi.hybrid.scipy_integrator.ScipyIntegrator`) and CVODE on the fused
diagram (:class:`~balsi.hybrid.compiled.cvode_integrator.CvodeIntegrator`) implement
it; a one-step integrator of a communication interval would too.

An integrator may also :meth:`~Integrator.fast_forward` over instants it can run
itself (the compiled backend runs a co-simulation FMU's communication points in
compiled code), provided it logs and records them as the event loop would.
"""

from __future__ import annotations

import abc
import dataclasses
from collections.abc import Callable
from typing import Any, Protocol

import numpy as np

from .bound import BoundEvent, Watch
from .guards import RunGuards
from .results import EventLog, Recorder
from .routing import FlatDiagram

__all__ = ["Integrator", "Crossing", "RunState", "non_finite_report"]


@dataclasses.dataclass
class Crossing:
    """The first guard crossing of a segment: the instant, the state x⁻ there and the events.

    Parameters
    ----------
    t : float
        The instant.
    X : ndarray
        The full state x⁻ there.
    events : list of BoundEvent
        The state events that cross there (the event loop adds the timed ones due).

    Examples
    --------
    >>> Crossing(1.0, np.zeros(1), []).t
    1.0
    """

    t: float
    X: np.ndarray
    events: list[BoundEvent]


class RunState(Protocol):
    """What an integrator may read and write of the run it serves (the event loop)."""

    diagram: FlatDiagram
    ufun: Callable[[float], np.ndarray]
    guards: RunGuards
    watch: Watch
    rec: Recorder
    log: EventLog
    t_eval: np.ndarray | None
    k_eval: int
    stats: dict[str, Any]
    state_events: list[BoundEvent]
    timed_events: list[BoundEvent]
    status: str
    stop_reason: str | None

    def record(self, t: float, x: np.ndarray) -> None: ...

    def record_grid(self, sol: Callable[[np.ndarray], np.ndarray], t_hi: float, inclusive: bool) -> None: ...

    def crossings(self, t: float, X: np.ndarray) -> list[BoundEvent]: ...


class Integrator(abc.ABC):
    """One run's ODE integrator, as the event loop drives it.

    The event loop calls :meth:`attach` once, then for every segment
    :meth:`fast_forward`, :meth:`restart` and :meth:`advance` (until it returns), and
    :meth:`finish` at the end (also after an error).

    Examples
    --------
    >>> Integrator.__abstractmethods__ == {"restart", "advance", "state", "interpolate"}
    True
    """

    #: How the run's statistics name this integrator ("scipy DOP853", "CVODE Adams", ...).
    name: str = ""
    run: RunState

    def attach(self, run: RunState) -> None:
        """Serve this run (its recorder, guards, events and watch)."""
        self.run = run

    def fast_forward(self, t: float, X: np.ndarray, t_end: float) -> tuple[float, np.ndarray, list[BoundEvent] | None]:
        """Run instants the integrator handles itself from (t, X); return (t, X, events).

        ``events`` is None to go on with an ordinary segment from (t, X) (t may be
        ``t_end``: the run is over), else the events of the instant at t, which the
        event loop iterates from the state X. The default runs nothing.
        """
        return t, X, None

    @abc.abstractmethod
    def restart(self, t: float, X: np.ndarray, t_bound: float) -> None:
        """Start a segment at (t, X) that ends at t_bound at the latest (a reset at an event)."""

    @abc.abstractmethod
    def advance(self) -> Crossing | None:
        """Integrate towards t_bound: the first located crossing, or None when t_bound is reached.

        Every accepted step goes through the run guards, and the samples passed (each
        step without t_eval, else the t_eval points) are recorded up to the crossing.
        """

    @abc.abstractmethod
    def state(self) -> np.ndarray:
        """The full state at the integrator's current time (a copy)."""

    @abc.abstractmethod
    def interpolate(self, times: np.ndarray) -> np.ndarray:
        """The dense output at times within the last step: one state per column."""

    def sample_outputs(self, times: np.ndarray, xs: np.ndarray, us: np.ndarray, y: np.ndarray) -> None:
        """The diagram's outputs at recorded samples (one state per column of xs, one input
        per row of us) into the rows of y."""
        outputs = self.run.diagram.outputs
        for i, t in enumerate(times.tolist()):
            outputs(t, xs[:, i], us[i], out=y[i])

    def finish(self) -> dict[str, Any]:
        """The integrator's statistics of the run (``n_steps``, ``n_rhs``); free its resources."""
        return {}


def non_finite_report(diagram: FlatDiagram, ufun: Callable[[float], np.ndarray], t: float, X: np.ndarray) -> str:
    """Name the non-finite block outputs and derivatives at (t, X), for a failure message.

    Examples
    --------
    >>> non_finite_report.__name__
    'non_finite_report'
    """
    try:
        dX = diagram.derivative(t, X, ufun(t))
    except Exception as exc:  # noqa: BLE001 - reported, not hidden
        return f"; evaluating the diagram at t={t:.12g} raised {type(exc).__name__}: {exc}"
    parts = []
    for lf in diagram.leaves:
        y = diagram.V[lf.y0 : lf.y1]
        bad = [lf.sys.output_labels[i] for i in np.flatnonzero(~np.isfinite(y))]
        if bad:
            parts.append(f"block {lf.path!r} outputs non-finite {bad[:5]}")
    bad_x = [diagram.state_labels[int(i)] for i in np.flatnonzero(~np.isfinite(dX))]
    if bad_x:
        parts.append(f"non-finite derivatives of {bad_x[:5]}")
    return f"; at t={t:.12g}: " + "; ".join(parts) if parts else ""
