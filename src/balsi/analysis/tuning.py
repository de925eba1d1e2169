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
from .study import ScenarioTask, specs_of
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
    "GAIN_KEYS",
    "TRIGGER_KEYS",
    "check_tuning_grid",
]

#: The scenario keys of the (α, β) map and of the (T, c) map.
GAIN_KEYS = ("controller.alpha", "controller.beta")
TRIGGER_KEYS = ("identifier.period", "identifier.margin")
#: Short names of those keys in the maps' tables (and figures).
_SHORT = {"controller.alpha": "alpha", "controller.beta": "beta", "identifier.period": "period",
          "identifier.margin": "margin"}

#: Default gain values (α and β): 0.25 … 4, geometric, including 1.
DEFAULT_ALPHAS = tuple(float(v) for v in np.round(np.geomspace(0.25, 4.0, 9), 4))
#: Default periods T [s].
DEFAULT_PERIODS = (0.5, 1.0, 2.0, 3.0, 5.0, 8.0)
#: Default trigger margins c in a(e) = c |e|².
DEFAULT_MARGINS = (0.05, 0.1, 0.2, 0.4, 0.8, 1.6, 3.2)


def linear_metrics(case: Any) -> dict[str, float]:
    """Linearised measures of a case's loop at its set-point.

    ``lin_abscissa`` and ``lin_damping`` with θ̂ = θ (the loop after identification;
    NaN when θ is unknown), ``lin_abscissa_theta0`` with θ̂ = θ̂0 (before the first
    update). A point where no operating point is found is NaN.

    Parameters
    ----------
    case : Case
        A case built with the identifier.

    Examples
    --------
    >>> from balsi.scenario import load_scenario
    >>> m = linear_metrics(load_scenario("paper").build())
    >>> round(m["lin_abscissa"], 6), round(m["lin_damping"], 4), m["lin_abscissa_theta0"] > 0
    (-1.0, 0.7071, True)
    """
    from ..core.errors import BalsiError
    from .linearise import linearise_at_set_point

    out = {}
    for key, at in (("", "theta"), ("_theta0", "theta_hat0")):
        damp = math.nan
        out[f"lin_abscissa{key}"] = math.nan
        if at == "theta" and case.theta_true is None:
            pass
        else:
            try:
                lin = linearise_at_set_point(case, at)
                out[f"lin_abscissa{key}"], damp = lin.spectral_abscissa, lin.damping
            except BalsiError:  # no operating point: reported as NaN
                pass
        if not key:
            out["lin_damping"] = damp
    return out


def _positive_values(values: Any, name: str) -> list[float]:
    v = as_vector(values, name)
    if v.size == 0 or np.any(v <= 0):
        raise InvalidArgumentError(f"{name} must be positive numbers, got {list(np.asarray(values).reshape(-1))}")
    return [float(x) for x in v]


def check_tuning_grid(scenario: Any, keys: Sequence[str], grids: Sequence[Sequence[float]]) -> None:
    """Check that the scenario accepts every value of the grids at their keys (before any run).

    Parameters
    ----------
    scenario : Scenario
        The base scenario.
    keys : sequence of str
        Dotted keys.
    grids : sequence of sequence of float
        Values of each key.

    Raises
    ------
    ScenarioError
        Naming the key, for a value the scenario refuses.

    Examples
    --------
    >>> from balsi.scenario import load_scenario
    >>> check_tuning_grid(load_scenario("pendulum"), ["controller.alpha"], [[1.0, 2.0]])
    """
    for key, values in zip(keys, grids):
        for v in values:
            scenario.replace(key, v)


def _run_grid(scenario: Any, keys: tuple[str, str], xs: list[float], ys: list[float], executor: Any,
              workers: int | None, progress: bool | None, desc: str) -> tuple[Any, list[Any]]:
    import pandas as pd

    overrides = [{keys[0]: x, keys[1]: y} for y in ys for x in xs]
    specs = specs_of(overrides)
    task = ScenarioTask.of(scenario, keys)
    rows = evaluate(task, specs, executor=executor, workers=workers, progress=progress, desc=desc)
    table = pd.DataFrame(rows)
    for key in keys:
        table[_SHORT[key]] = [o[key] for o in overrides]
    return table, overrides


