"""The tolerances each state is integrated to on the Python path.

Blocks may declare *precise* states (:attr:`HybridIOSystem.precise_states
<balsi.core.blocks.HybridIOSystem.precise_states>`): states whose errors the block
amplifies. The identifier's moments are such states: the estimate of a batch is the
solution of G ϑ = Z, so an error in G and Z of the solver's relative tolerance becomes an
error in ϑ of that tolerance times G's condition number. On the Python path the moments
also set DOP853's step (their error estimates are the largest relative to their scale), so
their tolerance decides the step everywhere. With an explicit method these states are
integrated at :data:`PRECISE_FACTOR` times ``rtol`` and ``atol``; the compiled backend
already runs every state at a thousandth of the tolerances
(:data:`~balsi.hybrid.compiled.cvode_integrator.TOLERANCE_FACTOR`).

Implicit methods take one scalar ``rtol`` in scipy (their Newton tolerance is derived
from it), so they integrate every state at the given tolerances.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from ..core.blocks import HybridIOSystem
from .options import SimulationOptions
from .routing import FlatDiagram
from .timing import EPS

__all__ = ["PRECISE_FACTOR", "MIN_RTOL", "precise_indices", "declared_indices", "state_tolerances"]

#: The fraction of rtol and atol that precise states are integrated to on the Python path.
PRECISE_FACTOR = 1e-3
#: The smallest relative tolerance an integrator is given: SciPy's floor (it warns and raises
#: smaller ones to this), and CVODE refuses tolerances near round-off.
MIN_RTOL = 100.0 * EPS


def precise_indices(diagram: FlatDiagram) -> np.ndarray:
    """Indices in the diagram's state vector of every block's precise states.

    Examples
    --------
    >>> import control as ct
    >>> blk = HybridIOSystem(lambda t, x, u, p: [1.0, x[0]], None, inputs=0, states=["x", "y"], outputs=0,
    ...                      precise_states=["y"], name="b")
    >>> precise_indices(FlatDiagram(blk)).tolist()
    [1]
    """
    return declared_indices(diagram, "precise_state_indices")


def declared_indices(diagram: FlatDiagram, attribute: str) -> np.ndarray:
    """Indices in the diagram's state vector of the states every block declares in ``attribute``
    (``"precise_state_indices"``, ``"held_state_indices"``), sorted."""
    idx = [lf.x0 + i for lf in diagram.leaves if isinstance(lf.sys, HybridIOSystem)
           for i in getattr(lf.sys, attribute)]
    return np.array(sorted(idx), dtype=int)


def state_tolerances(diagram: FlatDiagram, options: SimulationOptions) -> tuple[Any, Any]:
    """The ``rtol`` and ``atol`` the Python path gives its solver for this diagram.

    The options' own values where no block declares precise states or the method is
    implicit; else one per state, the precise ones at :data:`PRECISE_FACTOR` times theirs
    (rtol no lower than :data:`MIN_RTOL`).

    Examples
    --------
    >>> blk = HybridIOSystem(lambda t, x, u, p: [1.0, x[0]], None, inputs=0, states=["x", "y"], outputs=0,
    ...                      precise_states=["y"], name="b")
    >>> rtol, atol = state_tolerances(FlatDiagram(blk), SimulationOptions(rtol=1e-9, atol=1e-11))
    >>> [f"{v:.0e}" for v in rtol], [f"{v:.0e}" for v in atol]
    (['1e-09', '1e-12'], ['1e-11', '1e-14'])
    """
    idx = precise_indices(diagram)
    if not idx.size or not options.explicit:
        return options.rtol, options.atol
    n = diagram.nx
    rtol = np.array(np.broadcast_to(np.asarray(options.rtol, dtype=float), (n,)))
    atol = np.array(np.broadcast_to(np.asarray(options.atol, dtype=float), (n,)))
    rtol[idx] = np.maximum(rtol[idx] * PRECISE_FACTOR, MIN_RTOL)
    atol[idx] *= PRECISE_FACTOR
    return rtol, atol
