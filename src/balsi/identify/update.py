"""The BaLSI update laws: exact (21) and relaxed (23), closed form or by cvxpy.

- Exact: θ̂⁺ = argmin{|ϑ − θ̂|² : ϑ ∈ Θ, G ϑ = Z}. The equality is imposed on the
  directions of G the data resolve (eigenvalues above ``rank_tol`` times the largest and
  above the data's error); for Θ = Rᵖ this is θ̂ + G⁺(Z − G θ̂) on those directions. The
  directions it defers are pulled by the relaxed law's trust in them.
- Relaxed: θ̂⁺ = argmin{|ϑ − θ̂|² + Σ_k t_k (v_kᵀϑ − v_kᵀZ/λ_k)² : ϑ ∈ Θ} over the
  eigenpairs (λ_k, v_k) of G, for noisy data. The trust t_k = γ (λ_k |θ| / r_k)² compares
  what the batch says about v_kᵀθ (to within r_k/λ_k, r_k the resolution of its misfit) with
  the size of θ (:func:`relaxed_trust`): it grows with the information in the batch and is
  free of θ's and the data's units. For Θ = Rᵖ θ̂ moves along v_k by t_k/(1 + t_k) of the
  exact law's step.

An event counts as a change only when the data contradict θ̂ beyond their resolution; below
it the relaxed law keeps θ̂, and the exact law still takes the fit of its (growing) batch, the
most informed answer its data give, without counting it. Both report the conditioning of the
directions they used and a bound on the estimate's sensitivity to the data's error
(docs/method.md, "The numerical floor"). With constraints, the cvxpy problem
is built once (parametrised, DPP) and re-solved with new (G, Z, θ̂) at the events whose
unconstrained minimiser lies outside Θ (inside, that minimiser is the answer).
"""

from __future__ import annotations

import math
import threading
import warnings
from collections import OrderedDict
from collections.abc import Hashable, Sequence
from dataclasses import dataclass
from typing import Any, Literal

import cvxpy as cp
import numpy as np

from ..core.checks import as_positive_scalar
from ..core.errors import DataError, InfeasibleUpdateError, InvalidArgumentError, SimulationError
from .parameter_sets import ParameterSet
from .resolution import UNIT_ROUNDOFF, MomentError

