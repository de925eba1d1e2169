"""The hybrid simulator: integrate a diagram between events, apply resets at events."""

from __future__ import annotations

import collections
import dataclasses
import math
import time
from collections.abc import Callable, Mapping, Sequence
from typing import Any, Protocol, runtime_checkable

import control as ct
import numpy as np
from scipy.integrate import BDF, DOP853, LSODA, RK23, RK45, OdeSolver, Radau

from ..core.blocks import HybridIOSystem
from ..core.checks import as_vector, reject_unknown
from ..core.errors import (
    BudgetExceededError,
    DivergenceError,
    EventRateError,
    InvalidArgumentError,
    SimulationError,
    StiffnessError,
    ZenoError,
)
from ..core.events import StateEvent, TimedEvent
from .results import EventLog, EventRecord, HybridResponse, Recorder
from .routing import CompiledDiagram, Leaf, initial_state

__all__ = ["simulate", "SimulationCase", "DEFAULT_SOLVER", "DEFAULT_GUARDS", "OPTION_NAMES"]

_METHODS: dict[str, type[OdeSolver]] = {
    "RK23": RK23, "RK45": RK45, "DOP853": DOP853, "Radau": Radau, "BDF": BDF, "LSODA": LSODA,
}
#: Solver settings used when none are given (``first_step`` None: the solver's own choice).
DEFAULT_SOLVER: dict[str, Any] = {
    "method": "DOP853", "rtol": 1e-9, "atol": 1e-11, "max_step": math.inf, "first_step": None,
    "backend": "python",
}
#: The values of the ``backend`` option (see :func:`simulate`).
BACKENDS = ("python", "compiled", "auto")
#: Run guards used when none are given; see :func:`simulate`. ``math.inf`` switches a bound off.
DEFAULT_GUARDS: dict[str, Any] = {
    "max_state": 1e10,              # |x_i| above this (or non-finite): DivergenceError
    "max_events_per_instant": 100,  # events at one instant: ZenoError
    "max_window_events": 1000,      # more events than this within event_window: EventRateError
    "event_window": None,           # seconds of simulated time; None: horizon / 1000
    "min_step_ratio": 1e-5,         # step floor relative to max(|t|, horizon) ...
    "max_small_steps": 500,         # ... for this many accepted steps in a row: StiffnessError
    "wall_time": math.inf,          # seconds of wall-clock time: BudgetExceededError
    "progress": None,               # progress(t, t_end), called at most every PROGRESS_INTERVAL s
}
#: Every option a case's ``solver`` may set; each is also a keyword of :func:`simulate`.
OPTION_NAMES: tuple[str, ...] = tuple(DEFAULT_SOLVER) + tuple(DEFAULT_GUARDS)
#: Shortest wall-clock interval between two progress calls (s).
PROGRESS_INTERVAL = 0.1
_EXPLICIT = (RK23, RK45, DOP853)
# A collapsed step while a state is this many times its initial size (at least 1), and
# still grew by _STREAK_GROWTH over the small steps, is read as divergence, not stiffness.
_GROWTH = 10.0
_STREAK_GROWTH = 1.5
_EPS = np.finfo(float).eps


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


