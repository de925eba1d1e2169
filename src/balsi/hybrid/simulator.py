"""The hybrid simulator: resolve the configuration, pick an integrator, run the event loop."""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable, Mapping, Sequence
from typing import Any, Protocol, runtime_checkable

import control as ct
import numpy as np
from scipy.integrate import OdeSolver

from ..core.blocks import HybridIOSystem
from ..core.checks import as_vector, reject_unknown
from ..core.errors import InvalidArgumentError
from ..core.events import StateEvent, TimedEvent
from .backends import Readiness, choose_integrator, readiness
from .guards import PROGRESS_INTERVAL, RunGuards
from .loop import EventLoop
from .options import BACKENDS, SimulationOptions
from .results import HybridResponse
from .routing import FlatDiagram, initial_state

__all__ = ["simulate", "readiness_of", "SimulationCase", "SimulationOptions", "OPTION_NAMES", "BACKENDS",
           "PROGRESS_INTERVAL"]

#: Every option a case's ``solver`` may set; each is also a keyword of :func:`simulate`.
OPTION_NAMES: tuple[str, ...] = SimulationOptions.names()


@runtime_checkable
class SimulationCase(Protocol):
    """What :func:`simulate` reads from a case object (see :mod:`balsi.cases`).

    Examples
    --------
    >>> import balsi
    >>> isinstance(balsi.cases.paper(), SimulationCase)
    True
    """

    system: ct.InputOutputSystem
    x0: np.ndarray
    horizon: float
    solver: Mapping[str, Any]
    events: Sequence[StateEvent | TimedEvent]
    t_eval: np.ndarray | None


@dataclasses.dataclass
class _Config:
    """Everything a run needs, resolved and checked."""

    diagram: FlatDiagram
    X: np.ndarray
    t0: float
    t_end: float
    t_eval: np.ndarray | None
    events: tuple[StateEvent | TimedEvent, ...]
    inputs: Any
    params: Mapping[str, Any] | None
    options: SimulationOptions
    guards: RunGuards


