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

Joint friction and armature (:mod:`balsi.models.friction`) are added to whatever the equations
compute, for every subclass: the fields ``friction``, ``armature`` and ``coulomb_velocity``
(keyword-only on the built-in models) append the terms' parameters to θ, and the Python path
(:class:`_FrictionForms`) and the compiled kernels (:func:`balsi.models.kernels.friction_kernel`)
add the terms to the equations' M, bias, momentum equation and regressor.
"""

from __future__ import annotations

import functools
import importlib
from types import ModuleType
from typing import TYPE_CHECKING, Any, ClassVar

import numpy as np

from ..core.equations import flat_form, parse
from ..core.errors import InvalidArgumentError
from .euler_lagrange import EulerLagrangeModel
from .friction import COULOMB_VELOCITY, FrictionLayout, JointTable, friction_terms, regroup
from .friction_equations import joint_friction

if TYPE_CHECKING:
    from .kernels import ModelKernel

__all__ = ["DescribedModel"]

def _floats(x: Any) -> list[float]:
    return x.tolist() if isinstance(x, np.ndarray) else [float(v) for v in x]


class _Forms:
    """The Python path's callables of one equations module: ``name(*inputs)`` returns the
    outputs' entries as one flat tuple (the flat form when the function has one)."""

    def __init__(self, module: ModuleType) -> None:
        self.module = module
        self.known = [f.__name__ for f in module.FUNCTIONS]
        self.mass_and_bias = self._flat(module.mass_and_bias)
        self.momentum_equation = self._flat(module.momentum_equation)
        self.write_momentum = module.momentum_equation  # into a zeroed array
        self.regressor = self._flat(module.regressor)

    def _flat(self, fn: Any) -> Any:
        flat = flat_form(fn, self.known)
        if flat is not None:
            return flat
        parsed = parse(fn, self.known)
        shapes = [parsed.shapes[o] for o in parsed.outputs]

        def through_outputs(*inputs: Any) -> tuple[float, ...]:
            arrays = [np.zeros(shape) for shape in shapes]
            fn(*inputs, *arrays)
            return tuple(np.concatenate([a.ravel() for a in arrays]).tolist())

        return through_outputs


_FORMS: dict[str, _Forms] = {}


def _forms(name: str) -> _Forms:
    forms = _FORMS.get(name)
    if forms is None:
        forms = _FORMS[name] = _Forms(importlib.import_module(name))
    return forms


class _ClassForms:
    """``cls._forms`` (and ``cls._fm``): the first access puts the class's :class:`_Forms` on
    the class itself, so the hot paths find it with one attribute lookup (and it is never
    pickled). A model with friction has its own ``_fm`` (an instance attribute wins)."""

    def __init__(self, name: str) -> None:
        self.name = name

    def __get__(self, obj: Any, cls: type) -> _Forms:
        forms = _forms(cls.equations)  # type: ignore[attr-defined]
        setattr(cls, self.name, forms)
        return forms


