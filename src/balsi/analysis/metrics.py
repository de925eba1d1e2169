"""Performance measures of a simulated case: errors, settling, torque effort, estimates.

Errors are computed from the *plant's states* (the truth), not from the measured
outputs, so a run with measurement noise is judged by what the arm really did. The
reference is re-evaluated at each sample from the case's reference block.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass
from typing import Any

import numpy as np

from ..core.checks import as_vector
from ..core.errors import InvalidArgumentError

__all__ = [
    "ResponseMetrics",
    "response_metrics",
    "true_errors",
    "torques",
    "estimates",
    "parameter_error_trace",
    "settling_time",
    "integral",
]


def integral(t: Any, y: Any) -> float:
    """Trapezoidal integral of samples ``y`` over times ``t`` (repeated times count zero).

    Examples
    --------
    >>> integral([0.0, 1.0, 1.0, 2.0], [1.0, 1.0, 5.0, 5.0])
    6.0
    """
    t = as_vector(t, "t")
    y = as_vector(y, "y", t.size)
    return float(np.sum(0.5 * (y[1:] + y[:-1]) * np.diff(t))) if t.size > 1 else 0.0


def settling_time(t: Any, magnitude: Any, threshold: float) -> float:
    """First time after which ``magnitude`` stays at or below ``threshold``; NaN if it never does.

    Parameters
    ----------
    t : array_like
        Increasing sample times.
    magnitude : array_like
        A nonnegative signal (an error norm).
    threshold : float
        The band.

    Examples
    --------
    >>> settling_time([0, 1, 2, 3], [1.0, 0.5, 0.01, 0.001], 0.02)
    2.0
    >>> settling_time([0, 1], [1.0, 0.5], 0.02)
    nan
    """
    t = as_vector(t, "t")
    m = as_vector(magnitude, "magnitude", t.size, finite=False)
    above = np.flatnonzero(~(m <= threshold))
    if above.size == 0:
        return float(t[0])
    last = int(above[-1])
    return float(t[last + 1]) if last + 1 < t.size else math.nan


def _plant_states(case: Any, res: Any) -> np.ndarray:
    model = case.meta["model"]
    sig = model.signals
    plant = case.blocks["plant"]
    labels = [f"{plant.name}_{s}" for s in sig["q"] + sig["qd"]]
    if all(lab in res.state_labels for lab in labels):
        return np.array([res.state(lab) for lab in labels])
    return np.array([res.output(s) for s in sig["q"] + sig["qd"]])  # e.g. an FMU plant


def true_errors(case: Any, res: Any) -> np.ndarray:
    """The true error e = [q − q_des, q̇ − q̇_des] from the plant's states, shape (2n, N).

    Parameters
    ----------
    case : Case
        The simulated case (its plant and reference blocks).
    res : HybridResponse
        Its response.

    Examples
    --------
    >>> import balsi
    >>> from balsi.cases import paper
    >>> case = paper(horizon=1.0)
    >>> true_errors(case, balsi.simulate(case)).shape[0]
    4
    """
    x = _plant_states(case, res)
    n = x.shape[0] // 2
    ref = case.blocks["reference"]
    des = np.array([np.concatenate(ref.evaluate(float(tk))[:2]) for tk in res.t]).T
    return x - des[: 2 * n]


def torques(case: Any, res: Any) -> np.ndarray:
    """The applied torques, shape (n, N).

    Parameters
    ----------
    case, res : Case, HybridResponse
        The case and its response.

    Examples
    --------
    >>> import balsi
    >>> from balsi.cases import paper
    >>> case = paper(horizon=1.0)
    >>> torques(case, balsi.simulate(case)).shape[0]
    2
    """
    return np.array([res.output(s) for s in case.meta["model"].signals["tau"]])


def estimates(case: Any, res: Any, names: Any = None) -> np.ndarray:
    """θ̂ over time for the given parameter names (default the unknowns), shape (p, N).

    Parameters
    ----------
    case, res : Case, HybridResponse
        The case and its response.
    names : sequence of str, optional
        Parameter names.

    Examples
    --------
    >>> import balsi
    >>> from balsi.cases import paper
    >>> case = paper(horizon=1.0)
    >>> np.round(estimates(case, balsi.simulate(case), ["a1"])[:, 0], 3)
    array([2.338])
    """
    names = case.meta["unknown"] if names is None else names
    return np.array([res.output(f"{p}_hat") for p in names])


def parameter_error_trace(case: Any, res: Any) -> np.ndarray:
    """|θ̂_u(t) − θ_u| / |θ_u| over the unknown parameters.

    Parameters
    ----------
    case : Case
        The simulated case (``meta['unknown']``, ``meta['theta_true']``).
    res : HybridResponse
        Its response (outputs ``{p}_hat``).

    Examples
    --------
    >>> import balsi
    >>> from balsi.cases import paper
    >>> case = paper(horizon=1.0)
    >>> round(float(parameter_error_trace(case, balsi.simulate(case))[0]), 3)
    0.346
    """
    names = list(case.meta["theta_names"])
    idx = [names.index(p) for p in case.meta["unknown"]]
    true = np.asarray(case.meta["theta_true"], dtype=float)[idx]
    scale = float(np.linalg.norm(true)) or 1.0
    return np.linalg.norm(estimates(case, res) - true[:, None], axis=0) / scale


@dataclass(frozen=True)
class ResponseMetrics:
    """Scalar measures of one simulated run.

    Parameters
    ----------
    t_end : float
        Final time [s].
    final_error : float
        |e(t_end)| (angles and rates, true plant state).
    final_position_error : float
        |q − q_des| at t_end [rad].
    settling_time : float
        First time after which |e| stays within ``settle_fraction`` · |e(0)| [s]; NaN if never.
    iae : float
        ∫ |q − q_des| dt [rad·s].
    peak_torque : float
        max over t and joints of |τ_i| [N·m].
    rms_torque : float
        sqrt(mean over time of |τ|²) [N·m].
    effort : float
        ∫ |τ|² dt [N²·m²·s].
    final_param_error : float
        |θ̂_u − θ_u| / |θ_u| at t_end over the unknowns.
    first_trigger_time : float
        Time of the first regulation-trigger event; NaN if none.
    first_update_time, last_update_time : float
        Times of the first and the last event that changed θ̂; NaN if none.
    n_events : int
        Identifier events (trigger and period).
    n_updates : int
        Events that changed θ̂.
    final_rank : int
        Rank of G at the last event (−1 without events).

    Examples
    --------
    >>> import balsi
    >>> from balsi.cases import paper
    >>> case = paper(horizon=3.0)
    >>> m = response_metrics(case, balsi.simulate(case))
    >>> m.final_rank, sorted(m.as_dict())[:3]
    (4, ['effort', 'final_error', 'final_param_error'])
    """

    t_end: float
    final_error: float
    final_position_error: float
    settling_time: float
    iae: float
    peak_torque: float
    rms_torque: float
    effort: float
    final_param_error: float
    first_trigger_time: float
    first_update_time: float
    last_update_time: float
    n_events: int
    n_updates: int
    final_rank: int

    def as_dict(self) -> dict[str, float | int]:
        """The fields as a dict."""
        return asdict(self)


def response_metrics(case: Any, res: Any, *, settle_fraction: float = 0.02) -> ResponseMetrics:
    """Compute :class:`ResponseMetrics` for a case and its response.

    Parameters
    ----------
    case : Case
        A two-link case (``meta`` with ``model``, ``theta_true``, ``unknown``; blocks
        ``plant`` and ``reference``).
    res : HybridResponse
        Its simulation.
    settle_fraction : float
        Settling band as a fraction of |e(0)|.

    Examples
    --------
    >>> import balsi
    >>> from balsi.cases import paper
    >>> case = paper(horizon=8.0)
    >>> m = response_metrics(case, balsi.simulate(case))
    >>> m.n_updates, round(m.first_trigger_time, 3), m.final_param_error < 1e-8
    (1, 1.745, True)
    """
    if not 0.0 < settle_fraction < 1.0:
        raise InvalidArgumentError(f"settle_fraction must be in (0, 1), got {settle_fraction!r}")
    t = np.asarray(res.t, dtype=float)
    e = true_errors(case, res)
    n = e.shape[0] // 2
    enorm = np.linalg.norm(e, axis=0)
    pos = np.linalg.norm(e[:n], axis=0)
    tau = torques(case, res)
    tau_sq = np.sum(tau * tau, axis=0)
    effort = integral(t, tau_sq)
    span = float(t[-1] - t[0])
    ident = case.blocks.get("identifier")
    block = getattr(ident, "name", None)
    events = [ev for ev in res.events if block is not None and ev.block == block]
    triggers = [ev.t for ev in events if ev.kind == "trigger"]
    changes = [ev.t for ev in events if ev.info.get("changed")]
    return ResponseMetrics(
        t_end=float(t[-1]),
        final_error=float(enorm[-1]),
        final_position_error=float(pos[-1]),
        settling_time=settling_time(t, enorm, settle_fraction * float(enorm[0])),
        iae=integral(t, pos),
        peak_torque=float(np.max(np.abs(tau))),
        rms_torque=math.sqrt(effort / span) if span > 0 else float(np.sqrt(tau_sq[0])),
        effort=effort,
        final_param_error=float(parameter_error_trace(case, res)[-1]),
        first_trigger_time=float(triggers[0]) if triggers else math.nan,
        first_update_time=float(changes[0]) if changes else math.nan,
        last_update_time=float(changes[-1]) if changes else math.nan,
        n_events=len(events),
        n_updates=len(changes),
        final_rank=int(events[-1].info.get("rank", -1)) if events else -1,
    )