class _Event:
    """A declared event bound to its place in the diagram."""

    __slots__ = ("decl", "leaf", "order", "params", "name", "block", "sign")

    def __init__(self, decl: StateEvent | TimedEvent, leaf: Leaf | None, order: int, params: Mapping[str, Any]) -> None:
        self.decl: Any = decl  # a StateEvent or a TimedEvent; the callers know which
        self.leaf, self.order = leaf, order
        self.params = leaf.params if leaf is not None else params
        self.name = decl.name
        self.block = leaf.path if leaf is not None else None
        self.sign = 1.0  # orientation: h = sign * guard crosses from < 0 to >= 0

    def _args(self, X: np.ndarray, U: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        lf = self.leaf
        if lf is None:
            return X, U
        return X[lf.x0 : lf.x1], lf.u

    def guard(self, t: float, X: np.ndarray, U: np.ndarray) -> float:
        x, u = self._args(X, U)
        return float(self.decl.guard(t, x, u, self.params))

    def next_time(self, t: float, X: np.ndarray, U: np.ndarray) -> float:
        x, u = self._args(X, U)
        return float(self.decl.time(t, x, u, self.params))

    def reset(self, t: float, X: np.ndarray, U: np.ndarray) -> tuple[np.ndarray, dict]:
        if self.decl.reset is None:
            return X.copy(), {}
        x, u = self._args(X, U)
        out = self.decl.reset(t, x.copy(), u, self.params)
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


def _orientation(direction: int, g: float) -> float:
    """Sign s such that the event is armed when s*g < 0 (0.0: not armed)."""
    if direction == 1:
        return 1.0 if g < 0.0 else 0.0
    if direction == -1:
        return -1.0 if g > 0.0 else 0.0
    return -math.copysign(1.0, g) if g != 0.0 else 0.0


def _locate(h: Callable[[float], float], lo: float, hi: float, flo: float, fhi: float, xtol: float) -> float:
    """Smallest-bracket root of h with h(lo) < 0 <= h(hi); returns the right end (h >= 0).

    Illinois regula falsi, clamped away from the bracket ends so the bracket shrinks.
    """
    side = 0
    for _ in range(200):
        if hi - lo <= xtol:
            return hi
        m = hi - fhi * (hi - lo) / (fhi - flo) if fhi != flo else 0.5 * (lo + hi)
        m = min(max(m, lo + 0.25 * xtol), hi - 0.25 * xtol)
        fm = h(m)
        if fm >= 0.0:
            hi, fhi = m, fm
            if side == 1:
                flo *= 0.5
            side = 1
        else:
            lo, flo = m, fm
            if side == -1:
                fhi *= 0.5
            side = -1
    return hi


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
    progress: Callable[[float, float], Any] | None = None,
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

        x = x0;  apply every block initializer at t0 (diagram order)
        record (t0, x)
        while t < t_end:
            for each state event k:  s_k = orientation at (t, x)   # armed iff s_k*g_k(t, x) < 0
            t_next = min over timed events of time_k(t, x)  (only times > t count)
            integrate from t towards min(t_end, t_next), step by step:
                after each accepted step (ta, tb]:
                    guards(tb, x(tb), tb - ta)              # see "Run guards" below
                    armed k with s_k*g_k(tb) >= 0  ->  crossing in (ta, tb]
                    unarmed k with g_k(tb) on its arming side -> armed from now on
                crossings: locate each on the dense output (bracket shrunk to ~4 eps |t|,
                    right end taken, so s_k*g_k >= 0 there); t_e = earliest;
                    events within 1e-12 |t_e| of t_e are simultaneous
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
        A solver failure and a reset returning non-finite states raise the same way.

    Consequences: a guard that is zero at a segment's start (t0, or just after a reset)
    does not fire; a timed event at t0 does not fire; the guard must leave its arming
    side within a step to be seen (a double crossing inside one step is missed; lower
    ``max_step`` if that matters).

    Every option from ``method`` on may also come from a case's ``solver`` (a mapping or
    a dataclass instance); a keyword given here wins, then the case's value, then
    :data:`DEFAULT_SOLVER` / :data:`DEFAULT_GUARDS`. A key of ``case.solver`` that is not
    one of these options is an :class:`~balsi.core.InvalidArgumentError`.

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
    method : str or OdeSolver subclass
        "DOP853" (default), "RK45", "RK23", "Radau", "BDF" or "LSODA".
    rtol, atol : float
        Solver tolerances (default 1e-9, 1e-11).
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
        Step floor relative to ``max(|t|, horizon)`` (default 1e-9).
    max_small_steps : int
        Steps below the floor in a row that end the run (default 500; ``math.inf``: off).
    wall_time : float
        Wall-clock budget in seconds (default ``math.inf``: none).
    progress : callable, optional
        ``progress(t, t_end)``, called at the start, at most every 0.1 s of wall-clock
        time while running, and at the end; it must be cheap.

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
        Too many events at one instant (``exc.partial`` as above).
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
        "wall_time": wall_time, "progress": progress, "backend": backend,
    }
    case_opts: dict[str, Any] = {}
    if not isinstance(system, ct.InputOutputSystem) and isinstance(system, SimulationCase):
        case = system
        system = case.system
        x0 = case.x0 if x0 is None else x0
        horizon = case.horizon if horizon is None else horizon
        t_eval = case.t_eval if t_eval is None else t_eval
        events = tuple(case.events) + tuple(events)
        case_opts = _case_options(case.solver)
        params = getattr(case, "params", None) if params is None else params
    defaults = {**DEFAULT_SOLVER, **DEFAULT_GUARDS}
    opts = {k: (v if v is not None else case_opts.get(k, defaults[k])) for k, v in given.items()}

    if not isinstance(system, ct.InputOutputSystem):
        raise InvalidArgumentError(f"system must be a python-control I/O system or a case, got {type(system).__name__}")
    if horizon is None:
        raise InvalidArgumentError("horizon is required (the length of the simulation)")
    horizon = float(horizon)
    t0 = float(t0)
    if not (horizon > 0.0 and math.isfinite(horizon)) or not math.isfinite(t0):
        raise InvalidArgumentError(f"horizon must be positive and finite and t0 finite, got {horizon!r}, {t0!r}")
    t_end = t0 + horizon
    method = opts["method"]
    if isinstance(method, str):
        if method not in _METHODS:
            raise InvalidArgumentError(f"method must be one of {sorted(_METHODS)}, got {method!r}")
        solver_cls: Any = _METHODS[method]  # scipy-stubs type OdeSolver's base signature only
    elif isinstance(method, type) and issubclass(method, OdeSolver):
        solver_cls = method
    else:
        raise InvalidArgumentError(f"method must be a name or an OdeSolver subclass, got {method!r}")
    for nm in ("rtol", "atol"):
        try:
            arr = np.asarray(opts[nm], dtype=float)
        except (TypeError, ValueError):
            arr = np.array(np.nan)
        if not (np.all(arr > 0) and np.all(np.isfinite(arr))):
            raise InvalidArgumentError(f"{nm} must be positive and finite, got {opts[nm]!r}")
    rtol_v, atol_v = opts["rtol"], opts["atol"]
    max_step_v = _positive(opts["max_step"], "max_step", allow_inf=True)
    first = None if opts["first_step"] is None else _positive(opts["first_step"], "first_step")
    n_inst = opts["max_events_per_instant"]
    if isinstance(n_inst, bool) or not isinstance(n_inst, (int, np.integer)) or n_inst < 1:
        raise InvalidArgumentError(f"max_events_per_instant must be a positive int, got {n_inst!r}")
    guards = _Guards(
        max_state=_positive(opts["max_state"], "max_state", allow_inf=True),
        max_window_events=_count(opts["max_window_events"], "max_window_events"),
        event_window=horizon / 1000.0 if opts["event_window"] is None
        else _positive(opts["event_window"], "event_window"),
        min_step_ratio=_non_negative(opts["min_step_ratio"], "min_step_ratio"),
        max_small_steps=_count(opts["max_small_steps"], "max_small_steps"),
        wall_time=_positive(opts["wall_time"], "wall_time", allow_inf=True),
        progress=opts["progress"],
        horizon=horizon,
        t_end=t_end,
        explicit=issubclass(solver_cls, _EXPLICIT),
        method=solver_cls.__name__,
    )

    diagram = CompiledDiagram(system, params, t0)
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

    def make_solver(f: Callable, t: float, x: np.ndarray, tb: float) -> OdeSolver:
        h0 = None if first is None else min(first, tb - t)
        return solver_cls(f, t, x, tb, rtol=rtol_v, atol=atol_v, max_step=max_step_v, first_step=h0)

    run = _Run(
        diagram, _input_function(inputs, diagram.nu), events, dict(params or {}), t_eval,
        make_solver, int(n_inst), guards,
    )
    backend = opts["backend"]
    if backend not in BACKENDS:
        raise InvalidArgumentError(f"backend must be one of {list(BACKENDS)}, got {backend!r}")
    compiled, reason = None, "backend='python' asked for"
    if backend != "python":
        compiled, reason = _compiled_segments(
            run, params or {}, events, inputs, solver_cls, rtol_v, atol_v, max_step_v, first,
        )
        if compiled is None and backend == "compiled":
            raise InvalidArgumentError(f"backend='compiled' cannot run this diagram: {reason}")
    if compiled is not None:
        run.segment = compiled.segment  # type: ignore[method-assign]
    run.stats.update(backend="compiled" if compiled is not None else "python", backend_reason=reason)
    try:
        run.execute(t0, X, t_end)
    except SimulationError as exc:
        if exc.partial is None and run.rec.n:
            exc.partial = run.response(params, status="stopped", stop_reason=str(exc))
        raise
    finally:
        if compiled is not None:
            run.stats.update(compiled.finish())
    return run.response(params, status=run.status, stop_reason=run.stop_reason)


