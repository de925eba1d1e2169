"""What the controller FMU is exported with: one checked configuration, from a case or from options.

:func:`config_from_case` reads a built closed loop (a :class:`balsi.scenario.Case`, or
anything with its fields: ``model``, ``controller_block``, ``estimator_block``,
``reference_block``, ``horizon``): the model, the gains, the trigger, the identifier's
settings, θ̂0 and the reference. :func:`two_link_config` is the older keyword form for the
paper's two-link arm. Both give a :class:`ControllerConfig`, whose values become the FMU's
start values.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from ..control.certainty_equivalence import CertaintyEquivalenceController
from ..control.lyapunov import QuadraticMargin, TrackingLyapunov
from ..control.references import ConstantReference
from ..core.checks import as_gain_matrix, as_positive_scalar, as_vector, indices_of, reject_unknown
from ..core.errors import FMUError, InvalidArgumentError, ParameterSetError
from ..hybrid.options import SimulationOptions
from ..identify.identifier import BaLSIIdentifier
from ..identify.regression import MomentumRegression
from ..identify.resolution import Resolution
from ..identify.update import ExactUpdate, RelaxedUpdate
from ..models.euler_lagrange import EulerLagrangeModel
from ..models.two_link import TwoLinkArm
from .controller_reference import ReferenceGenerator, generator_of

__all__ = ["ControllerConfig", "config_from_case", "two_link_config", "DEFAULT_STEP", "HOST_DELAYS"]

#: The communication step of the FMU's default experiment [s].
DEFAULT_STEP = 1e-3
#: Values of ``host_delay``: -1 found from the data, 0 (Gauss–Seidel), 1 (Jacobi).
HOST_DELAYS = (-1, 0, 1)


@dataclass(frozen=True)
class ControllerConfig:
    """Everything the controller FMU's start values say (see ``fmus/models/BaLSIController/model.c``).

    Attributes
    ----------
    model : EulerLagrangeModel
        The identification model (its C comes from :func:`balsi.fmi.model_c.model_sources`).
    alpha, beta : ndarray
        The n × n gains.
    theta_hat0 : ndarray
        θ̂0, the known entries at the model's values.
    unknown : tuple of str
        The estimated parameters.
    period : float or None
        T, or None without the periodic update.
    trigger : bool
        Whether the regulation trigger is on.
    position_weight, velocity_weight, margin : float
        V = (w_p |e1|² + w_v |e2|²)/2 and a(e) = c |e|².
    rank_tol, data_tol : float
        As for :class:`balsi.identify.ExactUpdate`.
    gamma : float or None
        The relaxed update's γ, None for the exact update.
    data_rtol, data_atol : float
        The data's resolution (as :class:`balsi.identify.Resolution`'s tolerances).
    hold_compensation : bool
        Evaluate the law at the state predicted to the middle of the held step.
    host_delay, torque_source : int
        The host's loop delay (-1: found) and the applied-torque hypothesis (-1: found).
    reference : tuple of ndarray
        q_des, q̇_des, q̈_des at the start (start values of the reference inputs).
    generator : ReferenceGenerator
        The FMU's own reference generator and whether the law reads it or the inputs.
    horizon, step : float
        The default experiment.
    """

    model: EulerLagrangeModel
    alpha: np.ndarray
    beta: np.ndarray
    theta_hat0: np.ndarray
    unknown: tuple[str, ...]
    period: float | None = 5.0
    trigger: bool = True
    position_weight: float = 1.0
    velocity_weight: float = 2.5
    margin: float = 0.8
    rank_tol: float = 1e-10
    data_tol: float = 0.0
    gamma: float | None = None
    data_rtol: float = 0.0
    data_atol: float = 0.0
    hold_compensation: bool = True
    host_delay: int = -1
    torque_source: int = -1
    reference: tuple[np.ndarray, np.ndarray, np.ndarray] = field(default=(np.zeros(0),) * 3)
    generator: ReferenceGenerator = field(default_factory=ReferenceGenerator)
    horizon: float = 20.0
    step: float = DEFAULT_STEP

    @property
    def n_dof(self) -> int:
        """Number of joints."""
        return int(self.model.n_dof)

    @property
    def parameter_names(self) -> tuple[str, ...]:
        """Names of θ."""
        return tuple(self.model.parameter_names)

    @property
    def parameter_units(self) -> Mapping[str, str]:
        """Units of θ's entries, where the model gives them."""
        return dict(getattr(self.model, "parameter_units", {}) or {})

    @property
    def model_label(self) -> str:
        """The model's class name, for the description."""
        return type(self.model).__name__

    def _per_joint(self, revolute: str | None, prismatic: str | None) -> list[str | None]:
        kinds = tuple(getattr(self.model, "prismatic_joints", (False,) * self.n_dof))
        return [prismatic if p else revolute for p in kinds]

    @property
    def joint_units(self) -> list[str | None]:
        """rad or m per joint."""
        return self._per_joint("rad", "m")

    @property
    def rate_units(self) -> list[str | None]:
        """rad/s or m/s per joint."""
        return self._per_joint("rad/s", "m/s")

    @property
    def acceleration_units(self) -> list[str | None]:
        """rad/s2 or m/s2 per joint."""
        return self._per_joint("rad/s2", "m/s2")

    @property
    def force_units(self) -> list[str | None]:
        """N.m or N per joint."""
        return self._per_joint("N.m", "N")


