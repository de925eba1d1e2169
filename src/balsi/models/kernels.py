"""Compiled kernels of the Euler–Lagrange models and of the plant blocks built from them.

A model opts in to the compiled backend through
:meth:`~balsi.models.EulerLagrangeModel.model_kernel`, which returns a
:class:`ModelKernel`: the names of two numba functions mirroring the model's
``_mass_and_bias`` and ``_momentum_equation``, and the model's own constants (gravity
sign, ...; never θ, which is runtime data)::

    mass_and_bias(q, qd, theta, c, M, b)    # M[:, :] = M(q, θ); b[:] = C(q, q̇, θ) q̇ + G(q, θ)
    momentum_equation(q, qd, tau, c, W)     # W[:, :] = [[Y_M, 0], [−Y_CG, τ]], shape (2n, p + 1)
    regressor(q, qd, v, a, c, Y)            # optional: Y[:, :] with M a + C(q, q̇) v + G = Y θ

:func:`plant_derivative` and :func:`noisy_output` write the modules of the plant block's
kernels (they compose a model's ``mass_and_bias`` by importing it by name, so numba can
cache the result). Importing this module imports numba; the blocks import it only when
their compiled kernel is asked for.
"""

from __future__ import annotations

import dataclasses
from typing import Any

import numba
import numpy as np

from ..core.errors import InvalidArgumentError
from ..core.kernels import check_function_name, kernel_module

__all__ = [
    "ModelKernel",
    "plant_derivative",
    "noisy_output",
    "solve_small",
    "two_link_mass_and_bias",
    "two_link_momentum_equation",
    "two_link_regressor",
    "pendulum_mass_and_bias",
    "pendulum_momentum_equation",
    "pendulum_regressor",
]


@dataclasses.dataclass(frozen=True)
class ModelKernel:
    """The compiled form of an :class:`~balsi.models.EulerLagrangeModel`.

    Parameters
    ----------
    mass_and_bias : str
        ``"module:function"`` of ``fn(q, qd, theta, c, M, b)`` writing M(q, θ) into ``M``
        and C(q, q̇, θ) q̇ + G(q, θ) into ``b``.
    momentum_equation : str
        ``"module:function"`` of ``fn(q, qd, tau, c, W)`` writing
        [[Y_M, 0], [−Y_CG, τ]] (shape (2 n_dof, n_params + 1)) into ``W``.
    constants : array_like
        ``c``: the model's own constants (not θ), passed to every function.
    regressor : str, optional
        ``"module:function"`` of ``fn(q, qd, v, a, c, Y)`` writing the inverse-dynamics
        regressor Y (shape (n_dof, n_params)), with M(q) a + C(q, q̇) v + G(q) = Y θ; the
        Slotine–Li controller needs it. None: that controller runs in Python.

    Examples
    --------
    >>> from balsi.models import TwoLinkArm
    >>> TwoLinkArm().model_kernel().constants
    array([-1.])
    """

    mass_and_bias: str
    momentum_equation: str
    constants: Any = dataclasses.field(default_factory=lambda: np.zeros(0))
    regressor: str | None = None

    def __post_init__(self) -> None:
        check_function_name(self.mass_and_bias, "ModelKernel.mass_and_bias", optional=False)
        check_function_name(self.momentum_equation, "ModelKernel.momentum_equation", optional=False)
        check_function_name(self.regressor, "ModelKernel.regressor", optional=True)
        c = np.array(self.constants, dtype=np.float64).reshape(-1)
        if not np.all(np.isfinite(c)):
            raise InvalidArgumentError(f"ModelKernel constants must be finite, got {c.tolist()}")
        c.setflags(write=False)
        object.__setattr__(self, "constants", c)


# -- linear algebra --------------------------------------------------------------------


