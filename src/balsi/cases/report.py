"""Reports on a simulated paper case: the event table, the trajectory table and summary.json."""

from __future__ import annotations

from typing import Any

import numpy as np

from ..hybrid.results import HybridResponse
from .case import Case

__all__ = ["lyapunov_trace", "threshold_trace", "error_signals", "paper_summary", "event_table", "trajectory_table"]


def error_signals(case: Case, res: HybridResponse) -> np.ndarray:
    """The error vector e = [e1, e2] over time, shape (2n, N)."""
    sig = case.meta["model"].signals
    return np.array([res.output(n) for n in sig["e_q"] + sig["e_qd"]])


def _estimates(case: Case, res: HybridResponse) -> np.ndarray:
    return np.array([res.output(f"{p}_hat") for p in case.meta["theta_names"]])


def lyapunov_trace(case: Case, res: HybridResponse) -> np.ndarray:
    """V(θ̂(t), e(t)) along the response (the trigger's Lyapunov function)."""
    V = case.meta["lyapunov"]
    e, th = error_signals(case, res), _estimates(case, res)
    return np.array([V(th[:, k], e[:, k]) for k in range(res.t.size)])


def threshold_trace(case: Case, res: HybridResponse) -> np.ndarray | None:
    """The held trigger threshold over time, or None without an identifier."""
    label = "identifier_threshold"
    return res.state(label) if label in res.state_labels else None


def _final(case: Case, res: HybridResponse) -> dict[str, float]:
    e = error_signals(case, res)[:, -1]
    sig = case.meta["model"].signals
    tau = np.array([res.output(n)[-1] for n in sig["tau"]])
    theta = _estimates(case, res)[:, -1]
    return {
        "t": float(res.t[-1]),
        "error_norm": float(np.linalg.norm(e)),
        "theta_error_norm": float(np.linalg.norm(theta - case.meta["theta_true"])),
        "torque_norm": float(np.linalg.norm(tau)),
    }


def paper_summary(
    case: Case, res: HybridResponse, case_fixed: Case, res_fixed: HybridResponse, figures: list[str]
) -> dict[str, Any]:
    """The ``summary.json`` document of ``balsi paper`` (schema in the README).

    Parameters
    ----------
    case, res : Case, HybridResponse
        The run with the identifier.
    case_fixed, res_fixed : Case, HybridResponse
        The run with θ̂ = θ̂0 throughout.
    figures : list of str
        File names of the figures written.
    """
    meta = case.meta
    events = []
    for ev in res.events.filter(block="identifier"):
        info = ev.info
        events.append(
            {
                "t": float(ev.t),
                "kind": info["kind"],
                "rank": int(info["rank"]),
                "changed": bool(info["changed"]),
                "theta_before": [float(v) for v in info["theta_before"]],
                "theta_after": [float(v) for v in info["theta_after"]],
                "V": float(info["V"]),
                "threshold": float(info["threshold"]),
            }
        )
    fixed = _final(case_fixed, res_fixed)
    return {
        "scenario": meta["scenario"],
        "theta_names": list(meta["theta_names"]),
        "theta_true": [float(v) for v in meta["theta_true"]],
        "theta_hat0": [float(v) for v in meta["theta_hat0"]],
        "unknown": list(meta["unknown"]),
        "settings": {
            "horizon": case.horizon,
            "period": meta["period"],
            "solver": dict(case.solver),
            "alpha": case.blocks["controller"].alpha.tolist(),
            "beta": case.blocks["controller"].beta.tolist(),
        },
        "events": events,
        "final": _final(case, res),
        "no_identifier": {"final_error_norm": fixed["error_norm"], "final_torque_norm": fixed["torque_norm"]},
        "figures": list(figures),
    }


def event_table(summary: dict[str, Any]) -> str:
    """The identifier's events as a fixed-width text table."""
    names = summary["theta_names"]
    unknown = summary["unknown"]
    cols = [names.index(n) for n in unknown]
    head = f"{'t [s]':>9}  {'kind':<8} {'rank':>4}  {'V':>10}  {'threshold':>10}  " + "  ".join(
        f"{n + '_hat':>10}" for n in unknown
    )
    lines = [head, "-" * len(head)]
    for ev in summary["events"]:
        vals = "  ".join(f"{ev['theta_after'][i]:>10.6f}" for i in cols)
        lines.append(
            f"{ev['t']:>9.4f}  {ev['kind']:<8} {ev['rank']:>4}  {ev['V']:>10.4g}  {ev['threshold']:>10.4g}  {vals}"
        )
    true = "  ".join(f"{summary['theta_true'][i]:>10.6f}" for i in cols)
    lines.append(f"{'true':>9}  {'':<8} {'':>4}  {'':>10}  {'':>10}  {true}")
    return "\n".join(lines)


def trajectory_table(case: Case, res: HybridResponse) -> Any:
    """A pandas table of the response: time, outputs, V and the trigger threshold."""
    df = res.to_pandas()
    keep = ["time"] + list(res.output_labels)
    df = df[keep].copy()
    df["V"] = lyapunov_trace(case, res)
    thr = threshold_trace(case, res)
    if thr is not None:
        df["threshold"] = thr
    return df