def _initial_estimate(theta_hat0: Any, unknown: Sequence[str], model: EulerLagrangeModel,
                      parameter_set: Any) -> tuple[np.ndarray, tuple[str, ...]]:
    """θ̂0 with the known parameters' true values, and the unknown names (θ̂0 checked in Θ)."""
    names = tuple(model.parameter_names)
    if theta_hat0 is None:
        raise InvalidArgumentError(
            f"theta_hat0: expected the initial estimate of the {len(names)} base parameters "
            f"{', '.join(names)} (e.g. balsi.cases.paper_theta_hat0()), got None"
        )
    theta0 = np.array(as_vector(theta_hat0, "theta_hat0", len(names)), dtype=float)
    est = indices_of(unknown, names, "unknown")
    if not est:
        raise InvalidArgumentError("unknown: expected at least one parameter to estimate, got none")
    known = [i for i in range(len(names)) if i not in est]
    theta0[known] = np.asarray(model.base_parameters(), dtype=float)[known]  # known parameters are exact
    if parameter_set is not None:
        _check_in_set(theta0, parameter_set, len(names))
    return theta0, tuple(names[i] for i in est)


def _check_in_set(theta0: np.ndarray, parameter_set: Any, n: int) -> None:
    from ..identify.parameter_sets import ParameterSet

    if not isinstance(parameter_set, ParameterSet):
        raise InvalidArgumentError(f"parameter_set: expected a balsi.identify.ParameterSet, got {parameter_set!r}")
    parameter_set.check_dimension(n)
    if not parameter_set.contains(theta0):
        raise ParameterSetError(
            f"theta_hat0: expected an initial estimate in the parameter set {type(parameter_set).__name__}, got "
            f"{np.array2string(theta0, precision=6)}"
        )


def _flag(value: Any, name: str) -> bool:
    if not isinstance(value, (bool, np.bool_)):
        raise InvalidArgumentError(f"{name}: expected True or False, got {value!r}")
    return bool(value)


def _choice(value: Any, name: str, allowed: Sequence[int]) -> int:
    if isinstance(value, (bool, np.bool_)) or not isinstance(value, (int, np.integer)) or int(value) not in allowed:
        raise InvalidArgumentError(f"{name}: expected one of {list(allowed)}, got {value!r}")
    return int(value)


def _data_tol(value: Any) -> float:
    x = float(value)
    if not 0.0 <= x < 1.0:
        raise InvalidArgumentError(f"data_tol: expected a number in [0, 1), got {value!r}")
    return x


def _fmu_options(hold_compensation: Any, host_delay: Any, torque_source: Any, step: Any) -> dict[str, Any]:
    return {
        "hold_compensation": _flag(hold_compensation, "hold_compensation"),
        "host_delay": _choice(host_delay, "host_delay", HOST_DELAYS),
        "torque_source": _choice(torque_source, "torque_source", range(-1, 5)),
        "step": as_positive_scalar(step, "step"),
    }


