"""The Dormand–Prince 5(4) pair of SciPy's ``RK45``, as numba source for generated modules.

A co-simulation FMU's communication interval is short and its held outputs jump at
every point, so a multistep method (CVODE) must restart there; an embedded Runge–Kutta
pair restarts for free. This module writes SciPy's RK45 step by step as numba source:
the same tableau (:data:`C`, :data:`A`, :data:`B`, :data:`E`, :data:`P`), the same error
norm ``rms(err / (atol + max(|y|, |y_new|) rtol))``, the same step-size controller
(:data:`SAFETY`, :data:`MIN_FACTOR`, :data:`MAX_FACTOR`, exponent −1/5), the same first
step (``select_initial_step``) and the same 4th-order dense output (``RkDenseOutput``),
integrating forward only. Guard crossings inside a step are bracketed on the dense output
as the Python path does (Illinois regula falsi to a few ulps, the right end taken, the
direction respected; crossings within the simultaneity tolerance are one instant).

The source (:func:`dopri5_source`) is pasted into a generated module that defines

* ``_dp_f(t, Y, ud, F)``: the right-hand side of Y into F;
* ``_dp_g(t, Y, ud, G)``: the guards at (t, Y) into G;
* ``_dp_fg(t, Y, ud, F, G)``: both (a host may share their work: the end of a step is
  where the guards are checked and where the next step's first stage is evaluated);

so the steps call the right-hand side directly. The sizes are those of the arrays passed,
so the functions do not depend on a diagram's shape (the co-simulation driver compiles
them once for every shape). Nothing is allocated per step: the stages live in arrays the
caller allocates once. :func:`standalone_module` builds such a
module around a right-hand side given as source, with a driver ``run`` that records every
accepted step (used to check the steps against SciPy's).
"""

from __future__ import annotations

import functools
import sys
from typing import Any

import numpy as np

from ...core.errors import InvalidArgumentError
from ...core.kernels import kernel_module

__all__ = ["C", "A", "B", "E", "P", "SAFETY", "MIN_FACTOR", "MAX_FACTOR", "ERROR_EXPONENT", "TOO_SMALL",
           "dopri5_source", "standalone_module"]

#: Nodes, stage matrix, 5th-order weights, error weights and dense-output matrix (Dormand–Prince).
C = (0.0, 1 / 5, 3 / 10, 4 / 5, 8 / 9, 1.0)
A = (
    (),
    (1 / 5,),
    (3 / 40, 9 / 40),
    (44 / 45, -56 / 15, 32 / 9),
    (19372 / 6561, -25360 / 2187, 64448 / 6561, -212 / 729),
    (9017 / 3168, -355 / 33, 46732 / 5247, 49 / 176, -5103 / 18656),
)
B = (35 / 384, 0.0, 500 / 1113, 125 / 192, -2187 / 6784, 11 / 84)
E = (-71 / 57600, 0.0, 71 / 16695, -71 / 1920, 17253 / 339200, -22 / 525, 1 / 40)
P = (
    (1.0, -8048581381 / 2820520608, 8663915743 / 2820520608, -12715105075 / 11282082432),
    (0.0, 0.0, 0.0, 0.0),
    (0.0, 131558114200 / 32700410799, -68118460800 / 10900136933, 87487479700 / 32700410799),
    (0.0, -1754552775 / 470086768, 14199869525 / 1410260304, -10690763975 / 1880347072),
    (0.0, 127303824393 / 49829197408, -318862633887 / 49829197408, 701980252875 / 199316789632),
    (0.0, -282668133 / 205662961, 2019193451 / 616988883, -1453857185 / 822651844),
    (0.0, 40617522 / 29380423, -110615467 / 29380423, 69997945 / 29380423),
)
#: SciPy's step-size controller: safety factor, bounds of the step's change per step.
SAFETY, MIN_FACTOR, MAX_FACTOR = 0.9, 0.2, 10.0
#: −1 / (error estimator order + 1).
ERROR_EXPONENT = -1 / 5
#: The status of a step that fell below SciPy's minimum step (10 ulps of t).
TOO_SMALL = -100


def _combination(coefficients: tuple[float, ...], row: str) -> str:
    """``(K[0, i] * c0 + K[1, i] * c1 + ...)`` over the nonzero coefficients, in stage order."""
    terms = [f"K[{s}, {row}] * {c!r}" for s, c in enumerate(coefficients) if c != 0.0]
    return "(" + " + ".join(terms) + ")" if terms else "0.0"


def _stage(row: tuple[float, ...]) -> str:
    """``(((K[0, i] * a0) + K[1, i] * a1) + ...)``: every stage before, zeros included, as
    SciPy's ``K[:s].T @ a[:s]`` sums them (a zero times an infinite stage is NaN there too)."""
    terms = " + ".join(f"K[{j}, i] * {a!r}" for j, a in enumerate(row))
    return f"({terms})"