def _compiled_segments(
    run: _Run, params: Mapping[str, Any], events: Sequence[Any], inputs: Any, solver_cls: type,
    rtol: Any, atol: Any, max_step: float, first_step: float | None,
) -> tuple[Any, str]:
    """The compiled integrator of a run, or (None, why not)."""
    from ..core.kernels import numba_available

    if not numba_available():
        return None, "numba is not installed"
    if callable(inputs):
        return None, "the external inputs are a function of time (only constant inputs are compiled)"
    if np.ndim(rtol) != 0:
        return None, "rtol is a vector"
    from .compiled.fuse import NotCompilable, fuse
    from .compiled.run import CompiledSegments

    try:
        fused = fuse(run.diagram, params, events)
    except NotCompilable as exc:
        return None, str(exc)
    stiff = not issubclass(solver_cls, _EXPLICIT)
    segments = CompiledSegments(
        run, fused, stiff=stiff, rtol=float(rtol), atol=atol, max_step=max_step, first_step=first_step,
    )
    method = "CVODE BDF" if stiff else "CVODE Adams"
    reason = f"every block has a compiled kernel ({method})"
    if fused.sampled_leaf is not None:
        reason += f"; the communication points of {fused.sampled_leaf.path!r} run in compiled code"
    return segments, reason


