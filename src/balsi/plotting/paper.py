"""The paper's Figs. 2–8 from two simulated cases (with and without the identifier)."""

from __future__ import annotations

from typing import Any

import matplotlib.pyplot as plt
import numpy as np
from matplotlib.figure import Figure

from ..cases.case import Case
from ..cases.report import error_signals, lyapunov_trace, signal_units, threshold_trace
from ..hybrid.results import HybridResponse
from ..models.two_link import TwoLinkArm
from .run import pretty_unit

__all__ = ["paper_figures", "mark_events"]

_WITH = {"color": "tab:blue", "lw": 1.6, "label": "with identifier"}
_WITHOUT = {"color": "tab:red", "lw": 1.3, "ls": "--", "label": "without identifier"}
_EVENT_STYLE = {"trigger": {"color": "tab:orange", "ls": "-"}, "period": {"color": "tab:gray", "ls": ":"}}


def mark_events(ax: Any, res: HybridResponse, block: str = "identifier", label: bool = True) -> None:
    """Vertical lines at the identifier's events (solid: trigger, dotted: period).

    Parameters
    ----------
    ax : matplotlib.axes.Axes
        Where to draw.
    res : HybridResponse
        The simulation.
    block : str
        The identifier's block name.
    label : bool
        Add legend entries (once per kind).

    Examples
    --------
    >>> import balsi
    >>> res = balsi.simulate(balsi.cases.paper(horizon=3.0))
    >>> fig, ax = plt.subplots()
    >>> mark_events(ax, res)
    >>> len(ax.lines)
    1
    """
    seen: set[str] = set()
    for ev in res.events.filter(block=block):
        style = _EVENT_STYLE.get(ev.kind, {"color": "k", "ls": "-."})
        lab = f"{ev.kind} event" if label and ev.kind not in seen else None
        seen.add(ev.kind)
        ax.axvline(ev.t, lw=1.0, alpha=0.8, label=lab, **style)


def _legend_outside(ax: Any) -> None:
    """The axes' legend to the right of it, where it cannot cover data (constrained layout makes room)."""
    ax.legend(fontsize=8, loc="upper left", bbox_to_anchor=(1.01, 1.0), borderaxespad=0.0)


def _fig(title: str, nrows: int = 1, ncols: int = 1, size: tuple[float, float] = (10.0, 4.5)) -> tuple[Figure, Any]:
    fig, axes = plt.subplots(nrows, ncols, figsize=size, squeeze=False, constrained_layout=True)
    fig.suptitle(title)
    return fig, axes


def _estimates_figure(case: Case, res: HybridResponse) -> Figure:
    names = case.meta["theta_names"]
    true = case.meta["theta_true"]
    th = np.array([res.output(f"{p}_hat") for p in names])
    seed = np.array([TwoLinkArm.seed_theta(th[:, k]) for k in range(th.shape[1])]).T
    seed_true = TwoLinkArm.seed_theta(true)
    panels = [
        (th[i], true[i], f"${n[0]}_{n[1:]}$", f"$\\hat a_{n[1:]}$") for i, n in enumerate(names[:4])
    ] + [
        (seed[2], seed_true[2], r"$a_3^2 - a_4^2$", "seed θ₃"),
        (seed[3], seed_true[3], r"$a_3 a_4$", "seed θ₄"),
    ]
    units = ["kg·m²"] * 4 + ["(kg·m²)²"] * 2  # θ₃, θ₄ are products of two inertias
    fig, axes = _fig("Fig. 2 — parameter estimates (base parameters and the paper's θ₃, θ₄)", 2, 3, (11.0, 5.5))
    for ax, (traj, val, ylabel, _lab), unit in zip(axes.flat, panels, units):
        ax.plot(res.t, traj, color="tab:blue", lw=1.6, label="estimate")
        ax.axhline(val, color="k", lw=1.0, ls="--", label="true value")
        mark_events(ax, res)
        ax.set_ylabel(f"{ylabel} [{unit}]")
        ax.set_xlabel("time [s]")
        ax.grid(alpha=0.3)
    handles, labels = axes[0, 0].get_legend_handles_labels()
    fig.legend(handles, labels, loc="outside lower center", ncol=len(labels), fontsize=9)
    return fig


def _angles_figure(case: Case, res: HybridResponse) -> Figure:
    fig, axes = _fig("Fig. 3 — joint angles with parameter estimation")
    ax = axes[0, 0]
    for i, color in ((1, "tab:blue"), (2, "tab:green")):
        ax.plot(res.t, res.output(f"q{i}"), color=color, lw=1.6, label=f"$q_{i}$")
        ax.axhline(case.meta["q_des"][i - 1], color=color, lw=1.0, ls="--", label=f"$q_{{{i},des}}$")
    mark_events(ax, res)
    ax.set_xlabel("time [s]")
    ax.set_ylabel("joint angle [rad]")
    _legend_outside(ax)
    ax.grid(alpha=0.3)
    return fig


def _torque_figure(res: HybridResponse) -> Figure:
    fig, axes = _fig("Fig. 4 — control torques with parameter estimation")
    ax = axes[0, 0]
    ax.plot(res.t, res.output("tau1"), color="tab:blue", lw=1.6, label=r"$\tau_1$")
    ax.plot(res.t, res.output("tau2"), color="tab:green", lw=1.6, label=r"$\tau_2$")
    mark_events(ax, res)
    ax.set_xlabel("time [s]")
    ax.set_ylabel("torque [N·m]")
    _legend_outside(ax)
    ax.grid(alpha=0.3)
    return fig