def two_link_config(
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
    host_delay: int = -1,
    torque_source: int = -1,
    **kwargs: Any,
) -> ControllerConfig:
    """The configuration of the paper's two-link controller from keyword options (the older API).

    The scenario form (:func:`config_from_case` of ``balsi.load_scenario("paper")`` with its
    ``--set`` overrides) says the same for any model; this one stays for the two-link arm.
    ``theta_hat0`` is required (:func:`balsi.cases.paper_theta_hat0` is the paper's guess).
    ``data_tol`` keeps this form's old default 1e-8: with no solver tolerances to take the
    data's resolution from, it is what keeps an estimate that explains the sampled data to
    the quadrature's O(h⁴).

    Raises
    ------
    InvalidArgumentError
        For a bad option, naming it.
    ParameterSetError
        If θ̂0 is outside ``parameter_set``.

    Examples
    --------
    >>> from balsi.cases import paper_theta_hat0
    >>> cfg = two_link_config(theta_hat0=paper_theta_hat0(), period=2.0, alpha=[1.0, 2.0])
    >>> cfg.period, float(cfg.alpha[1, 1]), cfg.unknown
    (2.0, 2.0, ('a1', 'a2', 'a3', 'a4'))
    """
    reject_unknown(kwargs, "two_link_config")
    model = TwoLinkArm() if model is None else model
    if not isinstance(model, TwoLinkArm):
        raise InvalidArgumentError(f"model: expected a TwoLinkArm, got {type(model).__name__}")
    theta0, est = _initial_estimate(theta_hat0, unknown, model, parameter_set)
    return ControllerConfig(
        model=model, alpha=as_gain_matrix(alpha, "alpha", 2), beta=as_gain_matrix(beta, "beta", 2),
        theta_hat0=theta0, unknown=est,
        period=None if period is None or period == 0 else as_positive_scalar(period, "period"),
        trigger=_flag(trigger, "trigger"), position_weight=as_positive_scalar(position_weight, "position_weight"),
        velocity_weight=as_positive_scalar(velocity_weight, "velocity_weight"),
        margin=as_positive_scalar(margin, "margin"), rank_tol=as_positive_scalar(rank_tol, "rank_tol"),
        data_tol=_data_tol(data_tol),
        reference=(as_vector(q_des, "q_des", 2), np.zeros(2), np.zeros(2)),
        generator=generator_of(ConstantReference(as_vector(q_des, "q_des", 2)), 2),
        **_fmu_options(hold_compensation, host_delay, torque_source, DEFAULT_STEP),
    )


def _trigger_of(ident: BaLSIIdentifier) -> tuple[bool, float, float, float]:
    """(armed, w_p, w_v, c) of the identifier's trigger; FMUError for a rule the FMU does not have."""
    armed = any(ev.kind == "trigger" for ev in ident.events)
    V, a = ident.lyapunov, ident.margin
    if not isinstance(V, TrackingLyapunov) or not isinstance(a, QuadraticMargin):
        raise FMUError(
            f"identifier.lyapunov / margin: the controller FMU has the tracking V = (w_p|e1|^2 + w_v|e2|^2)/2 and "
            f"a(e) = c|e|^2, got {type(V).__name__} and {type(a).__name__}"
        )
    return armed, float(V.position_weight), float(V.velocity_weight), float(a.gain)


def _law_of(ident: BaLSIIdentifier) -> tuple[float, float, float | None]:
    """(rank_tol, data_tol, gamma or None) of the identifier's update law."""
    law = ident.update_law
    if isinstance(law, ExactUpdate):
        return float(law.rank_tol), float(law.data_tol), None
    if isinstance(law, RelaxedUpdate):
        return float(law.rank_tol), 0.0, float(law.gamma)
    raise FMUError(f"identifier.update: expected the exact or relaxed law, got {type(law).__name__}")


def _data_resolution(ident: BaLSIIdentifier, case: Any) -> Resolution:
    """The identifier's given resolution, else that of a run of the case at its own tolerances."""
    solver = getattr(case, "solver", None)
    solver = solver if isinstance(solver, Mapping) else {}
    defaults = SimulationOptions()
    rtol, atol = (solver.get(k) if solver.get(k) is not None else defaults[k] for k in ("rtol", "atol"))
    try:
        return ident.resolution_at(rtol, atol)
    except InvalidArgumentError as exc:
        raise InvalidArgumentError(f"case.solver: {exc}") from exc


