"""``balsi tune``: gain and trigger maps, a Pareto view and a recommended setting."""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Any

import numpy as np

from ..core.errors import InvalidArgumentError
from ..core.files import atomic_write, atomic_write_text, staged_output
from .options import floats
from .sweep import add_executor_options, executor_from_args, progress_from_args

__all__ = ["register", "run"]


def register(sub: Any) -> None:
    """Add the ``tune`` sub-command.

    Examples
    --------
    >>> p = argparse.ArgumentParser()
    >>> register(p.add_subparsers())
    >>> p.parse_args(["tune", "--out", "d", "--alpha-values", "1,2"]).alpha_values
    [1.0, 2.0]
    """
    from ..analysis.tuning import DEFAULT_ALPHAS, DEFAULT_MARGINS, DEFAULT_PERIODS

    p = sub.add_parser(
        "tune",
        help="map α, β, T and the trigger margin; recommend a setting",
        description=(
            "Simulate the paper scenario (with identification) over a grid of scalar gains α, β and, at the "
            "recommended gains, over a grid of periods T and trigger margins c (a(e) = c|e|²). Writes heat maps "
            "of the linearised spectral abscissa and damping, first trigger time, updates, settling time, peak "
            "and RMS torque and integral error; a Pareto plot of settling time against peak torque; the "
            "stability map of the non-adaptive loop over scalings of θ̂; and tune.json with every table and "
            "the recommendation with its reasons."
        ),
        formatter_class=argparse.ArgumentDefaultsHelpFormatter,
    )
    p.add_argument("--out", required=True, type=Path, help="output folder (created if missing)")
    p.add_argument("--alpha-values", type=floats, default=list(DEFAULT_ALPHAS), help="α grid, comma-separated")
    p.add_argument("--beta-values", type=floats, default=list(DEFAULT_ALPHAS), help="β grid, comma-separated")
    p.add_argument("--period-values", type=floats, default=list(DEFAULT_PERIODS), help="T grid [s], comma-separated")
    p.add_argument("--margin-values", type=floats, default=list(DEFAULT_MARGINS), help="trigger margin c grid, comma-separated")
    p.add_argument("--horizon", type=float, default=20.0, help="simulated time of each run [s]")
    p.add_argument("--min-damping", type=float, default=0.5, help="least linearised damping ratio of a recommended setting")
    p.add_argument("--stability-points", type=int, default=39, help="grid points per axis of the stability maps")
    p.add_argument("--rtol", type=float, default=1e-9, help="solver relative tolerance")
    p.add_argument("--atol", type=float, default=1e-11, help="solver absolute tolerance")
    add_executor_options(p)
    p.add_argument("--dpi", type=int, default=110, help="resolution of the PNG figures")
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


def run(args: argparse.Namespace) -> int:
    """Execute ``balsi tune``.

    Examples
    --------
    >>> import tempfile
    >>> p = argparse.ArgumentParser()
    >>> register(p.add_subparsers())
    >>> run(p.parse_args(["tune", "--out", tempfile.mkdtemp(), "--alpha-values", "1", "--beta-values", "1",
    ...                   "--period-values", "5", "--margin-values", "0.8", "--horizon", "8",
    ...                   "--stability-points", "2", "--workers", "0", "--quiet"]))
    0
    """
    import matplotlib.pyplot as plt

    from ..analysis.jsonio import dumps
    from ..analysis.stability import stability_map
    from ..analysis.study import RunSpec
    from ..analysis.tuning import tune
    from ..plotting.analysis import pareto_figure, stability_figure, tuning_map_figure

    if args.dpi <= 0:
        raise InvalidArgumentError(f"--dpi must be positive, got {args.dpi}")
    if args.stability_points < 2:
        raise InvalidArgumentError(f"--stability-points must be at least 2, got {args.stability_points}")
    out: Path = args.out
    if out.exists() and not out.is_dir():
        raise InvalidArgumentError(f"--out {out} exists and is not a folder")
    base = RunSpec(horizon=args.horizon, rtol=args.rtol, atol=args.atol)
    result = tune(args.alpha_values, args.beta_values, args.period_values, args.margin_values, base=base,
                  min_damping=args.min_damping, executor=executor_from_args(args), progress=progress_from_args(args))
    rec = result.recommendation
    scales = np.linspace(0.1, 2.0, args.stability_points)
    maps = [stability_map(x_group=("a1",), y_group=("a2",), x_scales=scales, y_scales=scales),
            stability_map(x_group=("a1", "a2"), y_group=("a3", "a4"), x_scales=scales, y_scales=scales)]
    gains, trigger = result.gains.copy(), result.trigger.copy()
    trigger["log10_param_error"] = np.log10(np.maximum(trigger["final_param_error"].astype(float), 1e-16))
    default = gains[np.isclose(gains["alpha"], 1.0) & np.isclose(gains["beta"], 1.0)]
    default_row = default.iloc[0].to_dict() if len(default) else None
    marks = [(rec.alpha, rec.beta, "*", f"recommended α = {rec.alpha:g}, β = {rec.beta:g}")]
    if default_row is not None:
        marks.insert(0, (1.0, 1.0, "o", "default α = β = 1"))
    figures = {
        "tune_gains": tuning_map_figure(
            gains, "alpha", "beta", _GAIN_PANELS, marks=marks, ncols=3,
            title=(f"Gain map over (α, β), paper scenario with identification (T = {base.period:g} s, c = {base.margin:g}); "
                   "scalar gains enter only as α + β and 1 + αβ, so the map is symmetric"),
        ),
        "tune_trigger": tuning_map_figure(
            trigger, "period", "margin", _TRIGGER_PANELS,
            marks=[(rec.period, rec.margin, "*", f"recommended T = {rec.period:g} s, c = {rec.margin:g}"),
                   (base.period, base.margin, "o", f"paper T = {base.period:g} s, c = {base.margin:g}")],
            title=(f"Trigger map over (T, c) at α = {rec.alpha:g}, β = {rec.beta:g} "
                   "(T and c decide when θ̂ is updated; they do not change the linearised loop)"),
        ),
        "tune_pareto": pareto_figure(gains[gains["status"] == "ok"], result.pareto[gains["status"].eq("ok").to_numpy()],
                                     rec.metrics, default_row),
        "tune_stability": stability_figure(maps),
    }
    doc = {
        "scenario": "paper",
        "settings": {"horizon": base.horizon, "period": base.period, "margin": base.margin, "rtol": base.rtol,
                     "atol": base.atol, "min_damping": args.min_damping, "unknown": list(base.unknown)},
        "recommendation": {"alpha": rec.alpha, "beta": rec.beta, "period": rec.period, "margin": rec.margin,
                           "reasons": rec.reasons},
        "gains": _records(gains.assign(pareto=result.pareto), _COLUMNS + ["pareto"]),
        "trigger": _records(trigger, _COLUMNS),
        "stability": [{"x_group": list(m.x_group), "y_group": list(m.y_group), "points": m.records()} for m in maps],
        "figures": [f"{stem}.png" for stem in figures],
    }
    with staged_output(out) as staging:
        for stem, fig in figures.items():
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
