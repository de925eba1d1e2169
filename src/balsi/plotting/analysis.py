"""Figures of the analysis tools: sweeps, gain tuning maps, stability maps, baselines."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

import matplotlib.colors as mcolors
import matplotlib.pyplot as plt
import matplotlib.ticker as mticker
import numpy as np
import pandas as pd
from matplotlib.figure import Figure

__all__ = ["sweep_figures", "tuning_map_figure", "pareto_figure", "stability_figure", "comparison_figure"]

_FLOOR = 1e-16
_CELL_COLORS = ("tab:blue", "tab:orange", "tab:green", "tab:red", "tab:purple", "tab:brown")

_AXIS_LABELS = {
    "alpha": "α [1/s]",
    "beta": "β [1/s]",
    "period": "T [s]",
    "margin": "trigger margin c",
    "noise": "angle noise RMS [rad]",
    "noise_rate": "rate noise RMS [rad/s]",
    "gamma": "relaxation γ",
    "scale_all": "scale of θ̂0",
}


def _cell_label(settings: Mapping[str, Any]) -> str:
    return ", ".join(f"{_AXIS_LABELS.get(k, k).split(' [')[0]} = {v:g}" if isinstance(v, float) else
                     f"{_AXIS_LABELS.get(k, k).split(' [')[0]} = {v}" for k, v in settings.items())


def _matches(column: Any, value: Any) -> np.ndarray:
    """Rows of a table column equal to a grid cell's value (numbers to rounding, text exactly)."""
    numbers = pd.to_numeric(column, errors="coerce").to_numpy(dtype=float)
    if isinstance(value, float):
        return np.isclose(numbers, value)
    return (column.astype(str) == str(value)).to_numpy()


#: Table columns that count something: their colour bars have whole-number ticks.
_COUNT_COLUMNS = frozenset({"n_updates", "n_events", "final_rank"})


def _wrap(title: str, fig: Figure, fontsize: float = 12.0) -> str:
    """The title broken into lines that fit the figure's width (a long one is cut off otherwise)."""
    import textwrap

    # An average character of the default sans-serif font is about 0.55 em wide; mathtext is shorter
    # than its source, so counting source characters errs on the safe side.
    width = int(fig.get_figwidth() * 72.0 / (0.55 * fontsize))
    return "\n".join(textwrap.wrap(title, width=max(width, 20), break_on_hyphens=False))


def _log_bins(values: np.ndarray, n: int = 30) -> np.ndarray:
    v = values[np.isfinite(values)]
    if v.size == 0:
        return np.logspace(-16, 0, n)
    lo, hi = np.log10(max(v.min(), _FLOOR)), np.log10(max(v.max(), _FLOOR))
    if hi - lo < 2.0:  # at least two decades, so the axis shows major ticks only
        mid = 0.5 * (lo + hi)
        lo, hi = mid - 1.0, mid + 1.0
    return np.logspace(lo, hi, n)


