"""Figures that say what they show: units on estimates and V, no zoom that turns noise into jumps,
titles that fit, whole-number counts, a constant panel said to be constant."""

import matplotlib

matplotlib.use("Agg")

import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import pandas as pd  # noqa: E402
import pytest  # noqa: E402

import balsi  # noqa: E402
from balsi.cases.report import lyapunov_unit, signal_units  # noqa: E402
from balsi.plotting.analysis import comparison_figure, sweep_figures, tuning_map_figure  # noqa: E402
from balsi.plotting.run import MIN_ESTIMATE_SPAN, run_figures  # noqa: E402
from balsi.scenario import load_scenario  # noqa: E402

pytest.importorskip("pinocchio")

# The unit a standard parameter's name implies (mass, first moment m·c, inertia), by physics.
BY_SUFFIX = {"m": "kg", "mx": "kg·m", "my": "kg·m", "mz": "kg·m"} | {
    s: "kg·m²" for s in ("Ixx", "Ixy", "Iyy", "Ixz", "Iyz", "Izz")}


@pytest.fixture(scope="module")
def ur5_run():
    case = load_scenario("ur5-payload").replace("simulation.horizon", 1.0).build()
    res = balsi.simulate(case)
    figs = run_figures(case, res)
    for f in figs.values():
        f.canvas.draw()
    yield case, res, figs
    plt.close("all")


def test_urdf_estimates_have_units_and_no_offset(ur5_run):
    case, _, figs = ur5_run
    axes = [ax for ax in figs["estimates"].axes if ax.get_visible()]
    assert len(axes) == len(case.unknown) == 10
    for ax, name in zip(axes, case.unknown):
        assert ax.get_ylabel() == f"{name} [{BY_SUFFIX[name.split('_')[-1]]}]"
        fmt = ax.yaxis.get_major_formatter()
        assert fmt.get_useOffset() is False and fmt.get_offset() == ""


def test_a_tiny_change_is_drawn_at_the_scale_of_its_kind(ur5_run):
    case, res, figs = ur5_run
    names = list(case.theta_names)
    th = np.vstack([res.output(s) for s in case.signals["theta_hat"]])
    axes = [ax for ax in figs["estimates"].axes if ax.get_visible()]
    for ax, name in zip(axes, case.unknown):
        kind = BY_SUFFIX[name.split("_")[-1]]
        same = [names.index(n) for n in case.unknown if BY_SUFFIX[n.split("_")[-1]] == kind]
        scale = max(max(np.abs(th[i]).max(), abs(case.theta_true[i]), abs(case.theta_hat0[i])) for i in same)
        lo, hi = ax.get_ylim()
        assert hi - lo >= MIN_ESTIMATE_SPAN * scale * (1 - 1e-9), name


def test_v_is_labelled_with_its_mixed_units():
    # V = ½(w_p|e1|² + w_v|e2|²) adds squared angles (or lengths, for a sliding joint) to squared rates.
    paper = balsi.cases.paper(horizon=1.0)
    assert lyapunov_unit(paper, signal_units(paper)) == "mixed: rad^2 and (rad/s)^2"
    three = load_scenario("three-link").build()
    assert three.model.prismatic_joints == (False, False, True)
    assert lyapunov_unit(three, signal_units(three)) == "mixed: rad^2 and m^2 and (rad/s)^2 and (m/s)^2"


def test_run_lyapunov_axis_shows_the_mixed_unit(ur5_run):
    _, _, figs = ur5_run
    assert figs["lyapunov"].axes[0].get_ylabel() == "V [mixed: rad² and (rad/s)²]"


def _inside_figure(fig, artist):
    fig.canvas.draw()
    box = artist.get_window_extent()
    return box.x0 >= 0 and box.x1 <= fig.bbox.width and box.y1 <= fig.bbox.height


def test_a_long_comparison_title_fits_the_figure():
    t = np.linspace(0.0, 1.0, 5)
    tr = {"t": t, "error": np.exp(-t), "param_error": np.full(5, 0.3), "torque": 1 + t, "effort": t}
    title = ("paper, same plant, reference and θ̂0: BaLSI and fixed CE with α = [[1.0, 0.5], [0.5, 2.0]], "
             "β = [[2.0, 0.5], [0.5, 2.0]]; Slotine–Li with Λ = [[1.0, 0.0], [0.0, 1.0]], $K_D$ = [[10.0, 0.0], "
             "[0.0, 10.0]], Γ = 5")
    fig = comparison_figure({"BaLSI": tr}, title)
    assert _inside_figure(fig, fig._suptitle)
    assert fig._suptitle.get_text().replace("\n", " ") == title
    plt.close(fig)


def _grid(values):
    a, b = np.meshgrid([0.5, 1.0, 2.0], [1.0, 2.0])
    return pd.DataFrame({"alpha": a.ravel(), "beta": b.ravel(), "n_updates": values,
                         "settling_time": np.linspace(3.0, 7.0, a.size)})


def _colorbars(fig):
    return [a for a in fig.axes if a.get_label() == "<colorbar>"]


def test_a_constant_map_panel_says_so_and_counts_have_whole_ticks():
    panels = [("n_updates", "updates that changed θ̂", "count"), ("settling_time", "settling", "s")]
    fig = tuning_map_figure(_grid([1] * 6), "alpha", "beta", panels, title="demo", ncols=2)
    fig.canvas.draw()
    assert fig.axes[0].get_title() == "updates that changed θ̂: 1 at every point"
    cbar = _colorbars(fig)[0]
    assert [float(v) for v in cbar.get_yticks()] == [1.0]
    plt.close(fig)
    fig = tuning_map_figure(_grid([1, 2, 3, 1, 5, 2]), "alpha", "beta", panels, title="demo", ncols=2)
    fig.canvas.draw()
    cbar = _colorbars(fig)[0]
    lo, hi = cbar.get_ylim()
    ticks = [v for v in cbar.get_yticks() if lo <= v <= hi]
    assert len(ticks) >= 2 and all(float(v).is_integer() for v in ticks)
    assert fig.axes[1].get_title() == "settling"  # a varying panel keeps its title
    plt.close(fig)


def test_sweep_update_counts_have_whole_ticks_and_the_legend_sits_off_the_bars():
    from balsi.analysis import SweepDesign, summarise

    rows = []
    for k, (alpha, upd) in enumerate([(1.0, 1), (1.0, 1), (1.0, 2), (2.0, 2), (2.0, 2), (2.0, 3)]):
        rows.append({"run_id": k, "status": "ok", "error": "", "controller.alpha": alpha,
                     "final_param_error": 1e-9 * (k + 1), "final_error": 1e-3 * (k + 1), "n_updates": upd,
                     "first_trigger_time": 1.0})
    table = pd.DataFrame(rows)
    design = SweepDesign(n=3, vary={"controller.alpha": "values(1.0, 2.0)"})
    fig = sweep_figures(table, summarise(table, design))["sweep_summary"]
    fig.canvas.draw()
    ax = fig.axes[2]
    lo, hi = ax.get_ylim()
    ticks = [v for v in ax.get_yticks() if lo <= v <= hi]
    assert all(float(v).is_integer() for v in ticks)
    assert ax.get_legend() is None and len(fig.legends) == 1
    legend_box = fig.legends[0].get_window_extent()
    for a in fig.axes[:3]:
        assert not legend_box.overlaps(a.get_window_extent())
    plt.close(fig)
