"""The settings of a simulation: one typed, validated, serialisable object.

:class:`SimulationOptions` is the one home of the solver, run-guard and backend
settings of :func:`balsi.simulate`, of their defaults and of their validation. A
scenario's ``[simulation]`` section and a case's ``solver`` are such an object.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Iterator, Mapping
from typing import Any

import numpy as np
from scipy.integrate import BDF, DOP853, LSODA, RK23, RK45, OdeSolver, Radau

from ..core.errors import InvalidArgumentError

__all__ = ["SimulationOptions", "METHODS", "BACKENDS", "EXPLICIT_METHODS", "solver_class", "is_explicit"]

#: The ODE methods by name (scipy's solvers; the compiled backend maps them onto CVODE).
METHODS: dict[str, type[OdeSolver]] = {
    "RK23": RK23, "RK45": RK45, "DOP853": DOP853, "Radau": Radau, "BDF": BDF, "LSODA": LSODA,
}
#: The explicit methods (the compiled backend runs CVODE's Adams method for them, else BDF).
EXPLICIT_METHODS: tuple[type[OdeSolver], ...] = (RK23, RK45, DOP853)
#: The values of the ``backend`` option.
BACKENDS = ("python", "compiled", "auto")


def solver_class(method: Any) -> type[OdeSolver]:
    """The scipy solver class of a method name or class (raises InvalidArgumentError).

    Examples
    --------
    >>> solver_class("RK45").__name__
    'RK45'
    """
    if isinstance(method, str):
        if method not in METHODS:
            raise InvalidArgumentError(f"method must be one of {sorted(METHODS)}, got {method!r}")
        return METHODS[method]
    if isinstance(method, type) and issubclass(method, OdeSolver):
        return method
    raise InvalidArgumentError(f"method must be a name or an OdeSolver subclass, got {method!r}")


def is_explicit(method: Any) -> bool:
    """Whether a method (name or class) is an explicit Runge–Kutta method.

    Examples
    --------
    >>> is_explicit("DOP853"), is_explicit("Radau")
    (True, False)
    """
    return issubclass(solver_class(method), EXPLICIT_METHODS)


def _positive(value: Any, name: str, *, allow_inf: bool = False) -> float:
    try:
        val = float(value)
    except (TypeError, ValueError):
        val = math.nan
    if isinstance(value, bool) or not val > 0.0 or (math.isinf(val) and not allow_inf):
        what = "a positive number" + (" (math.inf: no bound)" if allow_inf else ", finite")
        raise InvalidArgumentError(f"{name} must be {what}, got {value!r}")
    return val


def _non_negative(value: Any, name: str) -> float:
    try:
        val = float(value)
    except (TypeError, ValueError):
        val = math.nan
    if isinstance(value, bool) or not (val >= 0.0 and math.isfinite(val)):
        raise InvalidArgumentError(f"{name} must be a finite number >= 0, got {value!r}")
    return val


def _count(value: Any, name: str) -> float:
    """A positive whole count, or math.inf (the guard switched off)."""
    if isinstance(value, bool):
        raise InvalidArgumentError(f"{name} must be a positive int or math.inf, got {value!r}")
    val = _positive(value, name, allow_inf=True)
    if math.isfinite(val) and val != int(val):
        raise InvalidArgumentError(f"{name} must be a positive int or math.inf, got {value!r}")
    return float(int(val)) if math.isfinite(val) else val


def _tolerance(value: Any, name: str) -> float | tuple[float, ...]:
    try:
        arr = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        arr = np.array(np.nan)
    if isinstance(value, bool) or arr.ndim > 1 or not (np.all(arr > 0) and np.all(np.isfinite(arr))) or not arr.size:
        raise InvalidArgumentError(f"{name} must be positive and finite, got {value!r}")
    return float(arr) if arr.ndim == 0 else tuple(arr.tolist())


def _relative_tolerance(value: Any) -> float | tuple[float, ...]:
    rtol = _tolerance(value, "rtol")
    if np.any(np.asarray(rtol) >= 1.0):  # an error of 100 % or more of the state: no accuracy at all
        raise InvalidArgumentError(f"rtol must be below 1 (a relative tolerance, e.g. 1e-6), got {value!r}")
    return rtol


@dataclasses.dataclass(frozen=True)
class SimulationOptions(Mapping[str, Any]):
    """Solver, run-guard and backend settings of :func:`balsi.simulate`.

    Every value is checked when the object is made; :meth:`replace` makes a changed
    copy, :meth:`to_dict` / :meth:`from_dict` convert to and from plain values (what a
    scenario's ``[simulation]`` section and ``summary.json`` hold). It reads like a
    mapping too (``options["rtol"]``, ``dict(options)``).

    Parameters
    ----------
    method : str or OdeSolver subclass
        "DOP853", "RK45", "RK23", "Radau", "BDF" or "LSODA" (the compiled backend runs
        CVODE: Adams for the explicit methods, BDF for the others).
    rtol, atol : float (atol: or one per state)
        Solver tolerances (the blocks' precise states get a fraction of them,
        :mod:`balsi.hybrid.tolerances`).
    max_step : float
        Largest step (``math.inf``: unbounded).
    first_step : float or None
        First step of every segment (None: the solver's estimate).
    backend : {"python", "compiled", "auto"}
        The Python reference path (scipy), the compiled path (CVODE on the blocks'
        kernels; an error if the diagram cannot run there) or compiled where possible.
    max_state : float
        Divergence bound on every |x_i| (``math.inf``: non-finite only).
    max_events_per_instant : int
        Zeno guard: events at one instant.
    max_window_events : int or math.inf
        Event-rate guard: events within any ``event_window`` of simulated time.
    event_window : float or None
        Its window (s; None: ``horizon / 1000``).
    min_step_ratio : float
        Step floor relative to ``max(|t|, horizon)`` ...
    max_small_steps : int or math.inf
        ... for this many accepted steps in a row: StiffnessError.
    wall_time : float
        Wall-clock budget (s; ``math.inf``: none).

    Examples
    --------
    >>> opts = SimulationOptions(rtol=1e-8)
    >>> opts.replace(max_step=0.1).max_step, opts["method"]
    (0.1, 'DOP853')
    >>> SimulationOptions.from_dict(opts.to_dict()) == opts
    True
    """

    method: str | type[OdeSolver] = "DOP853"
    rtol: float = 1e-9
    atol: float | tuple[float, ...] = 1e-11
    max_step: float = math.inf
    first_step: float | None = None
    backend: str = "python"
    max_state: float = 1e10
    max_events_per_instant: int = 100
    max_window_events: float = 1000
    event_window: float | None = None
    min_step_ratio: float = 1e-5
    max_small_steps: float = 500
    wall_time: float = math.inf

    def __post_init__(self) -> None:
        solver_class(self.method)
        if self.backend not in BACKENDS:
            raise InvalidArgumentError(f"backend must be one of {list(BACKENDS)}, got {self.backend!r}")
        n_inst = self.max_events_per_instant
        if isinstance(n_inst, bool) or not isinstance(n_inst, (int, np.integer)) or n_inst < 1:
            raise InvalidArgumentError(f"max_events_per_instant must be a positive int, got {n_inst!r}")
        checked = {
            "rtol": _relative_tolerance(self.rtol),
            "atol": _tolerance(self.atol, "atol"),
            "max_step": _positive(self.max_step, "max_step", allow_inf=True),
            "first_step": None if self.first_step is None else _positive(self.first_step, "first_step"),
            "max_state": _positive(self.max_state, "max_state", allow_inf=True),
            "max_events_per_instant": int(n_inst),
            "max_window_events": _count(self.max_window_events, "max_window_events"),
            "event_window": None if self.event_window is None else _positive(self.event_window, "event_window"),
            "min_step_ratio": _non_negative(self.min_step_ratio, "min_step_ratio"),
            "max_small_steps": _count(self.max_small_steps, "max_small_steps"),
            "wall_time": _positive(self.wall_time, "wall_time", allow_inf=True),
        }
        for name, value in checked.items():  # normalised: equal settings give equal objects
            object.__setattr__(self, name, value)

    # -- construction ----------------------------------------------------------------

    @classmethod
    def names(cls) -> tuple[str, ...]:
        """Every option's name, in declaration order.

        Examples
        --------
        >>> SimulationOptions.names()[:3]
        ('method', 'rtol', 'atol')
        """
        return tuple(f.name for f in dataclasses.fields(cls))

    @classmethod
    def from_dict(cls, values: Mapping[str, Any], *, where: str = "options") -> SimulationOptions:
        """Options from plain values; a key that is not an option is refused by name.

        Parameters
        ----------
        values : mapping
            ``{option: value}``; missing options take their defaults.
        where : str
            How to name the mapping in the error message.

        Examples
        --------
        >>> SimulationOptions.from_dict({"method": "RK45"}).method
        'RK45'
        """
        if not isinstance(values, Mapping):
            raise InvalidArgumentError(f"{where} must be a mapping, got {type(values).__name__}")
        unknown = sorted(str(k) for k in values if k not in cls.names())
        if unknown:
            raise InvalidArgumentError(f"{where} has unknown option(s) {unknown}; simulate accepts {list(cls.names())}")
        return cls(**dict(values))

    def replace(self, **changes: Any) -> SimulationOptions:
        """A copy with some options changed (validated); ``None`` values are ignored.

        None leaves an option as it is, so keyword arguments that default to None can be
        passed straight through (``first_step`` and ``event_window`` are set to None by
        building a new object with :meth:`from_dict`).

        Examples
        --------
        >>> SimulationOptions().replace(rtol=1e-6, atol=None).atol
        1e-11
        """
        unknown = sorted(k for k in changes if k not in self.names())
        if unknown:
            raise TypeError(f"SimulationOptions.replace got unexpected option(s): {', '.join(unknown)}")
        given = {k: v for k, v in changes.items() if v is not None}
        return dataclasses.replace(self, **given) if given else self

    def to_dict(self) -> dict[str, Any]:
        """Every option as a plain value (the method by name; tuples as lists).

        Examples
        --------
        >>> SimulationOptions().to_dict()["max_step"]
        inf
        """
        out: dict[str, Any] = {}
        for name in self.names():
            value = getattr(self, name)
            if name == "method" and not isinstance(value, str):
                known = [k for k, v in METHODS.items() if v is value]
                if not known:
                    raise InvalidArgumentError(f"method {value!r} is not a named method: it cannot be serialised")
                value = known[0]
            out[name] = list(value) if isinstance(value, tuple) else value
        return out

    # -- derived ---------------------------------------------------------------------

    @property
    def solver(self) -> type[OdeSolver]:
        """The scipy solver class of :attr:`method`."""
        return solver_class(self.method)

    @property
    def explicit(self) -> bool:
        """Whether :attr:`method` is explicit."""
        return issubclass(self.solver, EXPLICIT_METHODS)

    def window(self, horizon: float) -> float:
        """The event-rate window (s) for a run of this horizon.

        Examples
        --------
        >>> SimulationOptions().window(10.0)
        0.01
        """
        return horizon / 1000.0 if self.event_window is None else float(self.event_window)

    # -- mapping view ----------------------------------------------------------------

    def __getitem__(self, key: str) -> Any:
        if key not in self.names():
            raise KeyError(key)
        return getattr(self, key)

    def __iter__(self) -> Iterator[str]:
        return iter(self.names())

    def __len__(self) -> int:
        return len(self.names())