def _phase_figure(joint: int, res: HybridResponse, res_fixed: HybridResponse, number: int) -> Figure:
    title = f"Fig. {number} — phase portrait of joint {joint}, with and without the identifier"
    fig, axes = _fig(title, size=(9.6, 5.6))
    ax = axes[0, 0]
    for r, style in ((res_fixed, _WITHOUT), (res, _WITH)):
        ax.plot(r.output(f"e_q{joint}"), r.output(f"e_qd{joint}"), **style)
    ax.plot(res.output(f"e_q{joint}")[0], res.output(f"e_qd{joint}")[0], "ko", ms=5, label="start")
    updates = res.events.filter(block="identifier")
    if len(updates):
        k = int(np.flatnonzero(res.t == updates[0].t)[0])
        ax.plot(res.output(f"e_q{joint}")[k], res.output(f"e_qd{joint}")[k], "D", color="tab:orange", ms=6,
                label=f"first update, t = {updates[0].t:.2f} s\n(the runs coincide until then)")
    ax.plot(0.0, 0.0, "k+", ms=12, mew=2, label="origin")
    ax.set_xlabel(f"$q_{joint} - q_{{{joint},des}}$ [rad]")
    ax.set_ylabel(f"$\\dot q_{joint} - \\dot q_{{{joint},des}}$ [rad/s]")
    _legend_outside(ax)
    ax.grid(alpha=0.3)
    return fig


def _lyapunov_label(case: Case) -> str:
    """V's formula with the case's own weights, and its (mixed) units."""
    unit = pretty_unit(signal_units(case)["V"])
    wp, wv = (getattr(case.lyapunov, k, None) for k in ("position_weight", "velocity_weight"))
    if wp is None or wv is None:
        return f"V [{unit}]"
    a, b = ("" if w == 1 else f"{w:g}" for w in (wp, wv))
    return rf"$V = \frac{{1}}{{2}}({a}|e_1|^2 + {b}|e_2|^2)$ [{unit}]"


def _lyapunov_figure(case: Case, res: HybridResponse, case_fixed: Case, res_fixed: HybridResponse) -> Figure:
    fig, axes = _fig("Fig. 7 — Lyapunov function V and the regulation trigger's threshold")
    ax = axes[0, 0]
    floor = 1e-16
    ax.semilogy(res_fixed.t, np.maximum(lyapunov_trace(case_fixed, res_fixed), floor), **_WITHOUT)
    ax.semilogy(res.t, np.maximum(lyapunov_trace(case, res), floor), **_WITH)
    thr = threshold_trace(case, res)
    if thr is not None:
        ax.semilogy(res.t, np.maximum(thr, floor), color="tab:purple", lw=1.2, drawstyle="steps-post",
                    label="trigger threshold $V(\\tau_i) + a(e(\\tau_i))$")
    mark_events(ax, res)
    ax.set_xlabel("time [s]")
    ax.set_ylabel(_lyapunov_label(case))
    _legend_outside(ax)  # the axis limits are matplotlib's: they hold every plotted point
    ax.grid(alpha=0.3, which="both")
    return fig


def _errors_figure(case: Case, res: HybridResponse) -> Figure:
    e = error_signals(case, res)
    title = "Fig. 8 — tracking errors and their time derivatives, with parameter estimation"
    fig, axes = _fig(title, 2, 1, (10.0, 6.2))
    for k, color in ((1, "tab:blue"), (2, "tab:green")):
        axes[0, 0].plot(res.t, e[k - 1], color=color, lw=1.6, label=f"$q_{k} - q_{{{k},des}}$")
        axes[1, 0].plot(res.t, e[1 + k], color=color, lw=1.6, label=f"$\\dot q_{k} - \\dot q_{{{k},des}}$")
    for ax, unit, title in ((axes[0, 0], "rad", "(a) tracking errors $e_1$"),
                            (axes[1, 0], "rad/s", "(b) their derivatives $e_2$")):
        mark_events(ax, res, label=ax is axes[0, 0])
        ax.set_title(title, fontsize=10)
        ax.set_ylabel(f"error [{unit}]")
        ax.grid(alpha=0.3)
        _legend_outside(ax)
    axes[1, 0].set_xlabel("time [s]")
    return fig


def paper_figures(
    case: Case, res: HybridResponse, case_fixed: Case, res_fixed: HybridResponse
) -> dict[str, Figure]:
    """The paper's Figs. 2–8, keyed by file stem.

    Parameters
    ----------
    case, res : Case, HybridResponse
        The run with the identifier.
    case_fixed, res_fixed : Case, HybridResponse
        The run with θ̂ = θ̂0 throughout.

    Returns
    -------
    dict of str to matplotlib.figure.Figure

    Examples
    --------
    >>> import balsi
    >>> from balsi.cases import paper
    >>> a, b = paper(horizon=3.0), paper(identify=False, horizon=3.0)
    >>> figs = paper_figures(a, balsi.simulate(a), b, balsi.simulate(b))
    >>> sorted(figs)[:2]
    ['fig2_estimates', 'fig3_joint_angles']
    >>> plt.close("all")
    """
    return {
        "fig2_estimates": _estimates_figure(case, res),
        "fig3_joint_angles": _angles_figure(case, res),
        "fig4_torques": _torque_figure(res),
        "fig5_phase_joint1": _phase_figure(1, res, res_fixed, 5),
        "fig6_phase_joint2": _phase_figure(2, res, res_fixed, 6),
        "fig7_lyapunov": _lyapunov_figure(case, res, case_fixed, res_fixed),
        "fig8_errors": _errors_figure(case, res),
    }