def sweep_figures(table: Any, summary: Mapping[str, Any]) -> dict[str, Figure]:
    """Summary figures of a sweep: distributions of the final errors and update counts.

    ``sweep_summary``: histograms of the final relative parameter error and the final
    tracking error (log axes) and a bar chart of update counts, one colour per grid
    cell (up to six). ``sweep_band`` (with a one-axis grid of two or more values): median
    and 5–95 % band of both final errors against the grid axis.

    Parameters
    ----------
    table : pandas.DataFrame
        The sweep's rows.
    summary : dict
        :func:`balsi.analysis.summarise` of the table.

    Returns
    -------
    dict of str to matplotlib.figure.Figure

    Examples
    --------
    >>> import pandas as pd
    >>> from balsi.analysis import SweepDesign, summarise
    >>> t = pd.DataFrame({"run_id": [0, 1], "status": ["ok", "ok"], "error": ["", ""], "noise.angle": [0.0, 0.01],
    ...                   "final_param_error": [1e-9, 1e-3], "final_error": [1e-6, 1e-2], "n_updates": [1, 3],
    ...                   "first_trigger_time": [1.0, 0.5]})
    >>> grid = SweepDesign(n=1, vary={"noise.angle": "values(0.0, 0.01)"})  # a one-axis grid
    >>> sorted(sweep_figures(t, summarise(t, grid)))
    ['sweep_band', 'sweep_summary']
    """
    ok = table[table["status"] == "ok"]
    axes_names = list(summary.get("axes", []))
    groups: list[tuple[str, Any]] = []
    cells = summary.get("cells", [])
    if axes_names and 1 < len(cells) <= len(_CELL_COLORS):
        for cell in cells:
            mask = np.ones(len(ok), dtype=bool)
            for a, v in cell["settings"].items():
                mask &= _matches(ok[a], v)
            groups.append((_cell_label(cell["settings"]), ok[mask]))
    else:
        groups.append(("all runs", ok))
    overall = summary["overall"]
    tol = float(summary.get("tolerance", 1e-6))

    fig, axes = plt.subplots(1, 3, figsize=(14.0, 4.6), constrained_layout=True)
    fig.suptitle(
        f"Sweep of {overall['n_runs']} runs ({overall['n_failed']} failed): final errors and parameter updates"
    )
    perr = np.maximum(ok["final_param_error"].to_numpy(dtype=float), _FLOOR)
    ferr = np.maximum(ok["final_error"].to_numpy(dtype=float), _FLOOR)
    for ax, col, bins, xlabel, title in (
        (axes[0], "final_param_error", _log_bins(perr), r"final $|\hat\theta_u - \theta_u| \,/\, |\theta_u|$",
         "(a) final relative parameter error"),
        (axes[1], "final_error", _log_bins(ferr), r"final tracking error $|e(t_{end})|$ [rad, rad/s]",
         "(b) final tracking error"),
    ):
        for k, (label, frame) in enumerate(groups):
            vals = np.maximum(frame[col].to_numpy(dtype=float), _FLOOR)
            vals = vals[np.isfinite(vals)]  # NaN: not known (an FMU plant's true θ), not plotted
            ax.hist(vals, bins=bins, histtype="step" if len(groups) > 1 else "bar", lw=1.8,
                    color=_CELL_COLORS[k % len(_CELL_COLORS)], alpha=1.0 if len(groups) > 1 else 0.8, label=label)
        ax.set_xscale("log")
        ax.xaxis.set_minor_formatter(mticker.NullFormatter())
        ax.set_xlabel(xlabel)
        ax.set_ylabel("number of runs")
        ax.yaxis.set_major_locator(mticker.MaxNLocator(integer=True))
        ax.set_title(title)
        ax.grid(alpha=0.3)
    tol_line = axes[0].axvline(tol, color="k", ls="--", lw=1.2, label=f"tolerance {tol:g}")
    ax = axes[2]
    counts_all = sorted({int(v) for v in ok["n_updates"].dropna()}) or [0]
    width = 0.8 / len(groups)
    for k, (label, frame) in enumerate(groups):
        vc = frame["n_updates"].dropna().astype(int).value_counts()
        heights = [int(vc.get(c, 0)) for c in counts_all]
        ax.bar(np.arange(len(counts_all)) + (k - (len(groups) - 1) / 2) * width, heights, width=width,
               color=_CELL_COLORS[k % len(_CELL_COLORS)], label=label)
    ax.set_xticks(np.arange(len(counts_all)), [str(c) for c in counts_all])
    ax.set_xlabel("updates that changed θ̂")
    ax.set_ylabel("number of runs")
    ax.yaxis.set_major_locator(mticker.MaxNLocator(integer=True))  # counts of runs are whole numbers
    ax.set_title("(c) number of parameter updates")
    ax.grid(alpha=0.3, axis="y")
    if len(groups) > 1:  # one legend of the grid cells for the figure, below the panels (never on a bar)
        handles, labels = axes[2].get_legend_handles_labels()
        fig.legend(handles + [tol_line], labels + [tol_line.get_label()], loc="outside lower center",
                   ncol=min(len(groups) + 1, 3), fontsize=8)
    else:
        axes[0].legend(fontsize=8)
    figs = {"sweep_summary": fig}

    if len(axes_names) == 1 and len(cells) >= 2 and all(isinstance(c["settings"][axes_names[0]], float) for c in cells):
        axis = axes_names[0]
        xs = np.array([c["settings"][axis] for c in cells])
        fig2, (b1, b2) = plt.subplots(1, 2, figsize=(12.0, 4.6), constrained_layout=True)
        fig2.suptitle(f"Error band over {_AXIS_LABELS.get(axis, axis)}: median, 5–95 % band and maximum")
        for ax, key, ylabel in ((b1, "final_param_error", r"final $|\hat\theta_u - \theta_u| / |\theta_u|$"),
                                (b2, "final_error", r"final $|e(t_{end})|$ [rad, rad/s]")):
            med = np.array([max(c[key]["median"], _FLOOR) for c in cells])
            lo = np.array([max(c[key]["p05"], _FLOOR) for c in cells])
            hi = np.array([max(c[key]["p95"], _FLOOR) for c in cells])
            mx = np.array([max(c[key]["max"], _FLOOR) for c in cells])
            ax.fill_between(xs, lo, hi, color="tab:blue", alpha=0.25, label="5–95 % of runs")
            ax.plot(xs, med, "o-", color="tab:blue", lw=1.8, label="median")
            ax.plot(xs, mx, "v", color="tab:red", label="maximum")
            ax.set_yscale("log")
            ax.set_xlabel(_AXIS_LABELS.get(axis, axis))
            ax.set_ylabel(ylabel)
            ax.grid(alpha=0.3, which="both")
            ax.legend(fontsize=8)
        figs["sweep_band"] = fig2
    return figs


