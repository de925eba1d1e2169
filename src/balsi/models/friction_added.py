"""Joint friction and armature added around a plain :class:`EulerLagrangeModel` subclass.

A model written as Python methods (``_mass_matrix``, ``_coriolis_matrix``, ``_gravity``,
``_momentum_regressor``, ``_momentum_rate_regressor``) gets the terms of
:mod:`balsi.models.friction` from :meth:`EulerLagrangeModel.with_friction`: a copy of the
model whose class puts :class:`_AddedTerms` in front of the model's own. Every method the
plant, the controller and the identifier call then reads the model's own methods on θ's first
``n_rigid`` entries and adds the terms (the friction torque from the one formula,
:func:`balsi.models.friction_equations.joint_friction`). The model's own compiled kernels do
not know the terms, so such a model runs on the Python path: its ``active_model_kernel()`` is
None and its ``model_kernel()`` refuses. For instance:

>>> import numpy as np
>>> from balsi.models import EulerLagrangeModel
>>> class Wheel(EulerLagrangeModel):
...     n_dof, parameter_names = 1, ("J",)
...     def base_parameters(self): return np.array([0.5])
...     def _mass_matrix(self, q, th): return np.array([[th[0]]])
...     def _coriolis_matrix(self, q, qd, th): return np.zeros((1, 1))
...     def _gravity(self, q, th): return np.zeros(1)
...     def _momentum_regressor(self, q, qd): return np.array([[qd[0]]])
...     def _momentum_rate_regressor(self, q, qd): return np.zeros((1, 1))
>>> w = Wheel().with_friction(friction={"joint1": {"viscous": 0.2}}, armature={"joint1": 0.1})
>>> w.parameter_names, w.describe_base()
(('J', 'joint1_fv'), {'J': 'J + joint1_ia', 'joint1_fv': 'joint1_fv'})
>>> w.inverse_dynamics([0.0], [1.0], [2.0]).round(12).tolist()
[1.4]
"""

from __future__ import annotations

from typing import Any

import numpy as np

from ..core.errors import InvalidArgumentError
from .friction import COULOMB_VELOCITY, FrictionLayout, JointTable, friction_terms, regroup
from .friction_equations import joint_friction

__all__ = ["add_friction", "joint_names_of"]

_MIXED: dict[type, type] = {}


def joint_names_of(model: Any) -> tuple[str, ...]:
    """The model's joint names: its ``joint_names``, or ``joint1`` .. ``jointN``.

    Examples
    --------
    >>> from balsi.models import TwoLinkArm
    >>> joint_names_of(TwoLinkArm())
    ('joint1', 'joint2')
    """
    return tuple(model.joint_names) or tuple(f"joint{i + 1}" for i in range(model.n_dof))


