"""The pendulum's mathematics, stated once: J q̈ + mgl sin q = τ, θ = [J, mgl].

Plain Python in balsi's scalar subset (:mod:`balsi.core.equations`), which
:class:`~balsi.models.Pendulum`'s methods call and the compiled backend runs under numba.
The pendulum has no constants outside θ (``c`` is empty); p = [m, lc, I, g].

For example:

>>> import numpy as np
>>> W = np.zeros((2, 3))
>>> momentum_equation([np.pi / 2], [2.0], [0.5], [], W)
>>> W.tolist()
[[2.0, 0.0, 0.0], [0.0, 1.0, 0.5]]
"""

import math

from ..core.equations import equation

__all__ = ["PHYSICAL", "CONSTANTS", "FUNCTIONS", "base_parameters", "mass_and_bias", "momentum_equation", "regressor",
           "potential_energy"]

#: The physical parameters :func:`base_parameters` reads, in order.
PHYSICAL = ("m", "lc", "I", "g")
#: The model's fields that make up ``c`` (none: g is in θ).
CONSTANTS: tuple[str, ...] = ()


@equation(theta=(2,))
def base_parameters(p, theta):
    """θ = [I + m lc², m g lc] from p = [m, lc, I, g]."""
    theta[0] = p[2] + p[0] * p[1]**2
    theta[1] = p[0] * p[3] * p[1]


@equation(M=(1, 1), b=(1,))
def mass_and_bias(q, qd, theta, c, M, b):
    """M = [J] and the bias C q̇ + G = [mgl sin q]."""
    M[0, 0] = theta[0]
    b[0] = theta[1] * math.sin(q[0])


@equation(W=(2, 3))
def momentum_equation(q, qd, tau, c, W):
    """[[Y_M, 0], [−Y_CG, τ]] = [[q̇, 0, 0], [0, sin q, τ]]."""
    W[0, 0] = qd[0]
    W[1, 1] = math.sin(q[0])
    W[1, 2] = tau[0]


@equation(Y=(1, 2))
def regressor(q, qd, v, a, c, Y):
    """Y = [a, sin q]: J a + mgl sin q = Y θ (C = 0)."""
    Y[0, 0] = a[0]
    Y[0, 1] = math.sin(q[0])


def potential_energy(q, theta, c):
    """U = −mgl cos q."""
    return -theta[1] * math.cos(q[0])


#: Every function above, for the compiled module and the C translation.
FUNCTIONS = (base_parameters, mass_and_bias, momentum_equation, regressor, potential_energy)
