"""Parameter sets Θ: closed convex sets the estimate must lie in.

See docs/method.md, "The update laws and the parameter set".

Each set is stated over the *full* parameter vector θ; when some parameters are known,
the identifier fixes them and optimises over the rest. Sets give cvxpy constraints, so
the update problems are built once and re-solved with new data.
"""

from __future__ import annotations

import hashlib
from abc import ABC, abstractmethod
from collections.abc import Callable, Hashable, Sequence
from dataclasses import dataclass
from typing import Any

import cvxpy as cp
import numpy as np

from ..core.checks import as_matrix, as_vector
from ..core.errors import InvalidArgumentError, ParameterSetError

__all__ = ["ParameterSet", "Split", "WholeSpace", "Box", "Polytope", "TwoLinkConsistentSet"]


@dataclass(frozen=True)
class Split:
    """Θ apart along some entries V of θ: θ ∈ Θ exactly when ``constraints`` (which involve only
    θ_V) hold and ``rest_contains(θ)`` (which does not depend on θ_V) is true.

    Parameters
    ----------
    constraints : callable
        ``constraints(theta)``: cvxpy constraints on the full vector expression ``theta``.
    rest_contains : callable
        ``rest_contains(theta)``: whether the other entries of the full vector ``theta`` admit a point of Θ.

    Examples
    --------
    >>> box = Split(lambda th: [th[0] >= 0.0], lambda th: bool(th[1] >= 0.0))  # Θ = {θ ≥ 0} in R², V = {0}
    >>> box.rest_contains(np.array([-5.0, 1.0]))
    True
    """

    constraints: Callable[[cp.Expression], list[cp.Constraint]]
    rest_contains: Callable[[np.ndarray], bool]


class ParameterSet(ABC):
    """Interface of a parameter set Θ ⊂ Rᵖ.

    Subclasses implement :meth:`constraints` and :meth:`contains`; ``dimension`` is the
    required length of θ, or None for any length.

    Examples
    --------
    >>> class Ball(ParameterSet):
    ...     def constraints(self, theta):
    ...         return [cp.norm(theta) <= 1.0]
    ...     def contains(self, theta, tol=1e-9):
    ...         return bool(np.linalg.norm(theta) <= 1.0 + tol)
    >>> Ball().contains([0.6, 0.6])
    True
    """

    dimension: int | None = None
    is_whole_space: bool = False

    @abstractmethod
    def constraints(self, theta: cp.Expression) -> list[cp.Constraint]:
        """cvxpy constraints that hold exactly when the full vector ``theta`` is in Θ."""

    @abstractmethod
    def contains(self, theta: Any, tol: float = 1e-9) -> bool:
        """Whether ``theta`` lies in Θ (up to ``tol``)."""

    def certainly_contains(self, theta: Any, tol: float = 1e-9) -> bool:
        """Whether a test without an optimisation shows that ``theta`` lies in Θ (up to ``tol``).

        True must imply :meth:`contains`; False may mean "not shown". The update laws ask it
        first: when their minimiser over Rᵖ lies in Θ it is their minimiser over Θ, and no
        conic problem is solved. The default is :meth:`contains`, right for sets whose test is
        a formula; a set whose :meth:`contains` solves an optimisation overrides it with a
        cheap sufficient test (:class:`~balsi.identify.PhysicallyConsistentSet` does).

        Examples
        --------
        >>> Box([0.0], [1.0]).certainly_contains([0.5]), Box([0.0], [1.0]).certainly_contains([2.0])
        (True, False)
        """
        return self.contains(theta, tol)

    def split(self, varying: Sequence[int]) -> Split | None:
        """Θ apart along the entries ``varying`` (:class:`Split`), or None (the default: no split).

        The update problems vary only the estimated entries; a set whose constraints on them
        do not involve the others says so here, and the problem keeps the smaller part.

        Examples
        --------
        >>> Box([0.0, 0.0], [1.0, 1.0]).split([0]) is None
        True
        """
        return None

    def cache_key(self) -> Hashable | None:
        """A value equal for two sets with the same :meth:`constraints`, or None (the default).

        Sets with equal keys share their compiled update problems (the runs of a sweep build
        new, equal sets: each would otherwise compile the same cvxpy problem again). A
        subclass that changes the constraints must return None or its own key.

        Examples
        --------
        >>> Box([0.0], [1.0]).cache_key() == Box([0.0], [1.0]).cache_key() != Box([0.0], [2.0]).cache_key()
        True
        """
        return None

    def check_dimension(self, p: int) -> None:
        """Raise :class:`ParameterSetError` unless Θ lives in Rᵖ."""
        if self.dimension is not None and self.dimension != p:
            raise ParameterSetError(
                f"{type(self).__name__} is a set in R^{self.dimension}, but theta has length {p}"
            )

    def _check_nonempty(self, p: int) -> None:
        theta = cp.Variable(p)
        prob = cp.Problem(cp.Minimize(0), self.constraints(theta))
        prob.solve(solver=cp.CLARABEL)
        if prob.status not in (cp.OPTIMAL, cp.OPTIMAL_INACCURATE):
            raise ParameterSetError(f"{type(self).__name__} is empty (cvxpy status: {prob.status})")


