"""``balsi tune``: gain and trigger maps of a scenario, a Pareto view and a recommended setting."""

from __future__ import annotations

import argparse
import math
from typing import Any

import numpy as np

from ..core.checks import check_figure_size
from ..core.errors import InvalidArgumentError, SizeLimitError
from ..core.files import atomic_write, atomic_write_text, check_output_dir, staged_output
from .options import add_overwrite_argument, add_scenario_arguments, floats, scenario_from_args
from .paper import DEFAULT_SCENARIO
from .running import NOMINAL_FIGURE, check_saved_figure
from .sweep import (
    add_executor_options,
    check_out,
    executor_from_args,
    progress_from_args,
)

__all__ = ["register", "run", "MAX_STABILITY_POINTS"]

#: The most points per axis of a stability map (a map evaluates the square of it).
MAX_STABILITY_POINTS = 400


def register(sub: Any) -> None:
    """Add the ``tune`` sub-command.

    Examples
    --------
    >>> p = argparse.ArgumentParser()
    >>> register(p.add_subparsers())
    >>> p.parse_args(["tune", "pendulum", "--out", "d", "--alpha-values", "1,2"]).alpha_values
    [1.0, 2.0]
    """
    from ..analysis.tuning import DEFAULT_ALPHAS, DEFAULT_MARGINS, DEFAULT_PERIODS

    p = sub.add_parser(
        "tune",
        help="map α, β, T and the trigger margin of a scenario; recommend a setting",
        description=(
            "Simulate SCENARIO (with identification) over a grid of scalar gains α, β (controller.alpha, "
            "controller.beta, times the identity) and, at the recommended gains, over a grid of periods T and "
            "trigger margins c (identifier.period, identifier.margin; a(e) = c|e|²). Writes heat maps of the "
            "linearised spectral abscissa and damping, first trigger time, updates, settling time, peak and RMS "
            "torque and integral error; a Pareto plot of settling time against peak torque; the stability map of "
            "the non-adaptive loop over scalings of θ̂ (when the true parameters are known); and tune.json with "
            "every table and the recommendation with its reasons. Every option is checked before the first run."
        ),
    )
    add_scenario_arguments(p, default=DEFAULT_SCENARIO)
    p.add_argument("--out", required=True, metavar="DIR", help="output folder (created if missing)")
    add_overwrite_argument(p, "a result of another command (balsi run, sweep, ...)")
    p.add_argument("--alpha-values", type=floats, default=list(DEFAULT_ALPHAS),
                   help=f"α grid, comma-separated (default {','.join(f'{v:g}' for v in DEFAULT_ALPHAS)})")
    p.add_argument("--beta-values", type=floats, default=list(DEFAULT_ALPHAS),
                   help="β grid, comma-separated (default: as α)")
    p.add_argument("--period-values", type=floats, default=list(DEFAULT_PERIODS),
                   help=f"T grid [s], comma-separated (default {','.join(f'{v:g}' for v in DEFAULT_PERIODS)})")
    p.add_argument("--margin-values", type=floats, default=list(DEFAULT_MARGINS),
                   help="trigger margin c grid, comma-separated "
                        f"(default {','.join(f'{v:g}' for v in DEFAULT_MARGINS)})")
    p.add_argument("--min-damping", type=float, default=0.5,
                   help="least linearised damping ratio of a recommended setting, in [-1, 1] (default 0.5)")
    p.add_argument("--stability-points", type=int, default=39,
                   help=f"grid points per axis of the stability maps, 2 to {MAX_STABILITY_POINTS} (default 39)")
    add_executor_options(p)
    p.add_argument("--dpi", type=int, default=110, help="resolution of the PNG figures (default 110)")
    p.add_argument("--quiet", action="store_true", help="print nothing on success")
    p.set_defaults(func=run)


def _records(frame: Any, columns: list[str]) -> list[dict[str, Any]]:
    cols = [c for c in columns if c in frame.columns]
    return frame[cols].to_dict(orient="records")


