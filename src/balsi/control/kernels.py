"""Compiled kernels of the control blocks and of the trigger's V and a.

Block kernels follow :mod:`balsi.core.kernels` (``output(t, x, u, p, y)``,
``derivative(t, x, u, p, dx)``); the trigger's functions are

    V(theta, e, p) -> float      # the Lyapunov function at the estimate θ̂ and error e
    a(e, p) -> float             # the margin

with ``p`` from the ``kernel()`` method of :class:`~balsi.control.TrackingLyapunov`,
:class:`~balsi.control.BacksteppingLyapunov` or :class:`~balsi.control.QuadraticMargin`.
The certainty-equivalence controller composes its model's ``mass_and_bias`` kernel
and the Slotine–Li controller its ``regressor``, so :func:`certainty_equivalence_output`
and :func:`slotine_li_kernels` write modules that import them by name.
Importing this module imports numba; the blocks import it only when their compiled
kernel is asked for.
"""

from __future__ import annotations

import numba
import numpy as np

from ..core.errors import InvalidArgumentError
from ..core.kernels import kernel_module
from ..models.kernels import ModelKernel

__all__ = [
    "constant_output",
    "sinusoidal_output",
    "minimum_jerk_output",
    "tracking_lyapunov",
    "backstepping_lyapunov",
    "quadratic_margin",
    "certainty_equivalence_output",
    "slotine_li_kernels",
]


# -- references: no state, no input, y = [q_des, qd_des, qdd_des] ---------------------


@numba.njit(cache=True, inline="always")
def constant_output(t: float, x: np.ndarray, u: np.ndarray, p: np.ndarray, y: np.ndarray) -> None:
    """A constant output ``y = p``: a constant reference (``p = [q_des, 0, 0]``) or a fixed θ̂.

    Parameters
    ----------
    t : float
        Time (unused).
    x, u : ndarray
        Empty state and input.
    p : ndarray
        The outputs.
    y : ndarray, same shape as p
        Receives them.

    Examples
    --------
    >>> y = np.empty(3)
    >>> constant_output(1.0, np.zeros(0), np.zeros(0), np.array([0.5, 0.0, 0.0]), y)
    >>> y.tolist()
    [0.5, 0.0, 0.0]
    """
    for i in range(y.shape[0]):
        y[i] = p[i]


@numba.njit(cache=True, inline="always")
def sinusoidal_output(t: float, x: np.ndarray, u: np.ndarray, p: np.ndarray, y: np.ndarray) -> None:
    """q_des = offset + A sin(ω t + φ) and its two derivatives.

    Parameters
    ----------
    t : float
        Time.
    x, u : ndarray
        Empty state and input.
    p : ndarray, shape (4n,)
        [A, ω, φ, offset], each per joint.
    y : ndarray, shape (3n,)
        Receives [q_des, qd_des, qdd_des].

    Examples
    --------
    >>> y = np.empty(3)
    >>> sinusoidal_output(0.0, np.zeros(0), np.zeros(0), np.array([0.5, 2.0, 0.0, 1.0]), y)
    >>> y.tolist()
    [1.0, 1.0, -0.0]
    """
    n = y.shape[0] // 3
    for i in range(n):
        amp, w, phase, offset = p[i], p[n + i], p[2 * n + i], p[3 * n + i]
        arg = w * t + phase
        s, c = np.sin(arg), np.cos(arg)
        y[i] = offset + amp * s
        y[n + i] = amp * w * c
        y[2 * n + i] = -amp * w * w * s