def tuning_map_figure(
    table: Any,
    x: str,
    y: str,
    panels: Sequence[tuple[str, str, str]],
    *,
    title: str,
    marks: Sequence[tuple[float, float, str, str]] = (),
    log_axes: bool = True,
    ncols: int = 4,
) -> Figure:
    """Heat maps of several metrics over a two-parameter grid.

    Parameters
    ----------
    table : pandas.DataFrame
        One row per grid point with columns ``x``, ``y`` and the metrics.
    x, y : str
        Grid columns.
    panels : sequence of (column, title, colour-bar label)
        What to draw, one panel each.
    title : str
        Figure title.
    marks : sequence of (x, y, marker, label)
        Points to mark on every panel (the default and the recommended setting).
    log_axes : bool
        Logarithmic x and y axes.
    ncols : int
        Panels per row.

    Examples
    --------
    >>> import pandas as pd
    >>> t = pd.DataFrame({"alpha": [1.0, 2.0, 1.0, 2.0], "beta": [1.0, 1.0, 2.0, 2.0], "iae": [3.0, 2.0, 2.0, 1.5]})
    >>> fig = tuning_map_figure(t, "alpha", "beta", [("iae", "integral error", "rad·s")], title="demo", ncols=1)
    >>> len(fig.axes)  # the panel and its colour bar
    2
    """
    xs = np.sort(table[x].unique().astype(float))
    ys = np.sort(table[y].unique().astype(float))
    nrows = int(np.ceil(len(panels) / ncols))
    fig, axes = plt.subplots(nrows, ncols, figsize=(4.1 * ncols, 3.6 * nrows), squeeze=False, constrained_layout=True)
    fig.suptitle(title)

    def edges(v: np.ndarray) -> np.ndarray:
        if v.size == 1:
            return np.array([v[0] * 0.8, v[0] * 1.25]) if log_axes else np.array([v[0] - 0.5, v[0] + 0.5])
        if log_axes:
            lv = np.log(v)
            mid = 0.5 * (lv[1:] + lv[:-1])
            return np.exp(np.concatenate([[lv[0] - (mid[0] - lv[0])], mid, [lv[-1] + (lv[-1] - mid[-1])]]))
        mid = 0.5 * (v[1:] + v[:-1])
        return np.concatenate([[v[0] - (mid[0] - v[0])], mid, [v[-1] + (v[-1] - mid[-1])]])

    ex, ey = edges(xs), edges(ys)
    for k, (col, ptitle, clabel) in enumerate(panels):
        ax = axes.flat[k]
        grid = np.full((ys.size, xs.size), np.nan)
        for _, r in table.iterrows():
            i = int(np.argmin(np.abs(ys - float(r[y]))))
            j = int(np.argmin(np.abs(xs - float(r[x]))))
            grid[i, j] = float(r[col]) if r[col] is not None else np.nan
        finite = grid[np.isfinite(grid)]
        cmap = plt.get_cmap("viridis").with_extremes(bad="lightgray")
        norm: mcolors.Normalize | None = None
        if col in ("lin_abscissa", "lin_abscissa_theta0") and finite.size and finite.min() < 0 < finite.max():
            norm = mcolors.TwoSlopeNorm(vcenter=0.0, vmin=finite.min(), vmax=finite.max())
            cmap = plt.get_cmap("RdBu_r").with_extremes(bad="lightgray")
        constant = finite.size > 0 and bool(np.all(finite == finite[0]))
        if constant:  # one value everywhere: say so, rather than a colour bar of made-up steps
            norm = mcolors.Normalize(vmin=finite[0] - 0.5, vmax=finite[0] + 0.5)
            ptitle = f"{ptitle}: {finite[0]:.4g} at every point"
        mesh = ax.pcolormesh(ex, ey, np.ma.masked_invalid(grid), cmap=cmap, norm=norm, shading="flat")
        cb = fig.colorbar(mesh, ax=ax)
        cb.set_label(clabel, fontsize=8)
        if constant:
            cb.set_ticks([float(finite[0])])
        elif col in _COUNT_COLUMNS:
            cb.locator = mticker.MaxNLocator(integer=True)
            cb.update_ticks()
        for i in range(ys.size):  # print the values: readable without the colour bar
            for j in range(xs.size):
                v = grid[i, j]
                txt = "n/a" if not np.isfinite(v) else (f"{v:.0f}" if abs(v) >= 100 else f"{v:.2g}")
                ax.text(xs[j], ys[i], txt, ha="center", va="center", fontsize=6, color="k",
                        bbox={"boxstyle": "round,pad=0.1", "fc": "white", "ec": "none", "alpha": 0.55})
        for mx, my, marker, label in marks:
            ax.plot(mx, my, marker, ms=13, mfc="none", mew=2.2, color="magenta" if marker == "*" else "k",
                    label=label)
        if log_axes:
            ax.set_xscale("log")
            ax.set_yscale("log")
        ax.set_xticks(xs, [f"{v:g}" for v in xs], fontsize=7, rotation=45)
        ax.set_yticks(ys, [f"{v:g}" for v in ys], fontsize=7)
        ax.minorticks_off()
        ax.set_xlabel(_AXIS_LABELS.get(x, x))
        ax.set_ylabel(_AXIS_LABELS.get(y, y))
        ax.set_title(ptitle, fontsize=10)
    if marks:  # one legend for the figure, outside the panels
        handles, labels = axes.flat[0].get_legend_handles_labels()
        fig.legend(handles, labels, loc="outside lower center", ncol=len(marks), fontsize=9)
    for ax in list(axes.flat)[len(panels):]:
        ax.set_visible(False)
    return fig


