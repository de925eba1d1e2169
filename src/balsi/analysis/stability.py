"""Where the non-adaptive loop is stable: spectral abscissa over scalings of θ̂.

With θ̂ held (no updates), the certainty-equivalence loop is an ordinary nonlinear
system; linearised at the set-point its spectral abscissa says whether a fixed estimate
θ̂ = s ⊙ θ is good enough. The map scans two groups of parameters, each group scaled by
one factor, the rest at their true values.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from ..core.checks import as_vector, indices_of, reject_unknown
from ..core.errors import BalsiError, InvalidArgumentError
from ..hybrid.routing import CompiledDiagram
from .linearise import freeze_held_states, linearise_loop, set_estimate

__all__ = ["StabilityMap", "stability_map", "set_point_state"]


@dataclass(frozen=True)
class StabilityMap:
    """Spectral abscissa and damping of the loop linearised with θ̂ = scaled θ.

    Parameters
    ----------
    x_group, y_group : tuple of str
        Parameters scaled by the x and y factors.
    x_scales, y_scales : ndarray
        The factors.
    abscissa : ndarray, shape (len(y_scales), len(x_scales))
        max Re λ of the linearised loop (NaN where no operating point was found).
    damping : ndarray
        Smallest damping ratio, same shape.
    theta : ndarray
        The reference parameter vector that is scaled.
    min_mass_eig : ndarray
        Smallest eigenvalue of M(q_des, θ̂) at each point (NaN without a model), a
        model-based indicator to compare with.

    Examples
    --------
    >>> m = stability_map(x_scales=[0.5, 1.0], y_scales=[1.0])
    >>> m.abscissa.shape, m.x_group, bool(m.stable[0, 1])
    ((1, 2), ('a1',), True)
    """

    x_group: tuple[str, ...]
    y_group: tuple[str, ...]
    x_scales: np.ndarray
    y_scales: np.ndarray
    abscissa: np.ndarray
    damping: np.ndarray
    theta: np.ndarray
    min_mass_eig: np.ndarray

    @property
    def stable(self) -> np.ndarray:
        """Boolean map: linearised loop exponentially stable."""
        return np.nan_to_num(self.abscissa, nan=np.inf) < 0.0

    def records(self) -> list[dict[str, float]]:
        """One dict per grid point (for JSON/CSV).

        Examples
        --------
        >>> m = stability_map(x_scales=[1.0], y_scales=[1.0])
        >>> sorted(m.records()[0])
        ['abscissa', 'damping', 'min_mass_eig', 'x_scale', 'y_scale']
        """
        out = []
        for i, ys in enumerate(self.y_scales):
            for j, xs in enumerate(self.x_scales):
                out.append({"x_scale": float(xs), "y_scale": float(ys), "abscissa": float(self.abscissa[i, j]),
                            "damping": float(self.damping[i, j]), "min_mass_eig": float(self.min_mass_eig[i, j])})
        return out


def set_point_state(case: Any) -> np.ndarray:
    """The case's initial state with the plant at rest at the set-point ``meta['q_des']``.

    Parameters
    ----------
    case : Case
        A case with ``blocks['plant']`` (states q, q̇) and ``meta['q_des']``.

    Examples
    --------
    >>> from balsi.cases import paper
    >>> np.round(set_point_state(paper())[:4], 4)
    array([-1.5708,  0.    ,  0.    ,  0.    ])
    """
    q_des = np.asarray(case.meta["q_des"], dtype=float)
    plant = case.blocks["plant"]
    X = np.array(case.x0, dtype=float)
    leaf = CompiledDiagram(case.system).leaf(plant.name)
    if leaf.x1 - leaf.x0 != 2 * q_des.size:
        raise InvalidArgumentError(f"the plant {plant.name!r} does not have the states (q, qd)")
    X[leaf.x0 : leaf.x1] = np.concatenate([q_des, np.zeros_like(q_des)])
    return X


def stability_map(
    case: Any = None,
    *,
    x_group: Sequence[str] = ("a1",),
    y_group: Sequence[str] = ("a2",),
    x_scales: Any = None,
    y_scales: Any = None,
    theta: Any = None,
    x: Any = None,
    **kwargs: Any,
) -> StabilityMap:
    """Spectral abscissa of the non-adaptive loop over two scalings of θ̂.

    At each grid point θ̂ = θ with the ``x_group`` entries multiplied by the x factor and
    the ``y_group`` entries by the y factor; θ̂ is held (the identifier is frozen, as in
    :func:`~balsi.analysis.linearise`), the operating point is found near the set-point
    and the loop linearised there.

    Parameters
    ----------
    case : Case, optional
        A case with a BaLSI identifier (default :func:`balsi.cases.paper`).
    x_group, y_group : sequence of str
        Parameter names scaled along each axis (disjoint).
    x_scales, y_scales : array_like, optional
        The factors (default 0.1 … 2.0, 39 points).
    theta : array_like, optional
        The vector that is scaled (default ``case.meta['theta_true']``).
    x : array_like, optional
        Full state giving the trim's start (default: plant at rest at the set-point).

    Returns
    -------
    StabilityMap

    Examples
    --------
    >>> m = stability_map(x_scales=[0.5, 1.0], y_scales=[0.2, 1.0])
    >>> m.stable.tolist()  # rows: a2 scaled by 0.2, 1.0; columns: a1 scaled by 0.5, 1.0
    [[False, False], [False, True]]
    """
    reject_unknown(kwargs, "stability_map")
    if case is None:
        from ..cases.paper import paper

        case = paper()
    if "identifier" not in getattr(case, "blocks", {}):
        raise InvalidArgumentError("case must contain a BaLSI identifier (blocks['identifier']) whose θ̂ is held")
    names = tuple(case.meta["theta_names"])
    ix = indices_of(x_group, names, "x_group")
    iy = indices_of(y_group, names, "y_group")
    if set(ix) & set(iy):
        raise InvalidArgumentError(f"x_group and y_group must be disjoint, got {list(x_group)} and {list(y_group)}")
    default = np.linspace(0.1, 2.0, 39)
    xs = default if x_scales is None else as_vector(x_scales, "x_scales")
    ys = default if y_scales is None else as_vector(y_scales, "y_scales")
    theta = np.asarray(case.meta["theta_true"], dtype=float) if theta is None else as_vector(theta, "theta", len(names))
    X0 = set_point_state(case) if x is None else as_vector(x, "x", case.system.nstates)
    loop = freeze_held_states(case, set_estimate(case, X0, theta))
    model = case.meta.get("model")
    q_des = np.asarray(case.meta.get("q_des", []), dtype=float)
    absc = np.full((ys.size, xs.size), np.nan)
    damp = np.full_like(absc, np.nan)
    mass = np.full_like(absc, np.nan)
    for i, sy in enumerate(ys):
        for j, sx in enumerate(xs):
            th = theta.copy()
            th[list(ix)] *= sx
            th[list(iy)] *= sy
            try:
                lin = linearise_loop(loop.at(set_estimate(case, X0, th)))
            except BalsiError:
                continue  # no operating point near the set-point: left as NaN
            absc[i, j], damp[i, j] = lin.spectral_abscissa, lin.damping
            if model is not None and q_des.size == model.n_dof:
                mass[i, j] = float(np.min(np.linalg.eigvalsh(model.mass_matrix(q_des, th))))
    return StabilityMap(tuple(names[k] for k in ix), tuple(names[k] for k in iy), xs, ys, absc, damp, theta, mass)
