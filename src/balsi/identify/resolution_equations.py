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
[ρ, α, L, m]. :func:`combination_bound` is the formula alone, from the combinations' sizes.

For example:

>>> import numpy as np
>>> from balsi.core.equations import interpreted
>>> f = interpreted(RESOLUTION_FUNCTIONS, {"M": 1, "K": 2})["combination_error"]
>>> tol = [1e-6, 0.0, 1.0, 1.0]  # ρ, α, L, m
>>> round(f(np.eye(2), np.zeros((1, 2)), [1.0, 0.0], [0.0, 1.0], tol, [0.0] * 10), 15)  # 2L(2ρ + 2ρ² + ρ)
6.000004e-06
"""

# ruff: noqa: F821 - M and K are declared below, not defined: the callers give them
import math

from ..core.equations import equation

__all__ = ["RESOLUTION_FUNCTIONS", "weighted_size", "total_size", "quadratic_norm", "sum_norm", "column_sums",
           "combination_bound", "combination_error"]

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


@equation(inputs={"parts": (10,), "tol": (4,)})
def combination_bound(parts, tol):
    """The bound on |aᵀ δB b| above from the sizes of a (``parts[0:5]``) and of b (``parts[5:10]``),
    each [|·|ᵀ√diag(Q), |·|₁, √(·ᵀQ·), |S·|, Σ|·_i| |S_i|], for tol = [ρ, α, L, m].

    Plain arithmetic without dimensions: the Python path calls it as it is, with arrays of sizes
    that broadcast to every pair of combinations at once.
    """
    rho = tol[0]
    alpha = tol[1]
    length = tol[2]
    rows = tol[3]
    root = math.sqrt(length)
    spread = alpha * math.sqrt(rows * length)
    ea = rho * parts[0] + spread * parts[1]
    eb = rho * parts[5] + spread * parts[6]
    na = parts[2]
    nb = parts[7]
    sa = parts[3]
    sb = parts[8]
    signals = length * (ea * nb + na * eb + 2.0 * ea * eb) + root * (ea * sb + sa * eb)
    integrals = rho * (length * na * nb + root * (na * sb + sa * nb))
    absolute = alpha * (length * parts[1] * parts[6] + math.sqrt(rows) * (parts[6] * parts[4] + parts[1] * parts[9]))
    return 2.0 * (signals + integrals + absolute)


@equation(inputs={"Q": ("K", "K"), "S": ("M", "K"), "a": ("K",), "b": ("K",), "tol": (4,)}, parts=(10,))
def combination_error(Q, S, a, b, tol, parts):
    """The bound on |aᵀ δB b| above, for tol = [ρ, α, L, m]; ``parts`` receives the two combinations' sizes."""
    parts[0] = weighted_size(Q, a)
    parts[1] = total_size(a)
    parts[2] = quadratic_norm(Q, a)
    parts[3] = sum_norm(S, a)
    parts[4] = column_sums(S, a)
    parts[5] = weighted_size(Q, b)
    parts[6] = total_size(b)
    parts[7] = quadratic_norm(Q, b)
    parts[8] = sum_norm(S, b)
    parts[9] = column_sums(S, b)
    return combination_bound(parts, tol)


#: Every function, callees first.
RESOLUTION_FUNCTIONS = (weighted_size, total_size, quadratic_norm, sum_norm, column_sums, combination_bound,
                        combination_error)
