"""Kernels shared by blocks whose continuous part is trivial (held states, sampled blocks)."""

from __future__ import annotations

import numba

__all__ = ["held_outputs", "zero_derivative", "never"]


@numba.njit(cache=True)
def held_outputs(t, x, u, p, y):
    """The outputs are the first len(y) states."""
    y[:] = x[: y.size]


@numba.njit(cache=True)
def zero_derivative(t, x, u, p, dx):
    """Every state is held: its derivative is zero."""
    dx[:] = 0.0


@numba.njit(cache=True)
def never(t, x, u, p):
    """A guard that changes only in resets (the event iteration, in Python, watches it)."""
    return -1.0
