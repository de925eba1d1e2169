"""BaLSI against the classic schemes on the paper scenario.

Three closed loops share the plant (:class:`~balsi.models.TwoLinkArm` with the true
θ), the reference (the constant set-point), the initial condition and the initial
guess θ̂0 of the unknowns:

- ``BaLSI``: the certainty-equivalence backstepping controller (42) with the BaLSI
  identifier (:func:`balsi.cases.paper`);
- ``Slotine–Li``: :class:`~balsi.control.SlotineLiController`, gradient adaptation
  dθ̂/dt = −Γ Yᵀ s;
- ``fixed CE``: the certainty-equivalence controller with θ̂ = θ̂0 held
  (``paper(identify=False)``).

The Slotine–Li gains are not in the paper. The defaults Λ = α, K_D = 10 N·m·s/rad,
Γ = 5 come from a small manual search for a fast, well-damped Slotine–Li loop whose
peak torque is about BaLSI's at α = β = 1; they are parameters. With a constant
set-point the regressor is not persistently exciting, so gradient adaptation drives
the tracking error to zero without identifying θ: that is the expected contrast.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import control as ct
import numpy as np

from ..core.checks import as_positive_scalar, as_vector, reject_unknown
from ..hybrid.routing import initial_state
from .metrics import (
    ResponseMetrics,
    parameter_error_trace,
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
    lam : float or None
        Λ [1/s] (None: the BaLSI controller's α).
    kd : float
        K_D [N·m·s/rad].
    gamma : float
        Γ (adaptation gain).

    Examples
    --------
    >>> SlotineLiGains().kd
    10.0
    """

    lam: float | None = None
    kd: float = 10.0
    gamma: float = 5.0

    def __post_init__(self) -> None:
        if self.lam is not None:
            as_positive_scalar(self.lam, "lam")
        as_positive_scalar(self.kd, "kd")
        as_positive_scalar(self.gamma, "gamma")


