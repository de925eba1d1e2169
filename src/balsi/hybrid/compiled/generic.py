"""Kernels shared by blocks whose continuous part is trivial (held states, sampled blocks)."""

from __future__ import annotations

import numba

__all__ = ["held_outputs", "zero_derivative", "never"]


@numba.njit(cache=True, inline="always")
def held_outputs(t, x, u, p, y):
    """The outputs are the first len(y) states."""
    for i in range(y.size):  # loops: numba's slice assignment costs ~150 ns a call
        y[i] = x[i]


@numba.njit(cache=True, inline="always")
def zero_derivative(t, x, u, p, dx):
    """Every state is held: its derivative is zero."""
    for i in range(dx.size):
        dx[i] = 0.0


@numba.njit(cache=True, inline="always")
def never(t, x, u, p):
    """A guard that changes only in resets (the event iteration, in Python, watches it)."""
    return -1.0
