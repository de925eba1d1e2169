"""Brute-force double quadrature of Z and G, eqs. (17)–(18), on a tensor Gauss–Legendre grid."""

from __future__ import annotations

from collections.abc import Callable

import numpy as np


def gauss_grid(edges: np.ndarray, order: int) -> tuple[np.ndarray, np.ndarray]:
    """Nodes and weights of composite Gauss–Legendre quadrature on the given panels."""
    x, w = np.polynomial.legendre.leggauss(order)
    a, b = edges[:-1, None], edges[1:, None]
    return (0.5 * (b - a) * x + 0.5 * (a + b)).ravel(), (0.5 * (b - a) * w).ravel()


def cumulative(fun: Callable[[float], np.ndarray], edges: np.ndarray, nodes: np.ndarray, order: int) -> np.ndarray:
    """∫_0^t fun for every node t: whole panels plus a Gauss–Legendre rule on the partial one."""
    x, w = np.polynomial.legendre.leggauss(order)
    whole = [np.zeros_like(np.asarray(fun(edges[0]), dtype=float))]
    for a, b in zip(edges[:-1], edges[1:]):
        panel = sum(wk * 0.5 * (b - a) * fun(0.5 * (b - a) * xk + 0.5 * (a + b)) for xk, wk in zip(x, w))
        whole.append(whole[-1] + panel)
    out = []
    for t in nodes:
        k = min(np.searchsorted(edges, t, side="right") - 1, edges.size - 2)
        a = edges[k]
        part = sum(wk * 0.5 * (t - a) * fun(0.5 * (t - a) * xk + 0.5 * (t + a)) for xk, wk in zip(x, w))
        out.append(whole[k] + part)
    return np.array(out)


def double_integrals(
    phi: np.ndarray, p: np.ndarray, weights: np.ndarray, chunk: int = 256
) -> tuple[np.ndarray, np.ndarray]:
    """G = ∫∫ qᵀq and Z = ∫∫ qᵀp over the square, q = Φ(t) − Φ(s), p = P(t) − P(s), summed directly."""
    n, m, k = phi.shape
    G, Z = np.zeros((k, k)), np.zeros(k)
    for i in range(0, n, chunk):
        dq = phi[i : i + chunk, None] - phi[None]
        dp = p[i : i + chunk, None] - p[None]
        w2 = weights[i : i + chunk, None] * weights[None]
        G += np.einsum("ij,ijab,ijac->bc", w2, dq, dq)
        Z += np.einsum("ij,ijab,ija->b", w2, dq, dp)
    return G, Z
