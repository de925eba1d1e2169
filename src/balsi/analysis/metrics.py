"""Performance measures of a simulated case: errors, settling, torque effort, estimates.

Errors are computed from the *plant's states* (the truth), not from the measured
outputs, so a run with measurement noise is judged by what the arm really did. The
reference is re-evaluated at each sample from the case's reference block.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import asdict, dataclass
from typing import Any

import numpy as np

from ..control.references import ConstantReference
from ..core.checks import as_vector
from ..core.errors import InvalidArgumentError

__all__ = [
    "ResponseMetrics",
    "response_metrics",
    "true_errors",
    "torques",
    "estimates",
    "parameter_error_trace",
    "peak_torque_trace",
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


def _signals(case: Any) -> Mapping[str, Any]:
    sig = getattr(case, "signals", None)
    return sig if sig else case.model.signals


def _plant_states(case: Any, res: Any) -> np.ndarray:
    sig = _signals(case)
    plant = case.plant_block
    names = list(sig["q"]) + list(sig["qd"])
    labels = [f"{plant.name}_{s}" for s in names]
    if all(lab in res.state_labels for lab in labels):
        return np.array([res.state(lab) for lab in labels])
    return np.array([res.output(s) for s in names])  # e.g. an FMU plant, or a noisy plant's states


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
    >>> from types import SimpleNamespace as NS
    >>> out = {"q1": [0.5, 0.1], "qd1": [0.0, 0.0], "tau1": [2.0, -3.0], "m_hat": [2.0, 1.0]}
    >>> res = NS(t=np.array([0.0, 1.0]), state_labels=[], events=[], output=lambda s: np.array(out[s]))
    >>> ref = NS(evaluate=lambda t: (np.array([0.0]), np.array([0.0]), np.array([0.0])))
    >>> case = NS(signals={"q": ["q1"], "qd": ["qd1"], "tau": ["tau1"]}, plant_block=NS(name="p"),
    ...           reference_block=ref, estimator_block=NS(name="identifier"), unknown=("m",),
    ...           theta_names=("m",), theta_true=np.array([1.0]))
    >>> true_errors(case, res).tolist()
    [[0.5, 0.1], [0.0, 0.0]]
    """
    x = _plant_states(case, res)
    n = x.shape[0] // 2
    ref = case.reference_block
    if isinstance(ref, ConstantReference):  # one evaluation for every sample (most of a sweep's metrics cost)
        des = np.concatenate(ref.evaluate(0.0)[:2])[:, None]
    else:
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
    >>> from types import SimpleNamespace as NS
    >>> out = {"q1": [0.5, 0.1], "qd1": [0.0, 0.0], "tau1": [2.0, -3.0], "m_hat": [2.0, 1.0]}
    >>> res = NS(t=np.array([0.0, 1.0]), state_labels=[], events=[], output=lambda s: np.array(out[s]))
    >>> ref = NS(evaluate=lambda t: (np.array([0.0]), np.array([0.0]), np.array([0.0])))
    >>> case = NS(signals={"q": ["q1"], "qd": ["qd1"], "tau": ["tau1"]}, plant_block=NS(name="p"),
    ...           reference_block=ref, estimator_block=NS(name="identifier"), unknown=("m",),
    ...           theta_names=("m",), theta_true=np.array([1.0]))
    >>> torques(case, res).tolist()
    [[2.0, -3.0]]
    """
    return np.array([res.output(s) for s in _signals(case)["tau"]])


def peak_torque_trace(tau: Any) -> np.ndarray:
    """max over joints of |τ_i(t)|: the curve whose maximum is the reported peak torque.

    Parameters
    ----------
    tau : array_like, shape (n, N)
        Torques over time (:func:`torques`).

    Examples
    --------
    >>> peak_torque_trace([[1.0, -3.0], [2.0, 0.5]]).tolist()
    [2.0, 3.0]
    """
    return np.max(np.abs(np.atleast_2d(np.asarray(tau, dtype=float))), axis=0)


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
    >>> from types import SimpleNamespace as NS
    >>> out = {"q1": [0.5, 0.1], "qd1": [0.0, 0.0], "tau1": [2.0, -3.0], "m_hat": [2.0, 1.0]}
    >>> res = NS(t=np.array([0.0, 1.0]), state_labels=[], events=[], output=lambda s: np.array(out[s]))
    >>> ref = NS(evaluate=lambda t: (np.array([0.0]), np.array([0.0]), np.array([0.0])))
    >>> case = NS(signals={"q": ["q1"], "qd": ["qd1"], "tau": ["tau1"]}, plant_block=NS(name="p"),
    ...           reference_block=ref, estimator_block=NS(name="identifier"), unknown=("m",),
    ...           theta_names=("m",), theta_true=np.array([1.0]))
    >>> estimates(case, res).tolist()
    [[2.0, 1.0]]
    """
    names = case.unknown if names is None else names
    return np.array([res.output(f"{p}_hat") for p in names]).reshape(len(names), -1)