@functools.lru_cache(maxsize=8)  # a pure function of safety, asked for by every run's plan
def dopri5_source(safety: float = SAFETY) -> str:
    """The numba source of the DOPRI5 functions (see the module docstring for what it needs).

    Parameters
    ----------
    safety : float
        The controller's safety factor (SciPy's by default; another value exists only to
        show that the step-by-step comparison with SciPy notices it).

    Returns
    -------
    str
        Source defining ``_dp_first_step``, ``_dp_step``, ``_dp_dense`` and ``_dp_crossing``.

    Examples
    --------
    >>> "_dp_step" in dopri5_source()
    True
    """
    if not 0.0 < safety <= 1.0:
        raise InvalidArgumentError(f"safety: expected a factor in (0, 1], got {safety!r}")
    stages = "\n".join(
        f"        {'if' if k == 1 else 'elif'} s == {k}:\n            for i in range(nc):\n"
        f"                ytmp[i] = y[i] + {_stage(row)} * h" for k, row in enumerate((*A[1:], B), start=1))
    dense = "\n".join(f"        q{k} = {_combination(tuple(row[k] for row in P), 'i')}" for k in range(4))
    return _SOURCE.format(
        stages=stages, c=repr([*C, 1.0]),
        error=_combination(E, "i"), dense=dense,
        safety=repr(float(safety)), min_factor=repr(MIN_FACTOR), max_factor=repr(MAX_FACTOR),
        exponent=repr(ERROR_EXPONENT), too_small=TOO_SMALL, eps=repr(float(np.finfo(float).eps)),
    )


