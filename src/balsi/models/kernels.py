"""Compiled kernels of the Euler–Lagrange models and of the plant blocks built from them.

A model opts in to the compiled backend through
:meth:`~balsi.models.EulerLagrangeModel.model_kernel`, which returns a
:class:`ModelKernel`: the names of numba functions computing the model's
``_mass_and_bias`` and ``_momentum_equation``, and the model's own constants (gravity
sign, ...; never θ, which is runtime data). A :class:`~balsi.models.described.DescribedModel`
gets them from its equations (:func:`equations_kernel`): the same Python functions its
methods call, compiled; nothing here restates a model's mathematics::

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
import importlib
from typing import Any

import numba
import numpy as np

from ..core.equations import compiled
from ..core.errors import InvalidArgumentError
from ..core.kernels import check_function_name, kernel_module

__all__ = [
    "ModelKernel",
    "plant_derivative",
    "noisy_output",
    "solve_small",
    "equations_kernel",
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


# -- models described by equations ---------------------------------------------------


def equations_kernel(equations: str, constants: Any = ()) -> ModelKernel:
    """The :class:`ModelKernel` of a module of equations (see :mod:`balsi.models.described`).

    The module's functions are compiled as they are (:func:`balsi.core.equations.compiled`);
    the kernels are their ``*_kernel`` forms, which zero the outputs first.

    Parameters
    ----------
    equations : str
        Dotted name of the equations module.
    constants : array_like
        ``c``.

    Returns
    -------
    ModelKernel

    Examples
    --------
    >>> equations_kernel("balsi.models.pendulum_equations").regressor.endswith(":regressor_kernel")
    True
    """
    if not isinstance(equations, str):
        raise InvalidArgumentError(f"equations must be a module name, got {type(equations).__name__}")
    try:
        module = importlib.import_module(equations)
    except ImportError as exc:
        raise InvalidArgumentError(f"equations: module {equations!r} cannot be imported: {exc}") from exc
    stem = equations.rpartition(".")[2]
    name = compiled(module.FUNCTIONS, stem).__name__
    return ModelKernel(
        mass_and_bias=f"{name}:mass_and_bias_kernel",
        momentum_equation=f"{name}:momentum_equation_kernel",
        regressor=f"{name}:regressor_kernel",
        constants=constants,
    )


def _builtin(equations: str, function: str) -> Any:
    return getattr(compiled(importlib.import_module(equations).FUNCTIONS, equations.rpartition(".")[2]), function)


#: The built-in models' kernels by their historical names (compiled from their equations).
two_link_mass_and_bias = _builtin("balsi.models.two_link_equations", "mass_and_bias_kernel")
two_link_momentum_equation = _builtin("balsi.models.two_link_equations", "momentum_equation_kernel")
two_link_regressor = _builtin("balsi.models.two_link_equations", "regressor_kernel")
pendulum_mass_and_bias = _builtin("balsi.models.pendulum_equations", "mass_and_bias_kernel")
pendulum_momentum_equation = _builtin("balsi.models.pendulum_equations", "momentum_equation_kernel")
pendulum_regressor = _builtin("balsi.models.pendulum_equations", "regressor_kernel")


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
