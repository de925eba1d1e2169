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
from .linearise import freeze_held_states, linearise_loop, set_estimate, set_point_state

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
    >>> from balsi.scenario import load_scenario
    >>> m = stability_map(load_scenario("paper").build(), x_group=("a1",), y_group=("a2",), x_scales=[0.5, 1.0],
    ...                   y_scales=[1.0])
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
        >>> from balsi.scenario import load_scenario
        >>> m = stability_map(load_scenario("pendulum").build(), x_group=(0,), x_scales=[1.0])
        >>> sorted(m.records()[0])
        ['abscissa', 'damping', 'min_mass_eig', 'x_scale', 'y_scale']
        """
        out = []
        for i, ys in enumerate(self.y_scales):
            for j, xs in enumerate(self.x_scales):
                out.append({"x_scale": float(xs), "y_scale": float(ys), "abscissa": float(self.abscissa[i, j]),
                            "damping": float(self.damping[i, j]), "min_mass_eig": float(self.min_mass_eig[i, j])})
        return out


def stability_map(
    case: Any,
    *,
    x_group: Sequence[str],
    y_group: Sequence[str] = (),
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
    case : Case
        A case with a BaLSI identifier (``scenario.build()``).
    x_group, y_group : sequence of str
        Parameter names scaled along each axis (disjoint); an empty ``y_group`` gives
        a one-row map (y factor 1).
    x_scales, y_scales : array_like, optional
        The factors (default 0.1 … 2.0, 39 points).
    theta : array_like, optional
        The vector that is scaled (default ``case.theta_true``; required when that is
        unknown).
    x : array_like, optional
        Full state giving the trim's start (default: plant at rest at the set-point).

    Returns
    -------
    StabilityMap

    Examples
    --------
    >>> from balsi.scenario import load_scenario
    >>> case = load_scenario("pendulum").build()
    >>> m = stability_map(case, x_group=case.theta_names[:1], x_scales=[0.5, 1.0], y_scales=[1.0])
    >>> m.abscissa.shape
    (1, 2)
    """
    reject_unknown(kwargs, "stability_map")
    from ..identify.identifier import BaLSIIdentifier

    if not isinstance(case.estimator_block, BaLSIIdentifier):
        raise InvalidArgumentError("case must contain a BaLSI identifier whose θ̂ is held (build it with identify=True)")
    if theta is None and case.theta_true is None:
        raise InvalidArgumentError("theta: this case's true parameters are unknown; give the vector to scale")
    names = tuple(case.theta_names)
    ix = indices_of(x_group, names, "x_group")
    iy = indices_of(y_group, names, "y_group")
    if set(ix) & set(iy):
        raise InvalidArgumentError(f"x_group and y_group must be disjoint, got {list(x_group)} and {list(y_group)}")
    default = np.linspace(0.1, 2.0, 39)
    xs = default if x_scales is None else as_vector(x_scales, "x_scales")
    ys = default if y_scales is None else as_vector(y_scales, "y_scales")
    if not iy:
        ys = np.ones(1)
    theta = np.asarray(case.theta_true, dtype=float) if theta is None else as_vector(theta, "theta", len(names))
    X0 = set_point_state(case) if x is None else as_vector(x, "x", case.system.nstates)
    loop = freeze_held_states(case, set_estimate(case, X0, theta))
    model = case.model
    q_des = np.asarray(case.q_des, dtype=float)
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
