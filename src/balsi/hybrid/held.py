"""The states an integrator integrates: every state but the blocks' held ones.

A block's held states (:attr:`HybridIOSystem.held_states
<balsi.core.blocks.HybridIOSystem.held_states>`: values that change only at events, such as
the identifier's estimate and threshold or a co-simulation FMU's outputs) have a zero
derivative. Both backends leave them out of the integrated vector: besides the vector work,
a solver's error norm averages over its components, so every held state (whose error is
always zero) would loosen the step control of the others. They are checked to have a zero
derivative once per run, as a block that declares a state held and moves it would
otherwise be frozen without a word.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np

from ..core.blocks import HybridIOSystem
from ..core.errors import InvalidArgumentError
from .routing import FlatDiagram

__all__ = ["held_indices", "check_held", "ContinuousPart"]


def held_indices(diagram: FlatDiagram) -> np.ndarray:
    """Indices in the diagram's state vector of every block's held states.

    Examples
    --------
    >>> blk = HybridIOSystem(lambda t, x, u, p: [1.0, 0.0], None, inputs=0, states=["x", "k"], outputs=0,
    ...                      held_states=["k"], name="b")
    >>> held_indices(FlatDiagram(blk)).tolist()
    [1]
    """
    idx = [lf.x0 + i for lf in diagram.leaves if isinstance(lf.sys, HybridIOSystem)
           for i in lf.sys.held_state_indices]
    return np.array(sorted(idx), dtype=int)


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


class ContinuousPart:
    """The part of the diagram's state a solver integrates, and the way back to the full state.

    Parameters
    ----------
    n_states : int
        Size of the full state.
    held : ndarray of int
        Indices of the held states.

    Examples
    --------
    >>> part = ContinuousPart(3, np.array([1]))
    >>> part.start(np.array([1.0, 5.0, 2.0])).tolist()
    [1.0, 2.0]
    >>> part.full(np.array([3.0, 4.0])).tolist()
    [3.0, 5.0, 4.0]
    """

    def __init__(self, n_states: int, held: np.ndarray) -> None:
        self.keep = np.setdiff1d(np.arange(n_states), held)
        self.base = np.zeros(n_states)

    def start(self, X: np.ndarray) -> np.ndarray:
        """Take the held values from the full state X; return its integrated part."""
        self.base = np.array(X, dtype=float)
        return self.base[self.keep]

    def full(self, y: np.ndarray) -> np.ndarray:
        """The full state (or states, one per column) of integrated part(s) ``y``."""
        y = np.asarray(y, dtype=float)
        if y.ndim == 1:
            out = self.base.copy()
        else:
            out = np.repeat(self.base[:, None], y.shape[1], axis=1)
        out[self.keep] = y
        return out

    def part(self, values: Any) -> Any:
        """Per-state values (tolerances) for the integrated part; a scalar as it is."""
        arr = np.asarray(values)
        return values if arr.ndim == 0 else arr[self.keep]

    def fun(self, derivative: Callable[[float, np.ndarray], np.ndarray]) -> Callable[[float, np.ndarray], np.ndarray]:
        """The integrated part's right-hand side from the full one."""
        keep, full = self.keep, self.full

        def fun(t: float, y: np.ndarray) -> np.ndarray:
            return np.asarray(derivative(t, full(y)), dtype=float)[keep]

        return fun
