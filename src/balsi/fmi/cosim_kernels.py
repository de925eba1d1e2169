"""The compiled outputs of a co-simulation block (:meth:`CoSimulationBlock.compiled_kernel`).

The block's states are, in order: the published outputs (ny), the outputs at the end of the
current step (ny), the inputs held over it (nu), ``comm_t0`` and ``comm_count``. Its outputs are
the published outputs, the held inputs, and for each declared pair (an output and the output
that is its derivative) both along the step's cubic Hermite interpolant (:mod:`.hermite`).

Parameter vector ``p``: ``[ny, nu, h, n_pairs, a_0, b_0, a_1, b_1, ...]`` (output indices).
"""

from __future__ import annotations

import numba

from .hermite import hermite

__all__ = ["cs_outputs"]

_hermite = numba.njit(cache=True, inline="always")(hermite)


@numba.njit(cache=True, inline="always")
def cs_outputs(t, x, u, p, y):
    """Published outputs, held inputs, then each pair along the step's Hermite interpolant."""
    ny, nu, h, npairs = int(p[0]), int(p[1]), p[2], int(p[3])
    for i in range(ny):
        y[i] = x[i]
    for i in range(nu):
        y[ny + i] = x[2 * ny + i]
    i_t0 = 2 * ny + nu
    t_k = x[i_t0] + (x[i_t0 + 1] - 1.0) * h  # the current step's start (comm_count steps made)
    s = (t - t_k) / h
    for j in range(npairs):
        a, b = int(p[4 + 2 * j]), int(p[5 + 2 * j])
        va, vb = _hermite(s, h, x[a], x[b], x[ny + a], x[ny + b])
        y[ny + nu + 2 * j] = va
        y[ny + nu + 2 * j + 1] = vb
