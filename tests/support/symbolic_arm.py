"""An independent symbolic Euler–Lagrange derivation of the two-link arm (sympy).

It starts from the geometry (centres of mass, link inertias) and the physical parameters,
never from a1..a4: M is the Hessian of the kinetic energy in q̇, C is built from Christoffel
symbols, G is the gradient of the potential energy. Shared by the model's and the kernels' tests.
"""

import functools

import numpy as np
import sympy as sp

__all__ = ["PARAMETER_SETS", "symbolic_arm", "stack"]

PARAMETER_SETS = [
    {},  # the paper's values
    {"delta_e": 0.35},
    {"delta_e": -1.1, "gravity_sign": 1},
    {"m1": 2.3, "l1": 0.7, "lc1": 0.31, "I1": 0.05, "me": 0.8, "lce": 0.45, "Ie": 0.11, "delta_e": 2.4, "g": 9.80665},
    {"m1": 0.4, "l1": 1.6, "lc1": 1.2, "I1": 0.3, "me": 3.1, "lce": 0.2, "Ie": 0.02, "delta_e": 0.0, "gravity_sign": 1},
]


@functools.lru_cache(maxsize=1)
def symbolic_arm():
    q1, q2, w1, w2 = sp.symbols("q1 q2 w1 w2", real=True)
    m1, l1, lc1, I1, me, lce, Ie, de, g, sgn = sp.symbols("m1 l1 lc1 I1 me lce Ie de g sgn", real=True)
    q, w = sp.Matrix([q1, q2]), sp.Matrix([w1, w2])
    # Centres of mass: link 2's sits at angle -de from the link's axis.
    p1 = sp.Matrix([lc1 * sp.cos(q1), lc1 * sp.sin(q1)])
    p2 = sp.Matrix([l1 * sp.cos(q1), l1 * sp.sin(q1)]) + lce * sp.Matrix(
        [sp.cos(q1 + q2 - de), sp.sin(q1 + q2 - de)]
    )
    v1, v2 = p1.jacobian(q) * w, p2.jacobian(q) * w
    kinetic = (m1 * v1.dot(v1) + me * v2.dot(v2) + I1 * w1**2 + Ie * (w1 + w2) ** 2) / 2
    potential = sgn * g * (m1 * p1[1] + me * p2[1])  # sgn = +1: gravity along -y
    M = sp.hessian(kinetic, w).applyfunc(sp.simplify)
    C = sp.zeros(2, 2)
    for k in range(2):
        for j in range(2):
            C[k, j] = sum(
                (sp.diff(M[k, j], q[i]) + sp.diff(M[k, i], q[j]) - sp.diff(M[i, j], q[k])) / 2 * w[i]
                for i in range(2)
            )
    G = sp.Matrix([sp.diff(potential, qi) for qi in q])
    Mdot = sum((sp.diff(M, q[i]) * w[i] for i in range(2)), sp.zeros(2, 2))
    args = (q1, q2, w1, w2, m1, l1, lc1, I1, me, lce, Ie, de, g, sgn)
    lam = lambda expr: sp.lambdify(args, expr.tolist() if hasattr(expr, "tolist") else expr, "numpy")  # noqa: E731
    return {
        "M": lam(M),
        "C": lam(C),
        "G": lam(G),
        "Mdot": lam(Mdot),
        "momentum": lam(M * w),
        "rate": lam(C.T * w - G),
        "energy": lam(kinetic + potential),
    }


def stack(value, n):
    """Evaluate a lambdified matrix on arrays: entries may come back as scalars."""
    rows = [[np.broadcast_to(np.asarray(e, dtype=float), (n,)) for e in row] for row in value]
    return np.moveaxis(np.array(rows), -1, 0)
