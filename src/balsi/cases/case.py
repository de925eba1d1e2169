"""The case object: a diagram with everything needed to simulate it."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import control as ct
import numpy as np

from ..core.events import StateEvent, TimedEvent

__all__ = ["Case"]


@dataclass
class Case:
    """A ready-to-run scenario; :func:`balsi.simulate` accepts it directly.

    Parameters
    ----------
    name, system, x0, horizon, solver, events, t_eval, params, blocks, meta
        As the attributes below.

    Attributes
    ----------
    name : str
        Scenario name.
    system : control.InterconnectedSystem
        The closed-loop diagram.
    x0 : ndarray
        Its initial state.
    horizon : float
        Simulated duration (s).
    solver : dict
        ``method``, ``rtol``, ``atol`` used by :func:`balsi.simulate`.
    events : tuple
        Diagram-level events (the blocks declare their own).
    t_eval : ndarray or None
        Output times.
    params : dict or None
        Block parameters.
    blocks : dict
        The diagram's blocks by role (``plant``, ``controller``, ``reference``,
        ``identifier`` or ``estimate``).
    meta : dict
        Scenario facts used in reports (true θ, initial estimate, unknown names, ...).

    Examples
    --------
    >>> import balsi
    >>> case = balsi.cases.paper(horizon=3.0)
    >>> isinstance(case, Case), case.x0.shape
    (True, (49,))
    >>> len(balsi.simulate(case).events)
    1
    """

    name: str
    system: ct.InterconnectedSystem
    x0: np.ndarray
    horizon: float
    solver: dict[str, Any]
    events: tuple[StateEvent | TimedEvent, ...] = ()
    t_eval: np.ndarray | None = None
    params: dict[str, Any] | None = None
    blocks: dict[str, Any] = field(default_factory=dict)
    meta: dict[str, Any] = field(default_factory=dict)