def slotine_li_case(
    *,
    horizon: float = 20.0,
    lam: float = 1.0,
    kd: float = 10.0,
    gamma: float = 5.0,
    unknown: Sequence[str] = ("a1", "a2", "a3", "a4"),
    theta_hat0: Any = None,
    q0: Sequence[float] = (0.0, math.pi / 6),
    qd0: Sequence[float] = (-0.4, -0.1),
    q_des: Sequence[float] = (-math.pi / 2, 0.0),
    rtol: float = 1e-9,
    atol: float = 1e-11,
    output_step: float = 0.01,
    **kwargs: Any,
) -> Any:
    """The paper scenario with the Slotine–Li controller instead of CE + BaLSI.

    Same plant, reference, initial condition and initial guess as
    :func:`balsi.cases.paper`; ``meta`` has the same keys, so the reports and metrics
    apply.

    Parameters
    ----------
    horizon : float
        Simulated time [s].
    lam, kd, gamma : float
        Λ [1/s], K_D [N·m·s/rad] and Γ of :class:`~balsi.control.SlotineLiController`.
    unknown : sequence of str
        Adapted parameters.
    theta_hat0 : array_like, optional
        Initial guess of all parameters (default the paper's).
    q0, qd0, q_des : sequence of float
        Initial angles [rad] and rates [rad/s], and the set-point [rad].
    rtol, atol, output_step : float
        Solver tolerances and output spacing [s].

    Examples
    --------
    >>> case = slotine_li_case(horizon=1.0)
    >>> case.name, case.blocks["controller"].unknown
    ('paper_slotine_li', ('a1', 'a2', 'a3', 'a4'))
    """
    from ..cases.case import Case
    from ..cases.paper import paper
    from ..control.slotine_li import SlotineLiController

    reject_unknown(kwargs, "slotine_li_case")
    ref_case = paper(identify=False, horizon=horizon, unknown=unknown, theta_hat0=theta_hat0, q0=q0, qd0=qd0,
                     q_des=q_des, rtol=rtol, atol=atol, output_step=output_step)
    meta = dict(ref_case.meta)
    model = meta["model"]
    plant, reference = ref_case.blocks["plant"], ref_case.blocks["reference"]
    ctrl = SlotineLiController(model, meta["theta_hat0"], unknown=meta["unknown"], lam=lam, kd=kd, gamma=gamma,
                               name="controller")
    system = ct.interconnect([plant, reference, ctrl], inputs=[], outputs=list(ref_case.system.output_labels),
                             name="paper_slotine_li", check_unused=False)
    x_arm = np.concatenate([as_vector(q0, "q0", 2), as_vector(qd0, "qd0", 2)])
    meta.update({"identify": False, "controller": "slotine-li", "lam": lam, "kd": kd, "gamma": gamma})
    return Case(name="paper_slotine_li", system=system, x0=initial_state(system, {plant.name: x_arm}),
                horizon=ref_case.horizon, solver=dict(ref_case.solver), t_eval=ref_case.t_eval,
                blocks={"plant": plant, "reference": reference, "controller": ctrl}, meta=meta)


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
    >>> c = compare(horizon=1.0)
    >>> sorted(c.traces["BaLSI"])
    ['effort', 'error', 'events', 'param_error', 't', 'torque']
    """

    cases: dict[str, Any]
    responses: dict[str, Any]
    metrics: dict[str, ResponseMetrics]
    table: Any
    traces: dict[str, dict[str, Any]] = field(default_factory=dict)
    settings: dict[str, Any] = field(default_factory=dict)


def compare(
    *,
    horizon: float = 20.0,
    alpha: float = 1.0,
    beta: float = 1.0,
    slotine: SlotineLiGains | None = None,
    theta_hat0: Any = None,
    unknown: Sequence[str] = ("a1", "a2", "a3", "a4"),
    tolerance: float = 1e-6,
    **kwargs: Any,
) -> Comparison:
    """Simulate BaLSI, Slotine–Li and fixed CE on the paper scenario (module docstring).

    Parameters
    ----------
    horizon : float
        Simulated time [s].
    alpha, beta : float
        Gains of the CE controller (BaLSI and fixed CE).
    slotine : SlotineLiGains, optional
        Gains of the Slotine–Li controller.
    theta_hat0 : array_like, optional
        Initial guess of all parameters (default the paper's).
    unknown : sequence of str
        Estimated parameters.
    tolerance : float
        "Parameters converged" means final relative error below this.
    **kwargs
        ``q0``, ``qd0``, ``q_des``, ``rtol``, ``atol``, ``output_step`` (as for
        :func:`balsi.cases.paper`).

    Returns
    -------
    Comparison
        ``table`` columns: ``controller``, ``final_error``, ``settling_time``, ``iae``,
        ``initial_param_error``, ``final_param_error``, ``param_converged``,
        ``peak_torque``, ``rms_torque``, ``effort``, ``n_updates``.

    Examples
    --------
    >>> c = compare(horizon=2.0)
    >>> list(c.table["controller"])
    ['BaLSI', 'Slotine–Li', 'fixed CE']
    """
    import pandas as pd

    from ..cases.paper import paper
    from ..hybrid.simulator import simulate

    allowed = {"q0", "qd0", "q_des", "rtol", "atol", "output_step"}
    reject_unknown({k: v for k, v in kwargs.items() if k not in allowed}, "compare")
    slotine = SlotineLiGains() if slotine is None else slotine
    common = dict(horizon=horizon, unknown=unknown, theta_hat0=theta_hat0, **kwargs)
    lam = float(alpha) if slotine.lam is None else float(slotine.lam)
    cases = {
        "BaLSI": paper(identify=True, alpha=alpha, beta=beta, **common),
        "Slotine–Li": slotine_li_case(lam=lam, kd=slotine.kd, gamma=slotine.gamma, **common),
        "fixed CE": paper(identify=False, alpha=alpha, beta=beta, **common),
    }
    responses = {k: simulate(c) for k, c in cases.items()}
    metrics, rows, traces = {}, [], {}
    for label in CONTROLLERS:
        case, res = cases[label], responses[label]
        m = response_metrics(case, res)
        metrics[label] = m
        perr = parameter_error_trace(case, res)
        tau = torques(case, res)
        tau_sq = np.sum(tau * tau, axis=0)
        t = np.asarray(res.t, dtype=float)
        effort = np.concatenate([[0.0], np.cumsum(0.5 * (tau_sq[1:] + tau_sq[:-1]) * np.diff(t))])
        ident = case.blocks.get("identifier")
        events = [ev.t for ev in res.events if ident is not None and ev.block == ident.name and ev.info.get("changed")]
        traces[label] = {"t": t, "error": np.linalg.norm(true_errors(case, res), axis=0), "param_error": perr,
                         "torque": np.sqrt(tau_sq), "effort": effort, "events": events}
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
    settings = {"horizon": float(horizon), "alpha": float(alpha), "beta": float(beta), "slotine_lambda": lam,
                "slotine_kd": float(slotine.kd), "slotine_gamma": float(slotine.gamma), "unknown": list(unknown),
                "theta_hat0": [float(v) for v in cases["BaLSI"].meta["theta_hat0"]], "tolerance": tolerance}
    return Comparison(cases, responses, metrics, pd.DataFrame(rows), traces, settings)
