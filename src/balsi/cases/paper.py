"""The source paper's two-link case study: a thin layer over the built-in ``paper`` scenario."""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np

from ..core.checks import reject_unknown
from ..core.errors import InvalidArgumentError
from ..identify.parameter_sets import ParameterSet
from ..identify.update import ExactUpdate, RelaxedUpdate
from ..models.two_link import TwoLinkArm
from ..scenario import Case, load_scenario
from ..scenario.build import build_case
from ..scenario.validate import NO_PERIOD

__all__ = ["paper", "PAPER_SEED_THETA_HAT0", "paper_theta_hat0"]

#: The paper's initial guess as printed, in its own parametrisation [a1, a2, a3² − a4², a3·a4]
#: (the ``paper`` scenario holds it as base parameters, ``TwoLinkArm.from_seed_theta`` of this).
PAPER_SEED_THETA_HAT0 = (2.338, 0.291, 0.72, 0.2)

#: Marks an argument of :func:`paper` left at the ``paper`` scenario's value.
_SCENARIO = None


class _ScenarioValue:
    """Default of ``period``, whose None already means "no periodic update"."""

    def __repr__(self) -> str:
        return "<the scenario's>"


_SCENARIO_PERIOD: Any = _ScenarioValue()


def paper_theta_hat0(model: TwoLinkArm | None = None) -> np.ndarray:
    """The paper's initial estimate as base parameters (the ``paper`` scenario's
    ``identifier.theta_hat0``); the other entries are the model's true ones.

    Parameters
    ----------
    model : TwoLinkArm, optional
        The arm whose true gravity parameters fill entries b1, b2c, b2s.

    Examples
    --------
    >>> np.round(paper_theta_hat0()[:4], 4)
    array([2.338 , 0.291 , 0.8785, 0.2277])
    """
    model = TwoLinkArm() if model is None else model
    if not isinstance(model, TwoLinkArm):
        raise InvalidArgumentError(f"model: expected a TwoLinkArm (the paper's arm), got {type(model).__name__}")
    theta = model.base_parameters().copy()
    names = list(model.parameter_names)
    guess = load_scenario("paper").identifier.theta_hat0  # the one home of the guess (a table of values)
    for name, value in ({} if isinstance(guess, str) else guess).items():
        theta[names.index(name)] = value
    return theta


