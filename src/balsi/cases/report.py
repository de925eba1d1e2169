"""Reports on a simulated case: traces, the event table, the trajectory table and summary.json.

Everything here works on any :class:`~balsi.scenario.Case` (any model, any number of
joints, true parameters known or not); :func:`paper_summary` is the document of
``balsi paper``, :func:`run_summary` that of ``balsi run``.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Any

import numpy as np

from ..core.version import __version__
from ..hybrid.results import HybridResponse
from ..scenario.case import Case
from ..scenario.validate import scenario_digest, toml_from_scenario

__all__ = [
    "lyapunov_trace",
    "threshold_trace",
    "lyapunov_unit",
    "error_signals",
    "estimates",
    "final_values",
    "event_records",
    "provenance",
    "paper_summary",
    "run_summary",
    "event_table",
    "trajectory_table",
    "signal_units",
    "EVENT_COLUMN",
]

#: Column of :func:`trajectory_table` marking the two rows of an event instant.
EVENT_COLUMN = "event_row"

_SIGNAL_UNITS = {
    "q": "rad", "qd": "rad/s", "tau": "N*m", "q_des": "rad", "qd_des": "rad/s", "e_q": "rad", "e_qd": "rad/s",
}
# The same signals of a prismatic joint.
_SLIDING_UNITS = {"q": "m", "qd": "m/s", "tau": "N", "q_des": "m", "qd_des": "m/s", "e_q": "m", "e_qd": "m/s"}
# Units of the two-link arm's base parameters (inertias, and gravity torques m*l*g).
_TWO_LINK_UNITS = {
    "a1": "kg*m^2", "a2": "kg*m^2", "a3": "kg*m^2", "a4": "kg*m^2", "b1": "N*m", "b2c": "N*m", "b2s": "N*m",
}


def error_signals(case: Case, res: HybridResponse) -> np.ndarray:
    """The error vector e = [e1, e2] over time, shape (2n, N).

    Parameters
    ----------
    case, res : Case, HybridResponse
        The run.

    Examples
    --------
    >>> import balsi
    >>> case = balsi.cases.paper(horizon=0.5)
    >>> error_signals(case, balsi.simulate(case)).shape[0]  # doctest: +SKIP
    4
    """
    return np.array([res.output(n) for n in case.signals["e_q"] + case.signals["e_qd"]])


def estimates(case: Case, res: HybridResponse) -> np.ndarray:
    """θ̂ over time, shape (p, N), in ``case.theta_names`` order.

    Parameters
    ----------
    case, res : Case, HybridResponse
        The run.

    Examples
    --------
    >>> import balsi
    >>> case = balsi.cases.paper(horizon=0.5)
    >>> estimates(case, balsi.simulate(case)).shape[0]  # doctest: +SKIP
    7
    """
    return np.array([res.output(n) for n in case.signals["theta_hat"]])


def lyapunov_trace(case: Case, res: HybridResponse) -> np.ndarray:
    """V(θ̂(t), e(t)) along the response (the trigger's Lyapunov function).

    Parameters
    ----------
    case, res : Case, HybridResponse
        The run.

    Examples
    --------
    >>> import balsi
    >>> case = balsi.cases.paper(horizon=0.5)
    >>> bool(lyapunov_trace(case, balsi.simulate(case))[0] > 0)  # doctest: +SKIP
    True
    """
    V = case.lyapunov
    e, th = error_signals(case, res), estimates(case, res)
    return np.array([V(th[:, k], e[:, k]) for k in range(res.t.size)])


def threshold_trace(case: Case, res: HybridResponse) -> np.ndarray | None:
    """The held trigger threshold over time, or None without an identifier.

    Parameters
    ----------
    case, res : Case, HybridResponse
        The run.

    Examples
    --------
    >>> import balsi
    >>> case = balsi.cases.paper(horizon=0.5, identify=False)
    >>> threshold_trace(case, balsi.simulate(case)) is None  # doctest: +SKIP
    True
    """
    label = f"{case.estimator_block.name}_threshold"
    return res.state(label) if case.identify and label in res.state_labels else None


def final_values(case: Case, res: HybridResponse) -> dict[str, Any]:
    """Time, |e|, |θ̂ − θ| (None when θ is unknown) and |τ| at the end of the run.

    Parameters
    ----------
    case, res : Case, HybridResponse
        The run.

    Examples
    --------
    >>> import balsi
    >>> case = balsi.cases.paper(horizon=0.5)
    >>> sorted(final_values(case, balsi.simulate(case)))  # doctest: +SKIP
    ['error_norm', 't', 'theta_error_norm', 'torque_norm']
    """
    e = error_signals(case, res)[:, -1]
    tau = np.array([res.output(n)[-1] for n in case.signals["tau"]])
    theta = estimates(case, res)[:, -1]
    err = None if case.theta_true is None else float(np.linalg.norm(theta - case.theta_true))
    return {
        "t": float(res.t[-1]),
        "error_norm": float(np.linalg.norm(e)),
        "theta_error_norm": err,
        "torque_norm": float(np.linalg.norm(tau)),
    }


def event_records(case: Case, res: HybridResponse) -> list[dict[str, Any]]:
    """The identifier's events as plain records (time, kind, rank, θ̂ before/after, V, threshold).

    Parameters
    ----------
    case, res : Case, HybridResponse
        The run.

    Examples
    --------
    >>> import balsi
    >>> case = balsi.cases.paper(horizon=3.0)
    >>> [ev["kind"] for ev in event_records(case, balsi.simulate(case))]  # doctest: +SKIP
    ['trigger']
    """
    out = []
    for ev in res.events.filter(block=case.estimator_block.name):
        info = ev.info
        out.append({
            "t": float(ev.t),
            "kind": info["kind"],
            "rank": int(info["rank"]),
            "changed": bool(info["changed"]),
            "theta_before": [float(v) for v in info["theta_before"]],
            "theta_after": [float(v) for v in info["theta_after"]],
            "V": float(info["V"]),
            "threshold": float(info["threshold"]),
            # The update's conditioning and the trigger floor (docs/method.md); inf is written as null.
            **{k: (None if isinstance(info[k], float) and not math.isfinite(info[k]) else info[k])
               for k in ("floor", "cond", "lambda_min", "sensitivity", "deferred", "misfit", "fallback") if k in info},
        })
    return out


def provenance(case: Case, options: Mapping[str, Any]) -> dict[str, Any]:
    """What reruns a result: the scenario's full TOML and digest, the command's options, versions.

    ``balsi run DIR/scenario.toml`` with the same options reproduces the run.

    Parameters
    ----------
    case : Case
        The run's case.
    options : mapping
        The command's options (everything that is not in the scenario).

    Examples
    --------
    >>> import balsi
    >>> p = provenance(balsi.cases.paper(horizon=1.0), {"dpi": 120})
    >>> sorted(p), len(p["scenario_digest"])
    (['balsi_version', 'options', 'scenario_digest', 'scenario_name', 'scenario_toml'], 64)
    """
    sc = case.scenario
    return {
        "scenario_name": sc.name,
        "scenario_digest": scenario_digest(sc),
        "scenario_toml": toml_from_scenario(sc),
        "options": dict(options),
        "balsi_version": __version__,
    }


def _settings(case: Case) -> dict[str, Any]:
    return {
        "horizon": case.horizon,
        "period": case.period,
        "solver": case.solver.to_dict(),
        "alpha": case.controller_block.alpha.tolist(),
        "beta": case.controller_block.beta.tolist(),
    }


def _common(case: Case) -> dict[str, Any]:
    return {
        "scenario": case.name,
        "theta_names": list(case.theta_names),
        "theta_true": None if case.theta_true is None else [float(v) for v in case.theta_true],
        "theta_hat0": [float(v) for v in case.theta_hat0],
        "unknown": list(case.unknown),
    }


def paper_summary(
    case: Case, res: HybridResponse, case_fixed: Case, res_fixed: HybridResponse, figures: list[str],
    options: Mapping[str, Any] | None = None,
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
    options : mapping, optional
        The command's options, recorded in ``provenance``.

    Examples
    --------
    >>> import balsi
    >>> a, b = balsi.cases.paper(horizon=1.0), balsi.cases.paper(horizon=1.0, identify=False)
    >>> s = paper_summary(a, balsi.simulate(a), b, balsi.simulate(b), [])  # doctest: +SKIP
    >>> s["scenario"], s["no_identifier"]["final_error_norm"] > 0  # doctest: +SKIP
    ('paper', True)
    """
    fixed = final_values(case_fixed, res_fixed)
    return {
        **_common(case),
        "settings": _settings(case),
        "events": event_records(case, res),
        "final": final_values(case, res),
        "no_identifier": {"final_error_norm": fixed["error_norm"], "final_torque_norm": fixed["torque_norm"]},
        "figures": list(figures),
        "provenance": provenance(case, options or {}),
    }


def run_summary(case: Case, res: HybridResponse, figures: list[str], options: Mapping[str, Any]) -> dict[str, Any]:
    """The ``summary.json`` document of ``balsi run``.

    Parameters
    ----------
    case, res : Case, HybridResponse
        The run.
    figures : list of str
        File names of the figures written.
    options : mapping
        The command's options, recorded in ``provenance``.

    Examples
    --------
    >>> import balsi
    >>> from balsi.scenario import load_scenario
    >>> case = load_scenario("pendulum").replace("simulation.horizon", 1.0).build()
    >>> s = run_summary(case, balsi.simulate(case), [], {})  # doctest: +SKIP
    >>> s["scenario"], s["identify"], len(s["final"]["theta_hat"])  # doctest: +SKIP
    ('pendulum', True, 2)
    """
    final = final_values(case, res)
    final["theta_hat"] = [float(v) for v in estimates(case, res)[:, -1]]
    return {
        **_common(case),
        "identify": case.identify,
        "description": case.scenario.description,
        "settings": _settings(case),
        "events": event_records(case, res),
        "final": final,
        "stats": {k: v if isinstance(v, str) else int(v) for k, v in res.stats.items()},
        "figures": list(figures),
        "provenance": provenance(case, options),
    }


def event_table(summary: Mapping[str, Any]) -> str:
    """The identifier's events as a fixed-width text table (true values when known).

    Parameters
    ----------
    summary : mapping
        A document of :func:`paper_summary` or :func:`run_summary`.

    Examples
    --------
    >>> s = {"theta_names": ["J"], "unknown": ["J"], "theta_true": None, "events": []}
    >>> print(event_table(s).splitlines()[0].split())
    ['t', '[s]', 'kind', 'rank', 'V', 'threshold', 'J_hat']
    """
    names = list(summary["theta_names"])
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
    if summary.get("theta_true") is not None:
        true = "  ".join(f"{summary['theta_true'][i]:>10.6f}" for i in cols)
        lines.append(f"{'true':>9}  {'':<8} {'':>4}  {'':>10}  {'':>10}  {true}")
    return "\n".join(lines)


def signal_units(case: Case) -> dict[str, str]:
    """Unit of every output signal of the case (and of V and the threshold).

    Parameters
    ----------
    case : Case
        The case.

    Examples
    --------
    >>> import balsi
    >>> u = signal_units(balsi.cases.paper(horizon=1.0))
    >>> u["q1"], u["tau2"], u["a1_hat"], u["b1_hat"]
    ('rad', 'N*m', 'kg*m^2', 'N*m')
    """
    from ..models.two_link import TwoLinkArm

    units: dict[str, str] = {}
    sliding = getattr(case.model, "prismatic_joints", ())
    for group, unit in _SIGNAL_UNITS.items():
        for i, name in enumerate(case.signals.get(group, ())):
            units[name] = _SLIDING_UNITS[group] if i < len(sliding) and sliding[i] else unit
    params = dict(getattr(case.model, "parameter_units", None) or {})
    if not params and isinstance(case.model, TwoLinkArm):
        params = _TWO_LINK_UNITS
    for p, name in zip(case.theta_names, case.signals["theta_hat"]):
        if p in params:
            units[name] = params[p]
    units["V"] = units["threshold"] = lyapunov_unit(case, units)
    return units


def lyapunov_unit(case: Case, units: Mapping[str, str]) -> str:
    """What V is measured in: a weighted sum of the squared errors, so of mixed units.

    V = ½(w_p |e1|² + w_v |e2|²) (or the backstepping ½|e1|² + ½|e2 + α e1|²) adds squared
    positions to squared velocities with plain-number weights: its terms are in rad² and
    (rad/s)² (m² and (m/s)² for a sliding joint), and V has no single unit.

    Parameters
    ----------
    case : Case
        The case.
    units : mapping
        Units of its error signals.

    Examples
    --------
    >>> import balsi
    >>> case = balsi.cases.paper(horizon=1.0)
    >>> lyapunov_unit(case, signal_units(case))
    'mixed: rad^2 and (rad/s)^2'
    """
    def squared(unit: str) -> str:
        return f"({unit})^2" if "/" in unit or "*" in unit else f"{unit}^2"

    parts = [squared(units[n]) for group in ("e_q", "e_qd") for n in case.signals[group]]
    return "mixed: " + " and ".join(dict.fromkeys(parts))  # no comma: it goes into CSV headers


def trajectory_table(case: Case, res: HybridResponse, *, units: bool = True) -> Any:
    """A pandas table of the response: time, outputs, V, the trigger threshold and event rows.

    With ``units`` the headers carry them (``t [s]``, ``q1 [rad]``, ``tau1 [N*m]``).
    An event instant appears twice, the state just before and just after the jump;
    column ``event_row`` marks those rows ``before`` and ``after`` (empty elsewhere),
    so nobody interpolates across a jump unknowingly.

    Parameters
    ----------
    case, res : Case, HybridResponse
        The run.
    units : bool
        Put units in the column names.

    Examples
    --------
    >>> import balsi
    >>> case = balsi.cases.paper(horizon=3.0)
    >>> df = trajectory_table(case, balsi.simulate(case))  # doctest: +SKIP
    >>> list(df.columns[:2]), sorted(set(df["event_row"]))  # doctest: +SKIP
    (['t [s]', 'q1 [rad]'], ['', 'after', 'before'])
    """
    import pandas as pd

    t = np.asarray(res.t, dtype=float)
    columns: dict[str, Any] = {"time": t}
    for name in res.output_labels:
        columns[name] = res.output(name)
    columns["V"] = lyapunov_trace(case, res)
    thr = threshold_trace(case, res)
    if thr is not None:
        columns["threshold"] = thr
    mark = np.full(t.size, "", dtype=object)
    for te in np.unique(res.events.times):
        rows = np.flatnonzero(t == te)
        if rows.size >= 2:
            mark[rows[0]], mark[rows[-1]] = "before", "after"
    columns[EVENT_COLUMN] = mark
    df = pd.DataFrame(columns)
    if units:
        u = {**signal_units(case), "time": "s"}
        df = df.rename(columns={c: f"{'t' if c == 'time' else c} [{u[c]}]" for c in df.columns if c in u})
    return df