def pareto_figure(table: Any, front: Any, recommended: Any, default: Any, *, speed: str = "settling_time",
                  effort: str = "peak_torque") -> Figure:
    """Speed against torque over the (α, β) grid, with the Pareto front and the choice.

    Parameters
    ----------
    table : pandas.DataFrame
        The (α, β) rows with ``speed``, ``effort``, ``lin_damping``.
    front : array_like of bool
        Pareto-optimal rows.
    recommended, default : dict or pandas.Series, optional
        Rows (``alpha``, ``beta``, metrics) to mark (None: not marked).
    speed, effort : str
        The two objective columns.

    Examples
    --------
    >>> import pandas as pd
    >>> t = pd.DataFrame({"alpha": [1.0, 2.0], "beta": [1.0, 1.0], "settling_time": [5.0, 3.0],
    ...                   "peak_torque": [45.0, 50.0], "lin_damping": [0.7, 0.8]})
    >>> pareto_figure(t, [True, True], t.iloc[1], t.iloc[0]).axes[0].get_xlabel()
    'settling time of |e| to 2 % of $|e(0)|$ [s]'
    """
    fig, ax = plt.subplots(figsize=(9.0, 7.0), constrained_layout=True)
    fig.suptitle("Speed against torque over the (α, β) grid: Pareto front and recommended gains")
    ts = table[speed].to_numpy(dtype=float)
    pk = table[effort].to_numpy(dtype=float)
    damp = table["lin_damping"].to_numpy(dtype=float)
    front = np.asarray(front, dtype=bool)
    sc = ax.scatter(ts, pk, c=damp, cmap="viridis", vmin=0.0, vmax=1.0, s=40, edgecolor="k", lw=0.4,
                    label="grid point (colour: damping ζ)")
    fig.colorbar(sc, ax=ax).set_label("linearised damping ratio ζ (θ̂ = θ)")
    order = np.argsort(ts[front])
    ax.plot(ts[front][order], pk[front][order], "-", color="tab:red", lw=2.0, label="Pareto front", zorder=0)
    ax.plot([], [], " ", label="red labels: α, β on the front (either order:\nscalar gains enter as α + β and 1 + αβ)")
    marks: list[tuple[float, float, float]] = []  # (x, y, marker radius in points) of the big markers
    if default is not None:
        ax.plot(default[speed], default[effort], "o", ms=14, mfc="none", mew=2.0, color="k",
                label=f"default α = {default['alpha']:g}, β = {default['beta']:g}")
        marks.append((float(default[speed]), float(default[effort]), 8.0))
    if recommended is not None:
        ax.plot(recommended[speed], recommended[effort], "*", ms=20, color="magenta", mec="k",
                label=f"recommended α = {recommended['alpha']:g}, β = {recommended['beta']:g}")
        marks.append((float(recommended[speed]), float(recommended[effort]), 11.0))
    ax.set_xlabel("settling time of |e| to 2 % of $|e(0)|$ [s]")
    ax.set_ylabel(r"peak torque $\max_i |\tau_i|$ [N·m]")
    ax.grid(alpha=0.3)
    handles, labels = ax.get_legend_handles_labels()
    fig.legend(handles, labels, loc="outside lower center", ncol=3, fontsize=8)  # off the data
    _label_front(fig, ax, table[front].sort_values(speed), speed, effort, np.column_stack([ts, pk]), marks)
    return fig


