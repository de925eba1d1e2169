"""Time and sign conventions shared by the event loop and every integrator.

Two event times closer than :func:`time_tol` are one instant; a state event is *armed*
when ``orientation * guard < 0`` and fires when the product reaches ``>= 0``;
:func:`locate_crossing` brackets such a crossing on an integrator's dense output.
"""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np

__all__ = ["EPS", "time_tol", "orientation", "locate_crossing", "location_tol"]

EPS = float(np.finfo(float).eps)


def time_tol(t: float) -> float:
    """Two events closer than this (s) are simultaneous.

    Examples
    --------
    >>> time_tol(0.0), time_tol(1e3)
    (1e-12, 1e-09)
    """
    return 1e-12 * max(1.0, abs(t))


def location_tol(t: float) -> float:
    """The width (s) to which a crossing near ``t`` is bracketed (a few ulps of t).

    Examples
    --------
    >>> location_tol(1.0) == 4 * EPS
    True
    """
    return 4.0 * EPS * max(1.0, abs(t))


def orientation(direction: int, g: float) -> float:
    """Sign s such that the event is armed when ``s * g < 0`` (0.0: not armed).

    Parameters
    ----------
    direction : {1, -1, 0}
        Crossings counted: rising, falling, or both.
    g : float
        The guard's value now.

    Examples
    --------
    >>> orientation(1, -2.0), orientation(1, 3.0), orientation(0, 3.0)
    (1.0, 0.0, -1.0)
    """
    if direction == 1:
        return 1.0 if g < 0.0 else 0.0
    if direction == -1:
        return -1.0 if g > 0.0 else 0.0
    return -math.copysign(1.0, g) if g != 0.0 else 0.0


def locate_crossing(h: Callable[[float], float], lo: float, hi: float, flo: float, fhi: float, xtol: float) -> float:
    """Smallest-bracket root of h with h(lo) < 0 <= h(hi); returns the right end (h >= 0).

    Illinois regula falsi, clamped away from the bracket ends so the bracket shrinks.

    Examples
    --------
    >>> t = locate_crossing(lambda t: t - 0.3, 0.0, 1.0, -0.3, 0.7, 1e-15)
    >>> abs(t - 0.3) < 1e-14
    True
    """
    side = 0
    for _ in range(200):
        if hi - lo <= xtol:
            return hi
        m = hi - fhi * (hi - lo) / (fhi - flo) if fhi != flo else 0.5 * (lo + hi)
        m = min(max(m, lo + 0.25 * xtol), hi - 0.25 * xtol)
        fm = h(m)
        if fm >= 0.0:
            hi, fhi = m, fm
            if side == 1:
                flo *= 0.5
            side = 1
        else:
            lo, flo = m, fm
            if side == -1:
                fhi *= 0.5
            side = -1
    return hi
