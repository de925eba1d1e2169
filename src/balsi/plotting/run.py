"""The generic figures of ``balsi run``: errors, torques, estimates against truth, V and its threshold.

They work for any :class:`~balsi.scenario.Case` (any number of joints and parameters,
true parameters known or not); the identifier's events are marked on every time axis.
"""

from __future__ import annotations

import math
from typing import Any

import matplotlib.pyplot as plt
import numpy as np
from matplotlib.figure import Figure

from ..cases.report import error_signals, estimates, lyapunov_trace, signal_units, threshold_trace
from ..hybrid.results import HybridResponse
from ..scenario.case import Case

__all__ = ["run_figures", "mark_identifier_events", "pretty_unit", "MIN_ESTIMATE_SPAN"]

_EVENT_STYLE = {"trigger": {"color": "tab:orange", "ls": "-"}, "period": {"color": "tab:gray", "ls": ":"}}


def mark_identifier_events(ax: Any, case: Case, res: HybridResponse, label: bool = True) -> None:
    """Vertical lines at the identifier's events (solid: trigger, dotted: period).

    Parameters
    ----------
    ax : matplotlib.axes.Axes
        Where to draw.
    case, res : Case, HybridResponse
        The run.
    label : bool
        Add one legend entry per kind.

    Examples
    --------
    >>> import balsi
    >>> case = balsi.cases.paper(horizon=3.0)
    >>> fig, ax = plt.subplots()
    >>> mark_identifier_events(ax, case, balsi.simulate(case))  # doctest: +SKIP
    >>> len(ax.lines)  # doctest: +SKIP
    1
    >>> plt.close(fig)
    """
    seen: set[str] = set()
    for ev in res.events.filter(block=case.estimator_block.name):
        style = _EVENT_STYLE.get(ev.kind, {"color": "k", "ls": "-."})
        lab = f"{ev.kind} event" if label and ev.kind not in seen else None
        ax.axvline(ev.t, lw=1.0, alpha=0.8, label=lab, **style)
        seen.add(ev.kind)


def _axes(n: int, title: str, height: float = 2.2) -> tuple[Figure, np.ndarray]:
    fig, axes = plt.subplots(n, 1, figsize=(8.0, 1.0 + height * n), sharex=True, squeeze=False, constrained_layout=True)
    fig.suptitle(title)
    return fig, axes[:, 0]


def _errors_figure(case: Case, res: HybridResponse, units: dict[str, str]) -> Figure:
    e = error_signals(case, res)
    n = len(case.signals["e_q"])
    fig, axes = _axes(2, f"{case.name}: tracking errors e1 = q − q_des, e2 = q̇ − q̇_des")
    panels = ((axes[0], range(n), case.signals["e_q"], "e1"), (axes[1], range(n, 2 * n), case.signals["e_qd"], "e2"))
    for ax, rows, names, symbol in panels:
        for k, name in zip(rows, names):
            ax.plot(res.t, e[k], lw=1.4, label=name)
        mark_identifier_events(ax, case, res)
        ax.axhline(0.0, color="k", lw=0.6)
        ax.set_ylabel(f"{symbol} [{pretty_unit(units[names[0]])}]")
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8, loc="best", ncol=min(4, n + 2))
    axes[-1].set_xlabel("time [s]")
    return fig


def _torques_figure(case: Case, res: HybridResponse, units: dict[str, str]) -> Figure:
    fig, axes = _axes(1, f"{case.name}: control torques", height=3.0)
    ax = axes[0]
    for name in case.signals["tau"]:
        ax.plot(res.t, res.output(name), lw=1.4, label=name)
    mark_identifier_events(ax, case, res)
    ax.set_ylabel(f"torque [{pretty_unit(units[case.signals['tau'][0]])}]")
    ax.set_xlabel("time [s]")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8, loc="best")
    return fig


#: The smallest y-range of an estimate's panel, as a share of the largest value among the
#: parameters of its unit: a change far below the scale of its kind is drawn as what it is.
MIN_ESTIMATE_SPAN = 0.02


def _scales(case: Case, th: np.ndarray, units: dict[str, str], shown: list[str]) -> dict[str, float]:
    """The largest magnitude (estimates, truth, initial guess) among the shown parameters of each unit."""
    out: dict[str, float] = {}
    for i, hat in enumerate(case.signals["theta_hat"]):
        if case.theta_names[i] not in shown:
            continue
        values = [np.max(np.abs(th[i])), abs(case.theta_hat0[i])]
        if case.theta_true is not None:
            values.append(abs(case.theta_true[i]))
        key = units.get(hat, hat)  # without a unit, a parameter is its own kind
        out[key] = max(out.get(key, 0.0), *map(float, values))
    return out


