"""What the integration and the measurements can resolve: the identifier's numerical floor.

The data of an update (G, Z) and the trigger's error e are computed, not known exactly: the
ODE solver integrates the moments and the plant to a tolerance, and a sensor adds noise. A
:class:`Resolution` states that accuracy and turns it into two bounds (docs/method.md,
"The numerical floor"):

- :meth:`Resolution.moment_error`: bounds on the error of the window matrix
  [[G, Z], [Zᵀ, H]] of :meth:`RunningMoments.window_gram` (:class:`MomentError`), entrywise
  and on the residual Z − G ϑ;
- :meth:`Resolution.signal_error`: the error of the trigger's signals, from which the
  trigger rule makes the lowest threshold it will set.

With ``rtol = atol = 0`` and no noise both reduce to the floating-point round-off of the
arithmetic, which is the exact-arithmetic semantics of the paper up to the last bits.

:func:`run_resolution` is the one rule from a run's solver tolerances (and a scenario's noise)
to a :class:`Resolution`: a scenario's identifier gets it from ``[simulation]`` and ``[noise]``,
an identifier built without ``resolution=`` from the tolerances of each run it is in.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from ..core.checks import as_positive_scalar
from ..core.errors import InvalidArgumentError
from .resolution_equations import combination_bound

__all__ = ["Resolution", "MomentError", "IntegrationError", "UNIT_ROUNDOFF", "run_resolution"]

#: Unit round-off of IEEE double precision (half the spacing of floats at 1).
UNIT_ROUNDOFF = float(np.finfo(float).eps) / 2.0


def _non_negative(value: Any, name: str) -> float:
    try:
        out = float(value)
    except (TypeError, ValueError):
        raise InvalidArgumentError(f"{name}: expected a non-negative number, got {value!r}") from None
    if not out >= 0.0 or math.isinf(out):
        raise InvalidArgumentError(f"{name}: expected a finite non-negative number, got {value!r}")
    return out


@dataclass(frozen=True)
class Resolution:
    """The accuracy of the identifier's data: solver tolerances and measurement noise.

    Parameters
    ----------
    rtol, atol : float
        Relative and absolute tolerance of the integration that produces the signals and
        the moments (the simulator's ``rtol`` and ``atol``); 0 means exact integration.
    noise : mapping of str to float
        RMS noise of measured signals by name (signals not listed are noise-free).
    noise_time : float, optional
        Correlation time of the noise [s] (about 1/(2·bandwidth)). The noise in the
        integrated part of the data grows as √(L·noise_time) over a window of length L;
        None takes the window length itself (fully correlated noise, the largest error).
    safety : float
        Factor ≥ 1 on the integration error: a solver keeps its *local* error within the
        tolerance, the global error of a long integral can be a few times larger.
    noise_peak : float
        Factor ≥ 1 from the RMS noise to the largest deviation of the trigger's signals.
    noise_sigmas : float
        How many standard deviations of the noise's (random) correlation with the data the
        moments' error estimate covers. Noise makes that part of the estimate statistical,
        not a worst case.

    Examples
    --------
    >>> r = Resolution(rtol=1e-9, atol=1e-11)
    >>> round(float(r.signal_error(np.array([2.0]), np.array([0.0]))[0]), 12)
    2.01e-08
    """

    rtol: float = 0.0
    atol: float = 0.0
    noise: Mapping[str, float] = field(default_factory=dict)
    noise_time: float | None = None
    safety: float = 10.0
    noise_peak: float = 4.0
    noise_sigmas: float = 2.0

    def __post_init__(self) -> None:
        object.__setattr__(self, "rtol", _non_negative(self.rtol, "rtol"))
        object.__setattr__(self, "atol", _non_negative(self.atol, "atol"))
        if not isinstance(self.noise, Mapping):
            raise InvalidArgumentError(f"noise: expected a mapping of signal name to RMS, got {self.noise!r}")
        clean = {str(k): _non_negative(v, f"noise[{k!r}]") for k, v in self.noise.items()}
        object.__setattr__(self, "noise", clean)
        if self.noise_time is not None:
            object.__setattr__(self, "noise_time", as_positive_scalar(self.noise_time, "noise_time"))
        for name in ("safety", "noise_peak", "noise_sigmas"):
            if not _non_negative(getattr(self, name), name) >= 1.0:
                raise InvalidArgumentError(f"{name}: expected a number >= 1, got {getattr(self, name)!r}")

    @property
    def relative(self) -> float:
        """The relative error of computed signals: ``safety · rtol`` plus the round-off."""
        return self.safety * self.rtol + UNIT_ROUNDOFF

    def noise_of(self, names: Any) -> np.ndarray:
        """RMS noise of the named signals (0 for the unlisted ones)."""
        return np.array([self.noise.get(n, 0.0) for n in names], dtype=float)

    def signal_error(self, scale: np.ndarray, noise: np.ndarray) -> np.ndarray:
        """How far computed signals can be from the exact ones, componentwise.

        ``relative · |scale| + safety · atol + noise_peak · noise``: ``scale`` is the size
        of the quantity the integrator resolves (the state behind each signal), ``noise``
        the RMS noise of each signal.
        """
        return (self.relative * np.abs(scale) + self.safety * self.atol) + self.noise_peak * noise

    def moment_error(self, big: np.ndarray, sums: np.ndarray, gram: np.ndarray, length: float,
                     shifts: np.ndarray | None = None) -> MomentError:
        """How far the window matrix ``big = 2(L·Q − SᵀS)`` can be from its exact value.

        Parameters
        ----------
        big : ndarray, shape (q, q)
            The window matrix [[G, Z], [Zᵀ, H]].
        sums : ndarray, shape (m, q)
            S = ∫(Ψ − C), the running sums about the centre.
        gram : ndarray, shape (q, q)
            Q = ∫(Ψ − C)ᵀ(Ψ − C).
        length : float
            The window length L.
        shifts : ndarray, shape (K, 2m, q), optional
            For each of K noisy signals, how Ψ's algebraic part (first m rows) and its
            integrand (last m rows) move when the signal moves by its RMS noise.

        Returns
        -------
        MomentError
        """
        L = float(length)
        sums = np.asarray(sums, dtype=float)
        m = sums.shape[0]
        integration = IntegrationError(self.relative, self.safety * self.atol, np.asarray(gram, dtype=float), sums, L)
        if shifts is None or not np.any(shifts) or not L > 0.0:
            return MomentError(integration, big, L, None, 0.0, 0.0)
        # Noise n in Ψ shifts the window's covariance 2L²·Cov(Ψ) by 2L²(2 Cov(Ψ, n) + Cov(n)).
        # The integrated noise is a random walk of size √(L·τ) (τ the correlation time);
        # Cov(Ψ, n) of the data and independent noise averages out as √(τ/L), and is taken
        # at noise_sigmas standard deviations; Cov(n) is a bias of the noise's own size.
        tau = L if self.noise_time is None else min(self.noise_time, L)
        per_signal = shifts[:, :m, :] + math.sqrt(L * tau) * shifts[:, m:, :]  # (K, m, q)
        return MomentError(integration, big, L, per_signal, self.noise_sigmas * math.sqrt(tau / L), 1.0)


def _loosest(value: Any, name: str) -> float:
    """A tolerance, or the largest entry of a per-state one."""
    try:
        arr = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        arr = np.array([np.nan])
    if arr.size == 0 or not np.all(np.isfinite(arr)) or np.any(arr < 0.0):
        raise InvalidArgumentError(f"{name}: expected a finite non-negative number or one per state, got {value!r}")
    return float(arr.max())


def run_resolution(rtol: Any, atol: Any, *, noise: Mapping[str, float] | None = None,
                   noise_time: float | None = None) -> Resolution:
    """The resolution of the data of a run at solver tolerances ``rtol``, ``atol``.

    The identifier's signals and moments are integrated to these tolerances, so they are
    the data's accuracy; measurement noise, when there is any, adds to it. A per-state
    tolerance (one entry per state of the diagram) is taken at its largest entry: the
    identifier reads signals from other blocks' states and integrates its moments at a
    fraction of the tolerances (:mod:`balsi.hybrid.tolerances`), and which entries lie
    behind a signal is not known here; the loosest one bounds the error of every state, so
    the floor it gives is never below what the run resolves (a tighter entry only makes
    the floor a little higher than it could be).

    Parameters
    ----------
    rtol, atol : float or sequence of float
        The run's solver tolerances (:class:`balsi.hybrid.SimulationOptions`).
    noise : mapping of str to float, optional
        RMS noise of measured signals by name (none by default).
    noise_time : float, optional
        The noise's correlation time (see :class:`Resolution`).

    Returns
    -------
    Resolution

    Raises
    ------
    InvalidArgumentError
        A tolerance that is not a finite non-negative number (or sequence of them).

    Examples
    --------
    >>> run_resolution(1e-9, [1e-11, 1e-8]).atol
    1e-08
    >>> run_resolution(1e-6, 1e-8, noise={"q1": 1e-4}).noise
    {'q1': 0.0001}
    """
    return Resolution(rtol=_loosest(rtol, "rtol"), atol=_loosest(atol, "atol"),
                      noise=dict(noise or {}), noise_time=noise_time)


class IntegrationError:
    """The integration error of a window matrix, along combinations of Ψ's columns.

    The bound is stated once, in :mod:`balsi.identify.resolution_equations` (whose C the
    controller FMU runs); this class computes the combinations' sizes with numpy and applies
    that statement's :func:`~balsi.identify.resolution_equations.combination_bound` to them.
    docs/method.md, "The error of the moments", derives it. The signals (the plant and the
    integrated parts of Ψ) and the integrals S = ∫D and Q = ∫DᵀD are solved to the same
    tolerances: each is off by at most ``relative`` times its size plus ``absolute``. For the
    integrals, whose error is the solver's error functional applied to their integrand (linear,
    and proportional to the integrand's derivatives, which for combinations of the same signals
    share one bandwidth), that size is the combination's own. Cauchy–Schwarz on the combinations
    themselves then bounds the error of aᵀBb by products of the *size of the error* of one
    combination and the *size* of the other: along a weak direction of G (Ψa nearly zero) and at
    the residual (Ψ[−ϑ; 1] nearly zero at the true ϑ) far below the entrywise sum |a|ᵀE|b|.

    Parameters
    ----------
    relative, absolute : float
        ρ and α.
    gram : ndarray, shape (K, K)
        Q = ∫DᵀD.
    sums : ndarray, shape (m, K)
        S = ∫D.
    length : float
        The window length L.

    Examples
    --------
    Two signals 1e-4 apart: the difference of the two is known far better than entrywise.

    >>> Q = np.array([[1.0, 1.0], [1.0, 1.0 + 1e-8]])
    >>> err = IntegrationError(1e-6, 0.0, Q, np.zeros((1, 2)), 1.0)
    >>> weak = np.array([1.0, -1.0]) / np.sqrt(2.0)
    >>> along, entrywise = err.pairs(weak[:, None], weak)[0], np.abs(weak) @ err.entrywise() @ np.abs(weak)
    >>> f"{along:.1e} against {entrywise:.1e}"
    '4.1e-10 against 1.2e-05'
    """

    def __init__(self, relative: float, absolute: float, gram: np.ndarray, sums: np.ndarray, length: float) -> None:
        self.relative, self.absolute = float(relative), float(absolute)
        self.gram, self.sums, self.length = gram, sums, float(length)
        self._q = np.sqrt(np.maximum(np.diag(gram), 0.0))
        self._s = np.sqrt((sums * sums).sum(axis=0))
        self._m = sums.shape[0]

    def _parts(self, a: np.ndarray) -> list[np.ndarray]:
        """The sizes :func:`~balsi.identify.resolution_equations.combination_bound` takes, per column
        of a: |a|ᵀ√diag(Q), |a|₁, √(aᵀQa), |Sa| and Σ|a_i||S_i|."""
        abs_a = np.abs(a)
        sa = self.sums @ a
        norm = np.sqrt(np.maximum(np.einsum("ir,ij,jr->r", a, self.gram, a), 0.0))
        return [self._q @ abs_a, abs_a.sum(axis=0), norm, np.sqrt((sa * sa).sum(axis=0)), self._s @ abs_a]

    def couplings(self, a: np.ndarray, b: np.ndarray) -> np.ndarray:
        """Bounds on |a_jᵀ δB b_k| for the columns a_j of a (K × r) and b_k of b (K × s): (r, s).

        The stated formula itself, on the sizes of every a_j (as a column) against every b_k
        (as a row): its arithmetic broadcasts to all pairs at once.
        """
        parts = [x[:, None] for x in self._parts(a)] + [x[None, :] for x in self._parts(b)]
        return np.asarray(combination_bound(parts, [self.relative, self.absolute, self.length, float(self._m)]))

    def pairs(self, a: np.ndarray, w: np.ndarray) -> np.ndarray:
        """Bounds on |a_jᵀ δB w| for the columns a_j of a (K × r) and one w (K): shape (r,)."""
        return self.couplings(a, np.asarray(w, dtype=float)[:, None])[:, 0]

    def entrywise(self) -> np.ndarray:
        """Bounds on |δB_ij|, entry by entry."""
        eye = np.eye(self.gram.shape[0])
        return self.couplings(eye, eye)


class MomentError:
    """Error bounds of a window matrix [[G, Z], [Zᵀ, H]] (from :meth:`Resolution.moment_error`).

    :attr:`matrix` bounds each entry; :meth:`residual` and :meth:`residual_along` bound the
    error of Z − G ϑ directly, which is much smaller than the entrywise sums near the true ϑ
    and along weak directions: errors (of the integration or the noise) that move Φ and P
    together leave P − Φϑ nearly unchanged.

    Parameters
    ----------
    integration : IntegrationError or ndarray of shape (q, q)
        The integration error, along combinations, or as an entrywise bound.
    big : ndarray, shape (q, q)
        The window matrix.
    length : float
        The window length L.
    noise : ndarray, shape (K, m, q) or None
        Per noisy signal, the RMS change of Ψ (random-walk part included).
    cross, bias : float
        Factors of the noise's correlation with the data and of its own covariance.

    Examples
    --------
    >>> err = Resolution(rtol=1e-9).moment_error(np.eye(2), np.zeros((1, 2)), np.eye(2), 1.0)
    >>> err.matrix.shape, bool(err.residual(np.array([1.0]))[0] > 0)
    ((2, 2), True)
    """

    def __init__(self, integration: IntegrationError | np.ndarray, big: np.ndarray, length: float,
                 noise: np.ndarray | None, cross: float, bias: float) -> None:
        self.integration, self.big, self.length = integration, big, float(length)
        self.noise, self.cross, self.bias = noise, cross, bias
        self._along = integration if isinstance(integration, IntegrationError) else None
        #: The integration's part of :attr:`matrix`: every error taken entry by entry.
        self.entrywise_integration: np.ndarray = (
            integration.entrywise() if isinstance(integration, IntegrationError) else integration)
        self.matrix = self.entrywise_integration if noise is None else (
            self.entrywise_integration + self._noise_terms(np.eye(big.shape[0])))

    def _rms(self, w: np.ndarray) -> np.ndarray:
        """RMS over signals and rows of the noise's shift of Ψw, for each column of w."""
        assert self.noise is not None
        a = self.noise @ w
        return np.sqrt((a * a).sum(axis=(0, 1)))

    def _dev(self, w: np.ndarray) -> np.ndarray:
        """The standard deviation of Ψw over the window, √(wᵀBw / 2L²), for each column of w."""
        L2 = self.length * self.length
        return np.sqrt(np.maximum(np.einsum("ir,ij,jr->r", w, self.big, w), 0.0) / (2.0 * L2))

    def _noise_terms(self, w: np.ndarray) -> np.ndarray:
        """2L²(dev ⊗ c_w + c ⊗ dev_w + b ⊗ b_w) for the columns of w (q × r): Ψ's columns against Ψw."""
        L2 = self.length * self.length
        n_cols, n_w = self._rms(np.eye(self.big.shape[0])), self._rms(w)
        dev = np.sqrt(np.maximum(np.diag(self.big), 0.0) / (2.0 * L2))
        cross = np.outer(dev, n_w) + np.outer(n_cols, self._dev(w))
        return 2.0 * L2 * (self.cross * cross + self.bias * np.outer(n_cols, n_w))

    def _noise_pairs(self, u: np.ndarray, w: np.ndarray) -> np.ndarray:
        """The noise's bound on |δ(u_kᵀ B w)| for each column u_k of u (q × r) and one w (q).

        Cauchy–Schwarz on the combinations themselves: |Cov(Ψu, n w)| ≤ dev(Ψu) rms(n w). Where
        Ψu nearly vanishes (a weak direction of G, or the residual at the true ϑ) this is far
        below the entrywise sum Σ_ij |u_i| |w_j| of the bounds of B's entries.
        """
        L2 = self.length * self.length
        w = w[:, None]
        n_u, n_w, dev_u, dev_w = self._rms(u), self._rms(w)[0], self._dev(u), self._dev(w)[0]
        return 2.0 * L2 * (self.cross * (dev_u * n_w + n_u * dev_w) + self.bias * n_u * n_w)

    def _integration_pairs(self, u: np.ndarray, w: np.ndarray) -> np.ndarray:
        """The integration's bound on |u_kᵀ δB w| for the columns u_k of u (q × r) and one w (q)."""
        if self._along is not None:
            return self._along.pairs(u, w)
        return np.abs(u).T @ (self.entrywise_integration @ np.abs(w))

    def residual(self, theta: np.ndarray) -> np.ndarray:
        """Bound on |δ(Z − G ϑ)| entrywise, for the unknowns ϑ (length q − 1)."""
        p = self.big.shape[0] - 1
        w = np.append(-np.asarray(theta, dtype=float), 1.0)
        out = self._integration_pairs(np.eye(p + 1)[:, :p], w)
        if self.noise is not None:
            out = out + self._noise_terms(w[:, None])[:p, 0]
        return out

    def residual_along(self, vec: np.ndarray, theta: np.ndarray) -> np.ndarray:
        """Bound on |v_kᵀ δ(Z − G ϑ)| for each column v_k of ``vec`` (p × r).

        The integration error and the noise are taken along v_k and w = [−ϑ; 1] themselves
        (:class:`IntegrationError`, :meth:`_noise_pairs`); an entrywise ``integration`` bound
        as |v_k|ᵀ E |w|.
        """
        w = np.append(-np.asarray(theta, dtype=float), 1.0)
        padded = np.vstack([vec, np.zeros((1, vec.shape[1]))])
        out = self._integration_pairs(padded, w)
        if self.noise is not None:
            out = out + self._noise_pairs(padded, w)
        return out

    def eigen_noise(self, vec: np.ndarray) -> np.ndarray:
        """Bound on the noise's part of |δG v_k| for each column v_k of ``vec`` (p × r), 0 without noise."""
        if self.noise is None:
            return np.zeros(vec.shape[1])
        p = self.big.shape[0] - 1
        terms = self._noise_terms(np.vstack([vec, np.zeros((1, vec.shape[1]))]))[:p]
        return np.sqrt((terms * terms).sum(axis=0))