class _AddedTerms:
    """The methods of a plain model with friction and armature (put before the model's class).

    The instance carries ``_plain`` (the model without the terms), ``_layout`` (a
    :class:`~balsi.models.friction.FrictionLayout`), the settings, and the instance's own
    ``parameter_names``.
    """

    _plain: Any
    _layout: FrictionLayout
    _settings: tuple[Any, Any, float]
    n_dof: int
    parameter_names: tuple[str, ...]

    # -- what the model is ---------------------------------------------------------------

    def __reduce__(self) -> tuple[Any, ...]:  # the class is made at run time: rebuild it
        return add_friction, (self._plain, *self._settings)

    def __eq__(self, other: object) -> bool:
        return (type(other) is type(self) and self._plain == other._plain
                and self._settings == other._settings)

    def __hash__(self) -> int:
        return hash((self._plain, self._settings))

    def __repr__(self) -> str:
        friction, armature, vc = self._settings
        return f"{self._plain!r}.with_friction(friction={friction!r}, armature={armature!r}, coulomb_velocity={vc!r})"

    @property
    def friction(self) -> JointTable | None:
        """The friction setting, ``{joint: {"viscous": f_v, "coulomb": f_c}}``."""
        return self._settings[0]

    @property
    def armature(self) -> JointTable | None:
        """The armature setting, ``{joint: i_a}``."""
        return self._settings[1]

    @property
    def coulomb_velocity(self) -> float:
        """v_c of the Coulomb term's s(v) = tanh(v / v_c)."""
        return self._settings[2]

    @property
    def joint_terms(self) -> FrictionLayout:
        """Where the friction and armature terms sit in θ."""
        return self._layout

    def describe_base(self) -> dict[str, str]:
        """Each entry of θ as a combination of the model's own parameters and the terms."""
        return self._layout.describe()

    def base_parameters(self) -> np.ndarray:
        """The true θ: the model's own, regrouped with the terms' values, then the kept terms."""
        return self._layout.theta(self._plain.base_parameters())

    # -- the terms -------------------------------------------------------------------------

    def _own(self, theta: Any) -> np.ndarray:
        return np.asarray(theta, dtype=float)[: self._layout.n_rigid]

    def _add_armature(self, m: np.ndarray, theta: Any) -> np.ndarray:
        m = np.array(m, dtype=float)
        for j, k in self._layout.kept("ia"):
            m[j, j] += theta[k]
        return m

    def _add_friction(self, b: np.ndarray, qd: Any, theta: Any) -> np.ndarray:
        """b + F_v q̇ + F_c s(q̇), per joint from :func:`joint_friction`."""
        b = np.array(b, dtype=float)
        fv, fc = dict(self._layout.kept("fv")), dict(self._layout.kept("fc"))
        vc, y = [self._settings[2]], [0.0, 0.0]
        for j in sorted(set(fv) | set(fc)):
            f = [float(theta[fv[j]]) if j in fv else 0.0, float(theta[fc[j]]) if j in fc else 0.0]
            joint_friction([float(qd[j])], f, vc, y)
            b[j] += y[1]
        return b

    def _term_columns(self, qd: Any) -> list[tuple[int, np.ndarray]]:
        """``(θ index, column of [[Y_M], [−Y_CG]])`` of each kept term."""
        cols = self._layout.terms.columns(qd)
        return [(k, cols[:, i]) for i, k in enumerate(self._layout.index) if k >= 0]

    # -- the model's methods, around the subclass's own --------------------------------------

    def _mass_matrix(self, q: np.ndarray, theta: np.ndarray) -> np.ndarray:
        return self._add_armature(self._plain._mass_matrix(q, self._own(theta)), theta)

    def _coriolis_matrix(self, q: np.ndarray, qd: np.ndarray, theta: np.ndarray) -> np.ndarray:
        return np.asarray(self._plain._coriolis_matrix(q, qd, self._own(theta)), dtype=float)

    def _gravity(self, q: np.ndarray, theta: np.ndarray) -> np.ndarray:
        return np.asarray(self._plain._gravity(q, self._own(theta)), dtype=float)

    def _potential_energy(self, q: np.ndarray, theta: np.ndarray) -> float:
        return float(self._plain._potential_energy(q, self._own(theta)))

    def _momentum_regressor(self, q: np.ndarray, qd: np.ndarray) -> np.ndarray:
        n = self.n_dof
        return self._momentum_equation(q, qd, np.zeros(n))[:n, :-1]

    def _momentum_rate_regressor(self, q: np.ndarray, qd: np.ndarray) -> np.ndarray:
        n = self.n_dof
        return -self._momentum_equation(q, qd, np.zeros(n))[n:, :-1]

    def _momentum_equation(self, q: np.ndarray, qd: np.ndarray, tau: np.ndarray) -> np.ndarray:
        p0, p = self._layout.n_rigid, len(self.parameter_names)
        own = np.asarray(self._plain._momentum_equation(q, qd, tau), dtype=float)
        w = np.zeros((2 * self.n_dof, p + 1))
        w[:, :p0], w[:, p] = own[:, :p0], own[:, p0]
        for k, col in self._term_columns(qd):
            w[:, k] = col
        return w

    def _mass_and_bias(self, q: np.ndarray, qd: np.ndarray, theta: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        m, b = self._plain._mass_and_bias(q, qd, self._own(theta))
        return self._add_armature(m, theta), self._add_friction(b, qd, theta)

    def _forward_dynamics(self, q: np.ndarray, qd: np.ndarray, tau: np.ndarray, theta: np.ndarray) -> np.ndarray:
        m, b = self._mass_and_bias(q, qd, theta)
        return np.linalg.solve(m, np.asarray(tau, dtype=float) - b)

    def _state_derivative(self, x: np.ndarray, tau: np.ndarray, theta: np.ndarray) -> np.ndarray:
        n = self.n_dof
        return np.concatenate((x[n:], self._forward_dynamics(x[:n], x[n:], tau, theta)))

    def _computed_torque(self, q: Any, qd: Any, v: Any, theta: Any) -> Any:
        m, b = self._mass_and_bias(np.asarray(q, float), np.asarray(qd, float), np.asarray(theta, float))
        return m @ np.asarray(v, float) + b

    def inverse_dynamics_regressor(self, q: Any, qd: Any, v: Any, a: Any) -> np.ndarray:
        """Y(q, q̇, v, a), with (M + I_a) a + C v + G + F_v q̇ + F_c s(q̇) = Y θ.

        The model's own columns are M, C and G at the unit vectors of its parameters (they are
        linear in θ); a kept armature adds a_j, a viscous term q̇_j, a Coulomb term s(q̇_j), in row j.
        """
        q, qd, v, a = (np.asarray(x, dtype=float) for x in (q, qd, v, a))
        p0, n = self._layout.n_rigid, self.n_dof
        y = np.zeros((n, len(self.parameter_names)))
        for k, e in enumerate(np.eye(p0)):
            y[:, k] = (self._plain._mass_matrix(q, e) @ a
                       + self._plain._coriolis_matrix(q, qd, e) @ v + self._plain._gravity(q, e))
        cols = self._layout.terms.columns(qd)
        for i, (t, k) in enumerate(zip(self._layout.terms.terms, self._layout.index)):
            if k >= 0:
                y[t.joint, k] = a[t.joint] if t.kind == "ia" else cols[n + t.joint, i]
        return y

    _regressor = inverse_dynamics_regressor

    # -- no compiled kernels: the model's own lack the terms --------------------------------

    def model_kernel(self) -> Any:
        """None, or an error when the model has kernels: they do not have the terms."""
        if self._plain.model_kernel() is None:
            return None
        raise InvalidArgumentError(
            f"{type(self).__name__}.model_kernel: the model's compiled kernels do not have the friction and "
            f"armature terms {list(self._layout.terms.names)}; run it on the Python path "
            "(active_model_kernel() is None for it)"
        )

    def active_model_kernel(self) -> None:
        """None: the blocks built from this model run in Python."""
        return None


def _mixed_class(cls: type) -> type:
    mixed = _MIXED.get(cls)
    if mixed is None:
        mixed = _MIXED[cls] = type(cls.__name__, (_AddedTerms, cls), {"__module__": cls.__module__,
                                                                      "__qualname__": cls.__qualname__,
                                                                      "__doc__": cls.__doc__})
    return mixed


def add_friction(model: Any, friction: Any = None, armature: Any = None,
                 coulomb_velocity: Any = COULOMB_VELOCITY) -> Any:
    """``model`` with the friction and armature terms (see :meth:`EulerLagrangeModel.with_friction`).

    Parameters
    ----------
    model : EulerLagrangeModel
        A plain model (one without terms of its own).
    friction, armature, coulomb_velocity
        As :func:`balsi.models.friction.friction_terms` takes them.

    Returns
    -------
    EulerLagrangeModel
        The model itself when no term is given, else a copy with the terms.

    Examples
    --------
    >>> import numpy as np
    >>> from balsi.models import EulerLagrangeModel
    >>> class Slider(EulerLagrangeModel):
    ...     n_dof, parameter_names, joint_names = 1, ("m",), ("rail",)
    ...     def base_parameters(self): return np.array([2.0])
    ...     def _mass_matrix(self, q, th): return np.array([[th[0]]])
    ...     def _coriolis_matrix(self, q, qd, th): return np.zeros((1, 1))
    ...     def _gravity(self, q, th): return np.zeros(1)
    ...     def _momentum_regressor(self, q, qd): return np.array([[qd[0]]])
    ...     def _momentum_rate_regressor(self, q, qd): return np.zeros((1, 1))
    >>> s = add_friction(Slider(), {"rail": {"coulomb": 0.1}})
    >>> s.parameter_names, s.momentum_rate_regressor([0.0], [1.0]).tolist()
    (('m', 'rail_fc'), [[0.0, -1.0]])
    """
    where = type(model).__name__
    terms = friction_terms(joint_names_of(model), friction, armature, where, coulomb_velocity)
    if not terms.terms:
        return model
    own = tuple(model.parameter_names)
    n = model.n_dof

    def rows(q: np.ndarray, qd: np.ndarray) -> np.ndarray:
        return np.asarray(model._momentum_equation(q, qd, np.zeros(n)), dtype=float)[:, : len(own)]

    layout = regroup(terms, own, rows)
    if not hasattr(model, "__dict__"):
        raise InvalidArgumentError(f"{where}.with_friction: expected a model with an instance __dict__, "
                                   "got one with __slots__ only")
    out: Any = object.__new__(_mixed_class(type(model)))
    out.__dict__.update(model.__dict__)
    settings = (None if friction is None else JointTable(friction), None if armature is None else JointTable(armature),
                terms.coulomb_velocity)
    for name, value in (("_plain", model), ("_layout", layout), ("_settings", settings),
                        ("parameter_names", own + layout.names)):
        object.__setattr__(out, name, value)  # a frozen dataclass's copy too
    return out
