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

from ..core.equations import compiled, compiled_name
from ..core.errors import InvalidArgumentError
from ..core.kernels import check_function_name, kernel_module

__all__ = [
    "ModelKernel",
    "plant_derivative",
    "noisy_output",
    "solve_small",
    "equations_kernel",
    "friction_kernel",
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
    # The name only, made once per process (compiled_name): the module is imported where it is resolved.
    name = compiled_name(tuple(module.FUNCTIONS), equations.rpartition(".")[2])
    return ModelKernel(
        mass_and_bias=f"{name}:mass_and_bias_kernel",
        momentum_equation=f"{name}:momentum_equation_kernel",
        regressor=f"{name}:regressor_kernel",
        constants=constants,
    )


_FRICTION_SOURCE = '''\
"""Generated by balsi.models.kernels.friction_kernel: a model's equations plus joint friction."""
import numba

from balsi.core.scratch_kernels import stack_matrix, stack_vector
from {base} import mass_and_bias_kernel as base_mass_and_bias
from {base} import momentum_equation_kernel as base_momentum_equation
from {base} import regressor_kernel as base_regressor
from {terms} import joint_friction_kernel as joint_friction

N, P0, P, NC0 = {n}, {p0}, {p}, {nc0}


@numba.njit(cache=True, inline="always")
def _joint(qd, theta, c, j, kv, kc, y):
    # y = [s(qd_j), f_v qd_j + f_c s(qd_j)]; c[NC0] = v_c; an index < 0: no such term.
    f = stack_vector(2)
    f[0] = theta[kv] if kv >= 0 else 0.0
    f[1] = theta[kc] if kc >= 0 else 0.0
    joint_friction(qd[j:j + 1], f, c[NC0:NC0 + 1], y)


@numba.njit(cache=True, inline="always")
def mass_and_bias_kernel(q, qd, theta, c, M, b):
    base_mass_and_bias(q, qd, theta[:P0], c[:NC0], M, b)
    y = stack_vector(2)
{mass_lines}


@numba.njit(cache=True, inline="always")
def momentum_equation_kernel(q, qd, tau, c, W):
    W0 = stack_matrix({n2}, {p0p1})
    base_momentum_equation(q, qd, tau, c[:NC0], W0)
    zero = stack_vector(P)
    for i in range(P):
        zero[i] = 0.0
    y = stack_vector(2)
    for i in range(2 * N):
        for k in range(P0):
            W[i, k] = W0[i, k]
        for k in range(P0, P):
            W[i, k] = 0.0
        W[i, P] = W0[i, P0]
{momentum_lines}


@numba.njit(cache=True, inline="always")
def regressor_kernel(q, qd, v, a, c, Y):
    Y0 = stack_matrix({n}, {p0})
    base_regressor(q, qd, v, a, c[:NC0], Y0)
    zero = stack_vector(P)
    for i in range(P):
        zero[i] = 0.0
    y = stack_vector(2)
    for i in range(N):
        for k in range(P0):
            Y[i, k] = Y0[i, k]
        for k in range(P0, P):
            Y[i, k] = 0.0
{regressor_lines}
'''


def friction_kernel(equations: str, layout: Any, n_dof: int, constants: Any) -> ModelKernel:
    """The :class:`ModelKernel` of an equations module with friction terms added.

    The generated kernels call the equations' own (on θ's first ``layout.n_rigid`` entries
    and the constants but the last) and add what :mod:`balsi.models.friction` states: the
    armatures on M's diagonal and as Y_M columns, the friction torque of
    :func:`~balsi.models.friction_equations.joint_friction` in the bias and its columns in
    −Y_CG, the same terms in the regressor. Which θ entry holds which term is a literal of
    the source.

    Parameters
    ----------
    equations : str
        Dotted name of the model's equations module.
    layout : FrictionLayout
        Where the terms sit in θ.
    n_dof : int
        Number of joints.
    constants : array_like
        ``c``: the equations' constants followed by v_c.

    Returns
    -------
    ModelKernel
    """
    base = equations_kernel(equations).mass_and_bias.partition(":")[0]
    terms = compiled(importlib.import_module("balsi.models.friction_equations").FUNCTIONS, "friction_equations")
    p0 = layout.n_rigid
    p = p0 + len(layout.names)
    fv, fc = dict(layout.kept("fv")), dict(layout.kept("fc"))
    rates = [(j, fv.get(j, -1), fc.get(j, -1)) for j in sorted(set(fv) | set(fc))]
    ind = "    "
    mass = [f"{ind}M[{j}, {j}] += theta[{k}]" for j, k in layout.kept("ia")]
    mass += [f"{ind}_joint(qd, theta, c, {j}, {kv}, {kc}, y)\n{ind}b[{j}] += y[1]" for j, kv, kc in rates]
    mom = [f"{ind}W[{j}, {k}] = qd[{j}]" for j, k in layout.kept("ia")]
    reg = [f"{ind}Y[{j}, {k}] = a[{j}]" for j, k in layout.kept("ia")]
    for j, kv, kc in rates:
        if kv >= 0:
            mom.append(f"{ind}W[{n_dof + j}, {kv}] = qd[{j}]")
            reg.append(f"{ind}Y[{j}, {kv}] = qd[{j}]")
        if kc >= 0:
            mom.append(f"{ind}_joint(qd, zero, c, {j}, -1, -1, y)\n{ind}W[{n_dof + j}, {kc}] = y[0]")
            reg.append(f"{ind}_joint(qd, zero, c, {j}, -1, -1, y)\n{ind}Y[{j}, {kc}] = y[0]")
    c = np.asarray(constants, dtype=float)
    source = _FRICTION_SOURCE.format(
        base=base, terms=terms.__name__, n=n_dof, n2=2 * n_dof, p0=p0, p0p1=p0 + 1, p=p, nc0=c.size - 1,
        mass_lines="\n".join(mass) or f"{ind}pass", momentum_lines="\n".join(mom) or f"{ind}pass",
        regressor_lines="\n".join(reg) or f"{ind}pass",
    )
    name = kernel_module(source, "friction_model")
    return ModelKernel(
        mass_and_bias=f"{name}:mass_and_bias_kernel",
        momentum_equation=f"{name}:momentum_equation_kernel",
        regressor=f"{name}:regressor_kernel",
        constants=c,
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