_GAIN_PANELS = [
    ("lin_abscissa", "linearised max Re λ, θ̂ = θ", "max Re λ [1/s]"),
    ("lin_damping", "linearised damping ζ, θ̂ = θ", "ζ [-]"),
    ("lin_abscissa_theta0", "linearised max Re λ, θ̂ = θ̂0 (before updates)", "max Re λ [1/s]"),
    ("first_trigger_time", "first regulation trigger", "time [s] (n/a: none)"),
    ("n_updates", "updates that changed θ̂", "count"),
    ("settling_time", "settling time of |e| (2 %)", "time [s]"),
    ("peak_torque", "peak torque max |τ_i|", "torque [N·m]"),
    ("rms_torque", "RMS torque", "torque [N·m]"),
    ("iae", "integral error ∫|q − q_des| dt", "[rad·s]"),
]
_TRIGGER_PANELS = [
    ("first_trigger_time", "first regulation trigger", "time [s] (n/a: none)"),
    ("n_updates", "updates that changed θ̂", "count"),
    ("n_events", "identifier events (trigger + period)", "count"),
    ("settling_time", "settling time of |e| (2 %)", "time [s]"),
    ("peak_torque", "peak torque max |τ_i|", "torque [N·m]"),
    ("rms_torque", "RMS torque", "torque [N·m]"),
    ("iae", "integral error ∫|q − q_des| dt", "[rad·s]"),
    ("log10_param_error", "final log₁₀ |θ̂ − θ|/|θ|", "log₁₀ relative error"),
]
_COLUMNS = ["alpha", "beta", "period", "margin", "status", "error", "lin_abscissa", "lin_damping",
            "lin_abscissa_theta0", "first_trigger_time", "first_update_time", "last_update_time", "n_updates",
            "n_events", "final_rank", "settling_time", "peak_torque", "rms_torque", "effort", "iae",
            "final_error", "final_param_error"]


def _positive(values: list[float], option: str) -> list[float]:
    bad = [v for v in values if not (math.isfinite(v) and v > 0)]
    if bad:
        raise InvalidArgumentError(f"{option}: expected positive numbers, got {bad[0]:g}")
    return values


def check_options(args: argparse.Namespace) -> None:
    """Check every option of ``balsi tune`` that needs no scenario (before any run).

    Examples
    --------
    >>> ns = argparse.Namespace(dpi=110, stability_points=5, min_damping=0.5, out="x", alpha_values=[1.0],
    ...                         beta_values=[1.0], period_values=[5.0], margin_values=[-1.0], workers=None, dask=None)
    >>> try:
    ...     check_options(ns)
    ... except InvalidArgumentError as exc:
    ...     print(exc)
    --margin-values: expected positive numbers, got -1
    """
    if args.dpi <= 0:
        raise InvalidArgumentError(f"--dpi must be positive, got {args.dpi}")
    check_figure_size(*NOMINAL_FIGURE, args.dpi)  # before the runs, not after them
    if args.stability_points < 2:
        raise InvalidArgumentError(f"--stability-points must be at least 2, got {args.stability_points}")
    if args.stability_points > MAX_STABILITY_POINTS:
        raise SizeLimitError(f"--stability-points: expected at most {MAX_STABILITY_POINTS} points per axis "
                             f"({MAX_STABILITY_POINTS ** 2:,} per map), got {args.stability_points}")
    if not (math.isfinite(args.min_damping) and -1.0 <= args.min_damping <= 1.0):
        raise InvalidArgumentError(f"--min-damping must be a damping ratio in [-1, 1], got {args.min_damping:g}")
    for option in ("alpha_values", "beta_values", "period_values", "margin_values"):
        _positive(getattr(args, option), "--" + option.replace("_", "-"))
    check_out(args.out)
    executor_from_args(args)


def _stability_groups(case: Any) -> list[tuple[tuple[str, ...], tuple[str, ...]]]:
    """Which θ̂ entries the stability maps scale: the first two unknowns, and the two halves of them."""
    unk = tuple(case.unknown)
    if len(unk) == 1:
        return [(unk, ())]
    groups = [(unk[:1], unk[1:2])]
    if len(unk) >= 4:
        half = len(unk) // 2
        groups.append((unk[:half], unk[half:]))
    return groups


