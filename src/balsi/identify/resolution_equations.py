"""The integration error of the identifier's data along combinations of its columns, stated once.

Plain Python in balsi's scalar subset (:mod:`balsi.core.equations`): the controller FMU
compiles its C (``balsi_control_equations.h``); the Python path's numpy form
(:class:`balsi.identify.IntegrationError`) is checked against it. docs/method.md ("The
error of the moments") derives it.

The window matrix is B = 2(L·Q − SᵀS) with S = ∫D (m × K) and Q = ∫DᵀD (K × K) of the
deviations D = Ψ − C. With ρ the relative and α the absolute error of the integration
(signals and integrals alike), for combinations a, b of the K columns:

    ε_a = ρ |a|ᵀ√diag(Q) + α |a|₁ √(mL)     (the size of the error of Da over the window)
    N_a = √(aᵀQa),  s_a = |Sa|                (the size of Da and of its integral)

    |aᵀ δB b| ≤ 2[L(ε_a N_b + N_a ε_b + 2 ε_a ε_b) + √L(ε_a s_b + s_a ε_b)]      the signals
              + 2ρ[L N_a N_b + √L(N_a s_b + s_a N_b)]                             the integrals
              + 2α[L |a|₁|b|₁ + √m(|b|₁ Σ|a_i| |S_i| + |a|₁ Σ|b_j| |S_j|)]        their atol

Constants the callers give: the dimensions ``M`` (rows m) and ``K`` (columns); ``tol`` is
[ρ, α, L].

For example:

>>> import numpy as np
>>> from balsi.core.equations import interpreted
>>> f = interpreted(RESOLUTION_FUNCTIONS, {"M": 1, "K": 2})["combination_error"]
>>> round(f(np.eye(2), np.zeros((1, 2)), [1.0, 0.0], [0.0, 1.0], [1e-6, 0.0, 1.0]), 15)  # 2L(2ρ + 2ρ² + ρ)
6.000004e-06
"""

# ruff: noqa: F821 - M and K are declared below, not defined: the callers give them
import math

from ..core.equations import equation

__all__ = ["RESOLUTION_FUNCTIONS", "weighted_size", "total_size", "quadratic_norm", "sum_norm", "column_sums",
           "combination_error"]

# Rows (equations) and columns of the window's deviations: dimensions the callers give.
M: int
K: int


@equation(inputs={"Q": ("K", "K"), "a": ("K",)})
def weighted_size(Q, a):
    """|a|ᵀ√diag(Q): the combination's size if each column errs by its own size."""
    out = 0.0
    for i in range(K):
        out += abs(a[i]) * math.sqrt(max(Q[i, i], 0.0))
    return out


@equation(inputs={"a": ("K",)})
def total_size(a):
    """|a|₁."""
    out = 0.0
    for i in range(K):
        out += abs(a[i])
    return out


@equation(inputs={"Q": ("K", "K"), "a": ("K",)})
def quadratic_norm(Q, a):
    """√(aᵀQa): the L² size of Da over the window."""
    out = 0.0
    for i in range(K):
        row = 0.0
        for j in range(K):
            row += Q[i, j] * a[j]
        out += a[i] * row
    return math.sqrt(max(out, 0.0))


@equation(inputs={"S": ("M", "K"), "a": ("K",)})
def sum_norm(S, a):
    """|Sa|: the size of ∫Da."""
    out = 0.0
    for r in range(M):
        sr = 0.0
        for i in range(K):
            sr += S[r, i] * a[i]
        out += sr * sr
    return math.sqrt(out)


@equation(inputs={"S": ("M", "K"), "a": ("K",)})
def column_sums(S, a):
    """Σ|a_i| |S_i|, S_i the columns of S."""
    out = 0.0
    for i in range(K):
        column = 0.0
        for r in range(M):
            column += S[r, i] * S[r, i]
        out += abs(a[i]) * math.sqrt(column)
    return out


@equation(inputs={"Q": ("K", "K"), "S": ("M", "K"), "a": ("K",), "b": ("K",), "tol": (3,)})
def combination_error(Q, S, a, b, tol):
    """The bound on |aᵀ δB b| above, for tol = [ρ, α, L]."""
    rho = tol[0]
    alpha = tol[1]
    length = tol[2]
    root = math.sqrt(length)
    spread = alpha * math.sqrt(M * length)
    ta = total_size(a)
    tb = total_size(b)
    na = quadratic_norm(Q, a)
    nb = quadratic_norm(Q, b)
    sa = sum_norm(S, a)
    sb = sum_norm(S, b)
    ea = rho * weighted_size(Q, a) + spread * ta
    eb = rho * weighted_size(Q, b) + spread * tb
    signals = length * (ea * nb + na * eb + 2.0 * ea * eb) + root * (ea * sb + sa * eb)
    integrals = rho * (length * na * nb + root * (na * sb + sa * nb))
    absolute = alpha * (length * ta * tb + math.sqrt(M) * (tb * column_sums(S, a) + ta * column_sums(S, b)))
    return 2.0 * (signals + integrals + absolute)


#: Every function, callees first.
RESOLUTION_FUNCTIONS = (weighted_size, total_size, quadratic_norm, sum_norm, column_sums, combination_error)