def _case_options(solver: Any) -> dict[str, Any]:
    """A case's ``solver`` as a dict of simulate options; unknown keys are refused by name."""
    if dataclasses.is_dataclass(solver) and not isinstance(solver, type):
        solver = dataclasses.asdict(solver)
    if not isinstance(solver, Mapping):
        raise InvalidArgumentError(
            f"case.solver must be a mapping or a dataclass instance, got {type(solver).__name__}"
        )
    unknown = sorted(str(k) for k in solver if k not in OPTION_NAMES)
    if unknown:
        raise InvalidArgumentError(
            f"case.solver has unknown option(s) {unknown}; simulate accepts {list(OPTION_NAMES)}"
        )
    return dict(solver)


def _positive(value: Any, name: str, *, allow_inf: bool = False) -> float:
    try:
        val = float(value)
    except (TypeError, ValueError):
        val = math.nan
    if not val > 0.0 or (math.isinf(val) and not allow_inf):
        what = "a positive number" + (" (math.inf: no bound)" if allow_inf else ", finite")
        raise InvalidArgumentError(f"{name} must be {what}, got {value!r}")
    return val


def _non_negative(value: Any, name: str) -> float:
    try:
        val = float(value)
    except (TypeError, ValueError):
        val = math.nan
    if not (val >= 0.0 and math.isfinite(val)):
        raise InvalidArgumentError(f"{name} must be a finite number >= 0, got {value!r}")
    return val


def _count(value: Any, name: str) -> float:
    """A positive whole count, or math.inf (the guard switched off)."""
    if isinstance(value, bool):
        raise InvalidArgumentError(f"{name} must be a positive int or math.inf, got {value!r}")
    val = _positive(value, name, allow_inf=True)
    if math.isfinite(val) and val != int(val):
        raise InvalidArgumentError(f"{name} must be a positive int or math.inf, got {value!r}")
    return val


class _Guards:
    """The run guards (divergence, event rate, step collapse, wall clock) and progress calls."""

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
        floor = self.ratio * max(abs(tb), self.horizon)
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


def _time_tol(t: float) -> float:
    """Two events closer than this are simultaneous."""
    return 1e-12 * max(1.0, abs(t))


