"""The identifier's moment integrands, stated once (eqs. (17)–(18), :mod:`balsi.identify.moments`).

Plain Python in balsi's scalar subset (:mod:`balsi.core.equations`): the compiled
identifier (:func:`balsi.identify.kernels.identifier_kernel`) runs these functions under
numba, and the controller FMU compiles their C (``balsi_control_equations.h``); the
Python path's numpy form (the identifier's ``updfcn``) is checked against them.

The regression gives, at each instant, A = [[Y_M, 0], [−Y_CG, τ]] (2m × (p+1)): the
algebraic part [Φ_alg | P_alg] in its first m rows and the integrand [Φ_int | P_int] of
the integral part in the others (Ψ = Ψ_alg + ∫Ψ_int). Reduced to the unknowns, the
known parameters' columns move to the right-hand side: W = [A_u | A_P − A_k θ_k]. With the
moments kept about a centre C (J = ∫Ψ_int − C, so the deviation is Ψ_alg + J), the
derivative of the moment states [S, J, Q] is

    S' = Ψ_alg + J,     J' = Ψ_int,     Q' = (Ψ_alg + J)ᵀ(Ψ_alg + J)  (upper triangle).

Constants the callers give: the dimensions ``M`` (equations m), ``P`` (parameters p),
``PU`` (unknowns) and the column indices ``UNKNOWN`` and ``KNOWN`` (tuples of ints: the
generated code reads them as literals); q = PU + 1 columns of the reduced terms; matrices
flat, row-major, but A.

For example:

>>> from balsi.core.equations import interpreted
>>> gram = [0.0] * 3
>>> interpreted([moment_gram], {"M": 2, "PU": 1})["moment_gram"]([1.0, 2.0, 3.0, 4.0], gram)
>>> gram  # [1·1 + 3·3, 1·2 + 3·4, 2·2 + 4·4]
[10.0, 14.0, 20.0]
"""

# ruff: noqa: F821 - M, P, PU, UNKNOWN and KNOWN are declared below, not defined: the callers give them
from ..core.equations import equation

__all__ = ["MOMENT_FUNCTIONS", "reduced_terms", "moment_gram", "moment_flow"]

# Equations (rows of Φ and P), parameters, unknowns, and which: constants the callers give.
M: int
P: int
PU: int
UNKNOWN: tuple[int, ...]
KNOWN: tuple[int, ...]


@equation(inputs={"A": ("2 * M", "P + 1")}, W=("2 * M * (PU + 1)",))
def reduced_terms(A, theta, W):
    """W = [A_u | A_P − A_k θ_k] (2m × q): the unknowns' columns (indices ``UNKNOWN``), and
    the right-hand side with the known parameters (indices ``KNOWN``) moved to it."""
    q = len(UNKNOWN) + 1
    for r in range(2 * M):
        for j in range(len(UNKNOWN)):
            W[r * q + j] = A[r, UNKNOWN[j]]
        rhs = A[r, P]
        for k in range(len(KNOWN)):
            c = KNOWN[k]
            rhs = rhs - A[r, c] * theta[c]
        W[r * q + q - 1] = rhs


@equation(gram=("(PU + 1) * (PU + 2) // 2",))
def moment_gram(dev, gram):
    """The upper triangle of devᵀdev (row by row) for the first m rows of dev (rows × q)."""
    q = PU + 1
    for a in range(q):
        for b in range(a, q):
            s = 0.0
            for i in range(M):
                s += dev[i * q + a] * dev[i * q + b]
            gram[a * q - (a * (a - 1)) // 2 + b - a] = s


@equation(inputs={"A": ("2 * M", "P + 1")}, W=("2 * M * (PU + 1)",), gram=("(PU + 1) * (PU + 2) // 2",))
def moment_flow(A, theta, J, W, gram):
    """The moment states' derivative: W = [[Ψ_alg + J], [Ψ_int]] (the [S, J] part, 2m × q) and
    ``gram`` = Q' (the upper triangle of (Ψ_alg + J)ᵀ(Ψ_alg + J))."""
    q = PU + 1
    reduced_terms(A, theta, W)
    for i in range(M):
        for j in range(q):
            W[i * q + j] += J[i * q + j]
    moment_gram(W, gram)


#: Every function, callees first.
MOMENT_FUNCTIONS = (reduced_terms, moment_gram, moment_flow)
