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

__all__ = ["Resolution", "MomentError", "UNIT_ROUNDOFF", "run_resolution"]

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
        rel = self.relative
        # Integration: the deviations D = Ψ − C are off by up to rel·|D| (and each state by
        # atol). Then |δ∫D_iᵀD_j| ≤ 2 rel ∫|D_i||D_j| ≤ 2 rel √(Q_ii Q_jj), and |δS_j| ≤
        # rel ∫|D_j| ≤ rel √(L Q_jj) with |S_j| ≤ √(L Q_jj) (Cauchy–Schwarz), so both terms
        # of 2(L·Q − SᵀS) are off by 2 rel L √(Q_ii Q_jj): the size of the terms, not of
        # the (smaller) difference.
        q_diag = np.sqrt(np.maximum(np.diag(gram), 0.0))
        s_norm = np.sqrt((sums * sums).sum(axis=0))
        atol = self.safety * self.atol
        integration = 8.0 * rel * L * np.outer(q_diag, q_diag) + 2.0 * atol * (L + np.add.outer(s_norm, s_norm))
        if shifts is None or not np.any(shifts) or not L > 0.0:
            return MomentError(integration, big, L, None, 0.0, 0.0)
        m = shifts.shape[1] // 2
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


class MomentError:
    """Error bounds of a window matrix [[G, Z], [Zᵀ, H]] (from :meth:`Resolution.moment_error`).

    :attr:`matrix` bounds each entry; :meth:`residual` bounds the error of Z − G ϑ directly,
    which is much smaller than ``|δZ| + |δG| |ϑ|`` near the true ϑ: noise that moves Φ and P
    together leaves P − Φϑ (and so Z − Gϑ) nearly unchanged.

    Parameters
    ----------
    integration : ndarray, shape (q, q)
        Entrywise bound of the integration error.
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

    def __init__(self, integration: np.ndarray, big: np.ndarray, length: float, noise: np.ndarray | None,
                 cross: float, bias: float) -> None:
        self.integration, self.big, self.length = integration, big, float(length)
        self.noise, self.cross, self.bias = noise, cross, bias
        self.matrix = integration if noise is None else integration + self._noise_terms(np.eye(big.shape[0]))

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

    def residual(self, theta: np.ndarray) -> np.ndarray:
        """Bound on |δ(Z − G ϑ)| entrywise, for the unknowns ϑ (length q − 1)."""
        p = self.big.shape[0] - 1
        w = np.append(-np.asarray(theta, dtype=float), 1.0)
        out = self.integration[:p] @ np.abs(w)
        if self.noise is not None:
            out = out + self._noise_terms(w[:, None])[:p, 0]
        return out

    def residual_along(self, vec: np.ndarray, theta: np.ndarray) -> np.ndarray:
        """Bound on |v_kᵀ δ(Z − G ϑ)| for each column v_k of ``vec`` (p × r).

        The integration part is entrywise (|v_k|ᵀ E |w|: a worst case over which states the
        solver errs in); the noise part is taken along v_k (:meth:`_noise_pairs`).
        """
        p = self.big.shape[0] - 1
        w = np.append(-np.asarray(theta, dtype=float), 1.0)
        out = np.abs(vec).T @ (self.integration[:p] @ np.abs(w))
        if self.noise is not None:
            out = out + self._noise_pairs(np.vstack([vec, np.zeros((1, vec.shape[1]))]), w)
        return out

    def eigen_noise(self, vec: np.ndarray) -> np.ndarray:
        """Bound on the noise's part of |δG v_k| for each column v_k of ``vec`` (p × r), 0 without noise."""
        if self.noise is None:
            return np.zeros(vec.shape[1])
        p = self.big.shape[0] - 1
        terms = self._noise_terms(np.vstack([vec, np.zeros((1, vec.shape[1]))]))[:p]
        return np.sqrt((terms * terms).sum(axis=0))