def _floor_span(ax: Any, scale: float) -> None:
    lo, hi = ax.get_ylim()
    span = MIN_ESTIMATE_SPAN * scale
    if scale > 0 and hi - lo < span:
        mid = 0.5 * (lo + hi)
        ax.set_ylim(mid - span / 2, mid + span / 2)


def _estimates_figure(case: Case, res: HybridResponse, units: dict[str, str]) -> Figure:
    th = estimates(case, res)
    names = list(case.theta_names)
    shown = list(case.unknown) or names
    cols = min(3, len(shown))
    rows = math.ceil(len(shown) / cols)
    fig, axes = plt.subplots(rows, cols, figsize=(3.6 * cols + 0.8, 2.6 * rows + 0.8), squeeze=False,
                             constrained_layout=True)
    truth = "against the true values" if case.theta_true is not None else "(true values unknown)"
    fig.suptitle(f"{case.name}: estimates of the unknown parameters {truth}")
    scales = _scales(case, th, units, shown)
    for ax, p in zip(axes.flat, shown):
        i = names.index(p)
        hat = case.signals["theta_hat"][i]
        ax.plot(res.t, th[i], color="tab:blue", lw=1.5, label="estimate")
        if case.theta_true is not None:
            ax.axhline(case.theta_true[i], color="k", lw=1.0, ls="--", label="true value")
        ax.axhline(case.theta_hat0[i], color="tab:green", lw=0.8, ls="-.", label="initial estimate")
        mark_identifier_events(ax, case, res, label=False)
        unit = units.get(hat)
        ax.set_title(p, fontsize=10)
        ax.set_ylabel(f"{p} [{pretty_unit(unit)}]" if unit else p)
        ax.set_xlabel("time [s]")
        ax.grid(alpha=0.3)
        ax.ticklabel_format(axis="y", useOffset=False)  # an offset makes tiny changes look like jumps
        _floor_span(ax, scales[units.get(hat, hat)])
    for ax in list(axes.flat)[len(shown):]:
        ax.set_visible(False)
    axes.flat[0].legend(fontsize=8, loc="best")
    return fig


def pretty_unit(unit: str | None) -> str:
    """A unit as the figures show it.

    Parameters
    ----------
    unit : str or None
        A unit as the CSV headers write it.

    Examples
    --------
    >>> pretty_unit("kg*m^2")
    'kg·m²'
    """
    text = unit or ""
    for plain, shown in (("^2", "²"), ("^3", "³"), ("*", "·")):
        text = text.replace(plain, shown)
    return text


def _lyapunov_figure(case: Case, res: HybridResponse, units: dict[str, str]) -> Figure:
    fig, axes = _axes(1, f"{case.name}: the trigger's V(θ̂, e) and its threshold V(τ) + a(e(τ))", height=3.0)
    ax = axes[0]
    V = lyapunov_trace(case, res)
    positive = bool(np.all(V > 0))
    ax.plot(res.t, V, color="tab:blue", lw=1.5, label="V")
    thr = threshold_trace(case, res)
    if thr is not None:
        ax.plot(res.t, thr, color="tab:red", lw=1.2, ls="--", label="threshold")
        positive = positive and bool(np.all(thr > 0))
    mark_identifier_events(ax, case, res)
    if positive:
        ax.set_yscale("log")
    ax.set_ylabel(f"V [{pretty_unit(units['V'])}]")  # a weighted sum of squared errors
    ax.set_xlabel("time [s]")
    ax.grid(alpha=0.3, which="both")
    ax.legend(fontsize=8, loc="best")
    return fig


def run_figures(case: Case, res: HybridResponse) -> dict[str, Figure]:
    """The figures of one run, by file stem.

    ``errors`` (e1, e2), ``torques``, ``estimates`` (the unknown parameters, with the true
    values when known and the initial estimate) and ``lyapunov`` (V with the trigger
    threshold, log scale when positive); events are marked on each.

    Parameters
    ----------
    case, res : Case, HybridResponse
        The run.

    Examples
    --------
    >>> import balsi
    >>> from balsi.scenario import load_scenario
    >>> case = load_scenario("pendulum").replace("simulation.horizon", 1.0).build()
    >>> figs = run_figures(case, balsi.simulate(case))  # doctest: +SKIP
    >>> sorted(figs)  # doctest: +SKIP
    ['errors', 'estimates', 'lyapunov', 'torques']
    >>> for f in figs.values(): plt.close(f)  # doctest: +SKIP
    """
    units = signal_units(case)
    return {
        "errors": _errors_figure(case, res, units),
        "torques": _torques_figure(case, res, units),
        "estimates": _estimates_figure(case, res, units),
        "lyapunov": _lyapunov_figure(case, res, units),
    }