def run(args: argparse.Namespace) -> int:
    """Execute ``balsi tune``.

    Examples
    --------
    >>> import tempfile
    >>> p = argparse.ArgumentParser()
    >>> register(p.add_subparsers())
    >>> run(p.parse_args(["tune", "paper", "--out", tempfile.mkdtemp(), "--alpha-values", "1", "--beta-values", "1",
    ...                   "--period-values", "5", "--margin-values", "0.8", "--set", "simulation.horizon=8",
    ...                   "--stability-points", "2", "--workers", "0", "--quiet"]))  # doctest: +SKIP
    0
    """
    import matplotlib.pyplot as plt

    from ..analysis.jsonio import dumps
    from ..analysis.stability import stability_map
    from ..analysis.tuning import GAIN_KEYS, TRIGGER_KEYS, check_tuning_grid, tune
    from ..plotting.analysis import pareto_figure, stability_figure, tuning_map_figure

    check_options(args)
    scenario = scenario_from_args(args)
    check_tuning_grid(scenario, GAIN_KEYS + TRIGGER_KEYS,
                      [args.alpha_values, args.beta_values, args.period_values, args.margin_values])
    case = scenario.build()  # builds (and so checks) the scenario before the first run
    out = check_output_dir(check_out(args.out), kind="tune", overwrite=args.overwrite)
    period, margin = scenario.get("identifier.period"), float(scenario.get("identifier.margin"))
    period_txt = "none" if period is None else f"{period:g} s"
    result = tune(scenario, args.alpha_values, args.beta_values, args.period_values, args.margin_values,
                  min_damping=args.min_damping, executor=executor_from_args(args), progress=progress_from_args(args))
    rec = result.recommendation
    scales = np.linspace(0.1, 2.0, args.stability_points)
    maps = []
    if case.theta_true is not None:
        maps = [stability_map(case, x_group=xg, y_group=yg, x_scales=scales, y_scales=scales)
                for xg, yg in _stability_groups(case)]
    gains, trigger = result.gains.copy(), result.trigger.copy()
    trigger["log10_param_error"] = np.log10(np.maximum(trigger["final_param_error"].astype(float), 1e-16))
    a0, b0 = scenario.get("controller.alpha"), scenario.get("controller.beta")
    scalar_base = all(np.ndim(v) == 0 for v in (a0, b0))
    default = gains[np.isclose(gains["alpha"], float(np.mean(a0))) & np.isclose(gains["beta"], float(np.mean(b0)))] \
        if scalar_base else gains.iloc[0:0]
    default_row = default.iloc[0].to_dict() if len(default) else None
    marks = [(rec.alpha, rec.beta, "*", f"recommended α = {rec.alpha:g}, β = {rec.beta:g}")]
    if default_row is not None:
        marks.insert(0, (float(a0), float(b0), "o", f"scenario's α = {float(a0):g}, β = {float(b0):g}"))
    trig_marks = [(rec.period, rec.margin, "*", f"recommended T = {rec.period:g} s, c = {rec.margin:g}")]
    if period is not None:
        trig_marks.append((float(period), margin, "o", f"scenario's T = {period:g} s, c = {margin:g}"))
    figures = {
        "tune_gains": tuning_map_figure(
            gains, "alpha", "beta", _GAIN_PANELS, marks=marks, ncols=3,
            title=(f"Gain map over (α, β), {scenario.name} with identification (T = {period_txt}, c = {margin:g})"),
        ),
        "tune_trigger": tuning_map_figure(
            trigger, "period", "margin", _TRIGGER_PANELS, marks=trig_marks,
            title=(f"Trigger map over (T, c) at α = {rec.alpha:g}, β = {rec.beta:g} "
                   "(T and c decide when θ̂ is updated; they do not change the linearised loop)"),
        ),
        "tune_pareto": pareto_figure(gains[gains["status"] == "ok"], result.pareto[gains["status"].eq("ok").to_numpy()],
                                     rec.metrics, default_row),
    }
    if maps:
        figures["tune_stability"] = stability_figure(maps)
    doc = {
        "scenario": {"name": scenario.name, "digest": scenario.digest, "toml": scenario.to_toml()},
        "settings": {"min_damping": args.min_damping, "unknown": list(case.unknown),
                     "alpha_values": args.alpha_values, "beta_values": args.beta_values,
                     "period_values": args.period_values, "margin_values": args.margin_values},
        "recommendation": {"alpha": rec.alpha, "beta": rec.beta, "period": rec.period, "margin": rec.margin,
                           "reasons": rec.reasons},
        "gains": _records(gains.assign(pareto=result.pareto), _COLUMNS + ["pareto"]),
        "trigger": _records(trigger, _COLUMNS),
        "stability": [{"x_group": list(m.x_group), "y_group": list(m.y_group), "points": m.records()} for m in maps],
        "figures": [f"{stem}.png" for stem in figures],
    }
    with staged_output(out, kind="tune", overwrite=args.overwrite) as staging:
        for stem, fig in figures.items():
            check_saved_figure(fig, args.dpi)
            fig.savefig(staging / f"{stem}.png", dpi=args.dpi)
            plt.close(fig)
        atomic_write_text(staging / "tune.json", dumps(doc))
        for name, frame in (("tune_gains.csv", gains), ("tune_trigger.csv", trigger)):
            with atomic_write(staging / name, newline="") as fh:
                frame[[c for c in _COLUMNS if c in frame.columns]].to_csv(fh, index=False, float_format="%.10g")
    if not args.quiet:
        print(f"recommended: α = {rec.alpha:g}, β = {rec.beta:g}, T = {rec.period:g} s, c = {rec.margin:g}")
        for reason in rec.reasons:
            print(f"  - {reason}")
        n_fail = int((gains["status"] != "ok").sum() + (trigger["status"] != "ok").sum())
        print(f"{len(gains)} + {len(trigger)} runs ({n_fail} failed); wrote {len(figures)} figures, tune.json and "
              f"tune_gains.csv, tune_trigger.csv to {out}")
    return 0