class _FrictionForms:
    """The Python path's forms of a model with friction: the equations' forms on θ's first
    ``n_rigid`` entries, plus the terms of :mod:`balsi.models.friction` (same signatures as
    :class:`_Forms`; ``c`` ends with v_c)."""

    def __init__(self, equations: str, layout: FrictionLayout, n: int, n_params: int) -> None:
        self.args = (equations, layout, n, n_params)  # what pickling rebuilds it from (not the module)
        self.base, self.n, self.p, self.p0 = _forms(equations), n, n_params, layout.n_rigid
        self.ia = layout.kept("ia")
        fv, fc = dict(layout.kept("fv")), dict(layout.kept("fc"))
        self.rates = [(j, fv.get(j, -1), fc.get(j, -1)) for j in sorted(set(fv) | set(fc))]
        self.vc = [layout.terms.coulomb_velocity]

    def __reduce__(self) -> tuple[Any, ...]:
        return _FrictionForms, self.args

    def _terms(self, qd: Any, theta: Any, j: int, kv: int, kc: int) -> list[float]:
        y = [0.0, 0.0]
        f = [theta[kv] if kv >= 0 else 0.0, theta[kc] if kc >= 0 else 0.0]
        joint_friction([qd[j]], f, self.vc, y)
        return y

    def mass_and_bias(self, q: Any, qd: Any, theta: Any, c: Any) -> tuple[float, ...]:
        n = self.n
        out = list(self.base.mass_and_bias(q, qd, theta[: self.p0], c))
        for j, k in self.ia:
            out[j * n + j] += theta[k]
        for j, kv, kc in self.rates:
            out[n * n + j] += self._terms(qd, theta, j, kv, kc)[1]
        return tuple(out)

    def write_momentum(self, q: Any, qd: Any, tau: Any, c: Any, W: np.ndarray) -> None:
        n, p0 = self.n, self.p0
        w0 = np.zeros((2 * n, p0 + 1))
        self.base.module.momentum_equation(q, qd, tau, c, w0)
        W[:, :p0] = w0[:, :p0]
        W[:, self.p] = w0[:, p0]
        for j, k in self.ia:
            W[j, k] = qd[j]
        for j, kv, kc in self.rates:  # the rows of −Y_CG: +q̇_j and +s(q̇_j)
            if kv >= 0:
                W[n + j, kv] = qd[j]
            if kc >= 0:
                W[n + j, kc] = self._terms(qd, [0.0] * self.p, j, -1, -1)[0]

    def regressor(self, q: Any, qd: Any, v: Any, a: Any, c: Any) -> tuple[float, ...]:
        n, p0, p = self.n, self.p0, self.p
        y = np.zeros((n, p))
        y[:, :p0] = np.reshape(self.base.regressor(q, qd, v, a, c), (n, p0))
        for j, k in self.ia:
            y[j, k] = a[j]
        for j, kv, kc in self.rates:
            if kv >= 0:
                y[j, kv] = qd[j]
            if kc >= 0:
                y[j, kc] = self._terms(qd, [0.0] * p, j, -1, -1)[0]
        return tuple(y.ravel().tolist())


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
    _forms: ClassVar[Any] = _ClassForms("_forms")
    _fm: ClassVar[Any] = _ClassForms("_fm")  # the forms the methods use: _forms, or a model's friction forms
    #: ``{joint: {"viscous": f_v, "coulomb": f_c}}`` (see :mod:`balsi.models.friction`).
    friction: Any = None
    #: ``{joint: i_a}``.
    armature: Any = None
    #: v_c of the Coulomb term's s(v) = tanh(v / v_c).
    coulomb_velocity: float = COULOMB_VELOCITY
    #: Where the friction terms sit in θ (None: the model has none).
    friction_layout: FrictionLayout | None = None

    def __init_subclass__(cls, **kwargs: Any) -> None:
        super().__init_subclass__(**kwargs)
        if "equations" in vars(cls):  # new equations: forget the forms a base class found
            cls._forms = _ClassForms("_forms")
            cls._fm = _ClassForms("_fm")

    def __post_init__(self) -> None:
        """Check the friction settings and append their parameters to θ (dataclass subclasses)."""
        if not self.joint_names:
            object.__setattr__(self, "joint_names", tuple(f"joint{i + 1}" for i in range(self.n_dof)))
        terms = friction_terms(self.joint_names, self.friction, self.armature, type(self).__name__,
                               self.coulomb_velocity)
        for name in ("friction", "armature"):
            if getattr(self, name) is not None:  # a frozen, hashable copy of the caller's mapping
                object.__setattr__(self, name, JointTable(getattr(self, name)))
        if not terms.terms:
            return
        own = type(self).parameter_names
        n, c = self.n_dof, self.constants()

        def rows(q: np.ndarray, qd: np.ndarray) -> np.ndarray:
            w = np.zeros((2 * n, len(own) + 1))
            self._forms.write_momentum(q.tolist(), qd.tolist(), [0.0] * n, c, w)
            return w[:, :-1]

        layout = regroup(terms, own, rows)
        set_ = object.__setattr__  # the built-in models are frozen dataclasses
        set_(self, "friction_layout", layout)
        set_(self, "parameter_names", tuple(own) + layout.names)
        set_(self, "_fm", _FrictionForms(type(self).equations, layout, n, len(own) + len(layout.names)))
        units = getattr(type(self), "parameter_units", None)
        if units is not None:
            set_(self, "parameter_units", {**units, **layout.units(self.prismatic_joints)})

    @property
    def _eq(self) -> ModuleType:
        return self._forms.module

    @functools.cached_property
    def _c(self) -> list[float]:
        """:meth:`constants`, computed once per model (the model is immutable; cached_property
        writes the instance's ``__dict__`` directly, which a frozen dataclass allows)."""
        return self.constants()

    def constants(self) -> list[float]:
        """``c``: the fields the equations' ``CONSTANTS`` name, as floats.

        Examples
        --------
        >>> from balsi.models import TwoLinkArm
        >>> TwoLinkArm(gravity_sign=1).constants()
        [1.0]
        """
        own = [float(getattr(self, k)) for k in self._eq.CONSTANTS]
        return own if self.friction_layout is None else own + [self.friction_layout.terms.coulomb_velocity]

    def base_parameters(self) -> np.ndarray:
        """The true θ, from the fields named by the equations' ``PHYSICAL`` (and the friction
        terms' values, regrouped: :meth:`describe_base`)."""
        self._check_attached()
        eq = self._eq
        theta = np.zeros(len(type(self).parameter_names))
        eq.base_parameters([float(getattr(self, k)) for k in eq.PHYSICAL], theta)
        return theta if self.friction_layout is None else self.friction_layout.theta(theta)

    def _check_attached(self) -> None:
        if self.friction_layout is None and (self.friction or self.armature):
            raise InvalidArgumentError(
                f"{type(self).__name__}: friction or armature is set but was never added to the model: its "
                "__post_init__ must call super().__post_init__() (DescribedModel's)"
            )

    def describe_base(self) -> dict[str, str]:
        """Each entry of θ as a combination of the equations' parameters and the friction terms.

        Examples
        --------
        >>> from balsi.models import Pendulum
        >>> Pendulum(armature={"joint1": 0.01}).describe_base()
        {'J': 'J + joint1_ia', 'mgl': 'mgl'}
        """
        if self.friction_layout is None:
            return {n: n for n in self.parameter_names}
        return self.friction_layout.describe()

    # -- the model's matrices, from the flat forms (lists in, one tuple out) -------------

    def _mass_and_bias(self, q: np.ndarray, qd: np.ndarray, theta: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        n = self.n_dof
        out = np.array(self._fm.mass_and_bias(_floats(q), _floats(qd), _floats(theta), self._c))
        return out[: n * n].reshape(n, n), out[n * n :]

    def _mass_matrix(self, q: np.ndarray, theta: np.ndarray) -> np.ndarray:
        return self._mass_and_bias(q, np.zeros(self.n_dof), theta)[0]

    def _gravity(self, q: np.ndarray, theta: np.ndarray) -> np.ndarray:
        return self._mass_and_bias(q, np.zeros(self.n_dof), theta)[1]

    def _regressor(self, q: Any, qd: Any, v: Any, a: Any) -> np.ndarray:
        """Y(q, q̇, v, a), with M(q) a + C(q, q̇) v + G(q) = Y θ."""
        y = self._fm.regressor(_floats(q), _floats(qd), _floats(v), _floats(a), self._c)
        return np.array(y).reshape(self.n_dof, self.n_params)

    def inverse_dynamics_regressor(self, q: Any, qd: Any, v: Any, a: Any) -> np.ndarray:
        """Y(q, q̇, v, a), with M(q) a + C(q, q̇) v + G(q) = Y θ: the ``regressor`` equation itself.

        Parameters
        ----------
        q, qd, v, a : array_like, shape (n_dof,)
            Joint positions, rates, the velocity C multiplies and the acceleration M multiplies.

        Returns
        -------
        ndarray, shape (n_dof, n_params)

        Examples
        --------
        >>> from balsi.models import Pendulum
        >>> p = Pendulum()
        >>> Y = p.inverse_dynamics_regressor([0.3], [0.0], [0.0], [2.0])
        >>> bool(np.allclose(Y @ p.base_parameters(), p.inverse_dynamics([0.3], [0.0], [2.0])))
        True
        """
        return self._regressor(q, qd, v, a)

    def _coriolis_matrix(self, q: np.ndarray, qd: np.ndarray, theta: np.ndarray) -> np.ndarray:
        # Y(q, q̇, v, 0) θ = C(q, q̇) v + G(q) is linear in v: column j is (Y(e_j) − Y(0)) θ.
        n = self.n_dof
        regressor, ql, qdl, c = self._fm.regressor, _floats(q), _floats(qd), self._c
        vs = [[0.0] * n] + np.eye(n).tolist()
        ys = np.array([regressor(ql, qdl, v, [0.0] * n, c) for v in vs]).reshape(n + 1, n, self.n_params)
        g = ys @ np.asarray(theta, float)
        return (g[1:] - g[0]).T

    def _momentum_regressor(self, q: np.ndarray, qd: np.ndarray) -> np.ndarray:
        n, p = self.n_dof, self.n_params
        return self._momentum_equation(q, qd, np.zeros(n))[:n, :p]

    def _momentum_rate_regressor(self, q: np.ndarray, qd: np.ndarray) -> np.ndarray:
        n, p = self.n_dof, self.n_params
        return -self._momentum_equation(q, qd, np.zeros(n))[n:, :p]

    def _potential_energy(self, q: np.ndarray, theta: np.ndarray) -> float:
        return float(self._eq.potential_energy(_floats(q), _floats(theta), self._c))

    # -- the blocks' hot paths ----------------------------------------------------------

    def _state_derivative(self, x: np.ndarray, tau: np.ndarray, theta: np.ndarray) -> np.ndarray:
        n = self.n_dof
        xs = x.tolist()
        if n == 2:  # Cramer's rule, unrolled (as the compiled solve_small): the plant's every call
            # q = xs whole: the equations read q[0] and q[1] only, and a slice costs more.
            m11, m12, m21, m22, b1, b2 = self._fm.mass_and_bias(xs, xs[2:], theta.tolist(), self._c)
            t1, t2 = tau.tolist()
            r1, r2 = t1 - b1, t2 - b2
            det = m11 * m22 - m12 * m21
            return np.array((xs[2], xs[3], (m22 * r1 - m12 * r2) / det, (m11 * r2 - m21 * r1) / det))
        mb = self._fm.mass_and_bias(xs[:n], xs[n:], theta.tolist(), self._c)
        t = tau.tolist()
        if n == 1:
            return np.array((xs[1], (t[0] - mb[1]) / mb[0]))
        m = np.array(mb[: n * n]).reshape(n, n)
        return np.concatenate((xs[n:], np.linalg.solve(m, np.array(t) - mb[n * n :])))

    def _forward_dynamics(self, q: np.ndarray, qd: np.ndarray, tau: np.ndarray, theta: np.ndarray) -> np.ndarray:
        return self._state_derivative(np.concatenate((q, qd)), tau, theta)[self.n_dof:]

    def _computed_torque(self, q: Any, qd: Any, v: Any, theta: Any) -> Any:
        n = self.n_dof
        mb = self._fm.mass_and_bias(q, qd, theta, self._c)  # sequences of floats
        if n == 2:  # unrolled: the controller's every call
            m11, m12, m21, m22, b1, b2 = mb
            v1, v2 = v
            return m11 * v1 + m12 * v2 + b1, m21 * v1 + m22 * v2 + b2
        return [sum([mb[i * n + j] * v[j] for j in range(n)]) + mb[n * n + i] for i in range(n)]

    def _momentum_equation(self, q: np.ndarray, qd: np.ndarray, tau: np.ndarray) -> np.ndarray:
        # Into a zeroed array: for W (mostly zeros) cheaper than building it from a flat tuple.
        w = np.zeros((2 * self.n_dof, self.n_params + 1))
        self._fm.write_momentum(q.tolist(), qd.tolist(), tau.tolist(), self._c, w)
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
        from .kernels import equations_kernel, friction_kernel

        self._check_attached()
        if self.friction_layout is not None:
            return friction_kernel(self.equations, self.friction_layout, self.n_dof, self.constants())
        return equations_kernel(self.equations, self.constants())
