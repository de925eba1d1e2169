"""The Euler–Lagrange model interface: M(q, θ) q̈ + C(q, q̇, θ) q̇ + G(q, θ) = τ.

M, C and G are linear in the base parameter vector θ, and C is chosen so that
Ṁ = C + Cᵀ. Then (docs/method.md, "the momentum form") the momentum M q̇ and the term Cᵀq̇ − G are linear in θ
too, with regressors Y_M and Y_CG:

    M(q) q̇ = Y_M(q, q̇) θ,        Cᵀ(q, q̇) q̇ − G(q) = Y_CG(q, q̇) θ,

which is what the identifier uses: d/dt(M q̇) = τ + Cᵀq̇ − G needs no acceleration.
"""

from __future__ import annotations

import dataclasses
from abc import ABC, abstractmethod
from collections.abc import Mapping
from typing import TYPE_CHECKING, Any

import numpy as np

from ..core.blocks import HybridIOSystem
from ..core.checks import as_vector
from ..core.errors import InvalidArgumentError
from ..core.kernels import BlockKernel
from .friction import COULOMB_VELOCITY

if TYPE_CHECKING:  # the kernels module imports numba: only the compiled backend loads it
    from .kernels import ModelKernel

__all__ = ["EulerLagrangeModel", "signal_names"]

#: The Python methods a ModelKernel mirrors: a subclass that overrides one of them below
#: the class giving the kernel has dynamics the kernel does not know.
_MIRRORED = (
    "_mass_matrix", "_coriolis_matrix", "_gravity", "_momentum_regressor", "_momentum_rate_regressor",
    "_mass_and_bias", "_forward_dynamics", "_state_derivative", "_computed_torque", "_momentum_equation",
    "_scalar_mass_and_bias", "_regressor",
)


def signal_names(n_dof: int) -> dict[str, list[str]]:
    """The standard signal names of an ``n_dof`` manipulator.

    Parameters
    ----------
    n_dof : int
        Number of joints.

    Returns
    -------
    dict
        ``q``, ``qd``, ``tau`` (joint angles, rates, torques), ``q_des``, ``qd_des``,
        ``qdd_des`` (reference) and ``e_q``, ``e_qd`` (tracking errors).

    Examples
    --------
    >>> signal_names(2)["qd"]
    ['qd1', 'qd2']
    """
    idx = range(1, n_dof + 1)
    return {
        "q": [f"q{i}" for i in idx],
        "qd": [f"qd{i}" for i in idx],
        "tau": [f"tau{i}" for i in idx],
        "q_des": [f"q{i}_des" for i in idx],
        "qd_des": [f"qd{i}_des" for i in idx],
        "qdd_des": [f"qdd{i}_des" for i in idx],
        "e_q": [f"e_q{i}" for i in idx],
        "e_qd": [f"e_qd{i}" for i in idx],
    }