def config_from_case(case: Any, *, step: float = DEFAULT_STEP, hold_compensation: bool = True,
                     host_delay: int = -1, torque_source: int = -1,
                     reference_source: int | None = None) -> ControllerConfig:
    """The controller FMU's configuration of a built closed loop.

    The data's resolution (``data_rtol``, ``data_atol``) is the identifier's ``resolution=``
    when it was given one (a scenario's identifier always is: its solver tolerances). An
    identifier built without one takes its resolution from the run it is in; the export is
    no run, so it uses the tolerances a run of the case would: the case's ``solver``
    (``balsi.simulate(case)``), or :class:`~balsi.hybrid.SimulationOptions`' defaults when
    the case has none. Whether and at which tolerances the identifier ran before does not
    change the export.

    Parameters
    ----------
    case : balsi.scenario.Case or balsi.scenario.Scenario
        The loop (a scenario is built first). Its controller must be the
        certainty-equivalence law and its estimator the BaLSI identifier with the momentum
        regression of the case's model.
    step : float
        Communication step of the FMU's default experiment.
    hold_compensation : bool
        Evaluate the law at the state predicted to the middle of the held step.
    host_delay : {-1, 0, 1}
        The host's loop delay in steps; -1 finds it from ``tau_applied`` or the data.
    torque_source : {-1, 0, 1, 2, 3, 4}
        Force one applied-torque hypothesis (see ``fmus/README.md``); -1 the data's choice.
    reference_source : {0, 1} or None
        Where the law reads the reference: 0 the inputs, 1 the FMU's own generator of the
        case's reference (:func:`balsi.fmi.controller_reference.generator_of`); None: the
        generator for a moving reference, the inputs for a set-point.

    Raises
    ------
    FMUError
        For a loop the controller FMU cannot express (another controller or identifier, a
        trigger rule other than the tracking V with a quadratic margin).

    Examples
    --------
    >>> import balsi
    >>> cfg = config_from_case(balsi.load_scenario("pendulum").build())
    >>> cfg.n_dof, cfg.parameter_names
    (1, ('J', 'mgl'))
    """
    if hasattr(case, "build") and not hasattr(case, "estimator_block"):
        case = case.build()
    ctrl, ident, model = case.controller_block, case.estimator_block, case.model
    if not isinstance(ctrl, CertaintyEquivalenceController):
        raise FMUError(f"controller: the FMU has the certainty-equivalence law, got {type(ctrl).__name__}")
    if not isinstance(ident, BaLSIIdentifier):
        raise FMUError(f"identifier: the FMU has the BaLSI identifier, got {type(ident).__name__} "
                       "(a case built with identify=False?)")
    if not isinstance(ident.regression, MomentumRegression):
        raise FMUError(f"identifier.regression: the FMU has the momentum regression, got "
                       f"{type(ident.regression).__name__}")
    armed, w_p, w_v, c = _trigger_of(ident)
    rank_tol, data_tol, gamma = _law_of(ident)
    theta0, est = _initial_estimate(ident.theta0, ident.unknown, model, ident.parameter_set)
    data = _data_resolution(ident, case)
    q, qd, qdd = case.reference_block.evaluate(0.0)
    return ControllerConfig(
        model=model, alpha=np.array(ctrl.alpha, dtype=float), beta=np.array(ctrl.beta, dtype=float),
        theta_hat0=theta0, unknown=est, period=ident.period, trigger=armed, position_weight=w_p,
        velocity_weight=w_v, margin=c, rank_tol=rank_tol, data_tol=data_tol, gamma=gamma,
        data_rtol=data.rtol, data_atol=data.atol,
        reference=(np.asarray(q, float), np.asarray(qd, float), np.asarray(qdd, float)),
        generator=generator_of(case.reference_block, int(model.n_dof), reference_source),
        horizon=float(case.horizon), **_fmu_options(hold_compensation, host_delay, torque_source, step),
    )
