"""One joint's friction, stated once in balsi's scalar subset (:mod:`balsi.core.equations`).

The Python path, the compiled kernels and the plant FMU's C all evaluate this function, so
the plant, the identifier and the controller use the same regularised sign. With v the
joint rate, f = [f_v, f_c] (viscous and Coulomb coefficients) and c = [v_c]:

    s(v) = tanh(v / v_c),        τ_f = f_v v + f_c s(v).

For example:

>>> y = [0.0, 0.0]
>>> joint_friction([0.5], [0.2, 1.0], [0.01], y)
>>> round(y[0], 12), round(y[1], 12)
(1.0, 1.1)
"""

import math

from ..core.equations import equation

__all__ = ["FUNCTIONS", "joint_friction"]


@equation(y=(2,))
def joint_friction(v, f, c, y):
    """y = [s(v), f_v v + f_c s(v)] with s(v) = tanh(v / v_c): the Coulomb column and the torque."""
    s = math.tanh(v[0] / c[0])
    y[0] = s
    y[1] = f[0] * v[0] + f[1] * s


#: Every function above, for the compiled module and the C translation.
FUNCTIONS = (joint_friction,)
