"""CVODE's segment driver, compiled once per machine for every diagram shape.

:func:`drive` runs CVODE one step at a time and records samples without returning to
Python. It reads everything that belongs to a diagram's shape at run time: the sizes and
offsets from ``layout`` (:data:`LAYOUT_FIELDS`), the positions of the continuous states in
``continuous``, and the diagram's outputs through the address of the fused module's
``cv_outputs`` callback. So numba compiles it once and caches it like a library function;
a new shape compiles only its own callbacks (:mod:`balsi.hybrid.compiled.fuse`). Calling
the outputs through an address, not as a numba function, also keeps their code out of
the driver's: numba re-optimises every function a caller links in, in each caller.
"""

from __future__ import annotations

import numpy as np
from numba import carray, njit

from .pointers import as_pointer, c_caller, call_cvode, call_getdky, nvector_data

__all__ = ["drive", "call_outputs", "LAYOUT_FIELDS"]

#: What the ``layout`` array passed to :func:`drive` holds, in order: the number of states, and
#: where the full state at CVODE's time and the interpolated one start in the user data.
LAYOUT_FIELDS = ("nx", "xt", "xi")

#: cv_outputs(t, X, ud, Y) of a fused module, called by its address.
call_outputs = c_caller("call_outputs", "f64", "ptr", "ptr", "ptr")


@njit(cache=True, inline="always")
def _expand(Y, X, continuous):
    """The continuous states Y into the full state X."""
    for j in range(continuous.size):
        X[continuous[j]] = Y[j]


@njit(cache=True, inline="always")
def _record(outputs, t, X, ud, rec_t, rec_x, rec_y, n):
    """Sample n: t, the state X and the outputs there."""
    rec_t[n] = t
    for i in range(X.size):  # a loop: a slice assignment brings in numba's shape-error formatting
        rec_x[n, i] = X[i]
    call_outputs(outputs, t, X.ctypes.data, ud.ctypes.data, rec_y[n].ctypes.data)


@njit(cache=True)
def drive(cvode, getdky, outputs, mem, yv, yi, tret, t_stop, t_eval, k, at_root, one_step, ud, layout,
          continuous, rec_t, rec_x, rec_y, max_state):
    """Integrate until a root, t_stop, a full record buffer, divergence or a failure.

    CVODE takes one step at a time (its stop time is t_stop); the t_eval points inside a
    step come from CVODE's own interpolant, and without t_eval every step is recorded.
    cvode and getdky are the addresses of CVode and CVodeGetDky (see pointers.c_caller),
    outputs that of the fused module's cv_outputs. Returns (flag, k, n): flag 0 buffer full
    (call again: the state is kept), 1 t_stop reached, 2 root at tret (the points before it
    recorded), 4 root with points before it still to record (call again with at_root), 3
    diverged, < 0 CVODE's failure flag; k the next t_eval index; n the samples written.
    """
    nx, xt, xi = layout[0], layout[1], layout[2]
    nc = max(continuous.size, 1)  # CVODE's vector has one dummy entry when no state is continuous
    Y = carray(nvector_data(as_pointer(yv)), (nc,), np.float64)  # type: ignore[call-arg]
    Yi = carray(nvector_data(as_pointer(yi)), (nc,), np.float64)
    X = ud[xt:xt + nx]
    Xi = ud[xi:xi + nx]
    n = 0
    cap = rec_t.size
    while True:
        t = tret[0]
        while k < t_eval.size and (t_eval[k] < t or (t_eval[k] == t and not at_root)):
            if n >= cap:
                return 4 if at_root else 0, k, n
            call_getdky(getdky, mem, t_eval[k], 0, yi)
            _expand(Yi, Xi, continuous)
            _record(outputs, t_eval[k], Xi, ud, rec_t, rec_x, rec_y, n)
            n += 1
            k += 1
        if at_root:
            return 2, k, n
        if t >= t_stop:
            return 1, k, n
        if n >= cap:
            return 0, k, n
        flag = call_cvode(cvode, mem, t_stop, yv, tret.ctypes.data, 2)
        if flag < 0:
            return flag, k, n
        _expand(Y, X, continuous)
        for i in range(nx):
            if not abs(X[i]) <= max_state:
                return 3, k, n
        if flag == 2:
            at_root = True
        elif one_step:
            _record(outputs, tret[0], X, ud, rec_t, rec_x, rec_y, n)
            n += 1