def parameter_error_trace(case: Any, res: Any) -> np.ndarray:
    """|θ̂_u(t) − θ_u| / |θ_u| over the unknown parameters (NaN when θ is not known).

    Parameters
    ----------
    case : Case
        The simulated case (``unknown``, ``theta_names``, ``theta_true``).
    res : HybridResponse
        Its response (outputs ``{p}_hat``).

    Examples
    --------
    >>> from types import SimpleNamespace as NS
    >>> out = {"q1": [0.5, 0.1], "qd1": [0.0, 0.0], "tau1": [2.0, -3.0], "m_hat": [2.0, 1.0]}
    >>> res = NS(t=np.array([0.0, 1.0]), state_labels=[], events=[], output=lambda s: np.array(out[s]))
    >>> ref = NS(evaluate=lambda t: (np.array([0.0]), np.array([0.0]), np.array([0.0])))
    >>> case = NS(signals={"q": ["q1"], "qd": ["qd1"], "tau": ["tau1"]}, plant_block=NS(name="p"),
    ...           reference_block=ref, estimator_block=NS(name="identifier"), unknown=("m",),
    ...           theta_names=("m",), theta_true=np.array([1.0]))
    >>> parameter_error_trace(case, res).tolist()
    [1.0, 0.0]
    """
    est = estimates(case, res)
    if case.theta_true is None:
        return np.full(est.shape[1], math.nan)
    names = list(case.theta_names)
    idx = [names.index(p) for p in case.unknown]
    true = np.asarray(case.theta_true, dtype=float)[idx]
    scale = float(np.linalg.norm(true)) or 1.0
    return np.linalg.norm(est - true[:, None], axis=0) / scale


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
    >>> from types import SimpleNamespace as NS
    >>> out = {"q1": [0.5, 0.1], "qd1": [0.0, 0.0], "tau1": [2.0, -3.0], "m_hat": [2.0, 1.0]}
    >>> res = NS(t=np.array([0.0, 1.0]), state_labels=[], events=[], output=lambda s: np.array(out[s]))
    >>> ref = NS(evaluate=lambda t: (np.array([0.0]), np.array([0.0]), np.array([0.0])))
    >>> case = NS(signals={"q": ["q1"], "qd": ["qd1"], "tau": ["tau1"]}, plant_block=NS(name="p"),
    ...           reference_block=ref, estimator_block=NS(name="identifier"), unknown=("m",),
    ...           theta_names=("m",), theta_true=np.array([1.0]))
    >>> m = response_metrics(case, res)
    >>> m.peak_torque, m.n_events, sorted(m.as_dict())[:3]
    (3.0, 0, ['effort', 'final_error', 'final_param_error'])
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
        Any case (its ``signals``, ``plant_block``, ``reference_block``,
        ``estimator_block``, ``unknown``, ``theta_names``, ``theta_true``).
    res : HybridResponse
        Its simulation.
    settle_fraction : float
        Settling band as a fraction of |e(0)|.

    Examples
    --------
    >>> from types import SimpleNamespace as NS
    >>> out = {"q1": [0.5, 0.1], "qd1": [0.0, 0.0], "tau1": [2.0, -3.0], "m_hat": [2.0, 1.0]}
    >>> res = NS(t=np.array([0.0, 1.0]), state_labels=[], events=[], output=lambda s: np.array(out[s]))
    >>> ref = NS(evaluate=lambda t: (np.array([0.0]), np.array([0.0]), np.array([0.0])))
    >>> case = NS(signals={"q": ["q1"], "qd": ["qd1"], "tau": ["tau1"]}, plant_block=NS(name="p"),
    ...           reference_block=ref, estimator_block=NS(name="identifier"), unknown=("m",),
    ...           theta_names=("m",), theta_true=np.array([1.0]))
    >>> m = response_metrics(case, res)
    >>> m.final_error, m.final_param_error, m.first_trigger_time
    (0.1, 0.0, nan)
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
    block = getattr(case.estimator_block, "name", None)
    events = [ev for ev in res.events if block is not None and ev.block == block]
    triggers = [ev.t for ev in events if ev.kind == "trigger"]
    changes = [ev.t for ev in events if ev.info.get("changed")]
    return ResponseMetrics(
        t_end=float(t[-1]),
        final_error=float(enorm[-1]),
        final_position_error=float(pos[-1]),
        settling_time=settling_time(t, enorm, settle_fraction * float(enorm[0])),
        iae=integral(t, pos),
        peak_torque=float(np.max(peak_torque_trace(tau))),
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
