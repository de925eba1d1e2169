"""The two-link arm's mathematics, stated once (paper eqs. (43)–(45)).

Plain Python in balsi's scalar subset (:mod:`balsi.core.equations`): the Python methods of
:class:`~balsi.models.TwoLinkArm` call these functions, the compiled backend runs them
under numba, and the arm's FMU is compiled from the C they translate to. θ = [a1, a2, a3,
a4, b1, b2c, b2s]; ``c = [σ]`` (the gravity sign); with h = a3 sin q2 − a4 cos q2,
k = a3 cos q2 + a4 sin q2 and g2 = b2c cos q12 + b2s sin q12:

    M = [[a1 + 2k, a2 + k], [a2 + k, a2]],
    C q̇ + G = [−h q̇2 (2 q̇1 + q̇2) + σ (b1 cos q1 + g2),  h q̇1² + σ g2].

For example:

>>> import numpy as np
>>> M, b = np.zeros((2, 2)), np.zeros(2)
>>> mass_and_bias([0.0, 0.0], [0.0, 0.0], [3.34, 0.97, 1.2, 0.0, 24.525, 11.772, 0.0], [-1.0], M, b)
>>> M.tolist(), b.round(3).tolist()
([[5.74, 2.17], [2.17, 0.97]], [-36.297, -11.772])
"""

import math

from ..core.equations import equation
from .friction_equations import joint_friction

__all__ = ["PHYSICAL", "CONSTANTS", "FUNCTIONS", "base_parameters", "mass_and_bias", "momentum_equation", "regressor",
           "potential_energy"]

#: The physical parameters :func:`base_parameters` reads, in order.
PHYSICAL = ("m1", "l1", "lc1", "I1", "me", "lce", "Ie", "delta_e", "g")
#: The model's fields that make up ``c``, in order.
CONSTANTS = ("gravity_sign",)


@equation(theta=(7,))
def base_parameters(p, theta):
    """θ from p = [m1, l1, lc1, I1, me, lce, Ie, δe, g] (see :class:`~balsi.models.TwoLinkArm`)."""
    m1, l1, lc1, I1 = p[0], p[1], p[2], p[3]
    me, lce, Ie, delta_e, g = p[4], p[5], p[6], p[7], p[8]
    a2 = Ie + me * lce**2
    k = me * l1 * lce
    bg = me * lce * g
    theta[0] = I1 + m1 * lc1**2 + a2 + me * l1**2
    theta[1] = a2
    theta[2] = k * math.cos(delta_e)
    theta[3] = k * math.sin(delta_e)
    theta[4] = (m1 * lc1 + me * l1) * g
    theta[5] = bg * math.cos(delta_e)
    theta[6] = bg * math.sin(delta_e)


@equation(M=(2, 2), b=(2,))
def mass_and_bias(q, qd, theta, c, M, b):
    """M(q, θ) into M and the bias C(q, q̇, θ) q̇ + G(q, θ) into b."""
    a1, a2, a3, a4 = theta[0], theta[1], theta[2], theta[3]
    b1, b2c, b2s = theta[4], theta[5], theta[6]
    q1, q2, w1, w2 = q[0], q[1], qd[0], qd[1]
    sg = c[0]
    c2, s2 = math.cos(q2), math.sin(q2)
    q12 = q1 + q2
    g2 = b2c * math.cos(q12) + b2s * math.sin(q12)
    k = a3 * c2 + a4 * s2
    h = a3 * s2 - a4 * c2
    M[0, 0] = a1 + 2.0 * k
    M[0, 1] = a2 + k
    M[1, 0] = a2 + k
    M[1, 1] = a2
    b[0] = -h * w2 * (2.0 * w1 + w2) + sg * (b1 * math.cos(q1) + g2)
    b[1] = h * w1 * w1 + sg * g2


@equation(W=(4, 8))
def momentum_equation(q, qd, tau, c, W):
    """[[Y_M, 0], [−Y_CG, τ]] into W: M q̇ = Y_M θ and Cᵀ q̇ − G = Y_CG θ."""
    q1, q2, w1, w2 = q[0], q[1], qd[0], qd[1]
    sg = c[0]
    c2, s2 = math.cos(q2), math.sin(q2)
    c12, s12 = math.cos(q1 + q2), math.sin(q1 + q2)
    r = 2.0 * w1 + w2
    w = w1 * (w1 + w2)
    g12c, g12s = sg * c12, sg * s12  # −Y_CG carries +σ on the gravity columns
    W[0, 0] = w1
    W[0, 1] = w2
    W[0, 2] = c2 * r
    W[0, 3] = s2 * r
    W[1, 1] = w1 + w2
    W[1, 2] = c2 * w1
    W[1, 3] = s2 * w1
    W[2, 4] = sg * math.cos(q1)
    W[2, 5] = g12c
    W[2, 6] = g12s
    W[2, 7] = tau[0]
    W[3, 2] = s2 * w
    W[3, 3] = -c2 * w
    W[3, 5] = g12c
    W[3, 6] = g12s
    W[3, 7] = tau[1]


@equation(Y=(2, 7))
def regressor(q, qd, v, a, c, Y):
    """Y(q, q̇, v, a) into Y, with M(q) a + C(q, q̇) v + G(q) = Y θ."""
    q1, q2, w1, w2 = q[0], q[1], qd[0], qd[1]
    sg = c[0]
    c2, s2 = math.cos(q2), math.sin(q2)
    q12 = q1 + q2
    gc, gs = sg * math.cos(q12), sg * math.sin(q12)
    # C v = h [−(q̇2 v1 + (q̇1 + q̇2) v2), q̇1 v1] with h = a3 s2 − a4 c2.
    cv1 = -(w2 * v[0] + (w1 + w2) * v[1])
    cv2 = w1 * v[0]
    Y[0, 0] = a[0]
    Y[0, 1] = a[1]
    Y[0, 2] = c2 * (2.0 * a[0] + a[1]) + s2 * cv1
    Y[0, 3] = s2 * (2.0 * a[0] + a[1]) - c2 * cv1
    Y[0, 4] = sg * math.cos(q1)
    Y[0, 5] = gc
    Y[0, 6] = gs
    Y[1, 1] = a[0] + a[1]
    Y[1, 2] = c2 * a[0] + s2 * cv2
    Y[1, 3] = s2 * a[0] - c2 * cv2
    Y[1, 5] = gc
    Y[1, 6] = gs


def potential_energy(q, theta, c):
    """U(q, θ) = −σ g · (mass-weighted height)."""
    q12 = q[0] + q[1]
    return c[0] * (theta[4] * math.sin(q[0]) + theta[5] * math.sin(q12) - theta[6] * math.cos(q12))


#: Every function above, for the compiled module and the C translation, and the joint friction
#: of :mod:`balsi.models.friction_equations` (the plant FMU's C adds it to the bias).
FUNCTIONS = (base_parameters, mass_and_bias, momentum_equation, regressor, potential_energy, joint_friction)