class _Run:
    """One simulation: the segment loop, event location and the event iteration."""

    def __init__(
        self,
        diagram: CompiledDiagram,
        ufun: Callable[[float], np.ndarray],
        events: Sequence[StateEvent | TimedEvent],
        params: dict[str, Any],
        t_eval: np.ndarray | None,
        make_solver: Callable[..., OdeSolver],
        max_events_per_instant: int,
        guards: _Guards,
    ) -> None:
        self.diagram, self.ufun, self.t_eval = diagram, ufun, t_eval
        self.make_solver, self.max_per_instant = make_solver, max_events_per_instant
        self.guards = guards
        self.status: str = "complete"
        self.stop_reason: str | None = None
        bound: list[_Event] = []
        for lf in diagram.leaves:  # blocks first, in diagram order, then diagram-level events
            for ev in getattr(lf.sys, "events", ()):
                bound.append(_Event(ev, lf, len(bound), params))
        for ev in events:
            bound.append(_Event(ev, None, len(bound), params))
        self.state_events = [e for e in bound if isinstance(e.decl, StateEvent)]
        self.timed_events = [e for e in bound if isinstance(e.decl, TimedEvent)]
        self.log = EventLog()
        self.stats: dict[str, Any] = {"n_steps": 0, "n_rhs": 0, "n_segments": 0}
        capacity = 256 if t_eval is None else t_eval.size + 256  # slack for event samples
        self.rec = Recorder(diagram.nx, len(diagram.output_labels), diagram.nu, capacity)
        self.k_eval = 0
        self.instant_t, self.instant_count = -math.inf, 0
        self.touched: set[int] = set()  # guards the last instant's resets moved

    # -- recording --------------------------------------------------------------------

    def record(self, t: float, x: np.ndarray) -> None:
        self.record_many(np.array([t]), np.reshape(x, (-1, 1)))

    def record_many(self, times: np.ndarray, xs: np.ndarray) -> None:
        """Record samples at ``times`` with states ``xs`` (one column each)."""
        rec, ufun, outputs = self.rec, self.ufun, self.diagram.outputs
        sl = rec.rows(times)
        rec.x[sl] = xs.T
        y, u = rec.y, rec.u
        k = sl.start
        for i, t in enumerate(times.tolist()):
            uk = ufun(t)
            if self.diagram.nu:
                u[k + i] = uk
            outputs(t, xs[:, i], uk, out=y[k + i])

    def record_grid(self, sol: Callable[[np.ndarray], np.ndarray], t_hi: float, inclusive: bool) -> None:
        """Record the t_eval points up to t_hi (the solver's dense output gives the states)."""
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

    def execute(self, t0: float, X: np.ndarray, t_end: float) -> None:
        diagram, ufun = self.diagram, self.ufun
        for lf in diagram.leaves:  # initialisation, as in an FMU's initialisation mode
            init = getattr(lf.sys, "initializer", None)
            if isinstance(lf.sys, HybridIOSystem) and init is not None:
                diagram.evaluate(t0, X, ufun(t0))
                X[lf.x0 : lf.x1] = np.asarray(init(t0, X[lf.x0 : lf.x1].copy(), lf.u, lf.params), dtype=np.float64)
        if self.t_eval is None or (self.t_eval.size and self.t_eval[0] == t0):
            self.record(t0, X)
            self.k_eval = 0 if self.t_eval is None else 1
        guards = self.guards
        guards.begin(t0, X, diagram.state_labels)
        guards.state(t0, X)
        t = t0
        while t < t_end:
            hit = self.segment(t, X, t_end)
            if hit is None:
                t = t_end
                break
            t, X, pending = hit
            X, stop = self.instant(t, X, pending)
            if stop:
                self.status = "terminated"
                self.stop_reason = f"terminal event at t={t:.12g}"
                break
        guards.finish(t)

    def segment(self, t: float, X: np.ndarray, t_end: float) -> tuple[float, np.ndarray, list[_Event]] | None:
        """Integrate from (t, X) to the first event or t_end; return (t_e, x-, events) or None."""
        diagram, ufun = self.diagram, self.ufun
        U = ufun(t)
        diagram.evaluate(t, X, U)
        self.t_seg = t
        self.signs = {id(e): _orientation(e.decl.direction, e.guard(t, X, U)) for e in self.state_events}
        timed = [(e.next_time(t, X, U), e) for e in self.timed_events]
        timed = [(tn, e) for tn, e in timed if tn > t + _time_tol(t)]
        t_timed = min((tn for tn, _ in timed), default=math.inf)
        due = [e for tn, e in timed if abs(tn - t_timed) <= _time_tol(t_timed)]
        t_bound = min(t_end, t_timed)

        guards = self.guards

        def fun(tt: float, xx: np.ndarray) -> np.ndarray:
            return diagram.derivative(tt, xx, ufun(tt))

        try:
            solver = self.make_solver(fun, t, X, t_bound)
        except ValueError as exc:
            raise InvalidArgumentError(f"solver settings rejected: {exc}") from exc
        self.stats["n_segments"] += 1
        try:
            while solver.status == "running":
                message = solver.step()
                if solver.status == "failed":
                    hint = self.diagnose(solver)
                    if not hint and guards.explicit:
                        hint = f"; stiff? try method='Radau' or method='BDF' (the {guards.method} method is explicit)"
                    raise SimulationError(f"the ODE solver failed at t={solver.t:.12g}: {message}{hint}")
                self.stats["n_steps"] += 1
                ta, tb, Xb = solver.t_old, solver.t, solver.y
                if Xb.size and not np.max(np.abs(Xb)) <= guards.max_state and np.all(np.isfinite(Xb)):
                    # Diverged within this step: record up to the first exceedance, then stop.
                    sol = solver.dense_output()
                    t_d, X_d = guards.first_exceedance(ta, tb, sol)
                    self.record_grid(sol, t_d, inclusive=False)
                    self.record(t_d, X_d)
                    guards.state(t_d, X_d)
                guards.state(tb, Xb)
                guards.step(ta, tb, Xb, tb >= t_bound)
                guards.clock(tb)
                hits = self.crossings(tb, Xb)
                if hits:
                    sol = solver.dense_output()
                    found = self.locate(hits, ta, tb, sol)
                    if found:
                        t_first = min(tc for tc, _ in found)
                        batch = [(tc, e) for tc, e in found if tc <= t_first + _time_tol(t_first)]
                        # The instant is the latest crossing of the batch, so every guard in
                        # it is on its crossing side in x-.
                        t_e = max(tc for tc, _ in batch)
                        events = [e for _, e in batch]
                        self.record_grid(sol, t_e, inclusive=False)
                        if abs(t_e - t_timed) <= _time_tol(t_e):
                            events += due
                        return t_e, sol(t_e), events
                if self.t_eval is None:
                    self.record(tb, Xb)
                elif self.k_eval < self.t_eval.size and self.t_eval[self.k_eval] <= tb:
                    self.record_grid(solver.dense_output(), tb, inclusive=True)
        finally:
            self.stats["n_rhs"] += solver.nfev
        if t_bound == t_timed:
            return t_bound, solver.y.copy(), due
        return None

    def diagnose(self, solver: OdeSolver) -> str:
        """Name the non-finite signals or derivatives near a solver failure (for its message).

        The failed trial point is not exposed by scipy, so probe the last state at the last
        time and just after it (within the last attempted step).
        """
        t, X = solver.t, solver.y
        h = float(getattr(solver, "h_abs", 0.0) or 0.0)
        for tt in (t, t + h, t + 1e-9 * max(1.0, abs(t)), t + 1e-6 * max(1.0, abs(t))):
            text = self._non_finite_report(tt, X)
            if text:
                return text
        return ""

    def _non_finite_report(self, t: float, X: np.ndarray) -> str:
        diagram = self.diagram
        try:
            dX = diagram.derivative(t, X, self.ufun(t))
        except Exception as exc:  # noqa: BLE001 - reported, not hidden
            return f"; evaluating the diagram at t={t:.12g} raised {type(exc).__name__}: {exc}"
        parts = []
        for lf in diagram.leaves:
            y = diagram.V[lf.y0 : lf.y1]
            bad = [lf.sys.output_labels[i] for i in np.flatnonzero(~np.isfinite(y))]
            if bad:
                parts.append(f"block {lf.path!r} outputs non-finite {bad[:5]}")
        bad_x = [diagram.state_labels[i] for i in np.flatnonzero(~np.isfinite(dX))]
        if bad_x:
            parts.append(f"non-finite derivatives of {bad_x[:5]}")
        return f"; at t={t:.12g}: " + "; ".join(parts) if parts else ""

    def crossings(self, t: float, X: np.ndarray) -> list[_Event]:
        """Armed state events whose guard reached its crossing side at (t, X); arm the others."""
        if not self.state_events:
            return []
        U = self.ufun(t)
        self.diagram.evaluate(t, X, U)
        hits = []
        signs = self.signs
        for e in self.state_events:
            g = e.guard(t, X, U)
            s = signs[id(e)]
            if s != 0.0:
                if s * g >= 0.0:
                    hits.append(e)
            else:
                signs[id(e)] = _orientation(e.decl.direction, g)
        return hits

    def locate(self, hits: list[_Event], ta: float, tb: float, sol: Any) -> list[tuple[float, _Event]]:
        """Locate each crossing in (ta, tb]; return [(time, event)].

        A guard that the previous instant's resets moved, and that crosses within the
        simultaneity tolerance of the segment's start, sat at zero up to rounding there (a
        reset left it at −2e-16, say): it does not fire, and is re-armed only when it leaves
        its crossing side. A guard no reset touched fires as usual.
        """
        diagram, ufun = self.diagram, self.ufun
        xtol = 4.0 * _EPS * max(1.0, abs(tb))
        found = []
        for e in hits:
            s = self.signs[id(e)]

            def h(tt: float, e: _Event = e, s: float = s) -> float:
                xx, uu = sol(tt), ufun(tt)
                diagram.evaluate(tt, xx, uu)
                return s * e.guard(tt, xx, uu)

            found.append((_locate(h, ta, tb, h(ta), h(tb), xtol), e))
        at_start = self.t_seg + _time_tol(self.t_seg)
        masked = [(tc, e) for tc, e in found if tc <= at_start and id(e) in self.touched]
        for _, e in masked:
            self.signs[id(e)] = 0.0
        return [item for item in found if item not in masked]

    def instant(self, t_e: float, X: np.ndarray, pending: list[_Event]) -> tuple[np.ndarray, bool]:
        """Apply the resets of one instant in order (the event iteration); return (x+, stop)."""
        diagram, ufun = self.diagram, self.ufun
        if self.rec.last_time == t_e:  # a step ended exactly here: keep one x- sample
            self.rec.drop_last()
        if self.t_eval is not None:
            while self.k_eval < self.t_eval.size and self.t_eval[self.k_eval] <= t_e:
                self.k_eval += 1
        self.record(t_e, X)
        if t_e > self.instant_t + _time_tol(t_e):
            self.instant_t, self.instant_count = t_e, 0
        order = lambda e: (e.decl.priority, e.order)  # noqa: E731
        pending = sorted(pending, key=order)
        U = ufun(t_e)
        diagram.evaluate(t_e, X, U)
        guards_before = [e.guard(t_e, X, U) for e in self.state_events]
        stop = False
        fired: list[str] = []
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
            armed = [(o, _orientation(o.decl.direction, o.guard(t_e, X, U)))
                     for o in self.state_events if o is not e and o not in pending]
            X_new, info = e.reset(t_e, X, U)
            self.log.append(EventRecord(float(t_e), e.name, e.block, e.decl.kind, X.copy(), X_new.copy(), info))
            fired.append(e.name)
            X = X_new
            self.guards.event(t_e)
            diagram.evaluate(t_e, X, U)
            fresh = True
            for o, s in armed:  # crossings caused by this reset fire at the same instant
                if s != 0.0 and s * o.guard(t_e, X, U) >= 0.0:
                    self.signs[id(o)] = s
                    pending.append(o)
            pending.sort(key=order)
            stop = stop or e.decl.terminal
        if not fresh:
            diagram.evaluate(t_e, X, U)
        self.touched = {
            id(e) for e, g in zip(self.state_events, guards_before) if e.guard(t_e, X, U) != g
        }
        self.record(t_e, X)
        self.guards.state(t_e, X)
        self.guards.clock(t_e)
        return X, stop

    def still_due(self, e: _Event, t_e: float, X: np.ndarray, U: np.ndarray, *, fresh: bool = False) -> bool:
        """Whether a pending event still holds after the resets before it (``fresh``: the
        diagram already holds (t_e, X, U)); a timed event leaves it at the segment start."""
        if isinstance(e.decl, StateEvent):
            s = self.signs.get(id(e), 0.0)
            if not fresh:
                self.diagram.evaluate(t_e, X, U)
            return s != 0.0 and s * e.guard(t_e, X, U) >= 0.0
        u_seg = self.ufun(self.t_seg)
        self.diagram.evaluate(self.t_seg, X, u_seg)
        return abs(e.next_time(self.t_seg, X, u_seg) - t_e) <= _time_tol(t_e)

    def response(
        self, params: Mapping[str, Any] | None, status: str = "complete", stop_reason: str | None = None
    ) -> HybridResponse:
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
