"""The blocks' held states: where they are, and the check that they do not move.

A block's held states (:attr:`HybridIOSystem.held_states
<balsi.core.blocks.HybridIOSystem.held_states>`: values that change only at events, such as
the identifier's estimate and threshold or a co-simulation FMU's outputs) have a zero
derivative. CVODE leaves them out of its vector; the Python path keeps them in SciPy's but
takes them out of its error norm (:mod:`balsi.hybrid.scipy_integrator`). Both check once a
run that they do not move: a block that declared a moving state held would otherwise be
frozen on one path and integrated with no error control on the other.
"""

from __future__ import annotations

import numpy as np

from ..core.errors import InvalidArgumentError
from .routing import FlatDiagram
from .tolerances import declared_indices

__all__ = ["held_indices", "check_held"]


def held_indices(diagram: FlatDiagram) -> np.ndarray:
    """Indices in the diagram's state vector of every block's held states.

    Examples
    --------
    >>> from balsi.core import HybridIOSystem
    >>> blk = HybridIOSystem(lambda t, x, u, p: [1.0, 0.0], None, inputs=0, states=["x", "k"], outputs=0,
    ...                      held_states=["k"], name="b")
    >>> held_indices(FlatDiagram(blk)).tolist()
    [1]
    """
    return declared_indices(diagram, "held_state_indices")


def check_held(diagram: FlatDiagram, held: np.ndarray, t: float, dX: np.ndarray) -> None:
    """Raise if a held state moves: ``dX`` is the diagram's derivative at ``t``.

    Raises
    ------
    InvalidArgumentError
        Naming the block and the state, if a held state's derivative is not zero.
    """
    moving = held[np.flatnonzero(np.asarray(dX, dtype=float)[held])]
    if moving.size:
        i = int(moving[0])
        lf = next(lf for lf in diagram.leaves if lf.x0 <= i < lf.x1)
        raise InvalidArgumentError(
            f"block {lf.path!r}: held state {lf.sys.state_labels[i - lf.x0]!r} has derivative "
            f"{dX[i]:.6g} at t={t:.12g}; a held state changes only at events (its derivative "
            "must be zero), so drop it from held_states"
        )
