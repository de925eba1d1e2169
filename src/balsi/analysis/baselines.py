"""BaLSI against the classic schemes on any scenario.

Three closed loops share the plant, the reference, the initial condition and the
initial guess θ̂0 of the unknowns, all taken from one :class:`~balsi.scenario.Case`:

- ``BaLSI``: the scenario's certainty-equivalence controller with the BaLSI
  identifier (``scenario.build()``);
- ``Slotine–Li``: :class:`~balsi.control.SlotineLiController` on the identification
  model, gradient adaptation dθ̂/dt = −Γ Yᵀ s (:func:`slotine_li_case`);
- ``fixed CE``: the certainty-equivalence controller with θ̂ = θ̂0 held
  (``scenario.build(identify=False)``).

The Slotine–Li gains are not part of a scenario. The defaults Λ = α (the CE
controller's gain), K_D = 10 N·m·s/rad, Γ = 5 come from a small manual search on the
paper's two-link arm for a fast, well-damped Slotine–Li loop whose peak torque is
about BaLSI's at α = β = 1; they are parameters. With a constant set-point the
regressor is not persistently exciting, so gradient adaptation drives the tracking
error to zero without identifying θ: that is the expected contrast.

Peak torque is max over time and joints of |τ_i| in both the table
(:class:`~balsi.analysis.metrics.ResponseMetrics`) and the figure's torque trace
(:func:`~balsi.analysis.metrics.peak_torque_trace`).
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from ..core.checks import as_positive_scalar
from ..core.errors import InvalidArgumentError
from ..core.wiring import connect_by_name
from ..hybrid.routing import FlatDiagram, initial_state
from .metrics import (
    ResponseMetrics,
    parameter_error_trace,
    peak_torque_trace,
    response_metrics,
    torques,
    true_errors,
)

__all__ = ["SlotineLiGains", "slotine_li_case", "Comparison", "compare", "CONTROLLERS"]

#: Labels of the compared controllers, in table order.
CONTROLLERS = ("BaLSI", "Slotine–Li", "fixed CE")


@dataclass(frozen=True)
class SlotineLiGains:
    """Gains of the Slotine–Li baseline.

    Parameters
    ----------
    lam : float, sequence or None
        Λ [1/s]: a scalar, a per-joint list or a matrix, like the controller's α
        (None: the CE controller's α).
    kd : float, sequence
        K_D [N·m·s/rad], in the same forms.
    gamma : float
        Γ (adaptation gain).

    Examples
    --------
    >>> SlotineLiGains().kd
    10.0
    """

    lam: Any = None
    kd: Any = 10.0
    gamma: float = 5.0

    def __post_init__(self) -> None:
        for name in ("lam", "kd"):
            val = getattr(self, name)
            if val is None:
                continue
            try:
                arr = np.asarray(val, dtype=float)
            except (TypeError, ValueError):
                arr = np.array([np.nan])
            if arr.ndim > 2 or arr.size == 0 or not np.all(np.isfinite(arr)):
                raise InvalidArgumentError(f"{name} must be a scalar, a per-joint list or a matrix of finite numbers, "
                                           f"got {val!r}")
            if arr.ndim == 0:
                as_positive_scalar(float(arr), name)
            object.__setattr__(self, name, float(arr) if arr.ndim == 0 else arr.tolist())
        as_positive_scalar(self.gamma, "gamma")


def slotine_li_case(case: Any, gains: SlotineLiGains | None = None) -> Any:
    """The case's loop with the Slotine–Li controller in place of CE + estimator.

    Same plant block, reference block, initial plant state, model, unknowns and θ̂0
    as ``case``; the diagram's outputs are the case's (the controller gives τ, the
    errors and ``{p}_hat``), so the metrics and reports apply.

    Parameters
    ----------
    case : Case
        Any case with an Euler–Lagrange identification model (``case.model``).
    gains : SlotineLiGains, optional
        Λ (default the CE controller's α), K_D and Γ.

    Returns
    -------
    Case
        A copy of ``case`` with the new diagram, ``x0``, ``controller_block`` and
        ``estimator_block`` (both the Slotine–Li block).

    Examples
    --------
    >>> from balsi.scenario import load_scenario
    >>> sl = slotine_li_case(load_scenario("pendulum").build(identify=False))
    >>> sl.controller_block.unknown == load_scenario("pendulum").build().unknown
    True
    """
    from ..control.slotine_li import SlotineLiController

    gains = SlotineLiGains() if gains is None else gains
    if not isinstance(gains, SlotineLiGains):
        raise InvalidArgumentError(f"gains must be SlotineLiGains, got {type(gains).__name__}")
    plant, reference = case.plant_block, case.reference_block
    lam = getattr(case.controller_block, "alpha", 1.0) if gains.lam is None else gains.lam
    ctrl = SlotineLiController(case.model, case.theta_hat0, unknown=case.unknown, lam=lam, kd=gains.kd,
                               gamma=gains.gamma, name="controller")
    outputs = [s for s in case.system.output_labels]
    name = f"{case.name}_slotine_li"
    system = connect_by_name([plant, reference, ctrl], outputs, name=name)
    leaf = FlatDiagram(case.system).leaf(plant.name)
    x_plant = np.asarray(case.x0, dtype=float)[leaf.x0 : leaf.x1]
    x0 = initial_state(system, {plant.name: x_plant} if x_plant.size else {})
    return dataclasses.replace(case, name=name, system=system, x0=x0, controller_block=ctrl, estimator_block=ctrl)


@dataclass
class Comparison:
    """The three loops simulated side by side.

    Parameters
    ----------
    cases, responses : dict
        By controller label (:data:`CONTROLLERS`).
    metrics : dict of ResponseMetrics
        By controller label.
    table : pandas.DataFrame
        One row per controller (see :func:`compare`).
    traces : dict
        Per controller: ``t``, ``error``, ``param_error``, ``torque``, ``effort``, ``events``.
    settings : dict
        Gains and scenario settings.

    Examples
    --------
    >>> Comparison({}, {}, {}, None).traces
    {}
    """

    cases: dict[str, Any]
    responses: dict[str, Any]
    metrics: dict[str, ResponseMetrics]
    table: Any
    traces: dict[str, dict[str, Any]] = field(default_factory=dict)
    settings: dict[str, Any] = field(default_factory=dict)


def _traces(case: Any, res: Any) -> dict[str, Any]:
    tau = torques(case, res)
    tau_sq = np.sum(tau * tau, axis=0)
    t = np.asarray(res.t, dtype=float)
    effort = np.concatenate([[0.0], np.cumsum(0.5 * (tau_sq[1:] + tau_sq[:-1]) * np.diff(t))])
    block = getattr(case.estimator_block, "name", None)
    events = [ev.t for ev in res.events if ev.block == block and ev.info.get("changed")]
    return {"t": t, "error": np.linalg.norm(true_errors(case, res), axis=0),
            "param_error": parameter_error_trace(case, res),
            "torque": peak_torque_trace(tau), "effort": effort, "events": events}


def compare(
    scenario: Any,
    *,
    slotine: SlotineLiGains | None = None,
    tolerance: float = 1e-6,
    progress: Callable[[str], Callable[[float, float], Any]] | None = None,
) -> Comparison:
    """Simulate BaLSI, Slotine–Li and fixed CE on a scenario (module docstring).

    Parameters
    ----------
    scenario : Scenario
        The scenario (its plant, reference, gains, θ̂0, initial state, horizon, solver).
    slotine : SlotineLiGains, optional
        Gains of the Slotine–Li controller.
    tolerance : float
        "Parameters converged" means final relative error below this.
    progress : callable, optional
        ``progress(label)`` gives the ``progress(t, t_end)`` callback of the run of one
        controller (see :func:`balsi.simulate`).

    Returns
    -------
    Comparison
        ``table`` columns: ``controller``, ``final_error``, ``settling_time``, ``iae``,
        ``initial_param_error``, ``final_param_error``, ``param_converged``,
        ``peak_torque``, ``rms_torque``, ``effort``, ``n_updates``.

    Examples
    --------
    >>> from balsi.scenario import load_scenario
    >>> c = compare(load_scenario("pendulum").replace("simulation.horizon", 1.0))  # doctest: +SKIP
    >>> list(c.table["controller"])  # doctest: +SKIP
    ['BaLSI', 'Slotine–Li', 'fixed CE']
    """
    import pandas as pd

    from ..hybrid.simulator import simulate

    slotine = SlotineLiGains() if slotine is None else slotine
    if not isinstance(slotine, SlotineLiGains):
        raise InvalidArgumentError(f"slotine must be SlotineLiGains, got {type(slotine).__name__}")
    tolerance = as_positive_scalar(tolerance, "tolerance")
    fixed = scenario.build(identify=False)
    cases = {"BaLSI": scenario.build(), "Slotine–Li": slotine_li_case(fixed, slotine), "fixed CE": fixed}
    responses = {k: simulate(c, progress=None if progress is None else progress(k)) for k, c in cases.items()}
    metrics, rows, traces = {}, [], {}
    for label in CONTROLLERS:
        case, res = cases[label], responses[label]
        m = response_metrics(case, res)
        metrics[label] = m
        tr = _traces(case, res)
        traces[label] = tr
        perr = tr["param_error"]
        rows.append({
            "controller": label,
            "final_error": m.final_error,
            "settling_time": m.settling_time,
            "iae": m.iae,
            "initial_param_error": float(perr[0]),
            "final_param_error": m.final_param_error,
            "param_converged": bool(m.final_param_error < tolerance),
            "peak_torque": m.peak_torque,
            "rms_torque": m.rms_torque,
            "effort": m.effort,
            "n_updates": m.n_updates,
        })
    sl = cases["Slotine–Li"].controller_block
    settings = {"scenario": getattr(scenario, "name", ""), "digest": scenario.digest,
                "slotine_lambda": sl.lam.tolist(), "slotine_kd": sl.kd.tolist(), "slotine_gamma": float(slotine.gamma),
                "unknown": list(cases["BaLSI"].unknown), "theta_hat0": [float(v) for v in cases["BaLSI"].theta_hat0],
                "tolerance": tolerance}
    return Comparison(cases, responses, metrics, pd.DataFrame(rows), traces, settings)