def paper(
    identify: bool = True,
    *,
    horizon: float | None = _SCENARIO,
    period: float | str | None = _SCENARIO_PERIOD,
    alpha: Any = None,
    beta: Any = None,
    unknown: Sequence[str] | None = _SCENARIO,
    theta_hat0: Any = None,
    q0: Sequence[float] | None = _SCENARIO,
    qd0: Sequence[float] | None = _SCENARIO,
    q_des: Sequence[float] | None = _SCENARIO,
    lyapunov: Any = None,
    margin: Any = None,
    update: ExactUpdate | RelaxedUpdate | None = None,
    parameter_set: ParameterSet | None = None,
    model: TwoLinkArm | None = None,
    plant: Any = None,
    method: str | None = _SCENARIO,
    rtol: float | None = _SCENARIO,
    atol: float | None = _SCENARIO,
    output_step: float | None = _SCENARIO,
    **kwargs: Any,
) -> Case:
    """The paper's closed loop: two-link arm, backstepping CE controller, BaLSI identifier.

    Every argument left out takes the built-in ``paper`` scenario's value
    (``balsi scenarios show paper``): q(0) = (0, π/6), q̇(0) = (−0.4, −0.1) rad/s,
    q_des = (−π/2, 0), T = 5 s, V = ½(|e1|² + 2.5|e2|²), a = 0.8(|e1|² + |e2|²),
    α = β = I, 20 s, four unknowns a1..a4 with the paper's initial guess, gravity known.
    The arguments that are scenario settings are applied with
    :meth:`Scenario.replace <balsi.scenario.Scenario.replace>` (so ``case.scenario``
    describes the run); objects (``plant``, ``lyapunov``, ``margin``, ``update``,
    ``parameter_set``) are passed to the build as they are.

    Parameters
    ----------
    identify : bool
        With the identifier (True) or with θ̂ = θ̂0 throughout (False).
    horizon : float, optional
        Simulated time (s).
    period : float, "none" or None, optional
        T of eq. (9); None or "none" disables the periodic update.
    alpha, beta : array_like, optional
        Controller gains: a scalar, a per-joint diagonal or a matrix.
    unknown : sequence of str, optional
        Parameters to estimate; the others are known exactly.
    theta_hat0 : array_like, optional
        Initial estimate of all seven parameters (its known entries are replaced by the
        true values).
    q0, qd0, q_des : sequence of float, optional
        Initial joint angles and rates, and the set-point.
    lyapunov, margin : callable, optional
        The trigger's V and a (default the scenario's quadratic ones).
    update : ExactUpdate or RelaxedUpdate, optional
        Update law (default the scenario's).
    parameter_set : ParameterSet, optional
        Θ (default the scenario's, the whole space).
    model : TwoLinkArm, optional
        The arm (plant, controller and identifier); its parameters replace the scenario's.
    plant : control.InputOutputSystem, optional
        A block to use as the plant instead of the model's (for example an FMU loaded
        with :func:`balsi.fmi.load`); it must take ``tau1, tau2`` and give
        ``q1, q2, qd1, qd2``, and its state starts at q(0), q̇(0) when it has four states
        or a ``set_initial_state`` method.
    method, rtol, atol : str, float, float, optional
        Solver settings stored in ``case.solver``.
    output_step : float, optional
        Spacing of the recorded output times.

    Returns
    -------
    Case
        Run it with :func:`balsi.simulate`.

    Examples
    --------
    >>> case = paper()
    >>> case.horizon, case.solver["method"], case.unknown
    (20.0, 'DOP853', ('a1', 'a2', 'a3', 'a4'))
    >>> paper(period=None).period is None
    True
    """
    reject_unknown(kwargs, "paper")
    sc = load_scenario("paper")
    changes: dict[str, Any] = {}
    if model is not None:
        if not isinstance(model, TwoLinkArm):
            raise TypeError(f"model must be a TwoLinkArm, got {type(model).__name__}")
        changes.update({f"plant.{k}": v for k, v in _fields(model).items()})
    simple = {
        "simulation.horizon": horizon, "simulation.method": method, "simulation.rtol": rtol,
        "simulation.atol": atol, "simulation.output_step": output_step, "controller.alpha": alpha,
        "controller.beta": beta, "initial.q": q0, "initial.qd": qd0, "reference.q_des": q_des,
    }
    changes.update({k: _listed(v) for k, v in simple.items() if v is not None})
    if period is not _SCENARIO_PERIOD:
        changes["identifier.period"] = NO_PERIOD if period is None else period
    if unknown is not None:
        chosen = [unknown] if isinstance(unknown, str) else list(unknown)
        changes["identifier.unknown"] = chosen
        # Known parameters are exact: the paper's guesses of the others are dropped.
        guess = sc.identifier.theta_hat0
        changes["identifier.theta_hat0"] = guess if isinstance(guess, str) else {
            k: v for k, v in guess.items() if k in chosen}
    if changes:
        sc = sc.replace(changes)
    if theta_hat0 is not None:
        names = TwoLinkArm.parameter_names
        try:
            theta = np.asarray(theta_hat0, dtype=float).reshape(-1)
        except (TypeError, ValueError) as exc:
            raise InvalidArgumentError(f"theta_hat0 must be a vector of numbers, got {theta_hat0!r}") from exc
        if theta.size != len(names):
            raise InvalidArgumentError(f"theta_hat0 must have length {len(names)}, got length {theta.size}")
        unknown_now = tuple(sc.identifier.unknown or names)
        sc = sc.replace("identifier.theta_hat0", {p: float(theta[names.index(p)]) for p in unknown_now})
    return build_case(sc, identify, plant=plant, lyapunov=lyapunov, margin=margin, update=update,
                      parameter_set=parameter_set)


def _listed(value: Any) -> Any:
    """Arrays and sequences as lists (the TOML types :meth:`Scenario.replace` takes)."""
    if isinstance(value, (str, int, float)):
        return value
    return np.asarray(value, dtype=float).tolist()


def _fields(model: TwoLinkArm) -> dict[str, Any]:
    import dataclasses

    return {f.name: getattr(model, f.name) for f in dataclasses.fields(model)}