@numba.njit(cache=True, inline="always")
def solve_small(A: np.ndarray, r: np.ndarray, out: np.ndarray) -> None:
    """Solve A x = r into ``out`` (A and r are overwritten as scratch).

    One and two unknowns use the closed form (Cramer's rule, as the two-link arm's
    Python path); larger systems Gaussian elimination with partial pivoting.

    Parameters
    ----------
    A : ndarray, shape (n, n)
        The matrix (destroyed).
    r : ndarray, shape (n,)
        The right-hand side (destroyed).
    out : ndarray, shape (n,)
        Receives x.

    Examples
    --------
    >>> x = np.empty(3)
    >>> solve_small(np.array([[2.0, 1, 0], [1, 3, 1], [0, 1, 4]]), np.array([3.0, 5, 5]), x)
    >>> x.round(12).tolist()
    [1.0, 1.0, 1.0]
    """
    n = r.shape[0]
    if n == 1:
        out[0] = r[0] / A[0, 0]
        return
    if n == 2:
        det = A[0, 0] * A[1, 1] - A[0, 1] * A[1, 0]
        out[0] = (A[1, 1] * r[0] - A[0, 1] * r[1]) / det
        out[1] = (A[0, 0] * r[1] - A[1, 0] * r[0]) / det
        return
    for k in range(n):
        piv = k
        big = abs(A[k, k])
        for i in range(k + 1, n):
            if abs(A[i, k]) > big:
                big = abs(A[i, k])
                piv = i
        if piv != k:
            for j in range(k, n):
                tmp = A[k, j]
                A[k, j] = A[piv, j]
                A[piv, j] = tmp
            tmp = r[k]
            r[k] = r[piv]
            r[piv] = tmp
        for i in range(k + 1, n):
            f = A[i, k] / A[k, k]
            for j in range(k + 1, n):
                A[i, j] -= f * A[k, j]
            r[i] -= f * r[k]
    for i in range(n - 1, -1, -1):
        acc = r[i]
        for j in range(i + 1, n):
            acc -= A[i, j] * out[j]
        out[i] = acc / A[i, i]


# -- the two-link arm (c = [gravity_sign]) -----------------------------------------------


@numba.njit(cache=True, inline="always")
def two_link_mass_and_bias(
    q: np.ndarray, qd: np.ndarray, theta: np.ndarray, c: np.ndarray, M: np.ndarray, b: np.ndarray
) -> None:
    """M(q, θ) and C q̇ + G of :class:`~balsi.models.TwoLinkArm` (``c = [gravity_sign]``).

    Parameters
    ----------
    q, qd : ndarray, shape (2,)
        Joint angles and rates.
    theta : ndarray, shape (7,)
        [a1, a2, a3, a4, b1, b2c, b2s].
    c : ndarray, shape (1,)
        [σ], the gravity sign.
    M : ndarray, shape (2, 2)
        Receives the mass matrix.
    b : ndarray, shape (2,)
        Receives the bias C q̇ + G.

    Examples
    --------
    >>> M, b = np.empty((2, 2)), np.empty(2)
    >>> th = np.array([3.34, 0.97, 1.2, 0.0, 24.525, 11.772, 0.0])
    >>> two_link_mass_and_bias(np.zeros(2), np.zeros(2), th, np.array([-1.0]), M, b)
    >>> M.tolist(), b.round(3).tolist()
    ([[5.74, 2.17], [2.17, 0.97]], [-36.297, -11.772])
    """
    a1, a2, a3, a4 = theta[0], theta[1], theta[2], theta[3]
    b1, b2c, b2s = theta[4], theta[5], theta[6]
    q1, q2, w1, w2 = q[0], q[1], qd[0], qd[1]
    sg = c[0]
    c2, s2 = np.cos(q2), np.sin(q2)
    q12 = q1 + q2
    g2 = b2c * np.cos(q12) + b2s * np.sin(q12)
    k = a3 * c2 + a4 * s2
    h = a3 * s2 - a4 * c2
    M[0, 0] = a1 + 2.0 * k
    M[0, 1] = a2 + k
    M[1, 0] = a2 + k
    M[1, 1] = a2
    b[0] = -h * w2 * (2.0 * w1 + w2) + sg * (b1 * np.cos(q1) + g2)
    b[1] = h * w1 * w1 + sg * g2


