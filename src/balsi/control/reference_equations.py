"""The reference generators' outputs, stated once.

Plain Python in balsi's scalar subset (:mod:`balsi.core.equations`), generic in the number
of joints n: the reference blocks of :mod:`balsi.control.references` run these functions
interpreted, their compiled kernels are the same functions under numba, and the controller
FMU's generator (``fmus/models/BaLSIController/reference.c``) calls their C
(``balsi_control_equations.h``, written by :func:`balsi.fmi.controller_c.controller_equations`).
Each writes ``y = [r, ṙ, r̈]`` (3n entries: the positions q_des, the rates q̇_des and the
accelerations q̈_des of every joint), the outputs of the blocks in their order; every entry
is written, so a caller may pass scratch. The time ``t`` is a one-entry array (the subset's
arguments are arrays):

- the set-point: r = q_des, ṙ = r̈ = 0;
- the sinusoid, per joint: r = o + A sin(ω t + φ), ṙ = A ω cos(ω t + φ), r̈ = −A ω² sin(ω t + φ);
- the minimum-jerk move from r0 to r1 over [t0, t0 + T], at rest at both ends: with
  s = clip((t − t0) / T, 0, 1) and d = r1 − r0,
  r = r0 + d s³ (10 − 15 s + 6 s²), ṙ = d 30 s² (1 − s)² / T, r̈ = d 60 s (1 − s)(1 − 2 s) / T².

``N`` (the joints) is a dimension the caller gives where C must know it; interpreted and
under numba the functions follow the arrays they are given.

For example:

>>> y = [0.0] * 3
>>> minimum_jerk([1.0], [0.0], [1.0], [2.0], [0.0], y)
>>> y  # halfway: half the move, at the peak rate 15 d / (8 T), no acceleration
[0.5, 0.9375, 0.0]
"""

# ruff: noqa: F821 - N is declared below, not defined: the caller gives it
import math

from ..core.equations import equation

__all__ = ["REFERENCE_FUNCTIONS", "set_point", "sinusoid", "minimum_jerk"]

# The joints: a dimension the caller gives where C needs it (constants={"N": n}).
N: int


@equation(inputs={"q_des": ("N",)}, y=("3 * N",))
def set_point(q_des, y):
    """y = [q_des, 0, 0]: a constant set-point, at rest."""
    n = len(q_des)
    for i in range(n):
        y[i] = q_des[i]
        y[n + i] = 0.0
        y[2 * n + i] = 0.0


@equation(inputs={"amplitude": ("N",)}, y=("3 * N",))
def sinusoid(t, amplitude, frequency, phase, offset, y):
    """y = [o + A sin(ω t + φ), A ω cos(ω t + φ), −A ω² sin(ω t + φ)], per joint (ω in rad/s)."""
    n = len(amplitude)
    for i in range(n):
        a = amplitude[i]
        w = frequency[i]
        arg = w * t[0] + phase[i]
        s = math.sin(arg)
        y[i] = offset[i] + a * s
        y[n + i] = a * w * math.cos(arg)
        y[2 * n + i] = -a * w * w * s


@equation(inputs={"q_start": ("N",)}, y=("3 * N",))
def minimum_jerk(t, q_start, q_end, duration, t_start, y):
    """The quintic rest-to-rest move from q_start (until t_start) to q_end (from t_start + duration)."""
    n = len(q_start)
    T = duration[0]
    s = min(max((t[0] - t_start[0]) / T, 0.0), 1.0)
    pos = s * s * s * (10.0 - 15.0 * s + 6.0 * s * s)
    vel = 30.0 * s * s * (1.0 - s) * (1.0 - s) / T
    acc = 60.0 * s * (1.0 - s) * (1.0 - 2.0 * s) / (T * T)
    for i in range(n):
        d = q_end[i] - q_start[i]
        y[i] = q_start[i] + d * pos
        y[n + i] = d * vel
        y[2 * n + i] = d * acc


#: The generators, for the compiled module and the C translation.
REFERENCE_FUNCTIONS = (set_point, sinusoid, minimum_jerk)
