"""Figures a control engineer can read: no legend over data, no clipped curve, units, labels off the markers."""

import matplotlib

matplotlib.use("Agg")

import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import pandas as pd  # noqa: E402
import pytest  # noqa: E402
from matplotlib.lines import Line2D  # noqa: E402

import balsi  # noqa: E402
from balsi.cases import paper  # noqa: E402
from balsi.plotting.analysis import pareto_figure, stability_figure  # noqa: E402
from balsi.plotting.paper import paper_figures  # noqa: E402


@pytest.fixture(scope="module")
def figures():
    a, b = paper(horizon=8.0), paper(identify=False, horizon=8.0)
    figs = paper_figures(a, balsi.simulate(a), b, balsi.simulate(b))
    for fig in figs.values():
        fig.canvas.draw()
    yield figs
    plt.close("all")


def _display_points(line: Line2D) -> np.ndarray:
    xy = np.column_stack([np.asarray(line.get_xdata(), float), np.asarray(line.get_ydata(), float)])
    xy = xy[np.all(np.isfinite(xy), axis=1)]
    return line.get_transform().transform(xy)


def _densify(pts: np.ndarray, spacing: float = 1.0) -> np.ndarray:
    """Points along the polyline every ~spacing pixels (a long straight segment crosses a box between its ends)."""
    out = [pts[:1]]
    for p, q in zip(pts[:-1], pts[1:]):
        n = int(min(np.hypot(*(q - p)) / spacing, 5000)) + 1
        out.append(p + np.outer(np.arange(1, n + 1) / n, q - p))
    return np.vstack(out)


def _legends(fig) -> list:
    on_axes = [ax.get_legend() for ax in fig.axes]
    return [leg for leg in on_axes if leg is not None] + list(fig.legends)


def _data_lines(fig):
    for ax in fig.axes:
        for line in ax.get_lines():
            if line.get_visible() and len(np.atleast_1d(line.get_xdata())) and line.get_label() != "_nolegend_":
                yield ax, line


@pytest.mark.parametrize("stem", ["fig2_estimates", "fig3_joint_angles", "fig4_torques", "fig5_phase_joint1",
                                  "fig6_phase_joint2", "fig7_lyapunov", "fig8_errors"])
def test_no_legend_covers_data_and_no_curve_is_clipped(figures, stem):
    fig = figures[stem]
    legends = _legends(fig)
    assert legends, "every paper figure has a legend"
    boxes = [leg.get_window_extent() for leg in legends]
    for ax, line in _data_lines(fig):
        pts = _display_points(line)
        if pts.size == 0:
            continue
        bb = ax.get_window_extent()
        # Every plotted point is inside the axes: no axis limit clips the curve it shows.
        inside = ((pts[:, 0] >= bb.x0 - 0.5) & (pts[:, 0] <= bb.x1 + 0.5)
                  & (pts[:, 1] >= bb.y0 - 0.5) & (pts[:, 1] <= bb.y1 + 0.5))
        assert inside.all(), f"{stem}: {line.get_label()!r} has {np.sum(~inside)} points outside the axes"
        dense = _densify(pts)
        for box in boxes:
            hit = ((dense[:, 0] > box.x0) & (dense[:, 0] < box.x1) & (dense[:, 1] > box.y0) & (dense[:, 1] < box.y1))
            assert not hit.any(), f"{stem}: the legend covers {line.get_label()!r}"


def test_the_check_sees_a_legend_over_data():
    fig, ax = plt.subplots()
    ax.plot([0, 1], [0, 1], label="diagonal")
    ax.axvline(0.5, label="event")
    ax.legend(loc="center")
    fig.canvas.draw()
    legend = ax.get_legend()
    assert legend is not None
    box = legend.get_window_extent()
    dense = _densify(_display_points(ax.get_lines()[1]))
    assert ((dense[:, 0] > box.x0) & (dense[:, 0] < box.x1) & (dense[:, 1] > box.y0) & (dense[:, 1] < box.y1)).any()
    plt.close(fig)


def test_fig2_units_of_the_seed_parameters(figures):
    labels = [ax.get_ylabel() for ax in figures["fig2_estimates"].axes]
    assert labels[:4] == [f"${n}$ [kg·m²]" for n in ("a_1", "a_2", "a_3", "a_4")]
    assert labels[4:6] == [r"$a_3^2 - a_4^2$ [(kg·m²)²]", r"$a_3 a_4$ [(kg·m²)²]"]


def test_pareto_labels_do_not_overlap_markers():
    rng = np.random.default_rng(0)
    alphas = np.repeat([0.5, 1.0, 2.0, 4.0], 4)
    betas = np.tile([0.5, 1.0, 2.0, 4.0], 4)
    t = pd.DataFrame({"alpha": alphas, "beta": betas, "settling_time": 12.0 / (alphas + betas) + rng.random(16) * 0.2,
                      "peak_torque": 20.0 * (1 + alphas * betas) + rng.random(16), "lin_damping": rng.random(16)})
    front = np.zeros(16, dtype=bool)
    front[np.argsort(t["settling_time"].to_numpy())[:8]] = True
    fig = pareto_figure(t, front, t.iloc[5], t.iloc[0])
    fig.canvas.draw()
    ax = fig.axes[0]
    centres = ax.transData.transform(t[["settling_time", "peak_torque"]].to_numpy(dtype=float))
    radius = 8.0  # pixels: the scatter markers (s=40) and a margin
    texts = [c for c in ax.texts if c.get_text()]
    assert len(texts) >= 3
    for txt in texts:
        box = txt.get_window_extent().expanded(1.0, 1.0)
        near = ((centres[:, 0] > box.x0 - radius) & (centres[:, 0] < box.x1 + radius)
                & (centres[:, 1] > box.y0 - radius) & (centres[:, 1] < box.y1 + radius))
        assert not near.any(), f"label {txt.get_text()!r} sits on a marker"
    plt.close(fig)


def test_stability_colour_bar_has_readable_ticks():
    from balsi.analysis import stability_map

    smap = stability_map(paper(), x_group=["a1", "a2"], y_group=["a3", "a4"], x_scales=[0.2, 0.6, 1.0, 1.4],
                         y_scales=[0.2, 0.6, 1.0, 1.4])
    fig = stability_figure([smap])
    fig.canvas.draw()
    cbar_ax = [ax for ax in fig.axes if ax.get_label() == "<colorbar>"][0]
    ticks = [t for t in cbar_ax.get_yticklabels() if t.get_text()]
    assert 3 <= len(ticks) <= 12
    boxes = [t.get_window_extent() for t in ticks]
    for b1, b2 in zip(boxes[:-1], boxes[1:]):
        assert not b1.overlaps(b2), "colour-bar tick labels overlap"
    values = [float(t.get_text().replace("\u2212", "-")) for t in ticks]
    assert 0.0 in values, "the stability boundary 0 is a tick"
    m = fig.axes[0].collections[0].norm
    if float(m.vmin) < 0 < float(m.vmax):  # type: ignore[arg-type]  # both sides of the two-slope scale carry ticks
        assert sum(v < 0 for v in values) >= 2 and sum(v > 0 for v in values) >= 2
    plt.close(fig)