@numba.njit(cache=True, inline="always")
def two_link_momentum_equation(q: np.ndarray, qd: np.ndarray, tau: np.ndarray, c: np.ndarray, W: np.ndarray) -> None:
    """[[Y_M, 0], [−Y_CG, τ]] of :class:`~balsi.models.TwoLinkArm`, shape (4, 8).

    Parameters
    ----------
    q, qd, tau : ndarray, shape (2,)
        Joint angles, rates and torques.
    c : ndarray, shape (1,)
        [σ], the gravity sign.
    W : ndarray, shape (4, 8)
        Receives the momentum-form identification equation.

    Examples
    --------
    >>> W = np.empty((4, 8))
    >>> two_link_momentum_equation(np.zeros(2), np.array([1.0, 0.0]), np.array([0.5, 0.25]),
    ...                            np.array([-1.0]), W)
    >>> W[:, [0, 2, 4, 7]].tolist()
    [[1.0, 2.0, 0.0, 0.0], [0.0, 1.0, 0.0, 0.0], [0.0, 0.0, -1.0, 0.5], [0.0, 0.0, 0.0, 0.25]]
    """
    q1, q2, w1, w2 = q[0], q[1], qd[0], qd[1]
    sg = c[0]
    c2, s2 = np.cos(q2), np.sin(q2)
    c12, s12 = np.cos(q1 + q2), np.sin(q1 + q2)
    r = 2.0 * w1 + w2
    w = w1 * (w1 + w2)
    g12c, g12s = sg * c12, sg * s12  # −Y_CG carries +σ on the gravity columns
    W[:, :] = 0.0
    W[0, 0] = w1
    W[0, 1] = w2
    W[0, 2] = c2 * r
    W[0, 3] = s2 * r
    W[1, 1] = w1 + w2
    W[1, 2] = c2 * w1
    W[1, 3] = s2 * w1
    W[2, 4] = sg * np.cos(q1)
    W[2, 5] = g12c
    W[2, 6] = g12s
    W[2, 7] = tau[0]
    W[3, 2] = s2 * w
    W[3, 3] = -c2 * w
    W[3, 5] = g12c
    W[3, 6] = g12s
    W[3, 7] = tau[1]


@numba.njit(cache=True, inline="always")
def two_link_regressor(
    q: np.ndarray, qd: np.ndarray, v: np.ndarray, a: np.ndarray, c: np.ndarray, Y: np.ndarray
) -> None:
    """Y(q, q̇, v, a) of :class:`~balsi.models.TwoLinkArm`: M a + C(q, q̇) v + G = Y θ.

    Parameters
    ----------
    q, qd : ndarray, shape (2,)
        Joint angles and rates (C is evaluated at q̇).
    v, a : ndarray, shape (2,)
        The vectors C and M multiply.
    c : ndarray, shape (1,)
        [σ], the gravity sign.
    Y : ndarray, shape (2, 7)
        Receives the regressor.

    Examples
    --------
    >>> Y = np.empty((2, 7))
    >>> two_link_regressor(np.zeros(2), np.zeros(2), np.zeros(2), np.array([1.0, 0.0]), np.array([-1.0]), Y)
    >>> Y.tolist()
    [[1.0, 0.0, 2.0, 0.0, -1.0, -1.0, -0.0], [0.0, 1.0, 1.0, 0.0, 0.0, -1.0, -0.0]]
    """
    q1, q2, w1, w2 = q[0], q[1], qd[0], qd[1]
    sg = c[0]
    c2, s2 = np.cos(q2), np.sin(q2)
    q12 = q1 + q2
    gc, gs = sg * np.cos(q12), sg * np.sin(q12)
    # C v = h [−(q̇2 v1 + (q̇1 + q̇2) v2), q̇1 v1] with h = a3 s2 − a4 c2.
    cv1 = -(w2 * v[0] + (w1 + w2) * v[1])
    cv2 = w1 * v[0]
    Y[0, 0] = a[0]
    Y[0, 1] = a[1]
    Y[0, 2] = c2 * (2.0 * a[0] + a[1]) + s2 * cv1
    Y[0, 3] = s2 * (2.0 * a[0] + a[1]) - c2 * cv1
    Y[0, 4] = sg * np.cos(q1)
    Y[0, 5] = gc
    Y[0, 6] = gs
    Y[1, 0] = 0.0
    Y[1, 1] = a[0] + a[1]
    Y[1, 2] = c2 * a[0] + s2 * cv2
    Y[1, 3] = s2 * a[0] - c2 * cv2
    Y[1, 4] = 0.0
    Y[1, 5] = gc
    Y[1, 6] = gs


# -- the pendulum (no constants) ---------------------------------------------------------


