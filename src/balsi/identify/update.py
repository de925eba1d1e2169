"""The BaLSI update laws: exact (21) and relaxed (23), closed form or by cvxpy.

- Exact: θ̂⁺ = argmin{|ϑ − θ̂|² : ϑ ∈ Θ, G ϑ = Z}. The equality is imposed on the
  numerical range of G (eigenvalues above ``rank_tol`` times the largest), so a
  rank-deficient G moves θ̂ only within that range. For Θ = Rᵖ this is
  θ̂ + G⁺(Z − G θ̂).
- Relaxed: θ̂⁺ = argmin{|ϑ − θ̂|² + γ |Z − G ϑ|² : ϑ ∈ Θ}, for noisy data; for Θ = Rᵖ
  it is θ̂ + γ (I + γ G²)⁻¹ G (Z − G θ̂).

With constraints, the cvxpy problem is built once (parametrised, DPP) and re-solved
with new (G, Z, θ̂) at every event.
"""

from __future__ import annotations

import math
import warnings
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any, Literal

import cvxpy as cp
import numpy as np

from ..core.checks import as_positive_scalar
from ..core.errors import DataError, InfeasibleUpdateError, InvalidArgumentError, SimulationError
from .parameter_sets import ParameterSet

__all__ = ["ExactUpdate", "RelaxedUpdate", "UpdateResult", "UpdateSolver", "numerical_rank"]

_CLARABEL_OPTS = {"tol_gap_abs": 1e-10, "tol_gap_rel": 1e-10, "tol_feas": 1e-10, "max_iter": 400}


@dataclass(frozen=True)
class ExactUpdate:
    """The exact update law (21).

    Parameters
    ----------
    rank_tol : float
        Eigenvalues of G below ``rank_tol`` times the largest count as zero.
    data_tol : float
        When |Z − G θ̂| ≤ data_tol · (|G| |θ̂| + |Z|), θ̂ already explains the data and is
        kept (so integration noise does not move a converged estimate).

    Examples
    --------
    >>> ExactUpdate().rank_tol
    1e-10
    """

    rank_tol: float = 1e-10
    data_tol: float = 1e-8

    def __post_init__(self) -> None:
        as_positive_scalar(self.rank_tol, "rank_tol")
        if not (0.0 <= float(self.data_tol) < 1.0):
            raise InvalidArgumentError(f"data_tol must be in [0, 1), got {self.data_tol!r}")


@dataclass(frozen=True)
class RelaxedUpdate:
    """The relaxed update law (23), for noisy data.

    Parameters
    ----------
    gamma : float
        Weight γ > 0 of the data misfit.
    rank_tol : float
        Used only to report the numerical rank of G.

    Examples
    --------
    >>> RelaxedUpdate(gamma=10.0).gamma
    10.0
    """

    gamma: float = 1.0
    rank_tol: float = 1e-10

    def __post_init__(self) -> None:
        as_positive_scalar(self.gamma, "gamma")
        as_positive_scalar(self.rank_tol, "rank_tol")


UpdateLaw = ExactUpdate | RelaxedUpdate


@dataclass(frozen=True)
class UpdateResult:
    """Outcome of one update.

    Attributes
    ----------
    theta : ndarray
        The new full parameter vector.
    rank : int
        Numerical rank of G.
    changed : bool
        Whether θ̂ moved.

    Parameters
    ----------
    theta, rank, changed
        As the attributes.

    Examples
    --------
    >>> UpdateResult(np.zeros(2), 2, False).rank
    2
    """

    theta: np.ndarray
    rank: int
    changed: bool


def numerical_rank(G: np.ndarray, rank_tol: float) -> tuple[int, np.ndarray, np.ndarray]:
    """Rank of a symmetric PSD matrix by a relative eigenvalue threshold.

    Parameters
    ----------
    G : ndarray
        Symmetric positive semidefinite matrix.
    rank_tol : float
        Eigenvalues below ``rank_tol`` times the largest count as zero.

    Returns
    -------
    rank, eigenvalues, eigenvectors
        Eigenpairs sorted by decreasing eigenvalue.

    Examples
    --------
    >>> numerical_rank(np.diag([1.0, 1e-14]), 1e-10)[0]
    1
    """
    lam, vec = np.linalg.eigh(G)
    lam, vec = lam[::-1], vec[:, ::-1]
    top = lam[0] if lam.size else 0.0
    if not top > 0.0:
        return 0, lam, vec
    return int(np.count_nonzero(lam > rank_tol * top)), lam, vec


