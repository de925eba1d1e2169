"""Gain tuning: maps over (α, β) and over (T, trigger margin), a Pareto view, a choice.

The (α, β) map combines the linearisation (θ̂ = θ, the loop after identification, and
θ̂ = θ̂0, the loop before the first update) with closed-loop simulations of the
adaptive scheme (first trigger time, updates, settling time, peak and RMS torque,
integral error). The (T, c) map is simulated at the gains chosen from the first map:
T and c do not change the linearised loop (they only decide *when* θ̂ is updated),
so it holds simulation measures only.

The recommendation (:func:`recommend`) is deliberately simple and stated:

1. candidates: settled within the horizon, θ̂ converged (relative error < tolerance),
   linearised damping ζ ≥ ``min_damping`` (0.5: overshoot below ~16 % per mode);
2. the Pareto front of settling time against peak torque among them;
3. on the front, normalised to [0, 1] per axis, the point nearest the utopia point
   (fastest and gentlest at once): the "knee";
4. (T, c): among converged, settled runs at those gains, the fastest settling; ties
   within 1 % go to fewer identifier events (fewer updates to compute and apply).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np

from ..core.checks import as_vector
from ..core.errors import InvalidArgumentError
from .executors import Executor, resolve_executor
from .study import RunSpec
from .sweep import evaluate

__all__ = [
    "linear_metrics",
    "gain_map",
    "trigger_map",
    "pareto_mask",
    "Recommendation",
    "recommend",
    "recommend_trigger",
    "TuningResult",
    "tune",
    "DEFAULT_ALPHAS",
    "DEFAULT_PERIODS",
    "DEFAULT_MARGINS",
]

#: Default gain values (α and β): 0.25 … 4, geometric, including 1.
DEFAULT_ALPHAS = tuple(float(v) for v in np.round(np.geomspace(0.25, 4.0, 9), 4))
#: Default periods T [s].
DEFAULT_PERIODS = (0.5, 1.0, 2.0, 3.0, 5.0, 8.0)
#: Default trigger margins c in a(e) = c |e|².
DEFAULT_MARGINS = (0.05, 0.1, 0.2, 0.4, 0.8, 1.6, 3.2)


def linear_metrics(alpha: float, beta: float, *, base: RunSpec | None = None) -> dict[str, float]:
    """Linearised measures of the paper loop at the set-point for scalar gains.

    Returns ``lin_abscissa`` and ``lin_damping`` with θ̂ = θ (the loop after
    identification; analytically those of ė1 = −αe1 + z, ż = −e1 − βz) and
    ``lin_abscissa_theta0`` with θ̂ = θ̂0 (before the first update).

    Parameters
    ----------
    alpha, beta : float
        Scalar gains.
    base : RunSpec, optional
        Other settings (θ̂0, set-point); noise is ignored.

    Examples
    --------
    >>> m = linear_metrics(1.0, 1.0)
    >>> round(m["lin_abscissa"], 6), round(m["lin_damping"], 4), m["lin_abscissa_theta0"] > 0
    (-1.0, 0.7071, True)
    """
    from .linearise import freeze_held_states, linearise_loop, set_estimate
    from .stability import set_point_state
    from .study import build_case

    spec = replace(base or RunSpec(), alpha=float(alpha), beta=float(beta), noise=0.0, noise_rate=0.0)
    case = build_case(spec)
    x = set_point_state(case)
    out = {}
    for key, theta in (("", case.meta["theta_true"]), ("_theta0", case.meta["theta_hat0"])):
        try:
            lin = linearise_loop(freeze_held_states(case, set_estimate(case, x, theta)))
            out[f"lin_abscissa{key}"], damp = lin.spectral_abscissa, lin.damping
        except Exception:  # noqa: BLE001 - no operating point: reported as NaN
            out[f"lin_abscissa{key}"], damp = math.nan, math.nan
        if not key:
            out["lin_damping"] = damp
    return out


def _run_grid(specs: list[RunSpec], executor: Any, workers: int | None, progress: bool | None, desc: str) -> Any:
    import pandas as pd

    rows = evaluate(specs, executor=executor, workers=workers, progress=progress, desc=desc)
    return pd.DataFrame(rows)


def gain_map(
    alphas: Sequence[float] = DEFAULT_ALPHAS,
    betas: Sequence[float] = DEFAULT_ALPHAS,
    *,
    base: RunSpec | None = None,
    executor: Any = None,
    workers: int | None = None,
    progress: bool | None = None,
) -> Any:
    """Simulated and linearised measures over a grid of scalar gains α, β.

    Parameters
    ----------
    alphas, betas : sequence of float
        Gain values (times the identity).
    base : RunSpec, optional
        All other settings (default the paper's: θ̂0, q0, T = 5 s, c = 0.8, 20 s).
    executor, workers, progress
        As for :func:`~balsi.analysis.evaluate`.

    Returns
    -------
    pandas.DataFrame
        One row per (α, β): the run's row plus ``lin_abscissa``, ``lin_damping``,
        ``lin_abscissa_theta0``.

    Examples
    --------
    >>> t = gain_map([1.0], [1.0, 2.0], base=RunSpec(horizon=3.0), executor="serial", progress=False)
    >>> t[["alpha", "beta"]].values.tolist(), bool(t["lin_abscissa"].lt(0).all())
    ([[1.0, 1.0], [1.0, 2.0]], True)
    """
    a = as_vector(alphas, "alphas")
    b = as_vector(betas, "betas")
    if np.any(a <= 0) or np.any(b <= 0):
        raise InvalidArgumentError("alphas and betas must be positive")
    base = base or RunSpec()
    specs = [replace(base, run_id=k, alpha=float(x), beta=float(y))
             for k, (y, x) in enumerate((y, x) for y in b for x in a)]
    table = _run_grid(specs, executor, workers, progress, "gain map")
    lin = [linear_metrics(s.alpha, s.beta, base=base) for s in specs]
    for key in ("lin_abscissa", "lin_damping", "lin_abscissa_theta0"):
        table[key] = [m[key] for m in lin]
    return table


def trigger_map(
    periods: Sequence[float] = DEFAULT_PERIODS,
    margins: Sequence[float] = DEFAULT_MARGINS,
    *,
    base: RunSpec | None = None,
    executor: Any = None,
    workers: int | None = None,
    progress: bool | None = None,
) -> Any:
    """Simulated measures over a grid of periods T and trigger margins c.

    Parameters
    ----------
    periods, margins : sequence of float
        T values [s] and c values of a(e) = c|e|².
    base : RunSpec, optional
        All other settings (gains, θ̂0, ...).
    executor, workers, progress
        As for :func:`~balsi.analysis.evaluate`.

    Returns
    -------
    pandas.DataFrame
        One row per (T, c).

    Examples
    --------
    >>> t = trigger_map([5.0], [0.4, 0.8], base=RunSpec(horizon=3.0), executor="serial", progress=False)
    >>> t["first_trigger_time"].round(3).tolist()
    [0.244, 1.745]
    """
    p = as_vector(periods, "periods")
    c = as_vector(margins, "margins")
    if np.any(p <= 0) or np.any(c <= 0):
        raise InvalidArgumentError("periods and margins must be positive")
    base = base or RunSpec()
    specs = [replace(base, run_id=k, period=float(x), margin=float(y))
             for k, (y, x) in enumerate((y, x) for y in c for x in p)]
    return _run_grid(specs, executor, workers, progress, "trigger map")


def pareto_mask(speed: Any, effort: Any) -> np.ndarray:
    """Rows not dominated in (speed, effort), both minimised; NaN rows are never optimal.

    Parameters
    ----------
    speed, effort : array_like
        The two objectives (equal points are all optimal).

    Examples
    --------
    >>> pareto_mask([1.0, 2.0, 3.0, 2.0], [3.0, 2.0, 1.0, 3.0]).tolist()
    [True, True, True, False]
    """
    s = as_vector(speed, "speed", finite=False)
    e = as_vector(effort, "effort", s.size, finite=False)
    ok = np.isfinite(s) & np.isfinite(e)
    mask = np.zeros(s.size, dtype=bool)
    for i in np.flatnonzero(ok):
        dominated = ok & (s <= s[i]) & (e <= e[i]) & ((s < s[i]) | (e < e[i]))
        mask[i] = not dominated.any()
    return mask


@dataclass(frozen=True)
class Recommendation:
    """A recommended setting and why.

    Parameters
    ----------
    alpha, beta, period, margin : float
        The setting (T in s; c of a(e) = c|e|²).
    metrics : dict
        Its measures (gain-map row, then trigger-map row).
    reasons : list of str
        Plain-language reasons.

    Examples
    --------
    >>> Recommendation(2.0, 1.5, 5.0, 0.4, reasons=["fast"]).reasons
    ['fast']
    """

    alpha: float
    beta: float
    period: float
    margin: float
    metrics: dict[str, Any] = field(default_factory=dict)
    reasons: list[str] = field(default_factory=list)


def _candidates(table: Any, tolerance: float, min_damping: float | None) -> np.ndarray:
    ok = (table["status"] == "ok").to_numpy().copy()
    ok &= np.isfinite(table["settling_time"].to_numpy(dtype=float))
    ok &= table["final_param_error"].to_numpy(dtype=float) < tolerance
    if min_damping is not None and "lin_damping" in table:
        ok &= table["lin_damping"].to_numpy(dtype=float) >= min_damping
    return ok


def recommend(
    gains: Any,
    *,
    default: tuple[float, float] = (1.0, 1.0),
    min_damping: float = 0.5,
    tolerance: float = 1e-6,
    speed: str = "settling_time",
    effort: str = "peak_torque",
) -> Recommendation:
    """Choose (α, β) from a gain map (module docstring, steps 1–3).

    Returns a :class:`Recommendation` with ``period`` and ``margin`` from the map's
    base settings (refine them with :func:`recommend_trigger`).

    Parameters
    ----------
    gains : pandas.DataFrame
        A gain map (:func:`gain_map`).
    default : (float, float)
        The (α, β) to compare with in the reasons.
    min_damping : float
        Least linearised damping ratio of a candidate.
    tolerance : float
        Largest final relative parameter error of a candidate.
    speed, effort : str
        The two columns of the Pareto front (minimised).

    Raises
    ------
    InvalidArgumentError
        If no grid point is a candidate.

    Examples
    --------
    >>> import pandas as pd
    >>> g = pd.DataFrame({"alpha": [1.0, 2.0, 4.0], "beta": [1.0, 1.0, 1.0], "status": ["ok"] * 3,
    ...     "settling_time": [6.0, 4.0, 3.9], "peak_torque": [40.0, 45.0, 90.0], "final_param_error": [0.0] * 3,
    ...     "lin_damping": [0.7, 0.7, 0.7], "lin_abscissa": [-1.0, -1.0, -1.0], "period": [5.0] * 3,
    ...     "margin": [0.8] * 3, "n_updates": [1] * 3, "first_update_time": [1.7] * 3})
    >>> recommend(g).alpha
    2.0
    """
    cand = _candidates(gains, tolerance, min_damping)
    if not cand.any():
        raise InvalidArgumentError(
            f"no (α, β) in the map settles, identifies θ (error < {tolerance:g}) and has damping >= {min_damping:g}"
        )
    sub = gains[cand].reset_index(drop=True)
    s = sub[speed].to_numpy(dtype=float)
    e = sub[effort].to_numpy(dtype=float)
    front = pareto_mask(s, e)
    fs, fe = s[front], e[front]
    span = lambda v: (v - v.min()) / (v.max() - v.min()) if v.max() > v.min() else np.zeros_like(v)  # noqa: E731
    knee = int(np.flatnonzero(front)[np.argmin(np.hypot(span(fs), span(fe)))])
    row = sub.iloc[knee]
    reasons = [
        f"α = {row['alpha']:g}, β = {row['beta']:g} is on the Pareto front of settling time against peak torque "
        f"({int(front.sum())} of {int(cand.sum())} admissible settings are Pareto-optimal) and is its knee: "
        "the front point nearest the ideal of fastest and gentlest at once (axes normalised).",
        f"admissible means: settles within the horizon, identifies θ (final relative error < {tolerance:g}) "
        f"and has linearised damping ζ ≥ {min_damping:g}; {int(cand.sum())} of {len(gains)} grid points are.",
        f"it settles (|e| within 2 % of |e(0)|) in {row[speed]:.2f} s with peak torque {row[effort]:.1f} N·m; "
        f"linearised loop (θ̂ = θ): max Re λ = {row['lin_abscissa']:.3f} 1/s, ζ = {row['lin_damping']:.2f}.",
        f"θ̂ is exact after {int(row['n_updates'])} update(s), the first at t = {row['first_update_time']:.2f} s.",
    ]
    d = gains[(np.isclose(gains["alpha"], default[0])) & (np.isclose(gains["beta"], default[1]))]
    if len(d):
        dr = d.iloc[0]
        dts = dr[speed]
        reasons.append(
            f"compared with the default α = {default[0]:g}, β = {default[1]:g}: settling "
            f"{'n/a' if not np.isfinite(dts) else f'{dts:.2f} s'} → {row[speed]:.2f} s, peak torque "
            f"{dr[effort]:.1f} → {row[effort]:.1f} N·m."
        )
    return Recommendation(float(row["alpha"]), float(row["beta"]), float(row["period"]), float(row["margin"]),
                          {k: (v.item() if hasattr(v, "item") else v) for k, v in row.items()}, reasons)


def recommend_trigger(trigger: Any, chosen: Recommendation, *, tolerance: float = 1e-6) -> Recommendation:
    """Refine a recommendation's (T, c) from a trigger map at its gains (module docstring, step 4).

    Parameters
    ----------
    trigger : pandas.DataFrame
        A trigger map (:func:`trigger_map`) at the recommended gains.
    chosen : Recommendation
        The recommendation to refine.
    tolerance : float
        Largest final relative parameter error of a candidate.

    Examples
    --------
    >>> import pandas as pd
    >>> t = pd.DataFrame({"period": [2.0, 5.0], "margin": [0.8, 0.8], "status": ["ok", "ok"],
    ...     "settling_time": [4.0, 4.02], "final_param_error": [0.0, 0.0], "n_events": [9, 4],
    ...     "first_update_time": [1.7, 1.7], "n_updates": [1, 1]})
    >>> recommend_trigger(t, Recommendation(1.0, 1.0, 5.0, 0.8)).period
    5.0
    """
    cand = _candidates(trigger, tolerance, None)
    if not cand.any():
        return replace(chosen, reasons=chosen.reasons + ["no (T, c) in the trigger map identifies θ and settles; "
                                                          "kept the base T and c."])
    sub = trigger[cand]
    ts = sub["settling_time"].to_numpy(dtype=float)
    near = sub[ts <= ts.min() * 1.01]
    row = near.sort_values(["n_events", "period"], ascending=[True, False]).iloc[0]
    reason = (
        f"T = {row['period']:g} s, c = {row['margin']:g}: fastest settling ({row['settling_time']:.2f} s) of the "
        f"{int(cand.sum())} (T, c) settings that identify θ at these gains, with {int(row['n_events'])} identifier "
        f"events (ties within 1 % go to fewer events); first update at t = {row['first_update_time']:.2f} s."
    )
    metrics = dict(chosen.metrics)
    metrics.update({f"trigger_{k}": (v.item() if hasattr(v, "item") else v) for k, v in row.items()})
    return replace(chosen, period=float(row["period"]), margin=float(row["margin"]), metrics=metrics,
                   reasons=chosen.reasons + [reason])


@dataclass(frozen=True)
class TuningResult:
    """Everything :func:`tune` computed.

    Parameters
    ----------
    gains : pandas.DataFrame
        The (α, β) map.
    trigger : pandas.DataFrame
        The (T, c) map at the recommended gains.
    pareto : ndarray of bool
        Pareto-optimal rows of ``gains`` among the admissible ones.
    recommendation : Recommendation
        The chosen setting.
    base : RunSpec
        The settings the maps vary from.

    Examples
    --------
    >>> r = tune([1.0], [1.0], [5.0], [0.8], base=RunSpec(horizon=8.0), executor="serial", progress=False)
    >>> len(r.gains), len(r.trigger), r.pareto.tolist()
    (1, 1, [True])
    """

    gains: Any
    trigger: Any
    pareto: np.ndarray
    recommendation: Recommendation
    base: RunSpec


def tune(
    alphas: Sequence[float] = DEFAULT_ALPHAS,
    betas: Sequence[float] = DEFAULT_ALPHAS,
    periods: Sequence[float] = DEFAULT_PERIODS,
    margins: Sequence[float] = DEFAULT_MARGINS,
    *,
    base: RunSpec | None = None,
    min_damping: float = 0.5,
    tolerance: float = 1e-6,
    executor: Any = None,
    workers: int | None = None,
    progress: bool | None = None,
) -> TuningResult:
    """Both maps, the Pareto front and the recommendation (module docstring).

    Parameters
    ----------
    alphas, betas : sequence of float
        The (α, β) grid.
    periods, margins : sequence of float
        The (T, c) grid, simulated at the recommended gains.
    base : RunSpec, optional
        All other settings (default the paper's).
    min_damping, tolerance : float
        As for :func:`recommend`.
    executor, workers, progress
        As for :func:`~balsi.analysis.evaluate`; one executor serves both maps.

    Returns
    -------
    TuningResult

    Examples
    --------
    >>> r = tune([1.0, 2.0], [1.0], [5.0], [0.8], base=RunSpec(horizon=10.0), executor="serial", progress=False)
    >>> r.recommendation.alpha in (1.0, 2.0), len(r.recommendation.reasons) >= 4
    (True, True)
    """
    base = base or RunSpec()
    own = not isinstance(executor, Executor) and not (hasattr(executor, "submit") and hasattr(executor, "scheduler_info"))
    ex = resolve_executor(executor, workers=workers)
    try:
        gains = gain_map(alphas, betas, base=base, executor=ex, progress=progress)
        rec = recommend(gains, min_damping=min_damping, tolerance=tolerance)
        cand = _candidates(gains, tolerance, min_damping)
        front = np.zeros(len(gains), dtype=bool)
        front[np.flatnonzero(cand)] = pareto_mask(gains["settling_time"][cand], gains["peak_torque"][cand])
        trig_base = replace(base, alpha=rec.alpha, beta=rec.beta)
        trigger = trigger_map(periods, margins, base=trig_base, executor=ex, progress=progress)
        rec = recommend_trigger(trigger, rec, tolerance=tolerance)
    finally:
        if own:
            ex.close()
    return TuningResult(gains, trigger, front, rec, base)
