"""Base parameters: the identifiable linear combinations β = K π of standard parameters.

Not every standard inertial parameter of a robot changes its dynamics: a link's mass at a
joint axis, inertia about an axis that never turns, and parameters that only ever appear
together (a distal link's mass and the proximal link's inertia) cannot be told apart.
The classical numerical reduction (Gautier's method) stacks the regressor W (rows: the
regressor at many random states; columns: the standard parameters), keeps a maximal set
of linearly independent columns W_b, and writes every other column as a combination of
them, W_d = W_b C. Then Wπ = W_b (π_b + C π_d), so β = π_b + C π_d = K π is the base
parameter vector and W_b its regressor: a column selection of the standard regressor.

Columns are visited in a fixed priority order (here: the order of the standard
parameters), and a column is kept when it is independent of the columns kept before it;
so each base parameter is named after its leading standard parameter and absorbs later
ones, e.g. ``link1.Izz + link2.m``.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from ..core.errors import InvalidArgumentError, SimulationError

__all__ = ["BaseReduction", "reduce_columns", "format_combination"]

#: A column counts as zero when its norm is below this fraction of the largest column's.
ZERO_COLUMN_TOL = 1e-10
#: A column counts as dependent when its part orthogonal to the kept columns is below this
#: fraction of its own norm.
DEPENDENCE_TOL = 1e-8
#: Coefficients of a dependent column below this magnitude are set to zero.
COEFFICIENT_TOL = 1e-10


@dataclass(frozen=True)
class BaseReduction:
    """The result of a base-parameter reduction.

    Attributes
    ----------
    independent : tuple of int
        Positions (in the standard vector) of the kept columns, one per base parameter.
    matrix : ndarray, shape (r, p)
        K, with β = K π; K[i, independent[i]] = 1.
    rank : int
        r, the number of base parameters.

    Parameters
    ----------
    independent, matrix, rank
        As the attributes.

    Examples
    --------
    >>> red = BaseReduction((0,), np.array([[1.0, 2.0]]), 1)
    >>> red.matrix @ [1.0, 1.0]
    array([3.])
    """

    independent: tuple[int, ...]
    matrix: np.ndarray
    rank: int


def reduce_columns(W: np.ndarray, groups: Sequence[Sequence[int]] | None = None) -> BaseReduction:
    """Reduce the columns of a stacked regressor to a base (Gautier's numerical method).

    Parameters
    ----------
    W : ndarray, shape (N, p)
        The standard regressor stacked at N/n random states (N ≥ p for a reliable rank).
    groups : sequence of sequences of int, optional
        Disjoint groups of columns reduced separately (their base parameters never mix);
        default one group with every column. Base parameters come group by group.

    Returns
    -------
    BaseReduction

    Examples
    --------
    Column 2 is twice column 0 and column 1 is zero:

    >>> W = np.array([[1.0, 0.0, 2.0, 0.0], [0.0, 0.0, 0.0, 1.0], [1.0, 0.0, 2.0, 1.0]])
    >>> red = reduce_columns(W)
    >>> red.independent, red.matrix.tolist()
    ((0, 3), [[1.0, 0.0, 2.0, 0.0], [0.0, 0.0, 0.0, 1.0]])
    """
    W = np.asarray(W, dtype=float)
    if W.ndim != 2 or not np.all(np.isfinite(W)):
        raise InvalidArgumentError(f"W must be a finite 2-D array, got shape {W.shape}")
    p = W.shape[1]
    groups = [list(range(p))] if groups is None else [list(map(int, g)) for g in groups]
    flat = [j for g in groups for j in g]
    if sorted(flat) != list(range(p)):
        raise InvalidArgumentError(f"groups must partition the {p} columns exactly once")
    norms = np.linalg.norm(W, axis=0)
    top = float(norms.max()) if p else 0.0
    rows: list[np.ndarray] = []
    independent: list[int] = []
    for group in groups:
        basis = np.zeros((W.shape[0], 0))
        kept: list[int] = []
        for j in group:
            if norms[j] <= ZERO_COLUMN_TOL * top:
                continue
            col = W[:, j] / norms[j]
            res = col - basis @ (basis.T @ col)
            res = res - basis @ (basis.T @ res)  # re-orthogonalise (Gram–Schmidt twice)
            size = float(np.linalg.norm(res))
            if size > DEPENDENCE_TOL:
                basis = np.column_stack((basis, res / size))
                kept.append(j)
        if not kept:
            continue
        Wb = W[:, kept]
        coef, *_ = np.linalg.lstsq(Wb, W[:, group], rcond=None)
        coef[np.abs(coef) < COEFFICIENT_TOL] = 0.0
        # Geometric constants such as l1² come out exact up to round-off: keep 12 digits.
        coef = np.vectorize(lambda c: float(f"{c:.12g}"))(coef)
        scale = max(float(np.linalg.norm(W[:, group])), 1.0)
        if np.linalg.norm(Wb @ coef - W[:, group]) > 1e-7 * scale:
            raise SimulationError("the base-parameter reduction is numerically unreliable for this regressor")
        for i, j in enumerate(kept):
            row = np.zeros(p)
            row[group] = coef[i]
            row[j] = 1.0
            rows.append(row)
            independent.append(j)
    K = np.array(rows).reshape(len(rows), p)
    return BaseReduction(tuple(independent), K, len(independent))


def format_combination(coefficients: np.ndarray, names: Sequence[str], digits: int = 6) -> str:
    """A readable linear combination such as ``"link1.Izz + 0.25·link2.m"``.

    Parameters
    ----------
    coefficients : ndarray
        One row of K.
    names : sequence of str
        Names of the standard parameters.
    digits : int
        Significant digits of the coefficients.

    Examples
    --------
    >>> format_combination(np.array([1.0, 0.0, -0.25]), ["a.m", "a.mx", "b.m"])
    'a.m - 0.25·b.m'
    """
    terms: list[str] = []
    for c, name in zip(np.asarray(coefficients, dtype=float), names):
        if c == 0.0:
            continue
        mag = abs(c)
        body = name if mag == 1.0 else f"{mag:.{digits}g}·{name}"
        if not terms:
            terms.append(body if c > 0 else f"-{body}")
        else:
            terms.append(("+ " if c > 0 else "- ") + body)
    return " ".join(terms) if terms else "0"