_SOURCE = '''
_DP_C = np.array({c})

@njit(cache=True, inline="always")
def _dp_rms(v, scale):
    """SciPy's norm of v / scale: the root mean square."""
    s = 0.0
    for i in range(v.size):
        r = v[i] / scale[i]
        s += r * r
    return np.sqrt(s) / np.sqrt(v.size)


@njit(cache=True)
def _dp_first_step(t0, y0, f0, t_bound, max_step, rtol, atol, ud, sc, y1, f1):
    """SciPy's select_initial_step for an error estimator of order 4, forward in time."""
    interval = abs(t_bound - t0)
    if interval == 0.0:
        return 0.0
    nc = y0.size
    for i in range(nc):
        sc[i] = atol[i] + abs(y0[i]) * rtol
    d0 = _dp_rms(y0, sc)
    d1 = _dp_rms(f0, sc)
    h0 = 1e-6 if d0 < 1e-5 or d1 < 1e-5 else 0.01 * d0 / d1
    h0 = min(h0, interval)
    for i in range(nc):
        y1[i] = y0[i] + h0 * f0[i]
    _dp_f_once(t0 + h0, y1, ud, f1)
    for i in range(nc):
        f1[i] = f1[i] - f0[i]
    d2 = _dp_rms(f1, sc) / h0
    if d1 <= 1e-15 and d2 <= 1e-15:
        h1 = max(1e-6, h0 * 1e-3)
    else:
        h1 = (0.01 / max(d1, d2)) ** 0.2
    return min(100 * h0, h1, interval, max_step)


@njit(cache=True)  # the rare evaluations (first step): one compiled copy of the right-hand side
def _dp_f_once(t, Y, ud, F):
    _dp_f(t, Y, ud, F)


@njit(cache=True)
def _dp_fg_once(t, Y, ud, F, G):
    _dp_fg(t, Y, ud, F, G)


@njit(cache=True, inline="always")
def _dp_stages(t, y, f, h, K, ynew, ytmp, ud, G):
    """One Dormand-Prince step of size h: the stages in K (K[6] = f(t + h, ynew), FSAL), G the
    guards at (t + h, ynew).

    The stages are a loop, so the right-hand side is called from one place (stage 6 is
    the new state, with the weights B as its row of the stage matrix); each stage's
    combination is written out with its coefficients, in SciPy's order, so that it
    vectorises over the states (a loop over the stage matrix's row did not).
    """
    nc = y.size
    for i in range(nc):
        K[0, i] = f[i]
    for s in range(1, 7):
{stages}
        if s == 6:
            for i in range(nc):
                ynew[i] = ytmp[i]
            _dp_fg(t + h, ynew, ud, K[6], G)
        else:
            _dp_f(t + _DP_C[s] * h, ytmp, ud, K[s])


@njit(cache=True, inline="always")
def _dp_step(t, y, f, h_abs, t_bound, max_step, rtol, atol, K, ynew, ytmp, sc, ud, out, G):
    """SciPy's RK45 step from (t, y) with f = f(t, y) towards t_bound, proposing h_abs first.

    Returns the number of right-hand sides evaluated, or {too_small} when the step fell
    below 10 ulps of t. On success out = [t_new, next h_abs, h], ynew holds y(t_new) and K
    the stages of the accepted step (K[6] is f there), G the guards there.
    """
    min_step = 10 * abs(np.nextafter(t, np.inf) - t)
    if h_abs > max_step:
        h_abs = max_step
    elif h_abs < min_step:
        h_abs = min_step
    rejected = False
    n_rhs = 0
    while True:
        if h_abs < min_step:
            return {too_small}
        t_new = t + h_abs
        if t_new - t_bound > 0:
            t_new = t_bound
        h = t_new - t
        h_abs = abs(h)
        _dp_stages(t, y, f, h, K, ynew, ytmp, ud, G)
        n_rhs += 6
        for i in range(y.size):
            sc[i] = atol[i] + max(abs(y[i]), abs(ynew[i])) * rtol
        for i in range(y.size):
            ytmp[i] = {error} * h
        err = _dp_rms(ytmp, sc)
        if err < 1:
            factor = {max_factor} if err == 0 else min({max_factor}, {safety} * err ** {exponent})
            if rejected:
                factor = min(1.0, factor)
            out[0] = t_new
            out[1] = h_abs * factor
            out[2] = h
            return n_rhs
        # a non-finite error shrinks the step by the smallest factor (Python's max does the same)
        shrink = {safety} * err ** {exponent}
        h_abs *= shrink if shrink > {min_factor} else {min_factor}
        rejected = True


@njit(cache=True, inline="always")
def _dp_dense(t, t_old, h, y_old, K, out):
    """RK45's dense output of the step from (t_old, y_old) of size h at t, into out."""
    if h == 0.0:
        for i in range(out.size):
            out[i] = y_old[i]
        return
    x = (t - t_old) / h
    p1 = x
    p2 = p1 * x
    p3 = p2 * x
    p4 = p3 * x
    for i in range(out.size):
{dense}
        out[i] = y_old[i] + h * (q0 * p1 + q1 * p2 + q2 * p3 + q3 * p4)


@njit(cache=True)
def _dp_locate(j, s, lo, hi, flo, fhi, xtol, t_old, h, y_old, K, ud, Yd, G):
    """The right end of a bracket no wider than xtol of the crossing of s * G[j] (Illinois)."""
    side = 0
    for _ in range(200):
        if hi - lo <= xtol:
            return hi
        m = hi - fhi * (hi - lo) / (fhi - flo) if fhi != flo else 0.5 * (lo + hi)
        m = min(max(m, lo + 0.25 * xtol), hi - 0.25 * xtol)
        _dp_dense(m, t_old, h, y_old, K, Yd)
        _dp_g(m, Yd, ud, G)
        fm = s * G[j]
        if fm >= 0.0:
            hi = m
            fhi = fm
            if side == 1:
                flo *= 0.5
            side = 1
        else:
            lo = m
            flo = fm
            if side == -1:
                fhi *= 0.5
            side = -1
    return hi


@njit(cache=True, inline="always")
def _dp_crossing(t_old, h, y_old, K, g_old, g_new, dirs, roots, rt, ud, Yd, G):
    """The instant of the first guard crossings in the step (inf: none); roots[j] their signs.

    A guard crosses when it was armed at the step's start (below zero for a rising
    direction, above for a falling one, off zero for both) and is on its crossing side
    (zero included) at the end. Crossings within 1e-12 max(1, |t|) of the first are one
    instant, taken at the latest of them, so each is on its crossing side there.
    """
    t_new = t_old + h
    xtol = 4.0 * {eps} * max(1.0, abs(t_new))
    t_first = np.inf
    for j in range(dirs.size):  # the real guards (NG is at least one)
        roots[j] = 0
        d = dirs[j]
        s = 0.0
        if d == 1:
            s = 1.0 if g_old[j] < 0.0 else 0.0
        elif d == -1:
            s = -1.0 if g_old[j] > 0.0 else 0.0
        elif g_old[j] != 0.0:
            s = -1.0 if g_old[j] > 0.0 else 1.0
        if s != 0.0 and s * g_new[j] >= 0.0:
            rt[j] = _dp_locate(j, s, t_old, t_new, s * g_old[j], s * g_new[j], xtol, t_old, h, y_old, K, ud, Yd, G)
            roots[j] = 1 if s > 0.0 else -1
            t_first = min(t_first, rt[j])
    if t_first == np.inf:
        return t_first
    t_e = t_first
    for j in range(dirs.size):
        if roots[j] != 0:
            if rt[j] <= t_first + 1e-12 * max(1.0, abs(t_first)):
                t_e = max(t_e, rt[j])
            else:
                roots[j] = 0
    return t_e
'''