__all__ = [
    "ExactUpdate", "RelaxedUpdate", "UpdateResult", "UpdateSolver", "numerical_rank", "relaxed_trust", "FALLBACKS",
    "DECISION_MARGIN", "MAX_TRUST",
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
        An extra relative acceptance: θ̂ is kept as it is when
        |Z − G θ̂| ≤ data_tol · (|G| |θ̂| + |Z|). The default 0 leaves the decision to the
        data's own resolution (see :meth:`UpdateSolver.solve`).
    fallback : {"relaxed", "error"}
        What an event does when G ϑ = Z has no solution in Θ (noisy data, or a Θ that
        excludes the true θ): apply the relaxed law :class:`RelaxedUpdate` with its default
        γ, on every direction above ``rank_tol``, for that event (recorded as
        ``fallback = "relaxed"`` in the event log), or stop with
        :class:`~balsi.InfeasibleUpdateError`.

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
    """The relaxed update law (23), for noisy data, weighted by the data's signal-to-noise ratio.

    θ̂⁺ = argmin{|ϑ − θ̂|² + Σ_k t_k (v_kᵀϑ − v_kᵀZ/λ_k)² : ϑ ∈ Θ}, the trust
    t_k = γ (λ_k w / r_k)² of each eigen-direction of G from its resolution r_k and the size
    w of θ (:func:`relaxed_trust`; docs/method.md, "The relaxed law's trust"). A direction
    the batch resolves well (t_k ≫ 1) is fitted to the data, one it barely resolves stays
    near θ̂. The identifier must know the noise (:class:`~balsi.identify.Resolution`; a
    scenario's ``[noise]`` table): with round-off as the only error every direction gets
    the largest trust :data:`MAX_TRUST` and the law is the exact one up to 1e-6.

    Parameters
    ----------
    gamma : float
        γ > 0: θ̂ is taken to be known to within |θ| / √γ. The default 1 trusts a batch
        along v_k where it measures v_kᵀθ to better than |θ|.
    rank_tol : float
        Eigenvalues of G below ``rank_tol`` times the largest are left out (not fitted).

    Examples
    --------
    >>> RelaxedUpdate().gamma, RelaxedUpdate(gamma=10.0).gamma
    (1.0, 10.0)
    """

    gamma: float = 1.0
    rank_tol: float = 1e-10

    def __post_init__(self) -> None:
        as_positive_scalar(self.gamma, "gamma")
        as_positive_scalar(self.rank_tol, "rank_tol")


UpdateLaw = ExactUpdate | RelaxedUpdate
#: An update counts as a change only when the data contradict θ̂ by this many times their resolution. The
#: resolution is an upper estimate (measured on noisy ur5 batches, the real error along a
#: direction is 0.01–0.3 of it; the integration part is a worst case far above the real error),
#: so a contradiction within twice it is not a measurable change; a larger margin held back
#: refinements that the data supported (docs/method.md, "The numerical floor").
DECISION_MARGIN = 2.0
#: The largest trust the relaxed law gives a direction (it then fits all but 1e-6 of the misfit):
#: beyond it the two terms of its objective are too far apart for the conic solver.
MAX_TRUST = 1e6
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
        Whether θ̂ changed measurably: the data contradicted it by more than
        :data:`DECISION_MARGIN` times their resolution. Below that the exact law still
        applies its fit (a move the data cannot tell from θ̂), the relaxed one keeps θ̂.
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
        Directions above ``rank_tol`` left mostly to later data: for the exact law those
        whose eigenvalue the data's error could have made (not fitted exactly, only pulled by
        the relaxed trust), for the relaxed law those with trust t_k < 1 (moved less than
        half of the way).
    misfit : float
        The largest |v_kᵀ(Z − G θ̂)| before the update over the directions used, in units
        of its resolution r_k, a bound on |v_kᵀ δ(Z − G θ̂)|: the round-off and the
        integration error taken entrywise, |v_k|ᵀ E |[−θ̂; 1]|, plus the noise's part along
        v_k (:meth:`balsi.identify.MomentError.residual_along`). Above :data:`DECISION_MARGIN` θ̂ moves.
    fallback : str or None
        "relaxed" when the exact law had no solution in Θ and the relaxed one was used.
    excitation : float
        How well the batch resolves its best direction: the largest λ_k / 2e_k over G's
        rank (0 for G = 0). A direction is resolved above 1; below it the update had
        nothing to fit (the value is then a ratio to a worst-case bound, not a measurement:
        how much richer the data must become at most).

    Parameters
    ----------
    theta, rank, changed, cond, lambda_min, sensitivity, deferred, misfit, fallback, excitation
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
    excitation: float = 0.0

    def record(self) -> dict[str, Any]:
        """The conditioning fields as plain numbers, for an event log.

        Examples
        --------
        >>> sorted(UpdateResult(np.zeros(1), 0, False).record())[:3]
        ['cond', 'deferred', 'excitation']
        """
        return {
            "cond": float(self.cond), "lambda_min": float(self.lambda_min), "sensitivity": float(self.sensitivity),
            "deferred": int(self.deferred), "misfit": float(self.misfit),
            "fallback": self.fallback, "excitation": float(self.excitation),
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
    """One law's cvxpy problem over Θ, built once (DPP), compiled at its first solve and re-solved
    with new data."""

    def __init__(self, exact: bool, parameter_set: ParameterSet, n_params: int, unknown: np.ndarray) -> None:
        p, pu = n_params, unknown.size
        select = np.zeros((p, pu))
        select[unknown, np.arange(pu)] = 1.0
        self.var = cp.Variable(pu)
        self.theta_hat = cp.Parameter(pu)
        self.fixed = cp.Parameter(p)
        # Where Θ splits along the unknowns, the problem keeps their part; the rest, fixed over a
        # run, is tested apart (at most once per fixed part).
        split = parameter_set.split(unknown.tolist())
        self.rest_contains = None if split is None else split.rest_contains
        self._rest: tuple[bytes, bool] | None = None
        cons = (parameter_set.constraints if split is None else split.constraints)(select @ self.var + self.fixed)
        self.mat = cp.Parameter((pu, pu)) if exact else None
        self.vec = cp.Parameter(pu) if exact else None
        # Unscaled: at the optimum the objective is O(|θ̂⁺ − θ̂|²) whatever the trust, so the
        # solver's gap tolerance bounds the position's error (scaling it by 1/trust did not).
        # The relaxed law's trust-weighted misfit; for the exact law that of its deferred directions.
        self.soft_mat = cp.Parameter((pu, pu))
        self.soft_vec = cp.Parameter(pu)
        # √weight, given to every term's parameters (a product of two parameters is not DPP):
        # 1 but for the retry in :meth:`solve`.
        self.root_weight = cp.Parameter(nonneg=True)
        objective = (cp.sum_squares(self.root_weight * self.var - self.theta_hat)
                     + cp.sum_squares(self.soft_mat @ self.var - self.soft_vec))
        if exact:
            cons = cons + [self.mat @ self.var == self.vec]
        self.problem = cp.Problem(cp.Minimize(objective), cons)
        self.parameter_set, self.unknown = parameter_set, unknown
        self.lock = threading.Lock()

    def solve(self, mat: np.ndarray | None, vec: np.ndarray | None, soft_mat: np.ndarray, soft_vec: np.ndarray,
              theta_u: np.ndarray, theta_full: np.ndarray) -> np.ndarray | None:
        """The minimiser for the unknowns, or None when the problem is infeasible."""
        with self.lock:  # the problem may be shared (:func:`_shared_problem`): one solve at a time
            fixed = theta_full.copy()
            fixed[self.unknown] = 0.0
            if not self._rest_inside(fixed):
                return None  # as the whole problem would find it: no point of Θ has these known entries
            self.fixed.value = fixed
            if self.mat is not None and self.vec is not None:
                self.mat.value, self.vec.value = mat, vec
            terms = (theta_u, soft_mat, soft_vec)
            status = self._solve(1.0, *terms)
            trust = float(np.max(soft_mat * soft_mat, initial=0.0))
            if status in (cp.INFEASIBLE, cp.INFEASIBLE_INACCURATE) and trust > 1.0:
                # Clarabel can declare a feasible problem infeasible when large trusts make the
                # objective's Hessian span many decades; the same problem scaled to O(1) is then
                # solved (its minimiser is the same; only the gap tolerance's meaning changes).
                status = self._solve(1.0 / np.sqrt(1.0 + trust), *terms)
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

    def _rest_inside(self, fixed: np.ndarray) -> bool:
        if self.rest_contains is None:
            return True
        key = fixed.tobytes()
        if self._rest is None or self._rest[0] != key:
            self._rest = (key, bool(self.rest_contains(fixed)))
        return self._rest[1]

    def _solve(self, root_weight: float, theta_u: np.ndarray, soft_mat: np.ndarray, soft_vec: np.ndarray) -> str:
        self.root_weight.value = root_weight
        self.theta_hat.value = root_weight * theta_u
        self.soft_mat.value, self.soft_vec.value = root_weight * soft_mat, root_weight * soft_vec
        try:
            with warnings.catch_warnings():
                # An "inaccurate" solution is checked against Θ below instead of warned about.
                warnings.filterwarnings("ignore", message="Solution may be inaccurate")
                # No warm start: a Clarabel solver updated with new data keeps the first data's
                # scaling, so its answer (to the solver's accuracy) would depend on earlier events
                # and runs; a new solver per event makes each update a function of its data alone.
                self.problem.solve(solver=cp.CLARABEL, warm_start=False, **_CLARABEL_OPTS)
        except cp.SolverError as exc:
            raise SimulationError(f"the update's optimisation failed: {exc}") from exc
        return str(self.problem.status)


#: How many compiled update problems are kept for sets of equal constraints (most recent first).
_SHARED_PROBLEMS = 8
_shared: OrderedDict[Hashable, _Problem] = OrderedDict()
_shared_lock = threading.Lock()


def _shared_problem(exact: bool, parameter_set: ParameterSet, n_params: int, unknown: np.ndarray) -> _Problem:
    """The update problem of (law, Θ, unknowns), shared by the solvers of sets with equal constraints
    (:meth:`ParameterSet.cache_key`): each run of a sweep builds its case anew, and compiling the
    problem costs ~0.2 s on a six-joint robot, against ~7 ms for a solve."""
    key = parameter_set.cache_key()
    if key is None:
        return _Problem(exact, parameter_set, n_params, unknown)
    full = (key, exact, n_params, unknown.tobytes())
    with _shared_lock:
        problem = _shared.get(full)
        if problem is None:
            problem = _shared[full] = _Problem(exact, parameter_set, n_params, unknown)
            while len(_shared) > _SHARED_PROBLEMS:
                _shared.popitem(last=False)
        _shared.move_to_end(full)
        return problem


@dataclass(frozen=True)
class _Errors:
    """Error bounds of G, Z and Z − G ϑ: the round-off of the arithmetic and the data's own
    (:class:`MomentError`)."""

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
            E_G = E_G + error.entrywise_integration[:pu, :pu]
        return cls(float(norm_g), G, Z, E_G, error)

    def eigen(self, vec: np.ndarray) -> np.ndarray:
        """|δG v_k| ≤ |E_G |v_k|| + the noise's part along v_k + round-off of the eigensolver.

        The integration part is entrywise, unlike the residual's (:meth:`along`): taken along the
        combinations, weak directions of an early batch pass the test and are fitted from it,
        to an accuracy that later batches, judged by their residual's resolution, cannot see.
        """
        a = self.E_G @ np.abs(vec)
        out = np.sqrt((a * a).sum(axis=0)) + vec.shape[0] * UNIT_ROUNDOFF * self.norm_g
        return out if self.source is None else out + self.source.eigen_noise(vec)

    def along(self, vec: np.ndarray, theta: np.ndarray) -> np.ndarray:
        """|v_kᵀ δ(Z − G θ)|: round-off entrywise, the data's error along v_k, for each column v_k."""
        pu = self.Z.size
        bound = np.abs(vec).T @ (pu * UNIT_ROUNDOFF * (np.abs(self.Z) + np.abs(self.G) @ np.abs(theta)))
        return bound if self.source is None else bound + self.source.residual_along(vec, theta)


def _excitation(lam: np.ndarray, e_k: np.ndarray) -> float:
    """max λ_k / 2e_k over the rank (λ_k > 0 there; an exact λ_k is resolved: inf), 0 without a rank."""
    if lam.size == 0:
        return 0.0
    return float(np.max(np.where(e_k > 0.0, lam / (2.0 * np.where(e_k > 0.0, e_k, 1.0)), math.inf)))


def _moment_error(error: Any, pu: int) -> MomentError | None:
    if error is None or isinstance(error, MomentError):
        return error
    E = np.asarray(error, dtype=float)
    if E.shape != (pu + 1, pu + 1):
        raise InvalidArgumentError(f"error: expected a MomentError or shape ({pu + 1}, {pu + 1}), got {E.shape}")
    return MomentError(E, np.zeros_like(E), 0.0, None, 0.0, 0.0)


def relaxed_trust(lam: np.ndarray, resolution: np.ndarray, width: float, gamma: float) -> np.ndarray:
    """The relaxed law's trust t_k = γ (λ_k w / r_k)², at most :data:`MAX_TRUST`, per direction.

    Along an eigenvector v_k of G the batch measures v_kᵀθ as v_kᵀZ / λ_k, to within
    r_k / λ_k (r_k the resolution of v_kᵀ(Z − G θ̂)); θ̂ is taken to be known to within
    w / √γ (w the size of θ, :func:`_prior_width`). The law moves θ̂ along v_k by the
    fraction t_k / (1 + t_k) of the misfit, the minimum-variance weighting of the two
    (docs/method.md, "The relaxed law's trust"): the trust grows with the information in
    the batch (λ_k against its error), and it is free of θ's and G's units.

    Examples
    --------
    >>> relaxed_trust(np.array([4.0, 1e-3]), np.array([1e-2, 1e-2]), 1.0, 1.0).round(6).tolist()
    [160000.0, 0.01]
    """
    lam, res = np.asarray(lam, dtype=float), np.asarray(resolution, dtype=float)
    snr = np.divide(lam * width, res, out=np.full(lam.shape, math.inf), where=res > 0.0)
    return np.minimum(gamma * snr * snr, MAX_TRUST)


def _prior_width(theta_u: np.ndarray, Z: np.ndarray, norm_g: float) -> float:
    """The size of θ the trust compares with: |θ̂|, or |Z| / ‖G‖ (≤ |θ| of the data) if larger."""
    return max(float(np.linalg.norm(theta_u)), float(np.linalg.norm(Z)) / norm_g if norm_g > 0.0 else 0.0)


def _sensitivity(errors: _Errors, vr: np.ndarray, lr: np.ndarray, er: np.ndarray, Z: np.ndarray,
                 theta_u: np.ndarray, gain: np.ndarray, exact: bool) -> float:
    """First order: the law moves θ̂ by gain_k · v_kᵀ(Z − G θ̂) along v_k, so an error δ(Z − G θ̂)
    moves its answer by gain_k |v_kᵀ δ(Z − G θ̂)|, with λ_k itself off by ≤ e_k; the exact law's
    answer also fits v_kᵀ(Z − G θ) = 0, so what θ̂ leaves of it counts too. A relaxed direction
    with λ_k ≤ 2 e_k (which the exact law defers) is counted as λ_k/2: its trust is small."""
    b_k = errors.along(vr, theta_u)
    if exact:
        b_k = b_k + np.abs(vr.T @ Z - lr * (vr.T @ theta_u))  # the residual in G's eigenbasis
    b_k = b_k * gain * lr / np.maximum(lr - er, 0.5 * lr)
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
        "auto" uses the closed form when Θ is the whole space, and also at an event whose
        minimiser over Rᵖ lies in Θ (:meth:`ParameterSet.certainly_contains`; it is then the
        minimiser over Θ); "cvxpy" solves the conic problem at every event.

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
        self.interior_first = method == "auto"
        self._problems: dict[bool, _Problem] = {}
        if not self.closed_form:
            self._problem(isinstance(law, ExactUpdate))

    def _problem(self, exact: bool) -> _Problem:
        if exact not in self._problems:  # the relaxed fallback's problem is built when first needed
            self._problems[exact] = _shared_problem(exact, self.parameter_set, self.n_params, self.unknown)
        return self._problems[exact]

    # -- the two laws on the resolved directions ----------------------------------------

    @staticmethod
    def _soft(trust: np.ndarray, vr: np.ndarray, lr: np.ndarray, Z: np.ndarray,
              pu: int) -> tuple[np.ndarray, np.ndarray]:
        """Rows √t_k (v_kᵀϑ − v_kᵀZ/λ_k): each direction's misfit in θ's units, weighted by its trust."""
        root = np.sqrt(trust)
        mat, rhs = np.zeros((pu, pu)), np.zeros(pu)
        mat[:lr.size] = root[:, None] * vr.T
        rhs[:lr.size] = root * (vr.T @ Z) / lr
        return mat, rhs

    def _exact(self, vr: np.ndarray, lr: np.ndarray, Z: np.ndarray, misfit: np.ndarray, theta_u: np.ndarray,
               theta_full: np.ndarray, soft: tuple[np.ndarray, np.ndarray, np.ndarray]) -> np.ndarray | None:
        """The exact law on the resolved directions, and the relaxed one on the deferred ``soft``
        = (trust, v, λ)."""
        trust, vd, ld = soft
        free = theta_u + vr @ ((vr.T @ misfit) / lr) + vd @ (trust / (1.0 + trust) * (vd.T @ misfit) / ld)
        if self.closed_form or self._in_set(free, theta_full):
            return free
        pu, rank = theta_u.size, lr.size
        mat, rhs = np.zeros((pu, pu)), np.zeros(pu)
        mat[:rank] = vr.T
        rhs[:rank] = (vr.T @ Z) / lr
        return self._problem(True).solve(mat, rhs, *self._soft(trust, vd, ld, Z, pu), theta_u, theta_full)

    def _relaxed(self, trust: np.ndarray, vr: np.ndarray, lr: np.ndarray, Z: np.ndarray,
                 misfit: np.ndarray, theta_u: np.ndarray, theta_full: np.ndarray) -> np.ndarray:
        free = theta_u + vr @ (trust / (1.0 + trust) * (vr.T @ misfit) / lr)
        if self.closed_form or self._in_set(free, theta_full):
            return free
        value = self._problem(False).solve(None, None, *self._soft(trust, vr, lr, Z, theta_u.size), theta_u, theta_full)
        if value is None:
            raise InfeasibleUpdateError("the relaxed update found the parameter set empty")
        return value

    def _in_set(self, free_u: np.ndarray, theta_full: np.ndarray) -> bool:
        """Whether the law's minimiser over Rᵖ lies in Θ: then it is the minimiser over Θ (the
        objective is convex), and the conic problem, whose answer it is to the solver's accuracy,
        is not solved. Only with ``method="auto"``; "cvxpy" always solves."""
        if not self.interior_first:
            return False
        full = theta_full.copy()
        full[self.unknown] = free_u
        return self.parameter_set.certainly_contains(full, tol=0.0)

    # -- public ---------------------------------------------------------------------

    def solve(self, G: Any, Z: Any, theta: Any, error: Any = None) -> UpdateResult:
        """Apply the law to data (G, Z) from the current full estimate ``theta``.

        The directions used are the eigenvectors of G whose eigenvalue exceeds both
        ``rank_tol`` · λ_max and 2 |δG v_k| (the data's error; a smaller eigenvalue could
        be an artefact of it, so its direction is deferred to later data). When the misfit
        along each of those directions, |v_kᵀ(Z − G θ̂)|, is within its resolution r_k (see
        ``UpdateResult.misfit``) times :data:`DECISION_MARGIN`, the event does not count as a
        change: the relaxed law keeps θ̂, the exact law still takes its fit where that lies in
        Θ (the batch holds all the data so far, and a fit it cannot tell from θ̂ is not worse;
        keeping θ̂ froze estimates whose error lay below the resolution, a worst case, but above
        what later batches really resolve). Within ``data_tol`` (|G| |θ̂| + |Z|) the exact law
        keeps θ̂. With ``error`` None the resolution is the round-off of the arithmetic alone.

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
        resolved = np.flatnonzero(lam[:n_rank] > 2.0 * e_k)
        excitation = _excitation(lam[:n_rank], e_k)
        # The exact law defers the others; the relaxed one weighs every direction by its trust.
        used = resolved if isinstance(law, ExactUpdate) else np.arange(n_rank)
        if used.size == 0:
            return UpdateResult(theta_full.copy(), 0, False, deferred=n_rank, excitation=excitation)
        vr, lr, er = vec[:, used], lam[used], e_k[used]
        misfit = Z - G @ theta_u
        seen, floor = np.abs(vr.T @ misfit), errors.along(vr, theta_u)
        ratio = float(np.max(np.where(floor > 0.0, seen / np.where(floor > 0.0, floor, 1.0),
                                      np.where(seen > 0.0, np.inf, 0.0))))
        keep = ratio <= DECISION_MARGIN
        accepted = isinstance(law, ExactUpdate) and law.data_tol > 0.0 and math.sqrt(misfit.dot(misfit)) <= (
            law.data_tol * (errors.norm_g * math.sqrt(theta_u.dot(theta_u)) + math.sqrt(Z.dot(Z))))
        keep = keep or accepted
        width = _prior_width(theta_u, Z, errors.norm_g)
        fallback, gain = None, 1.0 / lr
        deferred = n_rank - resolved.size
        if isinstance(law, RelaxedUpdate):
            trust = relaxed_trust(lr, floor, width, law.gamma)
            gain, deferred = trust / (1.0 + trust) / lr, int(np.count_nonzero(trust < 1.0))
            new_u = theta_u if keep else self._relaxed(trust, vr, lr, Z, misfit, theta_u, theta_full)
        elif accepted:
            new_u = theta_u
        else:
            # The deferred directions are not fitted exactly (their λ may be an artefact of the
            # error), but pulled by the relaxed law's trust in them, as far as the data resolve them.
            idx = np.setdiff1d(np.arange(n_rank), resolved)
            soft = (relaxed_trust(lam[idx], errors.along(vec[:, idx], theta_u), width, RelaxedUpdate.gamma),
                    vec[:, idx], lam[idx])
            solved = self._exact(vr, lr, Z, misfit, theta_u, theta_full, soft)
            if solved is None and keep:  # an unmeasurable change that leaves Θ: no fallback for it
                solved = theta_u
            elif solved is None:
                solved, gain = self._fallback(law, errors, vec[:, :n_rank], lam[:n_rank], Z, misfit, theta_u,
                                              theta_full, width)
                fallback, vr, lr, er = "relaxed", vec[:, :n_rank], lam[:n_rank], e_k
            new_u = solved
        sensitivity = _sensitivity(errors, vr, lr, er, Z, new_u, gain, exact=isinstance(law, ExactUpdate)
                                   and fallback is None)
        new = theta_full.copy()
        new[self.unknown] = new_u
        return UpdateResult(
            new, used.size, not keep, cond=float(lr.max() / lr.min()), lambda_min=float(lr.min()),
            sensitivity=sensitivity, deferred=deferred, misfit=ratio, fallback=fallback, excitation=excitation,
        )

    def _fallback(self, law: ExactUpdate, errors: _Errors, vr: np.ndarray, lr: np.ndarray, Z: np.ndarray,
                  misfit: np.ndarray, theta_u: np.ndarray, theta_full: np.ndarray,
                  width: float) -> tuple[np.ndarray, np.ndarray]:
        """The relaxed law with its default γ on every direction, where G ϑ = Z has no solution in Θ."""
        if law.fallback == "error":
            raise InfeasibleUpdateError(
                "the exact update has no solution in the parameter set (G θ = Z and θ ∈ Θ are "
                "inconsistent: noisy data, or a Θ that excludes the true θ); set the scenario key "
                'identifier.update = "relaxed" (RelaxedUpdate in Python), or identifier.fallback = "relaxed"'
            )
        trust = relaxed_trust(lr, errors.along(vr, theta_u), width, RelaxedUpdate.gamma)
        return self._relaxed(trust, vr, lr, Z, misfit, theta_u, theta_full), trust / (1.0 + trust) / lr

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
