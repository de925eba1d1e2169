"""The cubic Hermite interpolant of a co-simulation step: one statement for Python and numba.

Over a communication step [t_k, t_k + h] a co-simulation block knows an output ``a`` and the
output ``b`` that is its time derivative at both ends: (a0, b0) published at t_k and (a1, b1)
read after ``doStep``. The cubic through those four values is exact to O(h⁴) in ``a`` and its
derivative to O(h³) in ``b`` wherever the FMU's state is smooth over the step, which it is
when the inputs are held (zero-order hold). :func:`hermite` is plain Python so that the
Python path calls it and :mod:`balsi.fmi.cosim_kernels` compiles the same source.
"""

from __future__ import annotations

__all__ = ["hermite"]


def hermite(s: float, h: float, a0: float, b0: float, a1: float, b1: float) -> tuple[float, float]:
    """The interpolant and its derivative at ``s = (t − t_k) / h``.

    Parameters
    ----------
    s : float
        Position in the step (0 at t_k, 1 at t_k + h; outside [0, 1] it extrapolates).
    h : float
        The step length.
    a0, b0 : float
        The output and its derivative at t_k.
    a1, b1 : float
        The same at t_k + h.

    Returns
    -------
    (float, float)
        a(t) and da/dt(t) along the cubic.

    Examples
    --------
    >>> hermite(0.5, 2.0, 0.0, 0.0, 1.0, 0.0)  # a smooth step from 0 to 1 over 2 s
    (0.5, 0.75)
    >>> hermite(0.25, 1.0, 0.0, 0.0, 1.0, 3.0)  # t³ exactly: (1/64, 3/16)
    (0.015625, 0.1875)
    """
    s2 = s * s
    s3 = s2 * s
    a = (2.0 * s3 - 3.0 * s2 + 1.0) * a0 + (s3 - 2.0 * s2 + s) * h * b0 + (3.0 * s2 - 2.0 * s3) * a1 \
        + (s3 - s2) * h * b1
    b = (6.0 * s2 - 6.0 * s) * (a0 - a1) / h + (3.0 * s2 - 4.0 * s + 1.0) * b0 + (3.0 * s2 - 2.0 * s) * b1
    return a, b
