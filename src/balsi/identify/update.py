"""The BaLSI update laws: exact (21) and relaxed (23), closed form or by cvxpy.

- Exact: θ̂⁺ = argmin{|ϑ − θ̂|² : ϑ ∈ Θ, G ϑ = Z}. The equality is imposed on the
  directions of G the data resolve (eigenvalues above ``rank_tol`` times the largest and
  above the data's error), so θ̂ moves only within them. For Θ = Rᵖ this is
  θ̂ + G⁺(Z − G θ̂) on those directions.
- Relaxed: θ̂⁺ = argmin{|ϑ − θ̂|² + γ |Z − G ϑ|² / ‖G‖² : ϑ ∈ Θ}, for noisy data, with
  γ relative to ‖G‖ (scale-free); for Θ = Rᵖ it is θ̂ + g (I + g G²)⁻¹ G (Z − G θ̂),
  g = γ / ‖G‖².

Both keep θ̂ when the data do not contradict it beyond their resolution, and report the
conditioning of the directions they used and a bound on the estimate's sensitivity to the
data's error (docs/method.md, "The numerical floor"). With constraints, the cvxpy problem
is built once (parametrised, DPP) and re-solved with new (G, Z, θ̂) at every event.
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
from .resolution import UNIT_ROUNDOFF, MomentError

__all__ = [
    "ExactUpdate", "RelaxedUpdate", "UpdateResult", "UpdateSolver", "numerical_rank", "FALLBACKS", "DECISION_MARGIN",
]

_CLARABEL_OPTS = {"tol_gap_abs": 1e-10, "tol_gap_rel": 1e-10, "tol_feas": 1e-10, "max_iter": 400}


@dataclass(frozen=True)
class ExactUpdate:
    """The exact update law (21).

    Parameters
    ----------
    rank_tol : float
        Eigenvalues of G below ``rank_tol`` times the largest count as zero.
    data_tol : float
        An extra relative acceptance: θ̂ is also kept when
        |Z − G θ̂| ≤ data_tol · (|G| |θ̂| + |Z|). The default 0 leaves the decision to the
        data's own resolution (see :meth:`UpdateSolver.solve`).
    fallback : {"relaxed", "error"}
        What an event does when G ϑ = Z has no solution in Θ (noisy data, or a Θ that
        excludes the true θ): apply the relaxed law :class:`RelaxedUpdate` with its default
        γ for that event (recorded as ``fallback = "relaxed"`` in the event log), or stop
        with :class:`~balsi.InfeasibleUpdateError`.

    Examples
    --------
    >>> ExactUpdate().rank_tol, ExactUpdate().fallback
    (1e-10, 'relaxed')
    """

    rank_tol: float = 1e-10
    data_tol: float = 0.0
    fallback: str = "relaxed"

    def __post_init__(self) -> None:
        as_positive_scalar(self.rank_tol, "rank_tol")
        if not (0.0 <= float(self.data_tol) < 1.0):
            raise InvalidArgumentError(f"data_tol: expected a number in [0, 1), got {self.data_tol!r}")
        if self.fallback not in FALLBACKS:
            raise InvalidArgumentError(f"fallback: expected one of {FALLBACKS}, got {self.fallback!r}")


@dataclass(frozen=True)
class RelaxedUpdate:
    """The relaxed update law (23), for noisy data, with a scale-free weight.

    θ̂⁺ = argmin{|ϑ − θ̂|² + γ |Z − G ϑ|² / ‖G‖² : ϑ ∈ Θ}: γ is relative to ‖G‖₂, so
    scaling G and Z by the same factor gives the same update. A direction whose
    eigenvalue λ of G has γ (λ/‖G‖)² ≫ 1 is fitted to the data, one with γ (λ/‖G‖)² ≪ 1
    barely moves.

    Parameters
    ----------
    gamma : float
        Relative weight γ > 0 of the data misfit.
    rank_tol : float
        Eigenvalues of G below ``rank_tol`` times the largest are left out (not fitted).

    Examples
    --------
    >>> RelaxedUpdate(gamma=10.0).gamma
    10.0
    """

    gamma: float = 1e8
    rank_tol: float = 1e-10

    def __post_init__(self) -> None:
        as_positive_scalar(self.gamma, "gamma")
        as_positive_scalar(self.rank_tol, "rank_tol")


UpdateLaw = ExactUpdate | RelaxedUpdate
#: An update counts only when the data contradict θ̂ by this many times their resolution: the
#: resolution is an estimate good to a factor of a few, and a contradiction within that
#: factor (e.g. what two backends' integration errors tell apart) is not a measurable change.
DECISION_MARGIN = 10.0
#: What the exact update does when it has no solution in Θ (see :class:`ExactUpdate`).
FALLBACKS = ("relaxed", "error")


@dataclass(frozen=True)
class UpdateResult:
    """Outcome of one update, with the conditioning of its data.

    Attributes
    ----------
    theta : ndarray
        The new full parameter vector.
    rank : int
        Number of directions of G the update used (eigenvalues above both the relative
        ``rank_tol`` and the data's error).
    changed : bool
        Whether θ̂ moved: the data contradicted it by more than :data:`DECISION_MARGIN`
        times their resolution.
    cond : float
        λ_max / λ_min of G over the directions used (inf when none).
    lambda_min : float
        The smallest eigenvalue used (0 when none).
    sensitivity : float
        Bound (to first order in the data's error) on |θ̂⁺ − θ̂_exact| over the directions
        used, θ̂_exact being the law's answer on exact data:
        |b|, b_k = (|v_kᵀ(Z − G θ̂⁺)| + |v_k|ᵀ(E_Z + E_G |θ̂⁺|)) / (λ_k − e_k), with E_G, E_Z the
        entrywise error bounds of G and Z and e_k ≥ |δG v_k|.
    deferred : int
        Directions above ``rank_tol`` left for later data because the data's error is as
        large as their eigenvalue.
    misfit : float
        The largest |v_kᵀ(Z − G θ̂)| before the update over the directions used, in units
        of its resolution |v_k|ᵀ|δ(Z − G θ̂)|: above :data:`DECISION_MARGIN` θ̂ moves.
    fallback : str or None
        "relaxed" when the exact law had no solution in Θ and the relaxed one was used.

    Parameters
    ----------
    theta, rank, changed, cond, lambda_min, sensitivity, deferred, misfit, fallback
        As the attributes.

    Examples
    --------
    >>> UpdateResult(np.zeros(2), 2, False).rank
    2
    """

    theta: np.ndarray
    rank: int
    changed: bool
    cond: float = math.inf
    lambda_min: float = 0.0
    sensitivity: float = 0.0
    deferred: int = 0
    misfit: float = 0.0
    fallback: str | None = None

    def record(self) -> dict[str, Any]:
        """The conditioning fields as plain numbers, for an event log.

        Examples
        --------
        >>> sorted(UpdateResult(np.zeros(1), 0, False).record())[:3]
        ['cond', 'deferred', 'fallback']
        """
        return {
            "cond": float(self.cond), "lambda_min": float(self.lambda_min), "sensitivity": float(self.sensitivity),
            "deferred": int(self.deferred), "misfit": float(self.misfit),
            "fallback": self.fallback,
        }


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


class _Problem:
    """One law's cvxpy problem over Θ, built once (DPP) and re-solved with new data."""

    def __init__(self, exact: bool, parameter_set: ParameterSet, n_params: int, unknown: np.ndarray,
                 gamma: float = 0.0) -> None:
        p, pu = n_params, unknown.size
        select = np.zeros((p, pu))
        select[unknown, np.arange(pu)] = 1.0
        self.var = cp.Variable(pu)
        self.theta_hat = cp.Parameter(pu)
        self.fixed = cp.Parameter(p)
        cons = parameter_set.constraints(select @ self.var + self.fixed)
        self.mat = cp.Parameter((pu, pu))
        self.vec = cp.Parameter(pu)
        # The relaxed law's two terms weigh 1 and up to γ; the solver sees them scaled by
        # 1/(1 + γ) (the same minimiser), which keeps a large γ within its tolerances.
        self.scale = math.sqrt(1.0 + gamma)
        objective = cp.sum_squares((self.var - self.theta_hat) / self.scale)
        if exact:
            cons = cons + [self.mat @ self.var == self.vec]
        else:
            objective = objective + cp.sum_squares(self.mat @ self.var - self.vec)
        self.problem = cp.Problem(cp.Minimize(objective), cons)
        self.parameter_set, self.unknown = parameter_set, unknown

    def solve(self, mat: np.ndarray, vec: np.ndarray, theta_u: np.ndarray, theta_full: np.ndarray) -> np.ndarray | None:
        """The minimiser for the unknowns, or None when the problem is infeasible."""
        fixed = theta_full.copy()
        fixed[self.unknown] = 0.0
        self.fixed.value, self.theta_hat.value = fixed, theta_u
        self.mat.value, self.vec.value = mat, vec
        try:
            with warnings.catch_warnings():
                # An "inaccurate" solution is checked against Θ below instead of warned about.
                warnings.filterwarnings("ignore", message="Solution may be inaccurate")
                self.problem.solve(solver=cp.CLARABEL, **_CLARABEL_OPTS)
        except cp.SolverError as exc:
            raise SimulationError(f"the update's optimisation failed: {exc}") from exc
        status = self.problem.status
        if status in (cp.INFEASIBLE, cp.INFEASIBLE_INACCURATE):
            return None
        if status not in (cp.OPTIMAL, cp.OPTIMAL_INACCURATE) or self.var.value is None:
            raise SimulationError(f"the update's optimisation did not converge (status {status})")
        value = np.asarray(self.var.value, dtype=float)
        if status == cp.OPTIMAL_INACCURATE:
            full = theta_full.copy()
            full[self.unknown] = value
            if not self.parameter_set.contains(full, tol=1e-6):
                raise SimulationError("the update's optimisation returned an inaccurate point outside Θ")
        return value


@dataclass(frozen=True)
class _Errors:
    """Error bounds of G, Z and Z − G ϑ, with the round-off of the arithmetic included."""

    norm_g: float
    G: np.ndarray
    Z: np.ndarray
    E_G: np.ndarray
    source: MomentError | None

    @classmethod
    def of(cls, G: np.ndarray, lam: np.ndarray, Z: np.ndarray, error: MomentError | None) -> _Errors:
        pu = Z.size
        # ‖G‖₂ of a symmetric G is its largest |eigenvalue|, already at hand (an SVD costs more
        # than the whole update on small G).
        norm_g = max(lam[0], -lam[-1]) if lam.size and np.array_equal(G, G.T) else float(np.linalg.norm(G, 2))
        E_G = pu * UNIT_ROUNDOFF * np.abs(G)
        if error is not None:
            E_G = E_G + error.matrix[:pu, :pu]
        return cls(float(norm_g), G, Z, E_G, error)

    def eigen(self, vec: np.ndarray) -> np.ndarray:
        """|δG v_k| ≤ |E_G |v_k|| + round-off of the eigensolver, for each column v_k."""
        a = self.E_G @ np.abs(vec)
        return np.sqrt((a * a).sum(axis=0)) + vec.shape[0] * UNIT_ROUNDOFF * self.norm_g

    def along(self, vec: np.ndarray, theta: np.ndarray) -> np.ndarray:
        """|v_kᵀ δ(Z − G θ)| ≤ |v_k|ᵀ |δ(Z − G θ)|, for each column v_k."""
        pu = self.Z.size
        bound = pu * UNIT_ROUNDOFF * (np.abs(self.Z) + np.abs(self.G) @ np.abs(theta))
        if self.source is not None:
            bound = bound + self.source.residual(theta)
        return np.abs(vec).T @ bound


def _moment_error(error: Any, pu: int) -> MomentError | None:
    if error is None or isinstance(error, MomentError):
        return error
    E = np.asarray(error, dtype=float)
    if E.shape != (pu + 1, pu + 1):
        raise InvalidArgumentError(f"error: expected a MomentError or shape ({pu + 1}, {pu + 1}), got {E.shape}")
    return MomentError(E, np.zeros_like(E), 0.0, None, 0.0, 0.0)


def _relaxed_gain(gamma: float, norm_g: float, lam: np.ndarray) -> np.ndarray:
    """The relaxed law's gain g λ / (1 + g λ²) per direction, g = γ / ‖G‖² (scale-free)."""
    g = gamma / (norm_g * norm_g)
    return g * lam / (1.0 + g * lam * lam)


def _sensitivity(errors: _Errors, vr: np.ndarray, lr: np.ndarray, er: np.ndarray, Z: np.ndarray,
                 theta_u: np.ndarray, gain: np.ndarray, exact: bool) -> float:
    """First order: the law moves θ̂ by gain_k · v_kᵀ(Z − G θ̂) along v_k, so an error δ(Z − G θ̂)
    moves its answer by gain_k |v_kᵀ δ(Z − G θ̂)|, with λ_k itself off by ≤ e_k; the exact law's
    answer also fits v_kᵀ(Z − G θ) = 0, so what θ̂ leaves of it counts too."""
    b_k = errors.along(vr, theta_u)
    if exact:
        b_k = b_k + np.abs(vr.T @ Z - lr * (vr.T @ theta_u))  # the residual in G's eigenbasis
    b_k = b_k * gain * lr / (lr - er)
    return float(np.sqrt(b_k.dot(b_k)))


class UpdateSolver:
    """Solve an update law over Θ for the unknown entries of θ, the rest fixed.

    Both laws use only the directions of G that the data resolve, accept θ̂ when the data
    do not contradict it beyond their resolution, and report the conditioning of what they
    used (:class:`UpdateResult`).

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
        self._problems: dict[bool, _Problem] = {}
        if not self.closed_form:
            self._problem(isinstance(law, ExactUpdate))

    def _problem(self, exact: bool) -> _Problem:
        if exact not in self._problems:  # the relaxed fallback's problem is built when first needed
            gamma = 0.0 if exact else (self.law.gamma if isinstance(self.law, RelaxedUpdate) else RelaxedUpdate.gamma)
            self._problems[exact] = _Problem(exact, self.parameter_set, self.n_params, self.unknown, gamma)
        return self._problems[exact]

    # -- the two laws on the resolved directions ----------------------------------------

    def _exact(self, vr: np.ndarray, lr: np.ndarray, Z: np.ndarray, misfit: np.ndarray,
               theta_u: np.ndarray, theta_full: np.ndarray) -> np.ndarray | None:
        if self.closed_form:
            return theta_u + vr @ ((vr.T @ misfit) / lr)
        pu, rank = theta_u.size, lr.size
        mat, rhs = np.zeros((pu, pu)), np.zeros(pu)
        mat[:rank] = vr.T
        rhs[:rank] = (vr.T @ Z) / lr
        return self._problem(True).solve(mat, rhs, theta_u, theta_full)

    def _relaxed(self, gamma: float, norm_g: float, vr: np.ndarray, lr: np.ndarray, Z: np.ndarray,
                 misfit: np.ndarray, theta_u: np.ndarray, theta_full: np.ndarray) -> np.ndarray:
        g = gamma / (norm_g * norm_g)  # scale-free: γ relative to ‖G‖²
        if self.closed_form:
            return theta_u + vr @ (_relaxed_gain(gamma, norm_g, lr) * (vr.T @ misfit))
        problem = self._problem(False)
        pu, rank = theta_u.size, lr.size
        root = math.sqrt(g) / problem.scale
        mat, rhs = np.zeros((pu, pu)), np.zeros(pu)
        mat[:rank] = root * (lr[:, None] * vr.T)
        rhs[:rank] = root * (vr.T @ Z)
        value = problem.solve(mat, rhs, theta_u, theta_full)
        if value is None:
            raise InfeasibleUpdateError("the relaxed update found the parameter set empty")
        return value

    # -- public ---------------------------------------------------------------------

    def solve(self, G: Any, Z: Any, theta: Any, error: Any = None) -> UpdateResult:
        """Apply the law to data (G, Z) from the current full estimate ``theta``.

        The directions used are the eigenvectors of G whose eigenvalue exceeds both
        ``rank_tol`` · λ_max and 2 |δG v_k| (the data's error; a smaller eigenvalue could
        be an artefact of it, so its direction is deferred to later data). θ̂ is kept when
        the misfit along each of those directions, |v_kᵀ(Z − G θ̂)|, is within its
        resolution |v_k|ᵀ |δ(Z − G θ̂)| times :data:`DECISION_MARGIN` (or, for the exact
        law, within ``data_tol`` (|G| |θ̂| + |Z|)); the event then does not count as a change.
        With ``error`` None the resolution is the round-off of the arithmetic alone.

        Parameters
        ----------
        G : array_like, shape (p_u, p_u)
            Symmetric PSD matrix of eq. (18) for the unknowns.
        Z : array_like, shape (p_u,)
            Vector of eq. (17), with the known parameters' contribution removed.
        theta : array_like, shape (n_params,)
            Current full estimate (the known entries are kept).
        error : MomentError or array_like of shape (p_u + 1, p_u + 1), optional
            Bounds on the error of [[G, Z], [Zᵀ, H]]
            (:meth:`balsi.identify.Resolution.moment_error`), or an entrywise bound.

        Raises
        ------
        DataError
            If G, Z, θ̂ or the error are not finite.
        InfeasibleUpdateError
            If the exact law has no solution in Θ and its ``fallback`` is "error".
        """
        G, Z, theta_full, err = self._checked(G, Z, theta, error)
        theta_u = theta_full[self.unknown]
        law = self.law
        n_rank, lam, vec = numerical_rank(G, law.rank_tol)
        errors = _Errors.of(G, lam, Z, err)
        # A direction is resolved when its eigenvalue exceeds twice what the error can move it by.
        e_k = errors.eigen(vec[:, :n_rank])
        used = np.flatnonzero(lam[:n_rank] > 2.0 * e_k)
        deferred = n_rank - used.size
        if used.size == 0:
            return UpdateResult(theta_full.copy(), 0, False, deferred=deferred)
        vr, lr, er = vec[:, used], lam[used], e_k[used]
        misfit = Z - G @ theta_u
        seen, floor = np.abs(vr.T @ misfit), errors.along(vr, theta_u)
        ratio = float(np.max(np.where(floor > 0.0, seen / np.where(floor > 0.0, floor, 1.0),
                                      np.where(seen > 0.0, np.inf, 0.0))))
        keep = ratio <= DECISION_MARGIN
        if isinstance(law, ExactUpdate) and law.data_tol > 0.0:
            keep = keep or math.sqrt(misfit.dot(misfit)) <= law.data_tol * (
                errors.norm_g * math.sqrt(theta_u.dot(theta_u)) + math.sqrt(Z.dot(Z)))
        fallback = None
        if keep:
            new_u = theta_u
        elif isinstance(law, ExactUpdate):
            solved = self._exact(vr, lr, Z, misfit, theta_u, theta_full)
            if solved is None:
                if law.fallback == "error":
                    raise InfeasibleUpdateError(
                        "the exact update has no solution in the parameter set (G θ = Z and θ ∈ Θ are "
                        "inconsistent: noisy data, or a Θ that excludes the true θ); set the scenario key "
                        'identifier.update = "relaxed" (RelaxedUpdate in Python), or identifier.fallback = "relaxed"'
                    )
                fallback = "relaxed"
                solved = self._relaxed(RelaxedUpdate.gamma, errors.norm_g, vr, lr, Z, misfit, theta_u, theta_full)
            new_u = solved
        else:
            new_u = self._relaxed(law.gamma, errors.norm_g, vr, lr, Z, misfit, theta_u, theta_full)
        gamma = law.gamma if isinstance(law, RelaxedUpdate) else (RelaxedUpdate.gamma if fallback else None)
        gain = 1.0 / lr if gamma is None else _relaxed_gain(gamma, errors.norm_g, lr)
        sensitivity = _sensitivity(errors, vr, lr, er, Z, new_u, gain, exact=gamma is None)
        new = theta_full.copy()
        new[self.unknown] = new_u
        return UpdateResult(
            new, used.size, not keep, cond=float(lr.max() / lr.min()), lambda_min=float(lr.min()),
            sensitivity=sensitivity, deferred=deferred, misfit=ratio, fallback=fallback,
        )

    def _checked(self, G: Any, Z: Any, theta: Any, error: Any) -> tuple[np.ndarray, np.ndarray, np.ndarray,
                                                                        MomentError | None]:
        pu = self.unknown.size
        G = np.asarray(G, dtype=float)
        Z = np.asarray(Z, dtype=float).reshape(-1)
        theta_full = np.asarray(theta, dtype=float).reshape(-1)
        if G.shape != (pu, pu) or Z.shape != (pu,) or theta_full.shape != (self.n_params,):
            raise InvalidArgumentError(
                f"expected G ({pu}, {pu}), Z ({pu},), theta ({self.n_params},); "
                f"got {G.shape}, {Z.shape}, {theta_full.shape}"
            )
        err = _moment_error(error, pu)
        for arr, nm in ((G, "G"), (Z, "Z"), (theta_full, "theta"), (None if err is None else err.matrix, "error")):
            if arr is not None and not np.isfinite(arr).all():
                raise DataError(f"{nm} is not finite; the measured signals contain NaN or inf")
        return G, Z, theta_full, err