def _label_front(fig: Figure, ax: Any, rows: Any, speed: str, effort: str, points: np.ndarray,
                 marks: Sequence[tuple[float, float, float]]) -> None:
    """Label front points with "α, β", each where its box clears every marker and earlier label.

    Scalar gains give (α, β) and (β, α) the same point, so a point is labelled once. Candidate
    offsets are tried in turn; a label that fits nowhere is left out (its point stays marked).
    """
    fig.canvas.draw()  # the layout is final: display positions of markers and label boxes hold
    px = fig.dpi / 72.0
    finite = np.all(np.isfinite(points), axis=1)
    obstacles = [(c, 5.0 * px) for c in ax.transData.transform(points[finite])]  # s=40 scatter markers
    obstacles += [(ax.transData.transform((x, y)), r * px) for x, y, r in marks]
    boxes: list[Any] = []
    offsets = ((9, 7), (9, -15), (-9, 7), (-9, -15), (14, -4), (-14, -4), (0, 14), (0, -20), (18, 16), (18, -24))
    seen: set[tuple[float, float]] = set()
    for _, r in rows.iterrows():
        a, b = sorted((float(r["alpha"]), float(r["beta"])))
        key = (round(float(r[speed]), 9), round(float(r[effort]), 9))
        if key in seen or not np.isfinite(key).all():
            continue
        seen.add(key)
        for dx, dy in offsets:
            ann = ax.annotate(f"{b:.3g}, {a:.3g}", (r[speed], r[effort]), fontsize=8, xytext=(dx, dy),
                              textcoords="offset points", color="tab:red",
                              ha="left" if dx > 0 else ("right" if dx < 0 else "center"), va="center")
            ann.set_in_layout(False)
            box = ann.get_window_extent().expanded(1.05, 1.1)
            clear = all(
                not (box.x0 - rad < c[0] < box.x1 + rad and box.y0 - rad < c[1] < box.y1 + rad)
                for c, rad in obstacles
            ) and not any(box.overlaps(o) for o in boxes) and ax.get_window_extent().contains(box.x0, box.y0) \
                and ax.get_window_extent().contains(box.x1, box.y1)
            if clear:
                boxes.append(box)
                break
            ann.remove()


