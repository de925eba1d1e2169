"""Running moments of Φ and P: Z and G of eqs. (17)–(18) at O(1) cost per step.

With L = t − t0 and all integrals over [t0, t] (DESIGN.md §4),

    G = 2L ∫ΦᵀΦ − 2 (∫Φ)ᵀ(∫Φ),      Z = 2L ∫ΦᵀP − 2 (∫Φ)ᵀ(∫P).

Both are invariant under Φ → Φ − c and P → P − d for constants c, d, so the moments
are kept about a held centre (c, d) that is moved to the running mean at every event
(:meth:`RunningMoments.recentre`). The integrands are then deviations from the mean,
which keeps the subtraction above accurate on long horizons where Φ settles at a
large constant value (the naive formula loses digits there).

State layout (continuous, integrated by the ODE solver)::

    I_phi (m·p)  ∫Φ_int          I_p (m)  ∫P_int
    S1    (m·p)  ∫(Φ − c)        S2 (p(p+1)/2)  ∫(Φ − c)ᵀ(Φ − c), upper triangle
    R1    (m)    ∫(P − d)        R2 (p)  ∫(Φ − c)ᵀ(P − d)

Held (changed only by :meth:`recentre`): c (m·p), d (m).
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
    >>> mom = RunningMoments(2, 3)
    >>> mom.size, mom.held_size
    (27, 8)
    """

    def __init__(self, n_equations: int, n_unknown: int) -> None:
        m, p = int(n_equations), int(n_unknown)
        self.m, self.p = m, p
        mp, tri = m * p, p * (p + 1) // 2
        bounds = np.cumsum([0, mp, m, mp, tri, m, p])
        self.i_phi, self.i_p, self.s1, self.s2, self.r1, self.r2 = (
            slice(int(a), int(b)) for a, b in zip(bounds[:-1], bounds[1:])
        )
        self.size = int(bounds[-1])
        self.c = slice(0, mp)
        self.d = slice(mp, mp + m)
        self.held_size = mp + m
        self._iu = np.triu_indices(p)

    def state_names(self) -> tuple[list[str], list[str]]:
        """Names of the continuous and the held moment states."""
        m, p = self.m, self.p
        mat = lambda tag: [f"{tag}[{i},{j}]" for i in range(m) for j in range(p)]  # noqa: E731
        vec = lambda tag, k: [f"{tag}[{i}]" for i in range(k)]  # noqa: E731
        cont = (
            mat("I_phi") + vec("I_p", m) + mat("S1")
            + [f"S2[{i},{j}]" for i, j in zip(*self._iu)] + vec("R1", m) + vec("R2", p)
        )
        return cont, mat("c") + vec("d", m)

    def derivative(
        self,
        out: np.ndarray,
        state: np.ndarray,
        held: np.ndarray,
        phi_alg: np.ndarray,
        phi_int: np.ndarray,
        p_alg: np.ndarray,
        p_int: np.ndarray,
    ) -> None:
        """Write the time derivative of the continuous moment states into ``out``.

        ``phi_*`` are (m, p) and ``p_*`` are (m,), already reduced to the unknowns.
        """
        m, p = self.m, self.p
        phi_c = phi_alg + state[self.i_phi].reshape(m, p) - held[self.c].reshape(m, p)
        p_c = p_alg + state[self.i_p] - held[self.d]
        out[self.i_phi] = phi_int.ravel()
        out[self.i_p] = p_int
        out[self.s1] = phi_c.ravel()
        out[self.s2] = (phi_c.T @ phi_c)[self._iu]
        out[self.r1] = p_c
        out[self.r2] = phi_c.T @ p_c

    def phi_and_p(self, state: np.ndarray, phi_alg: np.ndarray, p_alg: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Φ(t) and P(t) from the integral states and the algebraic parts."""
        return phi_alg + state[self.i_phi].reshape(self.m, self.p), p_alg + state[self.i_p]

    def gram(self, state: np.ndarray, length: float) -> tuple[np.ndarray, np.ndarray]:
        """G and Z over a window of the given length (eqs. (17)–(18)).

        Raises
        ------
        DataError
            If the moments are not finite (the measured signals were not).
        """
        if not np.all(np.isfinite(state)):
            raise DataError("the identifier's moments are not finite: the measured signals contain NaN or inf")
        p = self.p
        s1 = state[self.s1].reshape(self.m, p)
        s2 = np.zeros((p, p))
        s2[self._iu] = state[self.s2]
        s2 = s2 + np.triu(s2, 1).T
        g = 2.0 * (length * s2 - s1.T @ s1)
        z = 2.0 * (length * state[self.r2] - s1.T @ state[self.r1])
        return 0.5 * (g + g.T), z

    def recentre(self, state: np.ndarray, held: np.ndarray, length: float) -> None:
        """Move the centre (c, d) to the running mean, in place; G and Z are unchanged."""
        if length <= 0.0:
            return
        m, p = self.m, self.p
        s1 = state[self.s1].reshape(m, p)
        r1 = state[self.r1]
        mean_phi, mean_p = s1 / length, r1 / length
        s2 = np.zeros((p, p))
        s2[self._iu] = state[self.s2]
        s2 = s2 + np.triu(s2, 1).T
        s2 -= s1.T @ mean_phi
        state[self.s2] = s2[self._iu]
        state[self.r2] = state[self.r2] - s1.T @ mean_p
        state[self.s1] = 0.0
        state[self.r1] = 0.0
        held[self.c] = held[self.c] + mean_phi.ravel()
        held[self.d] = held[self.d] + mean_p