class EulerLagrangeModel(ABC):
    """Base class of manipulator models linear in their base parameters.

    To define a model, subclass, set :attr:`n_dof` and :attr:`parameter_names`, and
    implement :meth:`base_parameters` and the five kernels ``_mass_matrix(q, theta)``,
    ``_coriolis_matrix(q, qd, theta)``, ``_gravity(q, theta)``,
    ``_momentum_regressor(q, qd)`` and ``_momentum_rate_regressor(q, qd)``. The kernels
    receive validated float arrays; the public methods validate, fill in the true θ
    when none is given and call them. Override ``_bias(q, qd, theta)`` (C q̇ + G) or
    ``_forward_dynamics`` only for speed. ``_potential_energy`` is optional, and so is
    :meth:`model_kernel` (compiled kernels for the compiled simulation backend). Joint
    friction and armature come from :meth:`with_friction` (a copy with the terms).

    Examples
    --------
    A pendulum with θ = [inertia about the pivot, m·g·l]:

    >>> import numpy as np
    >>> class Pendulum(EulerLagrangeModel):
    ...     n_dof, parameter_names = 1, ("J", "mgl")
    ...     def base_parameters(self): return np.array([0.5, 2.0])
    ...     def _mass_matrix(self, q, th): return np.array([[th[0]]])
    ...     def _coriolis_matrix(self, q, qd, th): return np.zeros((1, 1))
    ...     def _gravity(self, q, th): return np.array([th[1] * np.sin(q[0])])
    ...     def _momentum_regressor(self, q, qd): return np.array([[qd[0], 0.0]])
    ...     def _momentum_rate_regressor(self, q, qd): return np.array([[0.0, -np.sin(q[0])]])
    >>> Pendulum().mass_matrix([0.3])
    array([[0.5]])
    """

    #: Names of the entries of θ.
    parameter_names: tuple[str, ...] = ()
    #: Number of joints (the size of q).
    n_dof: int = 0
    #: The joints' names, in q's order (friction and armature settings are keyed by them;
    #: empty: ``joint1`` .. ``jointN``).
    joint_names: tuple[str, ...] = ()

    @abstractmethod
    def base_parameters(self) -> np.ndarray:
        """The true base parameter vector θ."""

    @abstractmethod
    def _mass_matrix(self, q: np.ndarray, theta: np.ndarray) -> np.ndarray: ...

    @abstractmethod
    def _coriolis_matrix(self, q: np.ndarray, qd: np.ndarray, theta: np.ndarray) -> np.ndarray: ...

    @abstractmethod
    def _gravity(self, q: np.ndarray, theta: np.ndarray) -> np.ndarray: ...

    @abstractmethod
    def _momentum_regressor(self, q: np.ndarray, qd: np.ndarray) -> np.ndarray: ...

    @abstractmethod
    def _momentum_rate_regressor(self, q: np.ndarray, qd: np.ndarray) -> np.ndarray: ...

    # -- sizes and names ---------------------------------------------------------------

    @property
    def n_params(self) -> int:
        """Length of θ."""
        return len(self.parameter_names)

    @property
    def prismatic_joints(self) -> tuple[bool, ...]:
        """Which joints slide (coordinate in m, force in N) rather than turn (rad, N·m).

        Examples
        --------
        >>> from balsi.models import TwoLinkArm
        >>> TwoLinkArm().prismatic_joints
        (False, False)
        """
        return (False,) * self.n_dof

    @property
    def signals(self) -> dict[str, list[str]]:
        """Signal names used by the blocks built from this model (see :func:`signal_names`)."""
        return signal_names(self.n_dof)

    # -- validated public API ----------------------------------------------------------

    def _q(self, q: Any, name: str = "q") -> np.ndarray:
        return as_vector(q, name, self.n_dof)

    def _theta(self, theta: Any) -> np.ndarray:
        if theta is None:
            return np.asarray(self.base_parameters(), dtype=float)
        return as_vector(theta, "theta", self.n_params)

    def mass_matrix(self, q: Any, theta: Any = None) -> np.ndarray:
        """The mass matrix M(q, θ) (θ defaults to the true parameters)."""
        return np.asarray(self._mass_matrix(self._q(q), self._theta(theta)), dtype=float)

    def coriolis_matrix(self, q: Any, qd: Any, theta: Any = None) -> np.ndarray:
        """The Coriolis matrix C(q, q̇, θ), with Ṁ = C + Cᵀ."""
        return np.asarray(
            self._coriolis_matrix(self._q(q), self._q(qd, "qd"), self._theta(theta)), dtype=float
        )

    def gravity(self, q: Any, theta: Any = None) -> np.ndarray:
        """The gravity vector G(q, θ)."""
        return np.asarray(self._gravity(self._q(q), self._theta(theta)), dtype=float)

    def momentum_regressor(self, q: Any, qd: Any) -> np.ndarray:
        """Y_M(q, q̇), with M(q) q̇ = Y_M θ (shape n_dof x n_params)."""
        return np.asarray(self._momentum_regressor(self._q(q), self._q(qd, "qd")), dtype=float)

    def momentum_rate_regressor(self, q: Any, qd: Any) -> np.ndarray:
        """Y_CG(q, q̇), with Cᵀ(q, q̇) q̇ − G(q) = Y_CG θ (shape n_dof x n_params)."""
        return np.asarray(self._momentum_rate_regressor(self._q(q), self._q(qd, "qd")), dtype=float)

    def forward_dynamics(self, q: Any, qd: Any, tau: Any, theta: Any = None) -> np.ndarray:
        """The joint accelerations q̈ = M⁻¹(τ − C q̇ − G)."""
        return self._forward_dynamics(
            self._q(q), self._q(qd, "qd"), self._q(tau, "tau"), self._theta(theta)
        )

    def inverse_dynamics(self, q: Any, qd: Any, qdd: Any, theta: Any = None) -> np.ndarray:
        """The torques τ = M q̈ + C q̇ + G."""
        q, qd, th = self._q(q), self._q(qd, "qd"), self._theta(theta)
        m, bias = self._mass_and_bias(q, qd, th)
        return m @ self._q(qdd, "qdd") + bias

    def energy(self, q: Any, qd: Any, theta: Any = None) -> float:
        """Total energy ½ q̇ᵀ M q̇ + U(q) (needs ``_potential_energy``)."""
        q, qd, th = self._q(q), self._q(qd, "qd"), self._theta(theta)
        return float(0.5 * qd @ self._mass_matrix(q, th) @ qd + self._potential_energy(q, th))

    def _potential_energy(self, q: np.ndarray, theta: np.ndarray) -> float:
        raise NotImplementedError(f"{type(self).__name__} does not define a potential energy")

    # -- hot-path kernels (unchecked) --------------------------------------------------

    def _mass_and_bias(self, q: np.ndarray, qd: np.ndarray, theta: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """M(q) and the bias C(q, q̇) q̇ + G(q); override for speed."""
        m = np.asarray(self._mass_matrix(q, theta), dtype=float)
        bias = np.asarray(self._coriolis_matrix(q, qd, theta), dtype=float) @ qd
        return m, bias + np.asarray(self._gravity(q, theta), dtype=float)

    def _forward_dynamics(self, q: np.ndarray, qd: np.ndarray, tau: np.ndarray, theta: np.ndarray) -> np.ndarray:
        m, bias = self._mass_and_bias(q, qd, theta)
        return np.linalg.solve(m, tau - bias)

    def _state_derivative(self, x: np.ndarray, tau: np.ndarray, theta: np.ndarray) -> np.ndarray:
        """d/dt [q, q̇] = [q̇, q̈] (the plant block's hot path); override for speed."""
        n = self.n_dof
        return np.concatenate((x[n:], self._forward_dynamics(x[:n], x[n:], tau, theta)))

    def _computed_torque(self, q: Any, qd: Any, v: Any, theta: Any) -> Any:
        """M(q, θ) v + C(q, q̇, θ) q̇ + G(q, θ) from sequences of floats (the controller's
        hot path); returns a sequence. Override for speed."""
        m, bias = self._mass_and_bias(np.asarray(q, float), np.asarray(qd, float), np.asarray(theta, float))
        return m @ np.asarray(v, float) + bias

    def _momentum_equation(self, q: np.ndarray, qd: np.ndarray, tau: np.ndarray) -> np.ndarray:
        """[[Y_M, 0], [−Y_CG, τ]], shape (2 n_dof, n_params + 1): the momentum-form
        identification equation in one array (the identifier's hot path); override for speed."""
        n = self.n_dof
        top = np.hstack((self._momentum_regressor(q, qd), np.zeros((n, 1))))
        bottom = np.hstack((-np.asarray(self._momentum_rate_regressor(q, qd)), np.reshape(tau, (n, 1))))
        return np.vstack((top, bottom))

    # -- joint friction and armature ------------------------------------------------------

    def with_friction(
        self, friction: Any = None, armature: Any = None, coulomb_velocity: Any = COULOMB_VELOCITY,
    ) -> EulerLagrangeModel:
        """A copy of the model with joint friction and armature (:mod:`balsi.models.friction`).

        The terms' parameters ``{joint}_ia``, ``{joint}_fv``, ``{joint}_fc`` follow the model's
        own in θ (armatures, viscous, Coulomb, each in joint order; one that only appears with
        the model's own parameters is regrouped onto them: :meth:`describe_base` of the copy).
        Every method of the copy adds the terms around the model's own: M (+ I_a), the bias
        (+ F_v q̇ + F_c s(q̇)), the momentum regressors, forward and inverse dynamics, the
        controller's computed torque. A model with compiled kernels runs on the Python path
        then (they lack the terms). A model that takes the settings itself (the built-in
        models, a ``DescribedModel``) gets them through its own fields.

        Parameters
        ----------
        friction : mapping, optional
            ``{joint: {"viscous": f_v, "coulomb": f_c}}``, keyed by :attr:`joint_names`.
        armature : mapping, optional
            ``{joint: i_a}``.
        coulomb_velocity : float
            v_c > 0 of s(v) = tanh(v / v_c).

        Returns
        -------
        EulerLagrangeModel
            The new model (this one when no term is given to a model without terms).

        Raises
        ------
        InvalidArgumentError
            For a bad setting (naming it), or a model whose friction is set another way
            (a :class:`~balsi.models.RigidBodyModel`: ``from_urdf``'s keywords).

        Examples
        --------
        >>> import numpy as np
        >>> class Pendulum(EulerLagrangeModel):
        ...     n_dof, parameter_names = 1, ("J", "mgl")
        ...     def base_parameters(self): return np.array([0.5, 2.0])
        ...     def _mass_matrix(self, q, th): return np.array([[th[0]]])
        ...     def _coriolis_matrix(self, q, qd, th): return np.zeros((1, 1))
        ...     def _gravity(self, q, th): return np.array([th[1] * np.sin(q[0])])
        ...     def _momentum_regressor(self, q, qd): return np.array([[qd[0], 0.0]])
        ...     def _momentum_rate_regressor(self, q, qd): return np.array([[0.0, -np.sin(q[0])]])
        >>> p = Pendulum().with_friction({"joint1": {"coulomb": 0.3}}, {"joint1": 0.1})
        >>> p.parameter_names, p.base_parameters().tolist()
        (('J', 'mgl', 'joint1_fc'), [0.6, 2.0, 0.3])
        """
        from .friction_added import add_friction

        plain = getattr(self, "_plain", None)
        if plain is not None:  # a copy with terms already: start again from the model without them
            return plain.with_friction(friction, armature, coulomb_velocity)
        owner = next((c for c in type(self).__mro__ if "friction" in vars(c)), None)
        if owner is not None:  # the model has settings of its own (a DescribedModel's fields)
            fields = getattr(self, "__dataclass_fields__", {})
            if all(k in fields for k in ("friction", "armature", "coulomb_velocity")):
                return dataclasses.replace(  # type: ignore[type-var]
                    self, friction=friction, armature=armature, coulomb_velocity=coulomb_velocity)
            raise InvalidArgumentError(
                f"{type(self).__name__}.with_friction: expected a model without friction settings of its own; "
                f"{owner.__name__} has them (give them when the model is made)"
            )
        return add_friction(self, friction, armature, coulomb_velocity)

    # -- compiled kernels --------------------------------------------------------------

    def model_kernel(self) -> ModelKernel | None:
        """The model's compiled kernels for the compiled backend, or None (run in Python).

        A subclass that returns a :class:`~balsi.models.kernels.ModelKernel` must mirror
        ``_mass_and_bias`` and ``_momentum_equation`` exactly; the plant block and the
        certainty-equivalence controller built from the model then compile too.

        Examples
        --------
        >>> from balsi.models import TwoLinkArm
        >>> TwoLinkArm().model_kernel().constants
        array([-1.])
        """
        return None

    def active_model_kernel(self) -> ModelKernel | None:
        """:meth:`model_kernel`, or None when a subclass changed the dynamics it mirrors.

        A subclass of a model with kernels that overrides one of the Python kernels
        (``_mass_matrix``, ``_state_derivative``, ...) — to add friction, say — inherits a
        :meth:`model_kernel` that no longer describes it; then the blocks run in Python.

        Examples
        --------
        >>> from dataclasses import dataclass
        >>> from balsi.models import TwoLinkArm
        >>> @dataclass(frozen=True)
        ... class Damped(TwoLinkArm):
        ...     def _state_derivative(self, x, tau, theta):
        ...         return super()._state_derivative(x, tau - 0.1 * x[2:], theta)
        >>> TwoLinkArm().active_model_kernel() is not None, Damped().active_model_kernel()
        (True, None)
        """
        kernel = self.model_kernel()
        if kernel is None or not self._states_dynamics("model_kernel"):
            return None
        return kernel

    def _states_dynamics(self, attr: str) -> bool:
        """Whether the method ``attr`` describes this model: no class below the one that
        defines it overrides one of the Python kernels a ModelKernel mirrors."""
        mro = type(self).__mro__
        owner = next((i for i, cls in enumerate(mro) if attr in vars(cls)), None)
        if owner is None:
            return False
        return not any(name in vars(cls) for cls in mro[:owner] for name in _MIRRORED)

    def _plant_kernel(self, theta: np.ndarray) -> BlockKernel | None:
        """The plant block's :class:`~balsi.core.kernels.BlockKernel` at θ = ``theta``, or None."""
        kernel = self.active_model_kernel()
        if kernel is None:
            return None
        from .kernels import plant_derivative

        return BlockKernel(
            derivative=plant_derivative(kernel, self.n_dof, self.n_params),
            params=np.concatenate((theta, kernel.constants)),
        )

    # -- blocks ------------------------------------------------------------------------

    def plant(self, name: str = "arm", theta: Any = None) -> HybridIOSystem:
        """The model as a python-control block.

        Parameters
        ----------
        name : str
            Block name.
        theta : array_like, optional
            The plant's parameters (default: the true ones).

        Returns
        -------
        HybridIOSystem
            States and outputs ``q1..qn, qd1..qdn``; inputs ``tau1..taun``. Its
            ``compiled_kernel`` is the compiled derivative when the model has a
            :meth:`model_kernel` (kernel parameters ``[θ, model constants]``), else None.

        Examples
        --------
        >>> from balsi.models import TwoLinkArm
        >>> TwoLinkArm().plant().state_labels
        ['q1', 'q2', 'qd1', 'qd2']
        """
        th = self._theta(theta)
        deriv = self._state_derivative

        def updfcn(t: float, x: np.ndarray, u: np.ndarray, params: Any) -> np.ndarray:
            return deriv(x, u, th)

        def kernel(params: Mapping[str, Any]) -> BlockKernel | None:
            return self._plant_kernel(th)  # like updfcn, independent of the block's params

        sig = self.signals
        states = sig["q"] + sig["qd"]
        return HybridIOSystem(
            updfcn,
            None,
            inputs=sig["tau"],
            outputs=states,
            states=states,
            name=name,
            feedthrough=False,
            kernel=kernel,
        )
