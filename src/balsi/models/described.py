"""Euler–Lagrange models whose mathematics is a module of equations, stated once.

A :class:`DescribedModel` names a module written in balsi's scalar subset
(:mod:`balsi.core.equations`) that defines ``base_parameters(p, theta)``,
``mass_and_bias(q, qd, theta, c, M, b)``, ``momentum_equation(q, qd, tau, c, W)``,
``regressor(q, qd, v, a, c, Y)``, ``potential_energy(q, theta, c)``, ``PHYSICAL`` (the
names of the model's fields ``base_parameters`` reads), ``CONSTANTS`` (the fields that
make up ``c``) and ``FUNCTIONS`` (all of them, for the compiled and C forms). Every Python
method of the model is computed from those functions, the compiled backend runs the same
functions under numba (:meth:`DescribedModel.model_kernel`), and C for an FMU is
translated from them (:func:`balsi.core.equations_c.c_source`). ``c`` is the model's own
constants (:meth:`DescribedModel.constants`), never θ. An FMU's C reads the same names
(:mod:`balsi.fmi.equations`).
"""

from __future__ import annotations

import importlib
import sys
from collections import defaultdict
from types import ModuleType
from typing import TYPE_CHECKING, Any, ClassVar

import numpy as np

from .euler_lagrange import EulerLagrangeModel

if TYPE_CHECKING:
    from .kernels import ModelKernel

__all__ = ["DescribedModel", "solve_dict"]


def solve_dict(m: Any, r: list[float]) -> list[float]:
    """Solve M x = r for M given as ``m[i, j]`` (a mapping with zeros for absent entries).

    One and two unknowns in closed form (as the compiled ``solve_small``), more by LU.

    Examples
    --------
    >>> solve_dict({(0, 0): 2.0, (0, 1): 1.0, (1, 0): 1.0, (1, 1): 3.0}, [3.0, 4.0])
    [1.0, 1.0]
    """
    n = len(r)
    if n == 1:
        return [r[0] / m[0, 0]]
    if n == 2:
        m11, m12, m21, m22 = m[0, 0], m[0, 1], m[1, 0], m[1, 1]
        det = m11 * m22 - m12 * m21
        return [(m22 * r[0] - m12 * r[1]) / det, (m11 * r[1] - m21 * r[0]) / det]
    a = np.array([[m.get((i, j), 0.0) for j in range(n)] for i in range(n)])
    return np.linalg.solve(a, np.array(r)).tolist()