_STANDALONE_HEAD = '''"""Generated by balsi.hybrid.compiled.dopri5: DOPRI5 on one right-hand side."""
import numpy as np
from numba import njit

NC, NG = {n}, {ng}


@njit(cache=True, inline="always")
def _dp_f(t, Y, ud, F):
{rhs}


@njit(cache=True, inline="always")
def _dp_g(t, Y, ud, G):
{guards}


@njit(cache=True, inline="always")
def _dp_fg(t, Y, ud, F, G):
    _dp_f(t, Y, ud, F)
    _dp_g(t, Y, ud, G)
'''

_STANDALONE_RUN = '''

@njit(cache=True)
def run(t0, y0, t_bound, rtol, atol, max_step, h_abs, ud, dirs, steps, ys, ks, roots, counts):
    """Integrate from (t0, y0) to t_bound or the first guard crossing, recording each step.

    h_abs 0 selects the first step as SciPy does. steps[m] = [t_old, t, next h_abs, h] and
    ys[m] = [y_old, y], ks[m] the stages of accepted step m. Returns (m, status, t_root):
    the steps taken, 0 at t_bound, 1 at a crossing (at t_root; roots[j] its signs),
    {too_small} when the step became too small.
    """
    y = np.empty(NC)
    f = np.empty(NC)
    ynew = np.empty(NC)
    ytmp = np.empty(NC)
    sc = np.empty(NC)
    K = np.empty((7, NC))
    g_old = np.empty(NG)
    g_new = np.empty(NG)
    rt = np.empty(NG)
    gs = np.empty(NG)
    out = np.empty(3)
    for i in range(NC):
        y[i] = y0[i]
    t = t0
    _dp_f(t, y, ud, f)
    counts[0] = 1
    if h_abs == 0.0:
        h_abs = _dp_first_step(t, y, f, t_bound, max_step, rtol, atol, ud, sc, ynew, ytmp)
        counts[0] += 1
    _dp_g(t, y, ud, g_old)
    m = 0
    while t < t_bound and m < steps.shape[0]:
        n_rhs = _dp_step(t, y, f, h_abs, t_bound, max_step, rtol, atol, K, ynew, ytmp, sc, ud, out, g_new)
        if n_rhs < 0:
            return m, n_rhs, t
        counts[0] += n_rhs
        steps[m, 0], steps[m, 1], steps[m, 2], steps[m, 3] = t, out[0], out[1], out[2]
        ys[m, 0, :] = y
        ys[m, 1, :] = ynew
        ks[m, :, :] = K
        m += 1
        t_root = _dp_crossing(t, out[2], y, K, g_old, g_new, dirs, roots, rt, ud, ytmp, gs)
        if t_root < np.inf:
            return m, 1, t_root
        t, h_abs = out[0], out[1]
        for j in range(NG):
            g_old[j] = g_new[j]
        for i in range(NC):
            y[i] = ynew[i]
            f[i] = K[6, i]
    return m, 0, t


@njit(cache=True)
def dense(t, step, y_old, K, out):
    """The dense output of a recorded step (steps[m], ys[m, 0], ks[m]) at t."""
    _dp_dense(t, step[0], step[3], y_old, K, out)
'''


def _indent(body: str) -> str:
    lines = [line for line in body.strip("\n").splitlines()]
    return "\n".join("    " + line for line in lines) or "    pass"


def standalone_module(rhs: str, n: int, guards: str = "", n_guards: int = 0, safety: float = SAFETY) -> Any:
    """A compiled module running DOPRI5 on a right-hand side written as numba source.

    Parameters
    ----------
    rhs : str
        The body of ``_dp_f(t, Y, ud, F)``: writes dY/dt into F (ud: a float64 array of
        parameters).
    n : int
        The number of states.
    guards : str
        The body of ``_dp_g(t, Y, ud, G)``: writes the guards into G.
    n_guards : int
        Their number (at least one slot is always allocated).
    safety : float
        The controller's safety factor.

    Returns
    -------
    module
        With ``run`` (the steps from a start to a bound or the first crossing) and
        ``dense`` (the dense output of a recorded step).

    Examples
    --------
    >>> mod = standalone_module("F[0] = -Y[0]", 1)
    >>> mod.NC
    1
    """
    if not isinstance(n, int) or n < 1:
        raise InvalidArgumentError(f"n: expected a positive number of states, got {n!r}")
    if not isinstance(n_guards, int) or n_guards < 0:
        raise InvalidArgumentError(f"n_guards: expected a number of guards >= 0, got {n_guards!r}")
    source = (
        _STANDALONE_HEAD.format(n=n, ng=max(n_guards, 1), rhs=_indent(rhs),
                                guards=_indent(guards) if guards.strip() else "    G[0] = 1.0")
        + dopri5_source(safety) + _STANDALONE_RUN.format(too_small=TOO_SMALL)
    )
    return sys.modules[kernel_module(source, f"dopri5_{n}x{max(n_guards, 1)}")]
