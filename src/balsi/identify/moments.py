"""Running moments of Φ and P: Z and G of eqs. (17)–(18) at O(1) cost per step.

With L = t − t0 and all integrals over [t0, t] (docs/method.md, "Z and G from running moments"),

    G = 2L ∫ΦᵀΦ − 2 (∫Φ)ᵀ(∫Φ),      Z = 2L ∫ΦᵀP − 2 (∫Φ)ᵀ(∫P).

Φ (m × p) and P (m) are kept side by side as one matrix Ψ = [Φ | P] (m × (p+1)), so a
single product ΨᵀΨ gives ΦᵀΦ, ΦᵀP and PᵀP (the last yields the fit residual h(ϑ)).
With Ψ = Ψ_alg + ∫Ψ_int, both formulas are invariant under Ψ → Ψ − C for a constant C,
so the moments are kept about a centre C that starts at Ψ(t0) and moves to the running
mean at every event (:meth:`RunningMoments.recentre`). The integrands are then
deviations from the mean, which keeps the subtraction accurate where a signal sits at a
large value (the naive formula loses digits there). Only J = ∫Ψ_int − C is stored, so
the deviation is Ψ_alg + J and the centre itself never enters the right-hand side.

State layout (continuous, integrated by the ODE solver; q = p + 1)::

    S  (m·q)          ∫(Ψ − C)
    J  (m·q)          ∫Ψ_int − C  (J' = Ψ_int; recentring shifts it)
    Q  (q(q+1)/2)     ∫(Ψ − C)ᵀ(Ψ − C), upper triangle

so the derivative of [S, J] is the array [[Ψ_alg + J], [Ψ_int]] raveled and that of Q
is (Ψ_alg + J)ᵀ(Ψ_alg + J) (the identifier evaluates this on its hot path). That
derivative is stated once in :mod:`balsi.identify.moment_equations`, which the compiled
identifier and the controller FMU run; the Python path's numpy form is checked against it.
"""

from __future__ import annotations

import numpy as np

from ..core.errors import DataError

__all__ = ["RunningMoments"]


class RunningMoments:
    """Layout and arithmetic of the moment states for m equations and p unknowns.

    Parameters
    ----------
    n_equations : int
        Rows m of Φ and P.
    n_unknown : int
        Columns p of Φ (unknown parameters).

    Examples
    --------
    >>> RunningMoments(2, 4).size
    35
    """

    def __init__(self, n_equations: int, n_unknown: int) -> None:
        m, p = int(n_equations), int(n_unknown)
        q = p + 1
        self.m, self.p = m, p
        mq, tri = m * q, q * (q + 1) // 2
        self.i_sum = slice(0, mq)
        self.i_int = slice(mq, 2 * mq)
        self.i_gram = slice(2 * mq, 2 * mq + tri)
        self.size = 2 * mq + tri
        self._iu = np.triu_indices(q)
        self._iu_flat = self._iu[0] * q + self._iu[1]
        self._il = (self._iu[1], self._iu[0])  # the mirror image of the upper triangle
        self._full = np.zeros((q, q))

    def state_names(self) -> list[str]:
        """Names of the moment states."""
        m, q = self.m, self.p + 1
        mat = lambda tag: [f"{tag}[{i},{j}]" for i in range(m) for j in range(q)]  # noqa: E731
        return mat("S") + mat("J") + [f"Q[{i},{j}]" for i, j in zip(*self._iu)]

    def start(self, state: np.ndarray, alg: np.ndarray) -> None:
        """Zero the moments at t0 with the centre C = Ψ(t0) = Ψ_alg(t0), in place."""
        state[: self.size] = 0.0
        state[self.i_int] = -alg.ravel()

    def _unpack(self, state: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        if not np.all(np.isfinite(state[: self.size])):
            raise DataError("the identifier's moments are not finite: the measured signals contain NaN or inf")
        s = state[self.i_sum].reshape(self.m, self.p + 1)
        return s, self._symmetric(state)

    def parts(self, state: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """S = ∫(Ψ − C), shape (m, p+1), and Q = ∫(Ψ − C)ᵀ(Ψ − C), shape (p+1, p+1).

        Raises
        ------
        DataError
            If the moments are not finite.
        """
        return self._unpack(state)

    def _symmetric(self, state: np.ndarray) -> np.ndarray:
        """∫(Ψ − C)ᵀ(Ψ − C) as a full matrix, from its stored upper triangle."""
        full = np.zeros_like(self._full)
        upper = state[self.i_gram]
        full[self._il] = upper
        full[self._iu] = upper
        return full

    def window_gram(self, state: np.ndarray, length: float) -> np.ndarray:
        """2(L ∫ΨᵀΨ − (∫Ψ)ᵀ(∫Ψ)), shape (p+1, p+1): [[G, Z], [Zᵀ, H]]."""
        s, full = self._unpack(state)
        out = 2.0 * (length * full - s.T @ s)
        return 0.5 * (out + out.T)

    def gram(self, state: np.ndarray, length: float) -> tuple[np.ndarray, np.ndarray]:
        """G and Z over a window of the given length (eqs. (17)–(18)).

        Raises
        ------
        DataError
            If the moments are not finite (the measured signals were not).
        """
        return self.split(self.window_gram(state, length))

    def split(self, big: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """G and Z from the matrix :meth:`window_gram` returns."""
        p = self.p
        return big[:p, :p], big[:p, p].copy()

    def residual(self, state: np.ndarray, length: float, theta: np.ndarray) -> float:
        """h(ϑ) = ∫∫ |p(t, s) − q(t, s) ϑ|² over the window, for the unknowns ϑ."""
        return self.residual_of(self.window_gram(state, length), theta)

    def residual_of(self, big: np.ndarray, theta: np.ndarray) -> float:
        """h(ϑ) from the matrix :meth:`window_gram` returns (no second pass over the moments)."""
        p = self.p
        th = np.asarray(theta, dtype=float)
        return float(th @ big[:p, :p] @ th - 2.0 * th @ big[:p, p] + big[p, p])

    def recentre(self, state: np.ndarray, length: float) -> None:
        """Move the centre C to the running mean, in place; G, Z and h are unchanged."""
        if length <= 0.0:
            return
        s = state[self.i_sum].reshape(self.m, self.p + 1)
        mean = s / length
        full = self._symmetric(state) - s.T @ mean
        state[self.i_gram] = full[self._iu]
        state[self.i_int] -= mean.ravel()
        state[self.i_sum] = 0.0