def simulate(
    system: Any,
    x0: Any = None,
    horizon: float | None = None,
    *,
    t0: float = 0.0,
    t_eval: Any = None,
    events: Sequence[StateEvent | TimedEvent] = (),
    inputs: Any = None,
    params: Mapping[str, Any] | None = None,
    options: SimulationOptions | Mapping[str, Any] | None = None,
    progress: Callable[[float, float], Any] | None = None,
    method: str | type[OdeSolver] | None = None,
    rtol: float | None = None,
    atol: Any = None,
    max_step: float | None = None,
    first_step: float | None = None,
    max_state: float | None = None,
    max_events_per_instant: int | None = None,
    max_window_events: float | None = None,
    event_window: float | None = None,
    min_step_ratio: float | None = None,
    max_small_steps: float | None = None,
    wall_time: float | None = None,
    backend: str | None = None,
    **kwargs: Any,
) -> HybridResponse:
    """Simulate a python-control system or diagram with events.

    The diagram is integrated segment by segment with a scipy ODE solver; events are
    located on the solver's dense output and their resets (jump maps) applied between
    segments. Blocks declare events on their own state and input vectors
    (:class:`~balsi.core.HybridIOSystem`); the simulator maps them onto the diagram's
    state by the block's name. ``events`` adds diagram-level events whose callbacks see
    the full state and the external input vector.

    Semantics (as in Drake's witness functions and FMI's event mode)::

        tell every block the run's rtol and atol (set_run_tolerances)
        x = x0;  apply every block initializer at t0 (diagram order)
        record (t0, x)
        while t < t_end:
            for each state event k:  s_k = orientation at (t, x)   # armed iff s_k*g_k(t, x) < 0
            t_next = min over timed events of time_k(t, x)  (only times > t count;
                     a time in (t, t + 1e-12 max(1, |t|)] cannot advance -> ZenoError)
            integrate from t towards min(t_end, t_next), step by step:
                after each accepted step (ta, tb]:
                    guards(tb, x(tb), tb - ta)              # see "Run guards" below
                    armed k with s_k*g_k(tb) >= 0  ->  crossing in (ta, tb]
                    unarmed k with g_k(tb) on its arming side -> armed from now on
                unarmed k that a reset left at zero (see below) and whose guard has moved
                    past its crossing side by more than 1e-12 of its scale -> ZenoError
                crossings: locate each on the dense output (bracket shrunk to ~4 eps |t|,
                    right end taken, so s_k*g_k >= 0 there); t_e = earliest;
                    events within 1e-12 |t_e| of t_e are simultaneous
                explicit methods: t_e and x- located again on the ends of fresh steps from
                    ta (every guard of the batch >= 0 there; see balsi.hybrid.event_step)
            if nothing happened before t_end: stop                  # status "complete"
            record (t_e, x-)
            pending = simultaneous events (+ timed events due at t_e), sorted by
                      (priority, declaration order: block order in the diagram, then `events`)
            while pending:                        # the event iteration of one instant
                e = pending.pop(0)
                if e no longer holds (s_e*g_e(t_e, x) < 0, or its time moved): skip it
                x = reset_e(t_e, x, u, params); log (t_e, e, x_before, x_after, info)
                add every state event that this reset made cross (armed before, not after)
                more than `max_events_per_instant` events at one instant -> ZenoError
                more than `max_window_events` events within `event_window` -> EventRateError
            record (t_e, x+);  t = t_e;  stop if a fired event is terminal  # status "terminated"

        Run guards, after every accepted step (and the clock ones after every event):
            any x_i non-finite or |x_i| > max_state              -> DivergenceError
            tb - ta < min_step_ratio * max(|tb|, horizon), for max_small_steps steps
                in a row (steps cut short by an event or t_end do not count) -> StiffnessError
            wall-clock time since the start > wall_time         -> BudgetExceededError
            progress(t, t_end) if PROGRESS_INTERVAL s of wall-clock time have passed
                since its last call (also once at the start and once at the end)

        A stopped run raises (a SimulationError subclass, with the message saying when,
        which state or which events); nothing computed is lost:
            exc.partial = the response up to the last accepted step or event,
                          with partial.status = "stopped", partial.stop_reason = str(exc),
                          partial.stop_time = its last time
        A solver failure and a reset returning non-finite states raise the same way, and
        so does a block function, guard, time function or reset that raises (a
        CallbackError naming the block or event and the time, chained to the original
        exception) or a guard that returns NaN (it could never fire).

    Consequences: a guard that is zero at a segment's start (t0, or just after a reset)
    does not fire; a one-sided guard left on its surface by an instant (its own reset left
    it on its crossing side, or the resets moved it and it crosses again within 1e-12 |t|
    of the segment's start) is disarmed until it leaves its crossing side, and if instead
    the state goes on across it (the events accumulate: a bouncing ball coming to rest) the
    run stops with a ZenoError dated at that instant, the accumulation time, and nothing
    past it recorded; a timed event at t0 does not fire; the guard must leave its arming
    side within a step to be seen (a double crossing inside one step is missed; lower
    ``max_step`` if that matters).

    The settings from ``method`` on are a :class:`~balsi.hybrid.SimulationOptions`
    (``options``, or a case's ``solver``: options, a mapping or a dataclass instance);
    a keyword given here wins, then ``options``, else the case's ``solver``, then the
    defaults of :class:`~balsi.hybrid.SimulationOptions`. A key of ``case.solver`` that
    is not an option is an :class:`~balsi.core.InvalidArgumentError`, an unknown keyword
    a ``TypeError``.

    Parameters
    ----------
    system : control.InputOutputSystem or case
        A ``NonlinearIOSystem``, ``StateSpace`` or (nested) ``InterconnectedSystem``;
        or an object with ``system``, ``x0``, ``horizon``, ``solver``, ``events`` and
        ``t_eval`` attributes (:class:`SimulationCase`), whose values are defaults.
    x0 : array_like or dict, optional
        Initial state, or ``{block_name: state}`` overriding the blocks' defaults.
    horizon : float
        Length of the simulation; it ends at ``t0 + horizon``.
    t0 : float
        Start time.
    t_eval : array_like, optional
        Times to record (within [t0, t0 + horizon]); default every solver step.
        Event instants are always recorded, twice.
    events : sequence of StateEvent or TimedEvent
        Diagram-level events, callbacks ``(t, x, u, params)`` on the full state.
    inputs : callable, array_like or None
        External inputs: ``u(t)``, a constant vector, or zero.
    params : dict, optional
        Block parameters, as for ``control.input_output_response``.
    options : SimulationOptions or mapping, optional
        Solver, guard and backend settings (the keywords below override single ones).
    progress : callable, optional
        ``progress(t, t_end)``, called at the start, at most every 0.1 s of wall-clock
        time while running, and at the end; it must be cheap.
    method : str or OdeSolver subclass
        "DOP853" (default), "RK45", "RK23", "Radau", "BDF" or "LSODA".
    rtol, atol : float
        Solver tolerances (default 1e-9, 1e-11); the blocks' precise states, such as the
        identifier's moments, are integrated at a fraction of them (:mod:`balsi.hybrid.tolerances`).
        Every block hears them before the run starts
        (:meth:`~balsi.core.HybridIOSystem.set_run_tolerances`): a BaLSI identifier built
        without ``resolution=`` takes its threshold floor and acceptance test from them.
    max_step : float
        Largest step (default unbounded).
    first_step : float, optional
        First step of every segment (default: the solver's estimate).
    max_state : float
        Divergence bound on every |x_i| (default 1e10; ``math.inf``: non-finite only).
    max_events_per_instant : int
        Zeno guard at one instant (default 100).
    max_window_events : int
        Event-rate guard: at most this many events within any ``event_window`` of
        simulated time (default 1000; ``math.inf`` switches it off).
    event_window : float, optional
        Its window (s; default ``horizon / 1000``).
    min_step_ratio : float
        Step floor relative to ``max(|t|, horizon)`` (default 1e-5).
    max_small_steps : int
        Steps below the floor in a row that end the run (default 500; ``math.inf``: off).
    wall_time : float
        Wall-clock budget in seconds (default ``math.inf``: none).
    backend : {"python", "compiled", "auto"}
        scipy on the Python blocks (default), CVODE on the blocks' compiled kernels (an
        error if the diagram has a block without one), or compiled where possible.

    Returns
    -------
    HybridResponse
        A ``control.TimeResponseData`` with ``.events``, ``.stats`` and ``.status``
        ("complete", or "terminated" by a terminal event).

    Raises
    ------
    InvalidArgumentError
        A bad argument, or an unknown key in ``case.solver``.
    DivergenceError, EventRateError, StiffnessError, BudgetExceededError
        A run guard stopped the run; ``exc.partial`` holds what was computed.
    ZenoError
        Too many events at one instant, events that accumulate, or a timed event that
        cannot advance (``exc.partial`` as above).
    CallbackError
        A block's or an event's function raised, or a guard returned NaN.
    SimulationError
        The solver failed (``exc.partial`` as above).

    Examples
    --------
    A ball dropped from 1 m bounces with restitution 0.5:

    >>> import control as ct
    >>> from balsi.core import StateEvent
    >>> ball = ct.nlsys(lambda t, x, u, p: [x[1], -9.81], None, states=["h", "v"],
    ...                 outputs=["h", "v"], inputs=0, name="ball")
    >>> bounce = StateEvent("impact", lambda t, x, u, p: -x[0],
    ...                     lambda t, x, u, p: [x[0], -0.5 * x[1]], direction=1)
    >>> res = simulate(ball, [1.0, 0.0], 1.0, events=[bounce])
    >>> round(res.events[0].t, 9) == round((2 / 9.81) ** 0.5, 9), res.status
    (True, 'complete')

    A guard stops a run that would not end; the error carries what was computed:

    >>> from balsi.core import DivergenceError
    >>> grow = ct.nlsys(lambda t, x, u, p: [x[0] ** 2], None, states=["x"], outputs=["x"],
    ...                 inputs=0, name="blowup")
    >>> try:
    ...     simulate(grow, [1.0], 2.0, max_state=1e6)
    ... except DivergenceError as exc:
    ...     print(exc.partial.status, exc.partial.t[-1] < 1.0)
    stopped True
    """
    reject_unknown(kwargs, "simulate")
    given = {
        "method": method, "rtol": rtol, "atol": atol, "max_step": max_step, "first_step": first_step,
        "max_state": max_state, "max_events_per_instant": max_events_per_instant,
        "max_window_events": max_window_events, "event_window": event_window,
        "min_step_ratio": min_step_ratio, "max_small_steps": max_small_steps,
        "wall_time": wall_time, "backend": backend,
    }
    cfg = _resolve(system, x0, horizon, t0, t_eval, events, inputs, params, options, given, progress)
    _tell_tolerances(cfg.diagram, cfg.options)
    integrator, backend_used, reason = choose_integrator(
        cfg.options, cfg.diagram, cfg.params or {}, cfg.events, cfg.inputs,
    )
    loop = EventLoop(
        cfg.diagram, _input_function(cfg.inputs, cfg.diagram.nu), cfg.events, dict(cfg.params or {}), cfg.t_eval,
        integrator, max_events_per_instant=cfg.options.max_events_per_instant, guards=cfg.guards,
    )
    loop.stats.update(backend=backend_used, backend_reason=reason)
    return loop.run(cfg.t0, cfg.X, cfg.t_end, cfg.params)