@numba.njit(cache=True, inline="always")
def minimum_jerk_output(t: float, x: np.ndarray, u: np.ndarray, p: np.ndarray, y: np.ndarray) -> None:
    """The quintic rest-to-rest move of :class:`~balsi.control.MinimumJerkReference`.

    Parameters
    ----------
    t : float
        Time.
    x, u : ndarray
        Empty state and input.
    p : ndarray, shape (2n + 2,)
        [q_start, q_end, duration, t_start].
    y : ndarray, shape (3n,)
        Receives [q_des, qd_des, qdd_des].

    Examples
    --------
    >>> y = np.empty(3)
    >>> minimum_jerk_output(1.0, np.zeros(0), np.zeros(0), np.array([0.0, 1.0, 2.0, 0.0]), y)
    >>> y.tolist()
    [0.5, 0.9375, 0.0]
    """
    n = y.shape[0] // 3
    duration, t_start = p[2 * n], p[2 * n + 1]
    s = min(max((t - t_start) / duration, 0.0), 1.0)
    # Float exponents: the same libm pow as Python's float ** int.
    pos = s**3.0 * (10.0 - 15.0 * s + 6.0 * s * s)
    vel = 30.0 * s * s * (1.0 - s) ** 2.0 / duration
    acc = 60.0 * s * (1.0 - s) * (1.0 - 2.0 * s) / duration**2.0
    for i in range(n):
        d = p[n + i] - p[i]
        y[i] = p[i] + d * pos
        y[n + i] = d * vel
        y[2 * n + i] = d * acc


# -- the trigger's V(θ̂, e) and a(e); e = [e1, e2] -----------------------------------------


@numba.njit(cache=True, inline="always")
def tracking_lyapunov(theta: np.ndarray, e: np.ndarray, p: np.ndarray) -> float:
    """V = ½ (w_p |e1|² + w_v |e2|²), ``p = [w_p, w_v]``.

    Parameters
    ----------
    theta : ndarray
        The estimate θ̂ (unused).
    e : ndarray, shape (2n,)
        The error [e1, e2].
    p : ndarray, shape (2,)
        The weights.

    Examples
    --------
    >>> tracking_lyapunov(np.zeros(7), np.array([1.0, 0.0, 0.0, 2.0]), np.array([1.0, 2.5]))
    5.5
    """
    n = e.shape[0] // 2
    s1 = 0.0
    s2 = 0.0
    for i in range(n):
        s1 += e[i] * e[i]
        s2 += e[n + i] * e[n + i]
    return 0.5 * (p[0] * s1 + p[1] * s2)


@numba.njit(cache=True, inline="always")
def backstepping_lyapunov(theta: np.ndarray, e: np.ndarray, p: np.ndarray) -> float:
    """V = ½ |e1|² + ½ |e2 + α e1|².

    ``p = [0, α]`` for a scalar α (any number of joints), or ``p = [n, α (n × n,
    row-major)]`` for a matrix; then e must have length 2n.

    Parameters
    ----------
    theta : ndarray
        The estimate θ̂ (unused).
    e : ndarray, shape (2n,)
        The error [e1, e2].
    p : ndarray
        The gain as above.

    Examples
    --------
    >>> backstepping_lyapunov(np.zeros(2), np.array([1.0, -1.0]), np.array([0.0, 1.0]))
    0.5
    """
    n = e.shape[0] // 2
    scalar = p[0] == 0.0
    if not scalar and (e.shape[0] != 2 * int(p[0]) or p.shape[0] != 1 + n * n):
        raise InvalidArgumentError("e must have length 2 n_dof for BacksteppingLyapunov")
    total = 0.0
    for i in range(n):
        if scalar:
            ae = p[1] * e[i]
        else:
            ae = 0.0
            for j in range(n):
                ae += p[1 + i * n + j] * e[j]
        z = e[n + i] + ae
        total += e[i] * e[i] + z * z
    return 0.5 * total


@numba.njit(cache=True, inline="always")
def quadratic_margin(e: np.ndarray, p: np.ndarray) -> float:
    """a = c |e|², ``p = [c]``.

    Parameters
    ----------
    e : ndarray
        The error.
    p : ndarray, shape (1,)
        The gain c.

    Examples
    --------
    >>> quadratic_margin(np.array([1.0, 1.0]), np.array([0.8]))
    1.6
    """
    s = 0.0
    for i in range(e.shape[0]):
        s += e[i] * e[i]
    return p[0] * s


# -- the certainty-equivalence controller ------------------------------------------------

