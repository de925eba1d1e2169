"""Export the adaptive controller (CE controller + BaLSI identifier + triggers) as an FMU.

The FMU is compiled C (``fmus/models/BaLSIController``): nothing but the FMU is
needed at run time, in any FMI 2.0 / 3.0 co-simulation host. The options of
:func:`export_controller` become the start values of its parameters (and of the
reference inputs), so the exported FMU runs the configured scenario as is; a host
may still change any parameter before initialisation.
"""

from __future__ import annotations

import math
import os
from collections.abc import Iterable, Sequence
from typing import Any

import numpy as np

from ..core.checks import as_gain_matrix, as_positive_scalar, as_vector, indices_of, reject_unknown
from ..core.errors import InvalidArgumentError, ParameterSetError
from ..models.two_link import TwoLinkArm
from .build import BuildResult, build_fmu

__all__ = ["export_controller", "controller_start_values", "CONTROLLER_MODEL"]

#: Name of the controller model in ``fmus/models``.
CONTROLLER_MODEL = "BaLSIController"


def controller_start_values(
    *,
    theta_hat0: Any = None,
    period: float | None = 5.0,
    alpha: Any = None,
    beta: Any = None,
    unknown: Sequence[str] = ("a1", "a2", "a3", "a4"),
    q_des: Sequence[float] = (-math.pi / 2, 0.0),
    position_weight: float = 1.0,
    velocity_weight: float = 2.5,
    margin: float = 0.8,
    trigger: bool = True,
    hold_compensation: bool = True,
    rank_tol: float = 1e-10,
    data_tol: float = 1e-8,
    model: TwoLinkArm | None = None,
    parameter_set: Any = None,
    **kwargs: Any,
) -> dict[str, Any]:
    """The controller FMU's start values for a configuration (checked like the Python blocks).

    Parameters
    ----------
    theta_hat0 : array_like
        Initial estimate of the seven base parameters (required: the initial guess is the
        experiment's choice; :func:`balsi.cases.paper_theta_hat0` is the paper's). Its
        entries for known parameters are replaced by ``model``'s true values.
    period : float or None
        T of eq. (9); None or 0 disables the periodic update.
    alpha, beta : array_like, optional
        Controller gains: a scalar, a length-2 diagonal or a 2x2 matrix with positive
        definite symmetric part (default identity).
    unknown : sequence of str
        Estimated parameters; the others are known and take ``model``'s true values.
    q_des : sequence of float
        The set-point (start values of the reference inputs ``q1_des, q2_des``).
    position_weight, velocity_weight : float
        Weights of the trigger's V = (w_p |e1|² + w_v |e2|²) / 2.
    margin : float
        c of the trigger margin a(e) = c |e|².
    trigger : bool
        Whether the regulation trigger is active.
    hold_compensation : bool
        Evaluate the law at the state predicted to the middle of the step the plant holds
        the torque over (see ``fmus/README.md``); False: at the sampled state.
    rank_tol, data_tol : float
        As for :class:`balsi.identify.ExactUpdate`.
    model : TwoLinkArm, optional
        The arm (gravity sign, true parameters); default the paper's.
    parameter_set : balsi.identify.ParameterSet, optional
        Θ: the initial estimate (with the known parameters' true values) must lie in
        it. The FMU's exact update is over Rᵖ, which equals the update over Θ whenever
        G has full rank and the data are exact (the solution is then the true θ ∈ Θ).

    Raises
    ------
    InvalidArgumentError
        For a bad option.
    ParameterSetError
        If the initial estimate is outside ``parameter_set``.

    Returns
    -------
    dict
        ``{FMU variable name: value}``.

    Examples
    --------
    >>> sv = controller_start_values(theta_hat0=[2.0, 0.3, 0.9, 0.2, 0.0, 0.0, 0.0], period=2.0, alpha=[1.0, 2.0])
    >>> sv["T"], sv["alpha_22"], sv["estimate_b1"]
    (2.0, 2.0, False)
    """
    reject_unknown(kwargs, "controller_start_values")
    model = _two_link(model)
    theta0, est = _initial_estimate(theta_hat0, unknown, model, parameter_set)
    out = _gain_values(alpha, beta)
    for k, n in enumerate(model.parameter_names):
        out[f"{n}_hat0"] = float(theta0[k])
        out[f"estimate_{n}"] = k in est
    out.update(_event_values(period, trigger, hold_compensation, position_weight, velocity_weight, margin))
    out.update(_update_tolerances(rank_tol, data_tol))
    out["gravity_sign"] = int(model.gravity_sign)
    qd = as_vector(q_des, "q_des", 2)
    out["q1_des"], out["q2_des"] = float(qd[0]), float(qd[1])
    return out


def _two_link(model: Any) -> TwoLinkArm:
    model = TwoLinkArm() if model is None else model
    if not isinstance(model, TwoLinkArm):
        raise InvalidArgumentError(f"model must be a TwoLinkArm, got {type(model).__name__}")
    return model


def _initial_estimate(
    theta_hat0: Any, unknown: Sequence[str], model: TwoLinkArm, parameter_set: Any
) -> tuple[np.ndarray, tuple[int, ...]]:
    """θ̂0 with the known parameters' true values, and the indices of the unknown ones (checked in Θ)."""
    names = model.parameter_names
    if theta_hat0 is None:
        raise InvalidArgumentError(
            f"theta_hat0: expected the initial estimate of the {len(names)} base parameters "
            f"{', '.join(names)} (e.g. balsi.cases.paper_theta_hat0()), got None"
        )
    theta0 = np.array(as_vector(theta_hat0, "theta_hat0", len(names)), dtype=float)
    est = indices_of(unknown, names, "unknown")
    if not est:
        raise InvalidArgumentError("unknown must name at least one parameter")
    known = [i for i in range(len(names)) if i not in est]
    theta0[known] = model.base_parameters()[known]  # known parameters are exact, as in balsi.cases.paper
    if parameter_set is not None:
        _check_in_set(theta0, parameter_set, len(names))
    return theta0, est