def readiness_of(case: Any) -> Readiness:
    """Whether a case can run on the compiled backend, and whether its diagram shape is compiled
    on this machine already (nothing is compiled here).

    Parameters
    ----------
    case : SimulationCase
        The case (its system, initial state, horizon, events, parameters and solver).

    Returns
    -------
    Readiness
    """
    cfg = _resolve(case, None, None, 0.0, None, (), None, None, None, {}, None)
    return readiness(cfg.options, cfg.diagram, cfg.params or {}, cfg.events, cfg.inputs)


def _resolve(
    system: Any, x0: Any, horizon: Any, t0: Any, t_eval: Any, events: Sequence[Any], inputs: Any,
    params: Mapping[str, Any] | None, options: Any, given: Mapping[str, Any],
    progress: Callable[[float, float], Any] | None,
) -> _Config:
    """The run's configuration: a case's values as defaults, the options merged, everything checked."""
    base: Any = options
    case_progress = None
    if not isinstance(system, ct.InputOutputSystem) and isinstance(system, SimulationCase):
        case = system
        system = case.system
        x0 = case.x0 if x0 is None else x0
        horizon = case.horizon if horizon is None else horizon
        t_eval = case.t_eval if t_eval is None else t_eval
        events = tuple(case.events) + tuple(events)
        params = getattr(case, "params", None) if params is None else params
        if base is None:
            base, case_progress = _case_options(case.solver)
    opts = _as_options(base, "options").replace(**given)
    progress = progress if progress is not None else case_progress
    if progress is not None and not callable(progress):
        raise InvalidArgumentError(f"progress must be a callable progress(t, t_end), got {progress!r}")
    if not isinstance(system, ct.InputOutputSystem):
        raise InvalidArgumentError(f"system must be a python-control I/O system or a case, got {type(system).__name__}")
    if horizon is None:
        raise InvalidArgumentError("horizon is required (the length of the simulation)")
    for name, value in (("horizon", horizon), ("t0", t0)):
        if isinstance(value, bool) or not isinstance(value, (int, float, np.integer, np.floating)):
            raise InvalidArgumentError(f"{name}: expected a number of seconds, got {value!r}")
    horizon, t0 = float(horizon), float(t0)
    if not (horizon > 0.0 and math.isfinite(horizon)) or not math.isfinite(t0):
        raise InvalidArgumentError(f"horizon must be positive and finite and t0 finite, got {horizon!r}, {t0!r}")
    t_end = t0 + horizon
    guards = RunGuards.from_options(opts, horizon=horizon, t_end=t_end, progress=progress)
    diagram = FlatDiagram(system, params, t0)
    if x0 is None or isinstance(x0, Mapping):
        X = initial_state(system, x0)
    else:
        X = as_vector(x0, "x0", diagram.nx).copy()
    if t_eval is not None:
        t_eval = as_vector(t_eval, "t_eval")
        if np.any(np.diff(t_eval) < 0) or t_eval[0] < t0 or t_eval[-1] > t_end:
            raise InvalidArgumentError(f"t_eval must be increasing and within [{t0}, {t_end}]")
    for ev in events:
        if not isinstance(ev, (StateEvent, TimedEvent)):
            raise InvalidArgumentError(f"events must be StateEvent or TimedEvent, got {type(ev).__name__}")
    return _Config(diagram, X, t0, t_end, t_eval, tuple(events), inputs, params, opts, guards)