@numba.njit(cache=True, inline="always")
def pendulum_mass_and_bias(
    q: np.ndarray, qd: np.ndarray, theta: np.ndarray, c: np.ndarray, M: np.ndarray, b: np.ndarray
) -> None:
    """M = [J] and the bias [mgl sin q] of :class:`~balsi.models.Pendulum` (``c`` empty).

    Parameters
    ----------
    q, qd : ndarray, shape (1,)
        Angle and rate.
    theta : ndarray, shape (2,)
        [J, mgl].
    c : ndarray, shape (0,)
        Unused (the pendulum has no constants outside θ).
    M : ndarray, shape (1, 1)
        Receives the mass matrix.
    b : ndarray, shape (1,)
        Receives the bias.

    Examples
    --------
    >>> M, b = np.empty((1, 1)), np.empty(1)
    >>> pendulum_mass_and_bias(np.array([np.pi / 2]), np.zeros(1), np.array([0.5, 2.0]), np.zeros(0), M, b)
    >>> M.tolist(), b.tolist()
    ([[0.5]], [2.0])
    """
    M[0, 0] = theta[0]
    b[0] = theta[1] * np.sin(q[0])


@numba.njit(cache=True, inline="always")
def pendulum_momentum_equation(q: np.ndarray, qd: np.ndarray, tau: np.ndarray, c: np.ndarray, W: np.ndarray) -> None:
    """[[Y_M, 0], [−Y_CG, τ]] of :class:`~balsi.models.Pendulum`, shape (2, 3).

    Parameters
    ----------
    q, qd, tau : ndarray, shape (1,)
        Angle, rate and torque.
    c : ndarray, shape (0,)
        Unused.
    W : ndarray, shape (2, 3)
        Receives the momentum-form identification equation.

    Examples
    --------
    >>> W = np.empty((2, 3))
    >>> pendulum_momentum_equation(np.array([np.pi / 2]), np.array([2.0]), np.array([0.5]), np.zeros(0), W)
    >>> W.tolist()
    [[2.0, 0.0, 0.0], [0.0, 1.0, 0.5]]
    """
    W[0, 0] = qd[0]
    W[0, 1] = 0.0
    W[0, 2] = 0.0
    W[1, 0] = 0.0
    W[1, 1] = np.sin(q[0])
    W[1, 2] = tau[0]


@numba.njit(cache=True, inline="always")
def pendulum_regressor(
    q: np.ndarray, qd: np.ndarray, v: np.ndarray, a: np.ndarray, c: np.ndarray, Y: np.ndarray
) -> None:
    """Y = [a, sin q] of :class:`~balsi.models.Pendulum`: J a + mgl sin q = Y θ.

    Parameters
    ----------
    q, qd, v, a : ndarray, shape (1,)
        Angle, rate, the vector C multiplies (C = 0) and the acceleration.
    c : ndarray, shape (0,)
        Unused.
    Y : ndarray, shape (1, 2)
        Receives the regressor.

    Examples
    --------
    >>> Y = np.empty((1, 2))
    >>> pendulum_regressor(np.array([np.pi / 2]), np.zeros(1), np.zeros(1), np.array([3.0]), np.zeros(0), Y)
    >>> Y.tolist()
    [[3.0, 1.0]]
    """
    Y[0, 0] = a[0]
    Y[0, 1] = np.sin(q[0])


# -- generated plant-block kernels -------------------------------------------------------


_PLANT_SOURCE = '''\
"""Generated by balsi.models.kernels.plant_derivative: an Euler–Lagrange plant's derivative."""
import numba

from balsi.core.scratch_kernels import stack_matrix, stack_vector
from balsi.models.kernels import solve_small
from {module} import {function} as mass_and_bias

N, P, NC = {n}, {p}, {nc}


@numba.njit(cache=True, inline="always")
def derivative(t, x, u, p, dx):
    # p = [theta (P), model constants (NC), ...]: later entries belong to other kernels.
    M = stack_matrix({n}, {n})  # on the stack: np.empty costs more than this arithmetic
    b = stack_vector({n})
    mass_and_bias(x[:N], x[N:], p[:P], p[P:P + NC], M, b)
    for i in range(N):
        dx[i] = x[N + i]
        b[i] = u[i] - b[i]
    solve_small(M, b, dx[N:])
'''