class DescribedModel(EulerLagrangeModel):
    """An :class:`EulerLagrangeModel` computed from a module of equations.

    Subclasses set :attr:`equations` (the module's name) besides ``n_dof`` and
    ``parameter_names``, and have the fields the module's ``PHYSICAL`` and ``CONSTANTS`` name.

    Examples
    --------
    >>> from balsi.models import Pendulum
    >>> Pendulum().equations
    'balsi.models.pendulum_equations'
    >>> Pendulum().momentum_regressor([0.0], [2.0]).tolist()
    [[2.0, 0.0]]
    """

    #: Dotted name of the equations module.
    equations: ClassVar[str] = ""

    @property
    def _eq(self) -> ModuleType:
        return sys.modules.get(self.equations) or importlib.import_module(self.equations)

    def constants(self) -> list[float]:
        """``c``: the fields the equations' ``CONSTANTS`` name, as floats.

        Examples
        --------
        >>> from balsi.models import TwoLinkArm
        >>> TwoLinkArm(gravity_sign=1).constants()
        [1.0]
        """
        return [float(getattr(self, k)) for k in self._eq.CONSTANTS]

    def base_parameters(self) -> np.ndarray:
        """The true θ, from the fields named by the equations' ``PHYSICAL``."""
        eq = self._eq
        theta = np.zeros(self.n_params)
        eq.base_parameters([float(getattr(self, k)) for k in eq.PHYSICAL], theta)
        return theta

    # -- the model's matrices -----------------------------------------------------------

    def _mass_and_bias(self, q: np.ndarray, qd: np.ndarray, theta: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        n = self.n_dof
        m, b = np.zeros((n, n)), np.zeros(n)
        self._eq.mass_and_bias(q.tolist(), qd.tolist(), np.asarray(theta, float).tolist(), self.constants(), m, b)
        return m, b

    def _mass_matrix(self, q: np.ndarray, theta: np.ndarray) -> np.ndarray:
        return self._mass_and_bias(q, np.zeros(self.n_dof), theta)[0]

    def _gravity(self, q: np.ndarray, theta: np.ndarray) -> np.ndarray:
        return self._mass_and_bias(q, np.zeros(self.n_dof), theta)[1]

    def _regressor(self, q: Any, qd: Any, v: Any, a: Any) -> np.ndarray:
        y = np.zeros((self.n_dof, self.n_params))
        self._eq.regressor(list(q), list(qd), list(v), list(a), self.constants(), y)
        return y

    def _coriolis_matrix(self, q: np.ndarray, qd: np.ndarray, theta: np.ndarray) -> np.ndarray:
        # Y(q, q̇, v, 0) θ = C(q, q̇) v + G(q) is linear in v: column j is C e_j.
        n = self.n_dof
        zero = [0.0] * n
        g = self._regressor(q, qd, zero, zero) @ theta
        return np.column_stack([self._regressor(q, qd, np.eye(n)[j], zero) @ theta - g for j in range(n)])

    def _momentum_regressor(self, q: np.ndarray, qd: np.ndarray) -> np.ndarray:
        n, p = self.n_dof, self.n_params
        return self._momentum_equation(q, qd, np.zeros(n))[:n, :p]

    def _momentum_rate_regressor(self, q: np.ndarray, qd: np.ndarray) -> np.ndarray:
        n, p = self.n_dof, self.n_params
        return -self._momentum_equation(q, qd, np.zeros(n))[n:, :p]

    def _potential_energy(self, q: np.ndarray, theta: np.ndarray) -> float:
        return float(self._eq.potential_energy(q.tolist(), np.asarray(theta, float).tolist(), self.constants()))

    # -- hot paths: lists in, a dict and a list out (cheaper than numpy entries) ----------

    def _scalar_mass_and_bias(self, q: list[float], qd: list[float], theta: list[float]) -> tuple[Any, list[float]]:
        m: defaultdict[tuple[int, int], float] = defaultdict(float)
        b = [0.0] * self.n_dof
        self._eq.mass_and_bias(q, qd, theta, self.constants(), m, b)
        return m, b

    def _state_derivative(self, x: np.ndarray, tau: np.ndarray, theta: np.ndarray) -> np.ndarray:
        n = self.n_dof
        xs = x.tolist()
        m, b = self._scalar_mass_and_bias(xs[:n], xs[n:], theta.tolist())
        acc = solve_dict(m, [t - bi for t, bi in zip(tau.tolist(), b, strict=True)])
        return np.array(xs[n:] + acc)

    def _forward_dynamics(self, q: np.ndarray, qd: np.ndarray, tau: np.ndarray, theta: np.ndarray) -> np.ndarray:
        return self._state_derivative(np.concatenate((q, qd)), tau, theta)[self.n_dof:]

    def _computed_torque(self, q: Any, qd: Any, v: Any, theta: Any) -> Any:
        n = self.n_dof
        m, b = self._scalar_mass_and_bias(list(q), list(qd), list(theta))
        return [sum(m[i, j] * v[j] for j in range(n)) + b[i] for i in range(n)]

    def _momentum_equation(self, q: np.ndarray, qd: np.ndarray, tau: np.ndarray) -> np.ndarray:
        w = np.zeros((2 * self.n_dof, self.n_params + 1))
        self._eq.momentum_equation(q.tolist(), qd.tolist(), tau.tolist(), self.constants(), w)
        return w

    # -- the compiled path --------------------------------------------------------------

    def model_kernel(self) -> ModelKernel:
        """The equations under numba (:func:`balsi.models.kernels.equations_kernel`).

        Examples
        --------
        >>> from balsi.models import TwoLinkArm
        >>> TwoLinkArm().model_kernel().mass_and_bias.endswith(":mass_and_bias_kernel")
        True
        """
        from .kernels import equations_kernel

        return equations_kernel(self.equations, self.constants())
