"""The source paper's two-link case study (DESIGN.md §2 item 6, §7)."""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

import control as ct
import numpy as np

from ..control.certainty_equivalence import CertaintyEquivalenceController, estimate_names
from ..control.lyapunov import QuadraticMargin, TrackingLyapunov
from ..control.references import ConstantReference
from ..core.checks import as_positive_scalar, as_vector, indices_of, reject_unknown
from ..core.errors import InvalidArgumentError
from ..hybrid.routing import initial_state
from ..identify.fixed import FixedEstimate
from ..identify.identifier import BaLSIIdentifier
from ..identify.parameter_sets import ParameterSet
from ..identify.regression import MomentumRegression
from ..identify.update import ExactUpdate, RelaxedUpdate
from ..models.two_link import TwoLinkArm
from .case import Case

__all__ = ["paper", "PAPER_SEED_THETA_HAT0", "paper_theta_hat0"]

#: The paper's initial guess in its own parametrisation [a1, a2, a3² − a4², a3·a4].
PAPER_SEED_THETA_HAT0 = (2.338, 0.291, 0.72, 0.2)


def paper_theta_hat0(model: TwoLinkArm | None = None) -> np.ndarray:
    """The paper's initial estimate as base parameters; gravity entries are the true ones.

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
    theta = model.base_parameters().copy()
    theta[:4] = TwoLinkArm.from_seed_theta(PAPER_SEED_THETA_HAT0)
    return theta


def paper(
    identify: bool = True,
    *,
    horizon: float = 20.0,
    period: float | None = 5.0,
    alpha: Any = None,
    beta: Any = None,
    unknown: Sequence[str] = ("a1", "a2", "a3", "a4"),
    theta_hat0: Any = None,
    q0: Sequence[float] = (0.0, math.pi / 6),
    qd0: Sequence[float] = (-0.4, -0.1),
    q_des: Sequence[float] = (-math.pi / 2, 0.0),
    lyapunov: Any = None,
    margin: Any = None,
    update: ExactUpdate | RelaxedUpdate | None = None,
    parameter_set: ParameterSet | None = None,
    model: TwoLinkArm | None = None,
    plant: Any = None,
    method: str = "DOP853",
    rtol: float = 1e-9,
    atol: float = 1e-11,
    output_step: float = 0.01,
    **kwargs: Any,
) -> Case:
    """The paper's closed loop: two-link arm, backstepping CE controller, BaLSI identifier.

    Defaults are DESIGN.md §2 item 6: q(0) = (0, π/6), q̇(0) = (−0.4, −0.1) rad/s,
    q_des = (−π/2, 0), T = 5 s, V = ½(|e1|² + 2.5|e2|²), a = 0.8(|e1|² + |e2|²),
    α = β = I, 20 s, four unknowns a1..a4 with the paper's initial guess, gravity known.

    Parameters
    ----------
    identify : bool
        With the identifier (True) or with θ̂ = θ̂0 throughout (False).
    horizon : float
        Simulated time (s).
    period : float or None
        T of eq. (9); None disables the periodic update.
    alpha, beta : array_like, optional
        Controller gains (default identity).
    unknown : sequence of str
        Parameters to estimate; the others are known exactly.
    theta_hat0 : array_like, optional
        Initial estimate of all seven parameters (default :func:`paper_theta_hat0`).
    q0, qd0, q_des : sequence of float
        Initial joint angles and rates, and the set-point.
    lyapunov, margin : callable, optional
        The trigger's V and a (default the paper's).
    update : ExactUpdate or RelaxedUpdate, optional
        Update law (default exact).
    parameter_set : ParameterSet, optional
        Θ (default the whole space; the paper's θ̂0 is not physically consistent).
    model : TwoLinkArm, optional
        The arm (default the paper's parameters); the controller and identifier use it.
    plant : control.InputOutputSystem, optional
        A block to use as the plant instead of ``model.plant()`` (for example an FMU
        loaded with :func:`balsi.fmi.load`); it must take ``tau1, tau2`` and give
        ``q1, q2, qd1, qd2``, and its state starts as given by its own default state
        unless it is named ``arm`` with four states.
    method, rtol, atol : str, float, float
        Solver settings stored in ``case.solver``.
    output_step : float
        Spacing of the recorded output times.

    Returns
    -------
    Case
        Run it with :func:`balsi.simulate`.

    Examples
    --------
    >>> case = paper()
    >>> case.horizon, case.solver["method"], case.meta["unknown"]
    (20.0, 'DOP853', ('a1', 'a2', 'a3', 'a4'))
    """
    reject_unknown(kwargs, "paper")
    model = TwoLinkArm() if model is None else model
    if not isinstance(model, TwoLinkArm):
        raise TypeError(f"model must be a TwoLinkArm, got {type(model).__name__}")
    horizon = as_positive_scalar(horizon, "horizon")
    output_step = as_positive_scalar(output_step, "output_step")
    names = model.parameter_names
    unknown = tuple(names[i] for i in indices_of(unknown, names, "unknown"))
    theta_true = model.base_parameters()
    theta_hat0 = paper_theta_hat0(model) if theta_hat0 is None else as_vector(theta_hat0, "theta_hat0", len(names))
    theta_hat0 = np.array(theta_hat0, dtype=float)
    known = [i for i, n in enumerate(names) if n not in unknown]
    theta_hat0[known] = theta_true[known]  # known parameters are exact
    lyapunov = TrackingLyapunov() if lyapunov is None else lyapunov
    margin = QuadraticMargin() if margin is None else margin

    if plant is None:
        plant = model.plant(name="arm")
    else:
        missing = [n for n in model.signals["q"] + model.signals["qd"] if n not in plant.output_labels]
        missing += [n for n in model.signals["tau"] if n not in plant.input_labels]
        if missing:
            raise InvalidArgumentError(f"plant lacks the arm's signals {missing}")
    reference = ConstantReference(as_vector(q_des, "q_des", 2), name="reference")
    controller = CertaintyEquivalenceController(model, alpha, beta, name="controller")
    if identify:
        estimator = BaLSIIdentifier(
            MomentumRegression(model),
            theta_hat0,
            unknown=unknown,
            parameter_set=parameter_set,
            update=update,
            lyapunov=lyapunov,
            margin=margin,
            period=period,
            name="identifier",
        )
    else:
        estimator = FixedEstimate(theta_hat0, names, name="estimate")
    sig = model.signals
    outputs = sig["q"] + sig["qd"] + sig["tau"] + sig["e_q"] + sig["e_qd"] + estimate_names(names)
    system = ct.interconnect(
        [plant, reference, controller, estimator],
        inputs=[],
        outputs=outputs,
        name="paper" if identify else "paper_no_identifier",
        check_unused=False,
    )
    x_arm = np.concatenate([as_vector(q0, "q0", 2), as_vector(qd0, "qd0", 2)])
    plant_x0 = {plant.name: x_arm} if plant.nstates == 4 else {}
    if hasattr(plant, "set_initial_state"):  # FMU blocks take q(0), q̇(0) as start values
        plant.set_initial_state(dict(zip(model.signals["q"] + model.signals["qd"], x_arm)))
    x0 = initial_state(system, plant_x0)
    n_out = int(round(horizon / output_step))
    return Case(
        name="paper",
        system=system,
        x0=x0,
        horizon=horizon,
        solver={"method": method, "rtol": float(rtol), "atol": float(atol)},
        t_eval=np.linspace(0.0, horizon, n_out + 1),
        blocks={
            "plant": plant,
            "reference": reference,
            "controller": controller,
            ("identifier" if identify else "estimate"): estimator,
        },
        meta={
            "scenario": "paper",
            "identify": identify,
            "model": model,
            "theta_names": names,
            "theta_true": theta_true,
            "theta_hat0": theta_hat0,
            "unknown": unknown,
            "q_des": np.asarray(q_des, dtype=float),
            "lyapunov": lyapunov,
            "margin": margin,
            "period": period,
        },
    )
