"""A diagram's Jacobians composed from its blocks' own, so a block's exact derivatives count.

Every leaf block k has a linearisation (A_k, B_k, C_k, D_k) at its state and input. The
diagram routes signals linearly: the leaves' inputs are u = K y + E w (y the stacked leaf
outputs, w the external inputs) and its outputs are P y + Q w. Substituting
y = C x + D u gives u = N (K C x + E w) with N = (I − K D)⁻¹, hence

    A = A_b + B_b N K C_b,        B = B_b N E,
    C = P (C_b + D_b N K C_b),    D = P D_b N E + Q,

with the block-diagonal A_b, B_b, C_b, D_b. A Model Exchange FMU block contributes its
directional derivatives (exact, when the FMU provides them); every other block central
differences of its own update and output functions.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from ..core.errors import AlgebraicLoopError
from ..hybrid.routing import FlatDiagram, Leaf

__all__ = ["composed_jacobians", "has_own_jacobian"]


def has_own_jacobian(leaf: Leaf) -> bool:
    """Whether a leaf linearises itself better than by differences (a Model Exchange FMU).

    Parameters
    ----------
    leaf : Leaf
        A leaf of a compiled diagram.

    Examples
    --------
    >>> from balsi.scenario import load_scenario
    >>> diagram = FlatDiagram(load_scenario("paper").build().system)
    >>> any(has_own_jacobian(lf) for lf in diagram.leaves)
    False
    """
    from ..fmi.blocks import ModelExchangeBlock

    return isinstance(leaf.sys, ModelExchangeBlock)


def _differences(fun: Any, z0: np.ndarray, rel: float, rows: int) -> np.ndarray:
    cols = []
    for i in range(z0.size):
        h = rel * max(1.0, abs(z0[i]))
        zp, zm = z0.copy(), z0.copy()
        zp[i] += h
        zm[i] -= h
        cols.append((np.asarray(fun(zp), dtype=float) - np.asarray(fun(zm), dtype=float)) / (zp[i] - zm[i]))
    return np.array(cols).T.reshape(rows, z0.size) if cols else np.zeros((rows, 0))


def _leaf_jacobians(leaf: Leaf, t: float, x: np.ndarray, u: np.ndarray, rel: float) -> tuple[np.ndarray, ...]:
    sys = leaf.sys
    nx, ny = sys.nstates, sys.noutputs
    if has_own_jacobian(leaf):
        lin = sys.linearize(x, u, t)
        return (np.asarray(lin.A, dtype=float).reshape(nx, nx), np.asarray(lin.B, dtype=float).reshape(nx, u.size),
                np.asarray(lin.C, dtype=float).reshape(ny, nx), np.asarray(lin.D, dtype=float).reshape(ny, u.size))
    p = leaf.params
    if nx == 0:  # a static block: no update function to differentiate
        return (np.zeros((0, 0)), np.zeros((0, u.size)), np.zeros((ny, 0)),
                _differences(lambda z: leaf.out(t, x, z, p), u, rel, ny))
    return (
        _differences(lambda z: leaf.upd(t, z, u, p), x, rel, nx),
        _differences(lambda z: leaf.upd(t, x, z, p), u, rel, nx),
        _differences(lambda z: leaf.out(t, z, u, p), x, rel, ny),
        _differences(lambda z: leaf.out(t, x, z, p), u, rel, ny),
    )


def composed_jacobians(diagram: FlatDiagram, t: float, X: Any, U: Any, rel: float) -> tuple[np.ndarray, ...]:
    """A, B, C, D of the whole diagram at (t, X, U), from the leaves' own Jacobians.

    Parameters
    ----------
    diagram : FlatDiagram
        The compiled diagram.
    t : float
        Time.
    X, U : array_like
        Full diagram state and external input.
    rel : float
        Relative step of the central differences of the leaves without their own Jacobian.

    Returns
    -------
    tuple of ndarray
        (A, B, C, D) over the full state, the external inputs and the diagram outputs.

    Raises
    ------
    AlgebraicLoopError
        If I − K D is singular (a feedthrough loop with no unique solution).

    Examples
    --------
    >>> from balsi.scenario import load_scenario
    >>> case = load_scenario("pendulum").build()
    >>> diagram = FlatDiagram(case.system)
    >>> A, B, C, D = composed_jacobians(diagram, 0.0, case.x0, [], 6e-6)
    >>> A.shape == (case.system.nstates, case.system.nstates)
    True
    """
    X = np.asarray(X, dtype=float)
    U = np.asarray(U, dtype=float).reshape(-1)
    diagram.evaluate(t, X, U)  # sets every leaf's input at the operating point
    blocks = [_leaf_jacobians(lf, t, X[lf.x0:lf.x1], np.array(lf.u, dtype=float), rel) for lf in diagram.leaves]
    nx, ny, nw = diagram.nx, diagram.ny, diagram.nu
    nu = sum(lf.nu for lf in diagram.leaves)
    Ab, Bb, Cb, Db = np.zeros((nx, nx)), np.zeros((nx, nu)), np.zeros((ny, nx)), np.zeros((ny, nu))
    route = np.zeros((nu, ny + nw))  # leaf inputs = route @ [leaf outputs; external inputs]
    r = 0
    for lf, (a, b, c, d) in zip(diagram.leaves, blocks):
        xs, ys, us = slice(lf.x0, lf.x1), slice(lf.y0, lf.y1), slice(r, r + lf.nu)
        Ab[xs, xs], Bb[xs, us], Cb[ys, xs], Db[ys, us] = a, b, c, d
        if lf.W is not None:
            route[us] = lf.W
        elif lf.nu:
            route[np.arange(r, r + lf.nu), np.asarray(lf.idx, dtype=int)] = 1.0
        r += lf.nu
    K, E = route[:, :ny], route[:, ny:]
    P, Q = diagram.out_map[:, :ny], diagram.out_map[:, ny:]
    try:
        N = np.linalg.inv(np.eye(nu) - K @ Db)
    except np.linalg.LinAlgError as exc:
        raise AlgebraicLoopError(
            "the diagram's feedthrough loop has no unique linearisation (I - K D is singular)"
        ) from exc
    A = Ab + Bb @ N @ K @ Cb
    B = Bb @ N @ E
    C = P @ (Cb + Db @ N @ K @ Cb)
    D = P @ Db @ N @ E + Q
    return A, B, C, D