def stability_figure(maps: Sequence[Any], box: tuple[float, float] | None = (0.3, 1.0)) -> Figure:
    """Spectral abscissa of the non-adaptive loop over scalings of θ̂ (one panel per map).

    Each panel shows max Re λ (blue: stable, red: unstable), the stability boundary
    (solid), the model-based indicator λ_min(M(q_des, θ̂)) = 0 (dashed) and the true θ.

    Parameters
    ----------
    maps : sequence of StabilityMap
    box : (float, float), optional
        A range of scalings to outline on both axes (the sweeps' under-estimation range).

    Examples
    --------
    >>> from balsi.analysis import stability_map
    >>> from balsi.scenario import load_scenario
    >>> m = stability_map(load_scenario("paper").build(), x_group=("a1",), y_group=("a2",), x_scales=[0.5, 1.0, 1.5],
    ...                   y_scales=[0.5, 1.0, 1.5])
    >>> fig = stability_figure([m])
    >>> fig.axes[0].get_title()
    'stable at 5 of 9 grid points'
    """
    fig, axes = plt.subplots(1, len(maps), figsize=(6.4 * len(maps), 5.2), squeeze=False, constrained_layout=True)
    fig.suptitle("Non-adaptive loop (θ̂ held) linearised at the set-point: spectral abscissa max Re λ")
    for ax, m in zip(axes.flat, maps):
        a = np.ma.masked_invalid(m.abscissa)
        lo = float(np.nanmin(m.abscissa)) if np.isfinite(m.abscissa).any() else -1.0
        hi = float(np.nanmax(m.abscissa)) if np.isfinite(m.abscissa).any() else 1.0
        lo, hi = min(lo, -1e-3), max(hi, 1e-3)  # both colour ranges used fully, white at 0
        mesh = ax.pcolormesh(m.x_scales, m.y_scales, a, cmap="RdBu_r", shading="nearest",
                             norm=mcolors.TwoSlopeNorm(vcenter=0.0, vmin=lo, vmax=hi))
        cb = fig.colorbar(mesh, ax=ax)
        cb.set_label("max Re λ [1/s]  (< 0: stable)")
        # The two-slope norm stretches each side differently: nice ticks on each side of 0.
        neg = [v for v in mticker.MaxNLocator(4).tick_values(lo, 0.0) if lo <= v < 0.0]
        pos = [v for v in mticker.MaxNLocator(5).tick_values(0.0, hi) if 0.0 < v <= hi]
        cb.set_ticks(neg + [0.0] + pos)
        cb.ax.yaxis.set_major_formatter(mticker.FormatStrFormatter("%g"))
        if np.nanmin(m.abscissa) < 0 < np.nanmax(m.abscissa):
            ax.contour(m.x_scales, m.y_scales, m.abscissa, levels=[0.0], colors="k", linewidths=2.0)
        if np.isfinite(m.min_mass_eig).any() and np.nanmin(m.min_mass_eig) < 0 < np.nanmax(m.min_mass_eig):
            ax.contour(m.x_scales, m.y_scales, m.min_mass_eig, levels=[0.0], colors="yellow",
                       linewidths=1.5, linestyles="--")
        ax.plot(1.0, 1.0, "k*", ms=14, label="θ̂ = θ (true)")
        if box is not None:
            ax.add_patch(plt.Rectangle((box[0], box[0]), box[1] - box[0], box[1] - box[0], fill=False, ec="k",
                                       ls=":", lw=1.5, label=f"under-estimation range [{box[0]:g}, {box[1]:g}]"))
        ax.plot([], [], "k-", lw=2, label="stability boundary (max Re λ = 0)")
        ax.plot([], [], "--", color="yellow", lw=1.5,
                label=r"$\lambda_{min}(M(q_{des}, \hat\theta)) = 0$ (model-based)")
        stable = m.stable
        ax.set_title(f"stable at {stable.sum()} of {stable.size} grid points")
        ax.set_xlabel(f"scale of {', '.join(m.x_group)} (θ̂ = scale · θ)")
        ax.set_ylabel(f"scale of {', '.join(m.y_group)}")
    handles, labels = axes.flat[0].get_legend_handles_labels()
    fig.legend(handles, labels, loc="outside lower center", ncol=len(labels), fontsize=9)
    return fig


