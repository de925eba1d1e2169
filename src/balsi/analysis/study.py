"""One run of a study on the paper scenario: its settings, its case and its result row.

A :class:`RunSpec` fully determines a run (initial guess, initial condition, gains,
trigger settings, noise, update law, solver), so a run gives the same row wherever and
whenever it executes; :func:`run_paper` is the picklable task the executors call. It
never raises: a failure becomes a row with ``status = "failed"`` and the error.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, fields
from typing import Any

import numpy as np

from ..core.checks import as_positive_scalar
from ..core.errors import InvalidArgumentError
from .metrics import ResponseMetrics

__all__ = ["RunSpec", "build_case", "run_paper", "row_columns", "input_row", "METRIC_COLUMNS"]

_PAPER_Q0 = (0.0, math.pi / 6)
_PAPER_QD0 = (-0.4, -0.1)
_UNKNOWN = ("a1", "a2", "a3", "a4")

#: Columns of a row that come from :class:`~balsi.analysis.metrics.ResponseMetrics`.
METRIC_COLUMNS = tuple(f.name for f in fields(ResponseMetrics))


@dataclass(frozen=True)
class RunSpec:
    """Settings of one run of the paper scenario.

    Parameters
    ----------
    run_id : int
        Key of the run in a study.
    scale : tuple of float or None
        θ̂0 of each unknown is ``scale[k] * θ_k`` (true value); None: the paper's θ̂0.
    q0, qd0 : tuple of float
        Initial joint angles [rad] and rates [rad/s].
    alpha, beta : float
        Controller gains (times the identity).
    period : float or None
        T [s]; None disables the periodic update.
    margin : float
        c in the trigger margin a(e) = c |e|².
    noise, noise_rate : float
        RMS measurement noise of the angles [rad] and rates [rad/s] (0: none).
    noise_bandwidth : float
        Noise bandwidth [Hz].
    noise_seed : int
        Seed of the noise.
    update : {"exact", "relaxed"}
        Update law (21) or (23).
    gamma : float
        γ of the relaxed law. G's eigenvalues are O(0.01–10) on this scenario, so
        γ = 1 barely moves θ̂ along weakly excited directions (noise-free runs then
        need many updates); γ ≈ 1e4 behaves like least squares on the excited ones
        and is the default.
    unknown : tuple of str
        Estimated parameters.
    horizon : float
        Simulated time [s].
    rtol, atol : float
        Solver tolerances.
    output_step : float
        Spacing of the recorded samples [s] (the metrics are computed on them).

    Examples
    --------
    >>> RunSpec(run_id=3, scale=(0.5, 0.5, 0.5, 0.5)).theta_hat0()[:2].round(3).tolist()
    [1.67, 0.485]
    """

    run_id: int = 0
    scale: tuple[float, ...] | None = None
    q0: tuple[float, float] = _PAPER_Q0
    qd0: tuple[float, float] = _PAPER_QD0
    alpha: float = 1.0
    beta: float = 1.0
    period: float | None = 5.0
    margin: float = 0.8
    noise: float = 0.0
    noise_rate: float = 0.0
    noise_bandwidth: float = 2.0
    noise_seed: int = 0
    update: str = "exact"
    gamma: float = 1e4
    unknown: tuple[str, ...] = _UNKNOWN
    horizon: float = 20.0
    rtol: float = 1e-9
    atol: float = 1e-11
    output_step: float = 0.01

    def __post_init__(self) -> None:
        if not isinstance(self.run_id, int) or isinstance(self.run_id, bool) or self.run_id < 0:
            raise InvalidArgumentError(f"run_id must be a non-negative int, got {self.run_id!r}")
        if self.scale is not None and len(self.scale) != len(self.unknown):
            raise InvalidArgumentError(f"scale must have one factor per unknown ({len(self.unknown)}), got {len(self.scale)}")
        for name in ("alpha", "beta", "margin", "gamma", "horizon", "rtol", "atol", "output_step", "noise_bandwidth"):
            as_positive_scalar(getattr(self, name), name)
        if self.period is not None:
            as_positive_scalar(self.period, "period")
        for name in ("noise", "noise_rate"):
            val = float(getattr(self, name))
            if not (val >= 0.0 and math.isfinite(val)):
                raise InvalidArgumentError(f"{name} must be finite and >= 0, got {val!r}")
        if self.update not in ("exact", "relaxed"):
            raise InvalidArgumentError(f"update must be 'exact' or 'relaxed', got {self.update!r}")

    def theta_hat0(self) -> np.ndarray:
        """The initial estimate of all parameters."""
        from ..cases.paper import paper_theta_hat0
        from ..models.two_link import TwoLinkArm

        model = TwoLinkArm()
        if self.scale is None:
            return paper_theta_hat0(model)
        theta = model.base_parameters().copy()
        names = list(model.parameter_names)
        for name, s in zip(self.unknown, self.scale):
            theta[names.index(name)] *= float(s)
        return theta

    def as_dict(self) -> dict[str, Any]:
        """The settings as a plain dict."""
        return asdict(self)


def build_case(spec: RunSpec) -> Any:
    """The paper case for a run's settings.

    Parameters
    ----------
    spec : RunSpec
        The run.

    Returns
    -------
    Case
        :func:`balsi.cases.paper` with those settings (and a noisy plant if asked).

    Examples
    --------
    >>> build_case(RunSpec(noise=1e-3, horizon=2.0)).blocks["plant"].noise[0].bandwidth
    2.0
    """
    from ..cases.paper import paper
    from ..control.lyapunov import QuadraticMargin
    from ..identify.update import ExactUpdate, RelaxedUpdate
    from ..models.two_link import TwoLinkArm
    from .noise import noisy_plant

    model = TwoLinkArm()
    plant = None
    if spec.noise > 0.0 or spec.noise_rate > 0.0:
        plant = noisy_plant(model, spec.noise, spec.noise_rate, bandwidth=spec.noise_bandwidth,
                            seed=spec.noise_seed, name="arm")
    return paper(
        identify=True,
        horizon=spec.horizon,
        period=spec.period,
        alpha=spec.alpha,
        beta=spec.beta,
        unknown=spec.unknown,
        theta_hat0=spec.theta_hat0(),
        q0=spec.q0,
        qd0=spec.qd0,
        margin=QuadraticMargin(spec.margin),
        update=RelaxedUpdate(spec.gamma) if spec.update == "relaxed" else ExactUpdate(),
        model=model,
        plant=plant,
        rtol=spec.rtol,
        atol=spec.atol,
        output_step=spec.output_step,
    )


def _input_columns(unknown: tuple[str, ...]) -> list[str]:
    return ([f"scale_{p}" for p in unknown] + ["q0_1", "q0_2", "qd0_1", "qd0_2", "alpha", "beta", "period",
            "margin", "noise", "noise_rate", "update", "gamma"])


def row_columns(unknown: tuple[str, ...] = _UNKNOWN) -> list[str]:
    """The columns of a result row for the given unknowns.

    Parameters
    ----------
    unknown : tuple of str
        Estimated parameters (one ``scale_`` and one ``theta_`` column each).

    Examples
    --------
    >>> row_columns(("a1",))[:4]
    ['run_id', 'status', 'error', 'scale_a1']
    """
    return (["run_id", "status", "error"] + _input_columns(tuple(unknown)) + list(METRIC_COLUMNS)
            + [f"theta_{p}" for p in unknown])


def input_row(spec: RunSpec) -> dict[str, Any]:
    """The settings columns of a run's row.

    Parameters
    ----------
    spec : RunSpec
        The run.

    Examples
    --------
    >>> input_row(RunSpec(scale=(0.5, 0.5, 0.5, 0.5)))["scale_a1"]
    0.5
    """
    from ..models.two_link import TwoLinkArm

    model = TwoLinkArm()
    names, true, th0 = list(model.parameter_names), model.base_parameters(), spec.theta_hat0()
    row: dict[str, Any] = {}
    for i, p in enumerate(spec.unknown):
        k = names.index(p)
        if spec.scale is not None:
            row[f"scale_{p}"] = float(spec.scale[i])
        else:  # the paper's guess, as a ratio to the truth
            row[f"scale_{p}"] = float(th0[k] / true[k]) if true[k] != 0 else math.nan
    row.update({
        "q0_1": float(spec.q0[0]), "q0_2": float(spec.q0[1]), "qd0_1": float(spec.qd0[0]), "qd0_2": float(spec.qd0[1]),
        "alpha": float(spec.alpha), "beta": float(spec.beta),
        "period": math.inf if spec.period is None else float(spec.period), "margin": float(spec.margin),
        "noise": float(spec.noise), "noise_rate": float(spec.noise_rate), "update": spec.update,
        "gamma": float(spec.gamma),
    })
    return row


def run_paper(spec: RunSpec) -> dict[str, Any]:
    """Simulate one run and return its row (never raises for a failing run).

    Parameters
    ----------
    spec : RunSpec
        The run.

    Returns
    -------
    dict
        ``run_id``, ``status`` ("ok" or "failed"), ``error``, the settings
        (:func:`input_row`), the :class:`~balsi.analysis.metrics.ResponseMetrics` and the
        final estimate ``theta_{p}``.

    Examples
    --------
    >>> row = run_paper(RunSpec(horizon=8.0, rtol=1e-8, atol=1e-10))
    >>> row["status"], row["n_updates"], row["final_param_error"] < 1e-6
    ('ok', 1, True)
    """
    from ..hybrid.simulator import simulate
    from .metrics import estimates, response_metrics

    row: dict[str, Any] = {"run_id": spec.run_id, "status": "ok", "error": ""}
    try:
        row.update(input_row(spec))
        case = build_case(spec)
        res = simulate(case)
        row.update(response_metrics(case, res).as_dict())
        final = estimates(case, res)[:, -1]
        row.update({f"theta_{p}": float(v) for p, v in zip(spec.unknown, final)})
    except Exception as exc:  # noqa: BLE001 - a failing run is data, the study goes on
        row["status"] = "failed"
        row["error"] = f"{type(exc).__name__}: {exc}"
    return row