_CE_SOURCE = '''\
"""Generated by balsi.control.kernels.certainty_equivalence_output."""
import numba

from balsi.core.scratch_kernels import stack_matrix, stack_vector
from {module} import {function} as mass_and_bias

N, P, NC = {n}, {p}, {nc}


@numba.njit(cache=True, inline="always")
def output(t, x, u, p, y):
    # u = [q, qd, q_des, qd_des, qdd_des, theta_hat]; p = [[K_P, K_D] (N x 2N), constants].
    # y = [tau, e1, e2] with tau = M(q, th) (qdd_des - K_P e1 - K_D e2) + C qd + G.
    M = stack_matrix({n}, {n})  # on the stack: np.empty costs more than this arithmetic
    b = stack_vector({n})
    v = stack_vector({n})
    e = stack_vector({n2})
    for i in range(2 * N):
        e[i] = u[i] - u[2 * N + i]
    for i in range(N):
        acc = 0.0
        for j in range(2 * N):
            acc += p[2 * N * i + j] * e[j]
        v[i] = u[4 * N + i] - acc
    mass_and_bias(u[:N], u[N:2 * N], u[5 * N:5 * N + P], p[2 * N * N:2 * N * N + NC], M, b)
    for i in range(N):
        acc = 0.0
        for j in range(N):
            acc += M[i, j] * v[j]
        y[i] = acc + b[i]
    for i in range(2 * N):
        y[N + i] = e[i]
'''


def _check_sizes(kernel: ModelKernel, n_dof: int, n_params: int) -> None:
    if not isinstance(kernel, ModelKernel):
        raise InvalidArgumentError(f"kernel must be a ModelKernel, got {type(kernel).__name__}")
    for value, label in ((n_dof, "n_dof"), (n_params, "n_params")):
        if isinstance(value, bool) or not isinstance(value, int) or value < 1:
            raise InvalidArgumentError(f"{label} must be a positive int, got {value!r}")


def certainty_equivalence_output(kernel: ModelKernel, n_dof: int, n_params: int) -> str:
    """The ``output`` kernel of a :class:`~balsi.control.CertaintyEquivalenceController`.

    It reads ``p = [[I + βα, α + β] (n × 2n, row-major), model constants]`` and writes
    ``y = [τ, e1, e2]``, exactly the block's Python outputs.

    Parameters
    ----------
    kernel : ModelKernel
        The controller model's kernels.
    n_dof, n_params : int
        Sizes of q and θ.

    Returns
    -------
    str
        ``"module:output"`` in a generated module.

    Examples
    --------
    >>> from balsi.models import Pendulum
    >>> from balsi.core.kernels import resolve
    >>> out = resolve(certainty_equivalence_output(Pendulum().model_kernel(), 1, 2))
    >>> u = np.array([np.pi / 2, 0.0, np.pi / 2, 0.0, 0.0, 0.5, 2.0])  # on the reference
    >>> y = np.empty(3)
    >>> out(0.0, np.zeros(0), u, np.array([2.0, 2.0]), y)
    >>> y.tolist()
    [2.0, 0.0, 0.0]
    """
    _check_sizes(kernel, n_dof, n_params)
    module, _, function = kernel.mass_and_bias.partition(":")
    source = _CE_SOURCE.format(
        module=module, function=function, n=n_dof, n2=2 * n_dof, p=n_params, nc=kernel.constants.size,
    )
    return kernel_module(source, "ce_controller") + ":output"


# -- the Slotine–Li controller -------------------------------------------------------------