def plant_derivative(kernel: ModelKernel, n_dof: int, n_params: int) -> str:
    """The ``derivative`` kernel of a plant block: d/dt [q, q̇] = [q̇, M⁻¹(τ − C q̇ − G)].

    The kernel reads ``p = [θ, constants, ...]``: the plant's θ (``n_params`` entries),
    then the model's constants; any further entries are ignored (a noisy plant appends
    its noise there).

    Parameters
    ----------
    kernel : ModelKernel
        The model's kernels.
    n_dof, n_params : int
        Sizes of q and θ.

    Returns
    -------
    str
        ``"module:derivative"`` in a generated module.

    Examples
    --------
    >>> from balsi.models import Pendulum
    >>> from balsi.core.kernels import resolve
    >>> name = plant_derivative(Pendulum().model_kernel(), 1, 2)
    >>> dx = np.empty(2)
    >>> resolve(name)(0.0, np.array([np.pi / 2, 0.3]), np.array([1.0]), np.array([0.5, 2.0]), dx)
    >>> dx.tolist()
    [0.3, -2.0]
    """
    if not isinstance(kernel, ModelKernel):
        raise InvalidArgumentError(f"kernel must be a ModelKernel, got {type(kernel).__name__}")
    for value, label in ((n_dof, "n_dof"), (n_params, "n_params")):
        if isinstance(value, bool) or not isinstance(value, int) or value < 1:
            raise InvalidArgumentError(f"{label} must be a positive int, got {value!r}")
    module, _, function = kernel.mass_and_bias.partition(":")
    source = _PLANT_SOURCE.format(
        module=module, function=function, n=n_dof, p=n_params, nc=kernel.constants.size,
    )
    return kernel_module(source, "el_plant") + ":derivative"


_NOISE_SOURCE = '''\
"""Generated by balsi.models.kernels.noisy_output: measurements with band-limited noise."""
import numba
import numpy as np

OFFSET, CHANNELS, K = {offset}, {channels}, {k}


@numba.njit(cache=True, inline="always")
def output(t, x, u, p, y):
    # p[OFFSET:] = [amplitude (CHANNELS), omega (CHANNELS x K), phase (CHANNELS x K)].
    amp = p[OFFSET:OFFSET + CHANNELS]
    omega = p[OFFSET + CHANNELS:OFFSET + CHANNELS + CHANNELS * K]
    phase = p[OFFSET + CHANNELS + CHANNELS * K:OFFSET + CHANNELS + 2 * CHANNELS * K]
    for i in range(CHANNELS):
        s = 0.0
        for k in range(K):
            s += np.cos(omega[i * K + k] * t + phase[i * K + k])
        y[i] = x[i] + amp[i] * s
'''


def noisy_output(offset: int, channels: int, components: int) -> str:
    """The ``output`` kernel of a noisy plant: y = x + n(t) (see :mod:`balsi.models.noise`).

    With ``i`` a channel (a state), n_i(t) = A_i Σ_k cos(ω_ik t + φ_ik); the kernel reads
    ``p[offset:] = [A (channels), ω (channels × components), φ (channels × components)]``.

    Parameters
    ----------
    offset : int
        Where the noise's entries start in ``p`` (after the plant's own).
    channels : int
        Number of noisy outputs (the plant's state size).
    components : int
        Cosines per channel.

    Returns
    -------
    str
        ``"module:output"`` in a generated module.

    Examples
    --------
    >>> from balsi.core.kernels import resolve
    >>> out = resolve(noisy_output(0, 1, 2))
    >>> y = np.empty(1)
    >>> out(0.0, np.array([1.0]), np.zeros(0), np.array([0.5, 1.0, 2.0, 0.0, np.pi]), y)
    >>> y.tolist()
    [1.0]
    """
    for value, label, least in ((offset, "offset", 0), (channels, "channels", 1), (components, "components", 1)):
        if isinstance(value, bool) or not isinstance(value, int) or value < least:
            raise InvalidArgumentError(f"{label} must be an int >= {least}, got {value!r}")
    source = _NOISE_SOURCE.format(offset=offset, channels=channels, k=components)
    return kernel_module(source, "noisy_output") + ":output"
