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
    period: float | None = 5.0,
    alpha: Any = None,
    beta: Any = None,
    theta_hat0: Any = None,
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
    period : float or None
        T of eq. (9); None or 0 disables the periodic update.
    alpha, beta : array_like, optional
        Controller gains: a scalar, a length-2 diagonal or a 2x2 matrix with positive
        definite symmetric part (default identity).
    theta_hat0 : array_like, optional
        Initial estimate of the seven base parameters (default the paper's guess).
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
    >>> sv = controller_start_values(period=2.0, alpha=[1.0, 2.0])
    >>> sv["T"], sv["alpha_22"], sv["estimate_b1"]
    (2.0, 2.0, False)
    """
    reject_unknown(kwargs, "controller_start_values")
    from ..cases.paper import paper_theta_hat0

    model = TwoLinkArm() if model is None else model
    if not isinstance(model, TwoLinkArm):
        raise InvalidArgumentError(f"model must be a TwoLinkArm, got {type(model).__name__}")
    names = model.parameter_names
    a = as_gain_matrix(alpha, "alpha", 2)
    b = as_gain_matrix(beta, "beta", 2)
    theta0 = paper_theta_hat0(model) if theta_hat0 is None else as_vector(theta_hat0, "theta_hat0", len(names))
    est = indices_of(unknown, names, "unknown")
    if not est:
        raise InvalidArgumentError("unknown must name at least one parameter")
    theta0 = np.array(theta0, dtype=float)
    known = [i for i in range(len(names)) if i not in est]
    theta0[known] = model.base_parameters()[known]  # known parameters are exact, as in balsi.cases.paper
    if parameter_set is not None:
        from ..identify.parameter_sets import ParameterSet

        if not isinstance(parameter_set, ParameterSet):
            raise InvalidArgumentError(f"parameter_set must be a balsi.identify.ParameterSet, got {parameter_set!r}")
        parameter_set.check_dimension(len(names))
        if not parameter_set.contains(theta0):
            raise ParameterSetError(
                f"the initial estimate {np.array2string(theta0, precision=6)} is outside the parameter set "
                f"{type(parameter_set).__name__}; choose theta_hat0 in the set"
            )
    qd = as_vector(q_des, "q_des", 2)
    out: dict[str, Any] = {}
    for g, mat in (("alpha", a), ("beta", b)):
        for i in range(2):
            for j in range(2):
                out[f"{g}_{i + 1}{j + 1}"] = float(mat[i, j])
    for k, n in enumerate(names):
        out[f"{n}_hat0"] = float(theta0[k])
        out[f"estimate_{n}"] = k in est
    if period is None or period == 0:
        out["period_enabled"] = False
    else:
        out["T"] = as_positive_scalar(period, "period")
        out["period_enabled"] = True
    if not isinstance(trigger, (bool, np.bool_)):
        raise InvalidArgumentError(f"trigger must be True or False, got {trigger!r}")
    out["trigger_enabled"] = bool(trigger)
    if not isinstance(hold_compensation, (bool, np.bool_)):
        raise InvalidArgumentError(f"hold_compensation must be True or False, got {hold_compensation!r}")
    out["hold_compensation"] = bool(hold_compensation)
    out["position_weight"] = as_positive_scalar(position_weight, "position_weight")
    out["velocity_weight"] = as_positive_scalar(velocity_weight, "velocity_weight")
    out["margin_gain"] = as_positive_scalar(margin, "margin")
    out["rank_tol"] = as_positive_scalar(rank_tol, "rank_tol")
    data_tol = float(data_tol)
    if not 0.0 <= data_tol < 1.0:
        raise InvalidArgumentError(f"data_tol must be in [0, 1), got {data_tol!r}")
    out["data_tol"] = data_tol
    out["gravity_sign"] = int(model.gravity_sign)
    out["q1_des"], out["q2_des"] = float(qd[0]), float(qd[1])
    return out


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
        ``period`` (T; None or 0 disables the periodic update), ``alpha``, ``beta``
        (scalar, diagonal or 2x2), ``theta_hat0`` (seven base parameters; default
        the paper's guess), ``unknown`` (estimated parameters; the others are known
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
    >>> [r.path.name for r in export_controller(tempfile.mkdtemp(), period=5.0)]  # doctest: +SKIP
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