def _base_trigger(scenario: Any) -> tuple[float, float]:
    period = scenario.get("identifier.period")
    return (math.inf if period is None else float(period)), float(scenario.get("identifier.margin"))


def gain_map(
    scenario: Any,
    alphas: Sequence[float] = DEFAULT_ALPHAS,
    betas: Sequence[float] = DEFAULT_ALPHAS,
    *,
    executor: Any = None,
    workers: int | None = None,
    progress: bool | None = None,
) -> Any:
    """Simulated and linearised measures over a grid of scalar gains α, β.

    Parameters
    ----------
    scenario : Scenario
        All other settings.
    alphas, betas : sequence of float
        Gain values (``controller.alpha`` and ``controller.beta``, times the identity).
    executor, workers, progress
        As for :func:`~balsi.analysis.evaluate`.

    Returns
    -------
    pandas.DataFrame
        One row per (α, β): the run's row, ``alpha``, ``beta``, the scenario's
        ``period`` and ``margin``, and ``lin_abscissa``, ``lin_damping``,
        ``lin_abscissa_theta0``.

    Examples
    --------
    >>> from balsi.scenario import load_scenario
    >>> sc = load_scenario("pendulum").replace("simulation.horizon", 2.0)
    >>> t = gain_map(sc, [1.0], [1.0, 2.0], executor="serial", progress=False)  # doctest: +SKIP
    >>> t[["alpha", "beta"]].values.tolist()  # doctest: +SKIP
    [[1.0, 1.0], [1.0, 2.0]]
    """
    a = _positive_values(alphas, "alphas")
    b = _positive_values(betas, "betas")
    check_tuning_grid(scenario, GAIN_KEYS, [a, b])
    table, overrides = _run_grid(scenario, GAIN_KEYS, a, b, executor, workers, progress, "gain map")
    table["period"], table["margin"] = _base_trigger(scenario)
    lin = [linear_metrics(scenario.replace(o).build()) for o in overrides]
    for key in ("lin_abscissa", "lin_damping", "lin_abscissa_theta0"):
        table[key] = [m[key] for m in lin]
    return table


