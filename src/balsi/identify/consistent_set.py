"""The physically consistent parameter set of any rigid-body robot, as linear matrix inequalities.

A body's ten standard parameters π_k = [m, h = m·c, Ī] (Ī about the body frame's origin)
belong to a physical rigid body — a non-negative mass density — exactly when its 4 x 4
pseudo-inertia

    J_k(π_k) = [[½ tr(Ī) 1 − Ī, h], [hᵀ, m]]  =  ∫ [x; 1][x; 1]ᵀ dm

is positive semidefinite (Wensing, Kim and Slotine, 2017). The joints' friction and armature
coefficients, standard parameters after the bodies', are ≥ 0. J_k ⪰ ε·1 with ε > 0 keeps every
body a genuine three-dimensional body; then M(q) ≻ 0 for every q. On the model's base
parameters β = K π the set is the projection

    Θ = {β : there is a π with K π = β and J_k(π_k) ⪰ ε·1 for every body k},

an SDP feasibility set in (β, π) that cvxpy handles with the Clarabel solver (installed with
cvxpy). The update problems of :mod:`balsi.identify.update` take its constraints, with π as
an auxiliary variable, and are still built once and re-solved at each event.
"""

from __future__ import annotations

import warnings
from collections.abc import Hashable, Mapping, Sequence
from typing import Any

import cvxpy as cp
import numpy as np

from ..core.checks import as_vector
from ..core.errors import InvalidArgumentError, ParameterSetError
from .parameter_sets import ParameterSet, Split, set_key
from .resolution import UNIT_ROUNDOFF

__all__ = ["PhysicallyConsistentSet", "pseudo_inertia"]

#: Default ε (kg, kg m²): small enough for every robot shipped with balsi, positive so that
#: M(q) ≻ 0 strictly.
DEFAULT_MARGIN = 1e-8

_CLARABEL_OPTS = {"tol_gap_abs": 1e-10, "tol_gap_rel": 1e-10, "tol_feas": 1e-10, "max_iter": 400}


def pseudo_inertia(pi: Any) -> np.ndarray:
    """The 4 x 4 pseudo-inertia matrix J(π) of one body's ten standard parameters.

    Parameters
    ----------
    pi : array_like, shape (10,)
        ``[m, mx, my, mz, Ixx, Ixy, Iyy, Ixz, Iyz, Izz]`` (inertia about the frame's origin).

    Examples
    --------
    A 2 kg point mass at (1, 0, 0):

    >>> pseudo_inertia([2, 2, 0, 0, 0, 0, 2, 0, 0, 2]).diagonal().tolist()
    [2.0, 0.0, 0.0, 2.0]
    """
    return _pseudo_inertias(as_vector(pi, "pi", 10)[None, :])[0]


def _pseudo_inertias(P: np.ndarray) -> np.ndarray:
    """J of each row of ``P`` (shape (n, 10)), shape (n, 4, 4)."""
    inertia = P[:, [[4, 5, 7], [5, 6, 8], [7, 8, 9]]]
    J = np.empty((P.shape[0], 4, 4))
    J[:, :3, :3] = 0.5 * np.trace(inertia, axis1=1, axis2=2)[:, None, None] * np.eye(3) - inertia
    J[:, :3, 3] = J[:, 3, :3] = P[:, 1:4]
    J[:, 3, 3] = P[:, 0]
    return J


def _pseudo_inertia_expr(pi: cp.Expression) -> cp.Expression:
    m, hx, hy, hz, ixx, ixy, iyy, ixz, iyz, izz = (pi[i] for i in range(10))
    half = 0.5 * (ixx + iyy + izz)
    return cp.bmat(
        [
            [half - ixx, -ixy, -ixz, hx],
            [-ixy, half - iyy, -iyz, hy],
            [-ixz, -iyz, half - izz, hz],
            [hx, hy, hz, m],
        ]
    )