def _check_in_set(theta0: np.ndarray, parameter_set: Any, n: int) -> None:
    from ..identify.parameter_sets import ParameterSet

    if not isinstance(parameter_set, ParameterSet):
        raise InvalidArgumentError(f"parameter_set must be a balsi.identify.ParameterSet, got {parameter_set!r}")
    parameter_set.check_dimension(n)
    if not parameter_set.contains(theta0):
        raise ParameterSetError(
            f"the initial estimate {np.array2string(theta0, precision=6)} is outside the parameter set "
            f"{type(parameter_set).__name__}; choose theta_hat0 in the set"
        )


def _gain_values(alpha: Any, beta: Any) -> dict[str, Any]:
    """``alpha_ij``, ``beta_ij``: the 2x2 gain matrices entry by entry."""
    out: dict[str, Any] = {}
    for g, mat in (("alpha", as_gain_matrix(alpha, "alpha", 2)), ("beta", as_gain_matrix(beta, "beta", 2))):
        for i in range(2):
            for j in range(2):
                out[f"{g}_{i + 1}{j + 1}"] = float(mat[i, j])
    return out


def _event_values(
    period: float | None,
    trigger: bool,
    hold_compensation: bool,
    position_weight: float,
    velocity_weight: float,
    margin: float,
) -> dict[str, Any]:
    """The period, the regulation trigger (its V and margin) and the hold compensation."""
    out: dict[str, Any] = {}
    if period is None or period == 0:
        out["period_enabled"] = False
    else:
        out["T"] = as_positive_scalar(period, "period")
        out["period_enabled"] = True
    out["trigger_enabled"] = _flag(trigger, "trigger")
    out["hold_compensation"] = _flag(hold_compensation, "hold_compensation")
    out["position_weight"] = as_positive_scalar(position_weight, "position_weight")
    out["velocity_weight"] = as_positive_scalar(velocity_weight, "velocity_weight")
    out["margin_gain"] = as_positive_scalar(margin, "margin")
    return out


def _update_tolerances(rank_tol: float, data_tol: float) -> dict[str, float]:
    """The exact update's rank and data tolerances."""
    out = {"rank_tol": as_positive_scalar(rank_tol, "rank_tol")}
    data_tol = float(data_tol)
    if not 0.0 <= data_tol < 1.0:
        raise InvalidArgumentError(f"data_tol must be in [0, 1), got {data_tol!r}")
    out["data_tol"] = data_tol
    return out


def _flag(value: Any, name: str) -> bool:
    if not isinstance(value, (bool, np.bool_)):
        raise InvalidArgumentError(f"{name} must be True or False, got {value!r}")
    return bool(value)


def export_controller(
    out_dir: str | os.PathLike[str],
    *,
    fmi_versions: Iterable[str] = ("2.0", "3.0"),
    sources: str | os.PathLike[str] | None = None,
    compiler: str | None = None,
    backend: str = "gcc",
    **options: Any,
) -> list[BuildResult]:
    """Write the adaptive controller as a co-simulation FMU (``BaLSIController-fmi{2,3}.fmu``).

    Inputs ``q1, q2, qd1, qd2`` and the reference ``q{i}_des, qd{i}_des, qdd{i}_des``
    (start values: the set-point ``q_des``, zero rates); outputs ``tau1, tau2``, the
    estimates ``{p}_hat``, ``V``, ``threshold``, ``n_updates``, ``last_update_time``,
    ``last_rank``, ``last_kind``. The identifier samples its inputs at the
    communication points (see ``fmus/models/BaLSIController/model.c``).

    Parameters
    ----------
    out_dir : path-like
        Output folder (created if missing).
    fmi_versions : iterable of str
        ``"2.0"`` and/or ``"3.0"``.
    sources, compiler, backend
        As for :func:`balsi.fmi.build_fmu`.
    **options
        The configuration, checked by :func:`controller_start_values`:
        ``theta_hat0`` (seven base parameters, required; :func:`balsi.cases.paper_theta_hat0`
        is the paper's guess), ``period`` (T; None or 0 disables the periodic update), ``alpha``,
        ``beta`` (scalar, diagonal or 2x2), ``unknown`` (estimated parameters; the others are known
        and take ``model``'s true values, as in :func:`balsi.cases.paper`), ``q_des`` (set-point), ``position_weight``,
        ``velocity_weight`` (the trigger's V), ``margin`` (its a(e) = c|e|²),
        ``trigger`` (regulation trigger on/off), ``rank_tol``, ``data_tol``, ``model``
        (a :class:`~balsi.models.TwoLinkArm`, for the gravity sign and default θ̂0),
        ``parameter_set`` (Θ, which must contain the initial estimate).

    Returns
    -------
    list of BuildResult

    Examples
    --------
    >>> import tempfile
    >>> from balsi.cases import paper_theta_hat0
    >>> [r.path.name for r in export_controller(tempfile.mkdtemp(), theta_hat0=paper_theta_hat0())]  # doctest: +SKIP
    ['BaLSIController-fmi2.fmu', 'BaLSIController-fmi3.fmu']
    """
    values = controller_start_values(**options)
    versions = list(fmi_versions)
    if not versions:
        raise InvalidArgumentError("fmi_versions must name at least one version")
    return [
        build_fmu(
            CONTROLLER_MODEL, out_dir, v, sources=sources, start_values=values, compiler=compiler, backend=backend
        )
        for v in versions
    ]
