"""The case: a built closed loop with everything needed to simulate and report it."""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from types import MappingProxyType
from typing import Any

import control as ct
import numpy as np

from ..core.events import StateEvent, TimedEvent
from ..hybrid.options import SimulationOptions
from ..models.euler_lagrange import EulerLagrangeModel
from .spec import ScenarioSpec

__all__ = ["Case"]


@dataclass(frozen=True, eq=False)
class Case:
    """A ready-to-run closed loop; :func:`balsi.simulate` accepts it directly.

    Made by :meth:`Scenario.build <balsi.scenario.Scenario.build>`; every field is typed
    (no string-keyed dictionaries of facts).

    Parameters
    ----------
    name, scenario, identify, system, x0, horizon, t_eval, solver, model, plant_block, \
controller_block, reference_block, estimator_block, theta_names, theta_true, theta_hat0, \
unknown, signals, q_des, lyapunov, margin, period, events, params
        As the attributes below.

    Attributes
    ----------
    name : str
        The scenario's name.
    scenario : ScenarioSpec
        The scenario it was built from: the :class:`~balsi.scenario.Scenario` whose
        :meth:`~balsi.scenario.Scenario.build` made it.
    identify : bool
        With the BaLSI identifier (True) or with θ̂ = θ̂0 throughout (False).
    system : control.InterconnectedSystem
        The closed-loop diagram.
    x0 : ndarray
        Its initial state.
    horizon : float
        Simulated duration [s].
    t_eval : ndarray
        Output times.
    solver : SimulationOptions
        The settings :func:`balsi.simulate` runs it with (from the ``[simulation]`` section).
    model : EulerLagrangeModel
        The identification model (the controller's and the identifier's).
    plant_block, controller_block, reference_block, estimator_block
        The diagram's blocks; the estimator is the identifier, or the fixed estimate.
    theta_names : tuple of str
        Names of the entries of θ.
    theta_true : ndarray or None
        The plant's true θ, None when unknown (an FMU plant, a block from a factory).
    theta_hat0 : ndarray
        The initial estimate (known entries take the identification model's values).
    unknown : tuple of str
        The estimated parameters.
    signals : Mapping
        The model's signal names: ``q``, ``qd``, ``tau``, ``q_des``, ``e_q``, ``e_qd``
        (tuples) and ``theta_hat`` (the estimate outputs).
    q_des : ndarray
        The reference at the end of the horizon (the set-point, for linearisation).
    lyapunov, margin : callable
        The trigger's V(θ̂, e) and a(e).
    period : float or None
        T [s], or None without a periodic update.
    events : tuple
        Diagram-level events (the blocks declare their own).
    params : dict or None
        Block parameters.

    Examples
    --------
    >>> import balsi
    >>> case = balsi.cases.paper(horizon=3.0)
    >>> isinstance(case, Case), case.x0.shape, case.unknown
    (True, (49,), ('a1', 'a2', 'a3', 'a4'))
    >>> len(balsi.simulate(case).events)  # doctest: +SKIP
    1
    """

    name: str
    scenario: ScenarioSpec
    identify: bool
    system: ct.InterconnectedSystem
    x0: np.ndarray
    horizon: float
    t_eval: np.ndarray
    solver: SimulationOptions
    model: EulerLagrangeModel
    plant_block: Any
    controller_block: Any
    reference_block: Any
    estimator_block: Any
    theta_names: tuple[str, ...]
    theta_true: np.ndarray | None
    theta_hat0: np.ndarray
    unknown: tuple[str, ...]
    signals: Mapping[str, tuple[str, ...]]
    q_des: np.ndarray
    lyapunov: Callable[[Any, np.ndarray], float]
    margin: Callable[[np.ndarray], float]
    period: float | None
    events: tuple[StateEvent | TimedEvent, ...] = ()
    params: dict[str, Any] | None = field(default=None)

    @property
    def blocks(self) -> Mapping[str, Any]:
        """The blocks by role (``plant``, ``reference``, ``controller``, and ``identifier``
        or ``estimate``): a read-only view kept for code written before the typed fields.

        Examples
        --------
        >>> import balsi
        >>> sorted(balsi.cases.paper(horizon=1.0).blocks)
        ['controller', 'identifier', 'plant', 'reference']
        """
        return MappingProxyType({
            "plant": self.plant_block,
            "reference": self.reference_block,
            "controller": self.controller_block,
            ("identifier" if self.identify else "estimate"): self.estimator_block,
        })

    @property
    def meta(self) -> Mapping[str, Any]:
        """The scenario facts under their former keys: a read-only view kept for code
        written before the typed fields (use the attributes).

        Examples
        --------
        >>> import balsi
        >>> balsi.cases.paper(horizon=1.0).meta["period"]
        5.0
        """
        return MappingProxyType({
            "scenario": self.name,
            "identify": self.identify,
            "model": self.model,
            "theta_names": self.theta_names,
            "theta_true": self.theta_true,
            "theta_hat0": self.theta_hat0,
            "unknown": self.unknown,
            "q_des": self.q_des,
            "lyapunov": self.lyapunov,
            "margin": self.margin,
            "period": self.period,
        })