def _tell_tolerances(diagram: FlatDiagram, options: SimulationOptions) -> None:
    """Give every hybrid block this run's tolerances (:meth:`HybridIOSystem.set_run_tolerances`)."""
    for leaf in diagram.leaves:
        if isinstance(leaf.sys, HybridIOSystem):
            leaf.sys.set_run_tolerances(options.rtol, options.atol)


def _as_options(value: Any, where: str) -> SimulationOptions:
    if value is None:
        return SimulationOptions()
    if isinstance(value, SimulationOptions):
        return value
    if isinstance(value, Mapping):
        return SimulationOptions.from_dict(value, where=where)
    raise InvalidArgumentError(f"{where} must be a SimulationOptions or a mapping, got {type(value).__name__}")


def _case_options(solver: Any) -> tuple[SimulationOptions, Any]:
    """A case's ``solver`` as options (and a progress callback it may carry); unknown keys
    are refused by name."""
    if isinstance(solver, SimulationOptions):
        return solver, None
    if dataclasses.is_dataclass(solver) and not isinstance(solver, type):
        solver = dataclasses.asdict(solver)
    if not isinstance(solver, Mapping):
        raise InvalidArgumentError(
            f"case.solver must be a mapping or a dataclass instance, got {type(solver).__name__}"
        )
    values = {k: v for k, v in solver.items() if k != "progress" and v is not None}
    return SimulationOptions.from_dict(values, where="case.solver"), solver.get("progress")


def _input_function(inputs: Any, nu: int) -> Callable[[float], np.ndarray]:
    if inputs is None:
        zero = np.zeros(nu)
        return lambda t: zero
    if callable(inputs):
        probe = np.asarray(inputs(0.0), dtype=float).reshape(-1)
        if probe.size != nu:
            raise InvalidArgumentError(f"inputs(t) must return {nu} values, got {probe.size}")
        return lambda t: np.asarray(inputs(t), dtype=float).reshape(-1)
    const = as_vector(inputs, "inputs", nu)
    return lambda t: const