class UpdateSolver:
    """Solve an update law over Θ for the unknown entries of θ, the rest fixed.

    Parameters
    ----------
    law : ExactUpdate or RelaxedUpdate
        The update law.
    parameter_set : ParameterSet
        Θ, over the full parameter vector.
    n_params : int
        Length of the full θ.
    unknown : sequence of int
        Indices of the estimated entries.
    method : {"auto", "closed-form", "cvxpy"}
        "auto" uses the closed form when Θ is the whole space.

    Examples
    --------
    >>> from balsi.identify import WholeSpace
    >>> solver = UpdateSolver(ExactUpdate(), WholeSpace(), 2, [0, 1])
    >>> G = np.array([[2.0, 0.0], [0.0, 1.0]])
    >>> solver.solve(G, G @ [1.0, 3.0], np.zeros(2)).theta
    array([1., 3.])
    """

    def __init__(
        self,
        law: UpdateLaw,
        parameter_set: ParameterSet,
        n_params: int,
        unknown: Sequence[int],
        method: Literal["auto", "closed-form", "cvxpy"] = "auto",
    ) -> None:
        if not isinstance(law, (ExactUpdate, RelaxedUpdate)):
            raise InvalidArgumentError(f"update must be ExactUpdate or RelaxedUpdate, got {type(law).__name__}")
        if not isinstance(parameter_set, ParameterSet):
            raise InvalidArgumentError(f"parameter_set must be a ParameterSet, got {type(parameter_set).__name__}")
        if method not in ("auto", "closed-form", "cvxpy"):
            raise InvalidArgumentError(f"method must be 'auto', 'closed-form' or 'cvxpy', got {method!r}")
        parameter_set.check_dimension(n_params)
        if method == "closed-form" and not parameter_set.is_whole_space:
            raise InvalidArgumentError("the closed form applies only when the parameter set is WholeSpace")
        self.law, self.parameter_set = law, parameter_set
        self.n_params = n_params
        self.unknown = np.asarray(unknown, dtype=int)
        self.closed_form = method == "closed-form" or (method == "auto" and parameter_set.is_whole_space)
        self._problem: cp.Problem | None = None
        if not self.closed_form:
            self._build_problem()

    # -- cvxpy problem, built once --------------------------------------------------

    def _build_problem(self) -> None:
        p, pu = self.n_params, self.unknown.size
        select = np.zeros((p, pu))
        select[self.unknown, np.arange(pu)] = 1.0
        var = cp.Variable(pu)
        self._theta_hat = cp.Parameter(pu)
        self._fixed = cp.Parameter(p)
        full = select @ var + self._fixed
        cons = self.parameter_set.constraints(full)
        self._mat = cp.Parameter((pu, pu))
        self._vec = cp.Parameter(pu)
        if isinstance(self.law, ExactUpdate):
            objective = cp.sum_squares(var - self._theta_hat)
            cons = cons + [self._mat @ var == self._vec]
        else:
            objective = cp.sum_squares(var - self._theta_hat) + cp.sum_squares(self._mat @ var - self._vec)
        self._var = var
        self._problem = cp.Problem(cp.Minimize(objective), cons)

    def _solve_cvxpy(self, theta_u: np.ndarray, theta_full: np.ndarray) -> np.ndarray:
        fixed = theta_full.copy()
        fixed[self.unknown] = 0.0
        self._fixed.value = fixed
        self._theta_hat.value = theta_u
        problem = self._problem
        assert problem is not None, "_build_problem runs whenever the closed form does not apply"
        try:
            with warnings.catch_warnings():
                # An "inaccurate" solution is checked against Θ below instead of warned about.
                warnings.filterwarnings("ignore", message="Solution may be inaccurate")
                problem.solve(solver=cp.CLARABEL, **_CLARABEL_OPTS)
        except cp.SolverError as exc:
            raise SimulationError(f"the update's optimisation failed: {exc}") from exc
        status = problem.status
        if status in (cp.INFEASIBLE, cp.INFEASIBLE_INACCURATE):
            raise InfeasibleUpdateError(
                "the exact update has no solution in the parameter set (G θ = Z and θ ∈ Θ are "
                "inconsistent, e.g. noisy data or a Θ that excludes the true θ); use RelaxedUpdate"
            )
        if status not in (cp.OPTIMAL, cp.OPTIMAL_INACCURATE) or self._var.value is None:
            raise SimulationError(f"the update's optimisation did not converge (status {status})")
        value = np.asarray(self._var.value, dtype=float)
        if status == cp.OPTIMAL_INACCURATE:
            full = theta_full.copy()
            full[self.unknown] = value
            if not self.parameter_set.contains(full, tol=1e-6):
                raise SimulationError("the update's optimisation returned an inaccurate point outside Θ")
        return value

    # -- public ---------------------------------------------------------------------

    def solve(self, G: Any, Z: Any, theta: Any) -> UpdateResult:
        """Apply the law to data (G, Z) from the current full estimate ``theta``.

        Parameters
        ----------
        G : array_like, shape (p_u, p_u)
            Symmetric PSD matrix of eq. (18) for the unknowns.
        Z : array_like, shape (p_u,)
            Vector of eq. (17), with the known parameters' contribution removed.
        theta : array_like, shape (n_params,)
            Current full estimate (the known entries are kept).

        Raises
        ------
        DataError
            If G, Z or θ̂ are not finite.
        InfeasibleUpdateError
            If the exact law has no solution in Θ.
        """
        pu = self.unknown.size
        G = np.asarray(G, dtype=float)
        Z = np.asarray(Z, dtype=float).reshape(-1)
        theta_full = np.asarray(theta, dtype=float).reshape(-1)
        if G.shape != (pu, pu) or Z.shape != (pu,) or theta_full.shape != (self.n_params,):
            raise InvalidArgumentError(
                f"expected G ({pu}, {pu}), Z ({pu},), theta ({self.n_params},); "
                f"got {G.shape}, {Z.shape}, {theta_full.shape}"
            )
        for arr, nm in ((G, "G"), (Z, "Z"), (theta_full, "theta")):
            if not np.isfinite(arr).all():
                raise DataError(f"{nm} is not finite; the measured signals contain NaN or inf")
        theta_u = theta_full[self.unknown]
        rank, lam, vec = numerical_rank(G, self.law.rank_tol)
        law = self.law
        misfit = Z - G @ theta_u
        if isinstance(law, ExactUpdate):
            # ‖G‖₂ of a symmetric G is its largest |eigenvalue|, already at hand (an SVD costs more
            # than the whole update on small G); vector norms as sqrt(x·x), which is np.linalg.norm's sum.
            if lam.size and np.array_equal(G, G.T):
                norm_g = max(lam[0], -lam[-1])
            else:
                norm_g = np.linalg.norm(G, 2)
            scale = norm_g * math.sqrt(theta_u.dot(theta_u)) + math.sqrt(Z.dot(Z))
            if rank == 0 or math.sqrt(misfit.dot(misfit)) <= law.data_tol * scale:
                return UpdateResult(theta_full.copy(), rank, False)
            vr, lr = vec[:, :rank], lam[:rank]
            if self.closed_form:
                new_u = theta_u + vr @ ((vr.T @ misfit) / lr)
            else:
                mat = np.zeros((pu, pu))
                rhs = np.zeros(pu)
                mat[:rank] = vr.T
                rhs[:rank] = (vr.T @ Z) / lr
                self._mat.value, self._vec.value = mat, rhs
                new_u = self._solve_cvxpy(theta_u, theta_full)
        else:
            if self.closed_form:
                gain = law.gamma * lam / (1.0 + law.gamma * lam * lam)
                new_u = theta_u + vec @ (gain * (vec.T @ misfit))
            else:
                root = np.sqrt(law.gamma)
                self._mat.value, self._vec.value = root * G, root * Z
                new_u = self._solve_cvxpy(theta_u, theta_full)
        new = theta_full.copy()
        new[self.unknown] = new_u
        return UpdateResult(new, rank, bool((new_u != theta_u).any()))