def set_key(owner: ParameterSet, cls: type, *parts: Any) -> tuple[str, str] | None:
    """(class name, digest of ``parts``) if ``owner`` is a ``cls`` itself (a subclass may constrain
    otherwise), else None."""
    if type(owner) is not cls:
        return None
    digest = hashlib.blake2b(digest_size=16)
    for part in parts:
        a = np.ascontiguousarray(part, dtype=float)
        digest.update(repr(a.shape).encode())
        digest.update(a.tobytes())
    return cls.__name__, digest.hexdigest()


class WholeSpace(ParameterSet):
    """Θ = Rᵖ: the update laws then have closed forms.

    Examples
    --------
    >>> WholeSpace().contains([1.0, -2.0])
    True
    """

    is_whole_space = True

    def constraints(self, theta: cp.Expression) -> list[cp.Constraint]:
        return []

    def cache_key(self) -> Hashable | None:
        return set_key(self, WholeSpace)

    def contains(self, theta: Any, tol: float = 1e-9) -> bool:
        return bool(np.all(np.isfinite(np.asarray(theta, dtype=float))))


class Box(ParameterSet):
    """Θ = {lower ≤ θ ≤ upper}; infinite bounds are allowed.

    Parameters
    ----------
    lower, upper : array_like
        Bounds of equal length.

    Examples
    --------
    >>> Box([0, 0], [1, np.inf]).contains([0.5, 7.0])
    True
    """

    def __init__(self, lower: Any, upper: Any) -> None:
        lo = as_vector(lower, "lower", finite=False)
        hi = as_vector(upper, "upper", lo.size, finite=False)
        if np.any(np.isnan(lo)) or np.any(np.isnan(hi)):
            raise InvalidArgumentError("Box bounds must not be NaN")
        if np.any(lo > hi):
            bad = np.flatnonzero(lo > hi).tolist()
            raise ParameterSetError(f"Box is empty: lower > upper at indices {bad}")
        self.lower, self.upper = lo, hi
        self.dimension = lo.size

    @classmethod
    def from_bounds(cls, bounds: dict[str, tuple[float, float]], parameter_names: Sequence[str]) -> Box:
        """A box from ``{name: (low, high)}``; unnamed parameters are unbounded.

        Examples
        --------
        >>> Box.from_bounds({"a2": (0.1, 2.0)}, ["a1", "a2"]).lower
        array([-inf,  0.1])
        """
        names = list(parameter_names)
        lo, hi = np.full(len(names), -np.inf), np.full(len(names), np.inf)
        for key, (a, b) in bounds.items():
            if key not in names:
                raise InvalidArgumentError(f"bounds: unknown parameter {key!r}; expected one of {names}")
            lo[names.index(key)], hi[names.index(key)] = a, b
        return cls(lo, hi)

    def constraints(self, theta: cp.Expression) -> list[cp.Constraint]:
        out = []
        lo_idx = np.flatnonzero(np.isfinite(self.lower))
        hi_idx = np.flatnonzero(np.isfinite(self.upper))
        if lo_idx.size:
            out.append(theta[lo_idx] >= self.lower[lo_idx])
        if hi_idx.size:
            out.append(theta[hi_idx] <= self.upper[hi_idx])
        return out

    def contains(self, theta: Any, tol: float = 1e-9) -> bool:
        th = np.asarray(theta, dtype=float)
        return bool(np.all(th >= self.lower - tol) and np.all(th <= self.upper + tol))

    def cache_key(self) -> Hashable | None:
        return set_key(self, Box, self.lower, self.upper)