class PhysicallyConsistentSet(ParameterSet):
    """Θ = {β : β = K π, J_k(π_k) ⪰ ε·1 for every body, bounds on π} of a rigid-body model.

    Parameters
    ----------
    model : RigidBodyModel
        The robot; Θ lives in its base-parameter space (its ``parameter_names``).
    margin : float
        ε ≥ 0 (kg and kg m²). Bodies whose nominal mass is zero (massless links) are held to
        J_k ⪰ 0 only.
    bounds : mapping of str to (float, float), optional
        Bounds on standard parameters by name, e.g. ``{"payload.m": (0.0, 5.0)}``.

    Raises
    ------
    InvalidArgumentError
        For a bad margin or an unknown name in ``bounds``.
    ParameterSetError
        If Θ is empty (inconsistent bounds).

    Examples
    --------
    >>> from balsi.models import robots
    >>> arm = robots.load_robot("two_link_planar", gravity=(0, 9.81, 0))
    >>> Theta = PhysicallyConsistentSet(arm)
    >>> Theta.contains(arm.base_parameters()), Theta.contains(-arm.base_parameters())
    (True, False)
    """

    def __init__(
        self, model: Any, margin: float = DEFAULT_MARGIN, bounds: Mapping[str, tuple[float, float]] | None = None
    ) -> None:
        from ..models.rigid_body import RigidBodyModel

        if not isinstance(model, RigidBodyModel):
            raise InvalidArgumentError(f"model must be a RigidBodyModel, got {type(model).__name__}")
        margin = float(margin)
        if not (np.isfinite(margin) and margin >= 0.0):
            raise InvalidArgumentError(f"margin must be finite and >= 0, got {margin!r}")
        self.model, self.margin = model, margin
        self.K = model.base_matrix()
        self.dimension = self.K.shape[0]
        names = model.standard_parameter_names
        self._n_std = len(names)
        lo, hi = np.full(self._n_std, -np.inf), np.full(self._n_std, np.inf)
        for key, pair in dict(bounds or {}).items():
            if key not in names:
                raise InvalidArgumentError(
                    f"bounds: unknown standard parameter {key!r}; expected names like {names[0]!r}"
                )
            a, b = (float(v) for v in pair)
            if np.isnan(a) or np.isnan(b) or a > b:
                raise ParameterSetError(f"bounds: {key!r} has an empty interval ({a}, {b})")
            i = names.index(key)
            lo[i], hi[i] = a, b
        self.lower, self.upper = lo, hi
        n_body = 10 * len(model.body_names)  # then the joint terms (friction, armature)
        self._joint_terms = np.arange(n_body, self._n_std)
        self._nominal = model.standard_parameters()
        self.body_margins = np.where(self._nominal[:n_body].reshape(-1, 10)[:, 0] > 0.0, margin, 0.0)
        # The certificate of membership (:meth:`certainly_contains`): the π closest to the model's
        # with K π = β, found by the pseudo-inverse.
        self._K_pinv = np.linalg.pinv(self.K)
        self._K_nominal = self.K @ self._nominal
        # Membership: the largest t ≤ ε with J_k ⪰ t·1 for some π with K π = β.
        self._beta = cp.Parameter(self.dimension)
        self._slack = cp.Variable()
        pi = cp.Variable(self._n_std)
        cons = self._body_constraints(pi, self._slack) + [self.K @ pi == self._beta, self._slack <= margin]
        self._membership = cp.Problem(cp.Maximize(self._slack), cons)
        if not self._feasible_somewhere():
            raise ParameterSetError("PhysicallyConsistentSet is empty: the bounds exclude every physical body")

    def _body_constraints(self, pi: cp.Variable, floor: cp.Expression | None = None,
                          columns: np.ndarray | None = None) -> list[cp.Constraint]:
        """J_k(π_k) ⪰ ε·1 (or ⪰ floor·1 when given) for the bodies with a margin, ⪰ 0 for the others.

        ``columns``: the standard parameters ``pi`` holds (whole bodies and joint terms; default all).
        """
        cols = np.arange(self._n_std) if columns is None else columns
        at = np.full(self._n_std, -1)
        at[cols] = np.arange(cols.size)  # where each standard parameter sits in pi
        cons: list[cp.Constraint] = []
        for k, eps in enumerate(self.body_margins):
            if at[10 * k] < 0:
                continue
            first = int(at[10 * k])
            S = cp.Variable((4, 4), symmetric=True)
            cons.append(S == _pseudo_inertia_expr(pi[first : first + 10]))
            if eps == 0.0:
                cons.append(S >> 0)
            else:
                cons.append(S - (float(eps) if floor is None else floor) * np.eye(4) >> 0)
        joint = at[self._joint_terms]
        joint = joint[joint >= 0]
        if joint.size:  # no negative friction or rotor inertia
            cons.append(pi[joint] >= 0.0)
        lower, upper = self.lower[cols], self.upper[cols]
        lo = np.flatnonzero(np.isfinite(lower))
        hi = np.flatnonzero(np.isfinite(upper))
        if lo.size:
            cons.append(pi[lo] >= lower[lo])
        if hi.size:
            cons.append(pi[hi] <= upper[hi])
        return cons

    def split(self, varying: Sequence[int]) -> Split | None:
        """Θ apart along the varying base parameters, when the bodies they involve involve nothing else.

        The rows of K for ``varying`` reach some standard parameters; with the whole bodies (and
        joint terms) among them, call them B. When no other row of K reaches B, β ∈ Θ exactly
        when K_VB π_B = β_V for a physical π_B, and the other rows have a physical solution on
        the other columns: the second does not depend on β_V, and the update's problem keeps
        only B's bodies (on the ur5 payload: one pseudo-inertia, not seven).

        Examples
        --------
        >>> from balsi.models import robots
        >>> arm = robots.load_robot("two_link_planar", gravity=(0, 9.81, 0))
        >>> PhysicallyConsistentSet(arm).split(range(arm.base_matrix().shape[0])) is None  # nothing to split off
        True
        """
        rows = np.unique(np.asarray(list(varying), dtype=int))
        n_body = 10 * self.body_margins.size
        reached = np.flatnonzero(np.any(self.K[rows] != 0.0, axis=0))
        bodies = np.unique(reached[reached < n_body] // 10)
        block = np.union1d((10 * bodies[:, None] + np.arange(10)).ravel(), reached[reached >= n_body])
        others = np.setdiff1d(np.arange(self.K.shape[0]), rows)
        if block.size == self._n_std or np.any(self.K[np.ix_(others, block)] != 0.0):
            return None
        inside = self._nominal.copy()  # a point of the varying part's set, to test the rest with
        floors = np.where(self.body_margins > 0.0, self.body_margins, 0.0)
        mine = np.zeros(self.body_margins.size, dtype=bool)
        mine[bodies] = True
        if not self._physical(self._nominal, np.where(mine, floors, -np.inf)):
            return None
        K_vb = self.K[np.ix_(rows, block)]
        beta_inside = self.K[rows] @ inside

        def constraints(theta: cp.Expression) -> list[cp.Constraint]:
            pi = cp.Variable(block.size)
            return [K_vb @ pi == theta[rows]] + self._body_constraints(pi, columns=block)

        def rest_contains(theta: np.ndarray) -> bool:
            probe = np.array(theta, dtype=float)
            probe[rows] = beta_inside
            return self.contains(probe)

        return Split(constraints, rest_contains)

    def _feasible_somewhere(self) -> bool:
        if self._physical(self._nominal, self.body_margins):  # the model's own parameters are a point of Θ
            return True
        pi = cp.Variable(self._n_std)
        prob = cp.Problem(cp.Minimize(0), self._body_constraints(pi))
        prob.solve(solver=cp.CLARABEL)
        return prob.status in (cp.OPTIMAL, cp.OPTIMAL_INACCURATE)

    def constraints(self, theta: cp.Expression) -> list[cp.Constraint]:
        pi = cp.Variable(self._n_std)
        return [self.K @ pi == theta] + self._body_constraints(pi)

    def cache_key(self) -> Hashable | None:
        # The constraints: K, the bodies' margins (their number), the bounds (and the joint terms
        # after the bodies, which K's width fixes).
        return set_key(self, PhysicallyConsistentSet, self.K, self.body_margins, self.lower, self.upper)

    def _physical(self, pi: np.ndarray, floors: np.ndarray) -> bool:
        """Whether π satisfies the constraints on π, J_k(π_k) ⪰ floors_k · 1 for every body."""
        n_body = floors.size * 10
        if np.any(np.linalg.eigvalsh(_pseudo_inertias(pi[:n_body].reshape(-1, 10)))[:, 0] < floors):
            return False
        return bool(np.all(pi[self._joint_terms] >= 0.0) and np.all(pi >= self.lower) and np.all(pi <= self.upper))

    def certainly_contains(self, theta: Any, tol: float = 1e-9) -> bool:
        """Whether one candidate π, the closest to the model's with K π = β, proves β ∈ Θ.

        A sufficient test without an optimisation (microseconds where :meth:`contains`'s
        SDP takes milliseconds): π = π₀ + K⁺(β − K π₀), π₀ the model's standard parameters,
        must map onto β to round-off and satisfy the constraints on π with the bodies' J_k(π_k)
        ⪰ (ε − tol)·1. False means "not shown": another π may still do.

        Examples
        --------
        >>> from balsi.models import robots
        >>> arm = robots.load_robot("two_link_planar", gravity=(0, 9.81, 0))
        >>> Theta = PhysicallyConsistentSet(arm)
        >>> Theta.certainly_contains(arm.base_parameters()), Theta.certainly_contains(-arm.base_parameters())
        (True, False)
        """
        th = np.asarray(theta, dtype=float).reshape(-1)
        if th.shape != (self.dimension,) or not np.all(np.isfinite(th)):
            return False
        pi = self._nominal + self._K_pinv @ (th - self._K_nominal)
        # K π = β to the round-off of the products (the SDP holds it to its feasibility tolerance).
        slack = self._n_std * UNIT_ROUNDOFF * (np.abs(self.K) @ np.abs(pi) + np.abs(th))
        if np.any(np.abs(self.K @ pi - th) > 4.0 * slack):
            return False
        return self._physical(pi, np.where(self.body_margins > 0.0, self.body_margins - tol, 0.0))

    def contains(self, theta: Any, tol: float = 1e-9) -> bool:
        th = np.asarray(theta, dtype=float).reshape(-1)
        if th.shape != (self.dimension,) or not np.all(np.isfinite(th)):
            return False
        if self.certainly_contains(th, tol):
            return True
        self._beta.value = th
        with warnings.catch_warnings():
            warnings.filterwarnings("ignore", message="Solution may be inaccurate")
            try:
                # No warm start: the answer of a new solver, whatever was asked before (see update.py).
                self._membership.solve(solver=cp.CLARABEL, warm_start=False, **_CLARABEL_OPTS)
            except cp.SolverError:
                return False
        if self._membership.status not in (cp.OPTIMAL, cp.OPTIMAL_INACCURATE) or self._slack.value is None:
            return False
        return float(self._slack.value) >= self.margin - tol

    def representative(self, theta: Any) -> np.ndarray:
        """A physical standard parameter vector π with K π = θ (the closest to the model's).

        Raises
        ------
        ParameterSetError
            If θ is outside Θ.

        Examples
        --------
        >>> from balsi.models import robots
        >>> arm = robots.load_robot("two_link_planar", gravity=(0, 9.81, 0))
        >>> pi = PhysicallyConsistentSet(arm).representative(arm.base_parameters())
        >>> bool(np.allclose(arm.base_matrix() @ pi, arm.base_parameters()))
        True
        """
        th = as_vector(theta, "theta", self.dimension)
        pi = cp.Variable(self._n_std)
        prob = cp.Problem(
            cp.Minimize(cp.sum_squares(pi - self.model.standard_parameters())),
            [self.K @ pi == th] + self._body_constraints(pi),
        )
        prob.solve(solver=cp.CLARABEL, **_CLARABEL_OPTS)
        if prob.status not in (cp.OPTIMAL, cp.OPTIMAL_INACCURATE) or pi.value is None:
            raise ParameterSetError(f"theta lies outside the physically consistent set (cvxpy status {prob.status})")
        return np.asarray(pi.value, dtype=float)