def trigger_map(
    scenario: Any,
    periods: Sequence[float] = DEFAULT_PERIODS,
    margins: Sequence[float] = DEFAULT_MARGINS,
    *,
    executor: Any = None,
    workers: int | None = None,
    progress: bool | None = None,
) -> Any:
    """Simulated measures over a grid of periods T and trigger margins c.

    Parameters
    ----------
    scenario : Scenario
        All other settings (gains, θ̂0, ...).
    periods, margins : sequence of float
        T values [s] (``identifier.period``) and c values of a(e) = c|e|²
        (``identifier.margin``).
    executor, workers, progress
        As for :func:`~balsi.analysis.evaluate`.

    Returns
    -------
    pandas.DataFrame
        One row per (T, c), with ``period`` and ``margin``.

    Examples
    --------
    >>> from balsi.scenario import load_scenario
    >>> sc = load_scenario("paper").replace("simulation.horizon", 3.0)
    >>> t = trigger_map(sc, [5.0], [0.4, 0.8], executor="serial", progress=False)  # doctest: +SKIP
    >>> t["first_trigger_time"].round(3).tolist()  # doctest: +SKIP
    [0.244, 1.745]
    """
    p = _positive_values(periods, "periods")
    c = _positive_values(margins, "margins")
    check_tuning_grid(scenario, TRIGGER_KEYS, [p, c])
    table, _ = _run_grid(scenario, TRIGGER_KEYS, p, c, executor, workers, progress, "trigger map")
    return table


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
    if not ok.any():
        return ok
    ok &= np.isfinite(table["settling_time"].to_numpy(dtype=float))
    perr = table["final_param_error"].to_numpy(dtype=float)
    if np.isfinite(perr).any():  # all NaN: the true θ is unknown (an FMU plant), not a criterion
        ok &= perr < tolerance
    if min_damping is not None and "lin_damping" in table:
        damp = table["lin_damping"].to_numpy(dtype=float)
        if np.isfinite(damp).any():
            ok &= damp >= min_damping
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
    scenario : Scenario
        The scenario the maps vary from.

    Examples
    --------
    >>> r = TuningResult(None, None, np.array([True]), Recommendation(1.0, 1.0, 5.0, 0.8), None)
    >>> r.pareto.tolist()
    [True]
    """

    gains: Any
    trigger: Any
    pareto: np.ndarray
    recommendation: Recommendation
    scenario: Any


def tune(
    scenario: Any,
    alphas: Sequence[float] = DEFAULT_ALPHAS,
    betas: Sequence[float] = DEFAULT_ALPHAS,
    periods: Sequence[float] = DEFAULT_PERIODS,
    margins: Sequence[float] = DEFAULT_MARGINS,
    *,
    min_damping: float = 0.5,
    tolerance: float = 1e-6,
    executor: Any = None,
    workers: int | None = None,
    progress: bool | None = None,
) -> TuningResult:
    """Both maps, the Pareto front and the recommendation (module docstring).

    Every argument, and every grid value against the scenario, is checked before the
    first run.

    Parameters
    ----------
    scenario : Scenario
        All other settings.
    alphas, betas : sequence of float
        The (α, β) grid.
    periods, margins : sequence of float
        The (T, c) grid, simulated at the recommended gains.
    min_damping, tolerance : float
        As for :func:`recommend`.
    executor, workers, progress
        As for :func:`~balsi.analysis.evaluate`; one executor serves both maps.

    Returns
    -------
    TuningResult

    Examples
    --------
    >>> from balsi.scenario import load_scenario
    >>> sc = load_scenario("paper").replace("simulation.horizon", 10.0)
    >>> r = tune(sc, [1.0, 2.0], [1.0], [5.0], [0.8], executor="serial", progress=False)  # doctest: +SKIP
    >>> r.recommendation.alpha in (1.0, 2.0), len(r.recommendation.reasons) >= 4  # doctest: +SKIP
    (True, True)
    """
    a, b = _positive_values(alphas, "alphas"), _positive_values(betas, "betas")
    p, c = _positive_values(periods, "periods"), _positive_values(margins, "margins")
    md = float(min_damping)
    if not (math.isfinite(md) and -1.0 <= md <= 1.0):
        raise InvalidArgumentError(f"min_damping must be a damping ratio in [-1, 1], got {min_damping!r}")
    tol = float(tolerance)
    if not (math.isfinite(tol) and tol > 0):
        raise InvalidArgumentError(f"tolerance must be a positive number, got {tolerance!r}")
    check_tuning_grid(scenario, GAIN_KEYS + TRIGGER_KEYS, [a, b, p, c])
    own = not isinstance(executor, Executor) and not (
        hasattr(executor, "submit") and hasattr(executor, "scheduler_info"))
    ex = resolve_executor(executor, workers=workers)
    try:
        gains = gain_map(scenario, a, b, executor=ex, progress=progress)
        rec = recommend(gains, min_damping=md, tolerance=tol)
        cand = _candidates(gains, tol, md)
        front = np.zeros(len(gains), dtype=bool)
        front[np.flatnonzero(cand)] = pareto_mask(gains["settling_time"][cand], gains["peak_torque"][cand])
        chosen = scenario.replace({"controller.alpha": rec.alpha, "controller.beta": rec.beta})
        trigger = trigger_map(chosen, p, c, executor=ex, progress=progress)
        rec = recommend_trigger(trigger, rec, tolerance=tol)
    finally:
        if own:
            ex.close()
    return TuningResult(gains, trigger, front, rec, scenario)