class Polytope(ParameterSet):
    """Θ = {θ : A θ ≤ b}.

    Parameters
    ----------
    A : array_like, shape (k, p)
        Constraint matrix.
    b : array_like, shape (k,)
        Right-hand side.

    Raises
    ------
    ParameterSetError
        If the polytope is empty.

    Examples
    --------
    >>> simplex = Polytope([[-1, 0], [0, -1], [1, 1]], [0, 0, 1])
    >>> simplex.contains([0.2, 0.3]), simplex.contains([1.0, 1.0])
    (True, False)
    """

    def __init__(self, A: Any, b: Any) -> None:
        self.A = as_matrix(A, "A")
        self.b = as_vector(b, "b", self.A.shape[0])
        self.dimension = self.A.shape[1]
        self._check_nonempty(self.dimension)

    def constraints(self, theta: cp.Expression) -> list[cp.Constraint]:
        return [self.A @ theta <= self.b]

    def contains(self, theta: Any, tol: float = 1e-9) -> bool:
        return bool(np.all(self.A @ np.asarray(theta, dtype=float) <= self.b + tol))

    def cache_key(self) -> Hashable | None:
        return set_key(self, Polytope, self.A, self.b)


class TwoLinkConsistentSet(ParameterSet):
    """The two-link arm's physically consistent set {M(q) ≻ 0 for all q}.

    With M11 = a1 + 2k, M12 = a2 + k, M22 = a2 and k = a3 cos q2 + a4 sin q2 ranging over
    [−r, r], r = √(a3² + a4²), M(q) ≻ 0 for all q exactly when a2 > 0, a1 > a2 and
    a2 (a1 − a2) > a3² + a4²: a rotated second-order cone. ``margin`` ≥ 0 tightens the
    strict inequalities to a2 ≥ margin, a1 − a2 ≥ margin and
    a2 (a1 − a2) ≥ a3² + a4² + margin so that Θ is closed.

    Parameters
    ----------
    margin : float
        Non-negative tightening.
    indices : sequence of int
        Positions of a1, a2, a3, a4 in θ (default the first four, as in :class:`TwoLinkArm`).

    Examples
    --------
    >>> Theta = TwoLinkConsistentSet()
    >>> Theta.contains([3.34, 0.97, 1.2, 0.0, 0, 0, 0])
    True
    >>> Theta.contains([2.338, 0.291, 0.8785, 0.2277, 0, 0, 0])  # the paper's initial guess
    False
    """

    def __init__(self, margin: float = 0.0, indices: Sequence[int] = (0, 1, 2, 3)) -> None:
        margin = float(margin)
        if not (margin >= 0.0 and np.isfinite(margin)):
            raise InvalidArgumentError(f"margin must be finite and >= 0, got {margin!r}")
        idx = tuple(int(i) for i in indices)
        if len(idx) != 4 or len(set(idx)) != 4 or min(idx) < 0:
            raise InvalidArgumentError(f"indices must be four distinct positions of a1..a4, got {indices!r}")
        self.margin, self.indices = margin, idx

    def constraints(self, theta: cp.Expression) -> list[cp.Constraint]:
        a1, a2, a3, a4 = (theta[i] for i in self.indices)
        eps = self.margin
        # 4 a2 (a1 − a2) ≥ 4(a3² + a4² + eps)  ⇔  ‖(2a3, 2a4, 2a2 − a1, 2√eps)‖ ≤ a1.
        vec = cp.hstack([2 * a3, 2 * a4, 2 * a2 - a1, 2.0 * np.sqrt(eps)])
        return [a2 >= eps, a1 - a2 >= eps, cp.norm(vec) <= a1]

    def contains(self, theta: Any, tol: float = 1e-9) -> bool:
        th = np.asarray(theta, dtype=float)
        if th.size <= max(self.indices):
            return False
        a1, a2, a3, a4 = (th[i] for i in self.indices)
        eps = self.margin
        return bool(
            a2 >= eps - tol and a1 - a2 >= eps - tol and a2 * (a1 - a2) >= a3 * a3 + a4 * a4 + eps - tol
        )

    def cache_key(self) -> Hashable | None:
        return set_key(self, TwoLinkConsistentSet, self.margin, self.indices)