def comparison_figure(traces: Mapping[str, Mapping[str, Any]], title: str) -> Figure:
    """Controllers side by side: tracking error, parameter error, torque and effort over time.

    Parameters
    ----------
    traces : mapping of label to dict
        Per controller: ``t``, ``error`` (|e|), ``param_error`` (relative), ``torque``
        (max_i |τ_i|, see :func:`balsi.analysis.peak_torque_trace`), ``effort`` (∫|τ|² dt), ``events`` (update times).
    title : str
        Figure title.

    Examples
    --------
    >>> t = np.linspace(0.0, 1.0, 5)
    >>> tr = {"t": t, "error": np.exp(-t), "param_error": np.full(5, 0.3), "torque": 1 + t, "effort": t}
    >>> len(comparison_figure({"BaLSI": tr}, "demo").axes)
    4
    """
    colors = {"BaLSI": "tab:blue", "Slotine–Li": "tab:green", "fixed CE": "tab:red"}
    fig, axes = plt.subplots(2, 2, figsize=(13.0, 8.0), constrained_layout=True)
    fig.suptitle(_wrap(title, fig))
    panels = (
        (axes[0, 0], "error", "log", r"tracking error $|e| = |(q - q_{des}, \dot q)|$ [rad, rad/s]",
         "(a) tracking error"),
        (axes[0, 1], "param_error", "log", r"$|\hat\theta_u - \theta_u| / |\theta_u|$", "(b) relative parameter error"),
        (axes[1, 0], "torque", "linear", r"torque $\max_i |\tau_i|$ [N·m]", "(c) torque (its peak is the table's)"),
        (axes[1, 1], "effort", "linear", r"effort $\int_0^t |\tau|^2\,dt$ [N²·m²·s]", "(d) cumulative torque effort"),
    )
    for ax, key, scale, ylabel, ptitle in panels:
        for label, tr in traces.items():
            y = np.asarray(tr[key], dtype=float)
            if scale == "log":
                y = np.maximum(y, _FLOOR)
            ax.plot(tr["t"], y, color=colors.get(label), lw=1.6, label=label)
        if scale == "log":
            ax.set_yscale("log")
        ax.set_xlabel("time [s]")
        ax.set_ylabel(ylabel)
        ax.set_title(ptitle)
        ax.grid(alpha=0.3, which="both")
    for label, tr in traces.items():
        for k, te in enumerate(tr.get("events", ())):
            axes[0, 1].axvline(te, color=colors.get(label), ls=":", lw=1.0,
                               label=f"{label} update" if k == 0 else None)
    axes[0, 1].set_ylim(bottom=1e-12)
    axes[0, 0].set_ylim(bottom=1e-12)
    axes[0, 0].legend(fontsize=8)
    axes[0, 1].legend(fontsize=8)
    return fig