_SLOTINE_LI_SOURCE = '''\
"""Generated by balsi.control.kernels.slotine_li_kernels."""
import numba

from balsi.core.scratch_kernels import stack_matrix, stack_vector
from {module} import {function} as regressor

N, P, PU, NC = {n}, {p}, {pu}, {nc}
PK = P - PU
# p = [Lambda (N x N), K_D (N x N), Gamma (PU x PU), unknown (PU), known (PK), theta0 (P), constants (NC)]
O_KD = N * N
O_GAM = 2 * N * N
O_UNK = O_GAM + PU * PU
O_KNOWN = O_UNK + PU
O_TH = O_KNOWN + PK
O_C = O_TH + P


@numba.njit(cache=True, inline="always")
def signals(u, p, Y, s, e, v, a):
    # Fills Y (N x P), s, e = [e1, e2], v, a (the callers' stack arrays):
    # e = [q - q_des, qd - qd_des]; s = e2 + Lambda e1; Y at v = qd_des - Lambda e1, a = qdd_des - Lambda e2.
    for i in range(N):
        e[i] = u[i] - u[2 * N + i]
        e[N + i] = u[N + i] - u[3 * N + i]
    for i in range(N):
        l1 = 0.0
        l2 = 0.0
        for j in range(N):
            l1 += p[i * N + j] * e[j]
            l2 += p[i * N + j] * e[N + j]
        v[i] = u[3 * N + i] - l1
        a[i] = u[4 * N + i] - l2
        s[i] = e[N + i] + l1
    regressor(u[:N], u[N:2 * N], v, a, p[O_C:O_C + NC], Y)


@numba.njit(cache=True, inline="always")
def output(t, x, u, p, y):
    # y = [tau, e, theta_hat (all P, the known ones at theta0)]
    Y, s, e = stack_matrix({n}, {p}), stack_vector({n}), stack_vector({n2})
    signals(u, p, Y, s, e, stack_vector({n}), stack_vector({n}))
    for i in range(N):
        acc = 0.0
        for j in range(PU):
            acc += Y[i, int(p[O_UNK + j])] * x[j]
        damp = 0.0
        for j in range(N):
            damp += p[O_KD + i * N + j] * s[j]
        tau = acc - damp
        if PK > 0:
            known = 0.0
            for j in range(PK):
                k = int(p[O_KNOWN + j])
                known += Y[i, k] * p[O_TH + k]
            tau = tau + known
        y[i] = tau
    for i in range(2 * N):
        y[N + i] = e[i]
    for k in range(P):
        y[3 * N + k] = p[O_TH + k]
    for j in range(PU):
        y[3 * N + int(p[O_UNK + j])] = x[j]


@numba.njit(cache=True, inline="always")
def derivative(t, x, u, p, dx):
    # d theta_u / dt = -Gamma Y_u^T s
    Y, s = stack_matrix({n}, {p}), stack_vector({n})
    signals(u, p, Y, s, stack_vector({n2}), stack_vector({n}), stack_vector({n}))
    w = stack_vector({pu})
    for j in range(PU):
        k = int(p[O_UNK + j])
        acc = 0.0
        for i in range(N):
            acc += Y[i, k] * s[i]
        w[j] = acc
    for i in range(PU):
        acc = 0.0
        for j in range(PU):
            acc += p[O_GAM + i * PU + j] * w[j]
        dx[i] = -acc
'''


def slotine_li_kernels(kernel: ModelKernel, n_dof: int, n_params: int, n_unknown: int) -> tuple[str, str]:
    """The ``output`` and ``derivative`` kernels of a :class:`~balsi.control.SlotineLiController`.

    They read ``p = [Λ (n × n), K_D (n × n), Γ (p_u × p_u), unknown indices (p_u),
    known indices (p − p_u), θ0 (p), model constants]`` (matrices row-major, indices as
    floats) and need the model's ``regressor`` kernel.

    Parameters
    ----------
    kernel : ModelKernel
        The controller model's kernels (with a ``regressor``).
    n_dof, n_params : int
        Sizes of q and θ.
    n_unknown : int
        Number of adapted parameters (the block's state size), 1 to ``n_params``.

    Returns
    -------
    tuple of str
        ``("module:output", "module:derivative")`` in a generated module.

    Examples
    --------
    >>> from balsi.models import Pendulum
    >>> out, der = slotine_li_kernels(Pendulum().model_kernel(), 1, 2, 1)
    >>> out.split(":")[1], der.split(":")[1]
    ('output', 'derivative')
    """
    _check_sizes(kernel, n_dof, n_params)
    if kernel.regressor is None:
        raise InvalidArgumentError("the model's kernel has no regressor (the Slotine–Li controller needs one)")
    if isinstance(n_unknown, bool) or not isinstance(n_unknown, int) or not 1 <= n_unknown <= n_params:
        raise InvalidArgumentError(f"n_unknown must be an int in 1..{n_params}, got {n_unknown!r}")
    module, _, function = kernel.regressor.partition(":")
    source = _SLOTINE_LI_SOURCE.format(
        module=module, function=function, n=n_dof, n2=2 * n_dof, p=n_params, pu=n_unknown,
        nc=kernel.constants.size,
    )
    name = kernel_module(source, "slotine_li")
    return f"{name}:output", f"{name}:derivative"
