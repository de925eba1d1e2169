"""The Slotine–Li adaptive controller (gradient adaptation), a baseline for BaLSI.

With e = q − q_des, the reference velocity q̇_r = q̇_des − Λ e, the sliding variable
s = q̇ − q̇_r = ė + Λ e and q̈_r = q̈_des − Λ ė, the controller is

    τ = Y(q, q̇, q̇_r, q̈_r) θ̂ − K_D s,        dθ̂_u/dt = −Γ Y_uᵀ s,

where M(q) a + C(q, q̇) v + G(q) = Y(q, q̇, v, a) θ and Y_u holds the columns of the
unknown parameters (the known ones are used at their true values). The law is stated once
in :mod:`balsi.control.law_equations`: this block runs it interpreted, the compiled path
under numba. Because
Ṁ − 2C is skew-symmetric (Ṁ = C + Cᵀ in :class:`~balsi.models.EulerLagrangeModel`),
V = ½ sᵀ M s + ½ θ̃ᵀ Γ⁻¹ θ̃ gives V̇ = −sᵀ K_D s: s → 0 and e → 0, but θ̂ converges to
θ only under persistent excitation.

The regressor Y is built generically from the model's kernels: M, C and G are linear
in θ, so column k is M(q, e_k) a + C(q, q̇, e_k) v + G(q, e_k) for the unit vector
e_k. The block checks that linearity once at construction. A model (or a caller)
can supply a faster regressor through the ``regressor`` argument (hook:
``regressor(q, qd, v, a) -> (n, p)`` array).
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from typing import Any

import numpy as np

from ..core.blocks import HybridIOSystem
from ..core.checks import as_gain_matrix, as_vector, indices_of, reject_unknown
from ..core.equations import interpreted
from ..core.errors import InvalidArgumentError, WrongTypeError
from ..core.kernels import BlockKernel
from ..models.euler_lagrange import EulerLagrangeModel
from .certainty_equivalence import estimate_names
from .law_equations import SLOTINE_LI_FUNCTIONS

__all__ = ["SlotineLiController", "inverse_dynamics_regressor"]

_LAW = interpreted(SLOTINE_LI_FUNCTIONS)

Regressor = Callable[[np.ndarray, np.ndarray, np.ndarray, np.ndarray], np.ndarray]


def inverse_dynamics_regressor(model: EulerLagrangeModel) -> Regressor:
    """Y(q, q̇, v, a) with M(q) a + C(q, q̇) v + G(q) = Y θ, from the model's kernels.

    Parameters
    ----------
    model : EulerLagrangeModel
        A model whose M, C and G are linear in θ.

    Returns
    -------
    callable
        ``Y(q, qd, v, a) -> ndarray`` of shape (n_dof, n_params); unchecked inputs.

    Examples
    --------
    >>> from balsi.models import TwoLinkArm
    >>> arm = TwoLinkArm()
    >>> Y = inverse_dynamics_regressor(arm)
    >>> q, qd, a = np.array([0.3, -0.2]), np.array([0.1, 0.5]), np.array([1.0, -2.0])
    >>> bool(np.allclose(Y(q, qd, qd, a) @ arm.base_parameters(), arm.inverse_dynamics(q, qd, a)))
    True
    """
    if not isinstance(model, EulerLagrangeModel):
        raise WrongTypeError(f"model must be an EulerLagrangeModel, got {type(model).__name__}")
    own = getattr(model, "inverse_dynamics_regressor", None)
    # A model's direct regressor (a described model's equation, a few pinocchio calls for a URDF
    # robot, a plain model's with friction), unless a subclass changed the dynamics it states.
    states = model.active_model_kernel() is not None or model._states_dynamics("inverse_dynamics_regressor")
    if callable(own) and states:
        return own
    p = model.n_params
    units = np.eye(p)
    mass, cor, grav = model._mass_matrix, model._coriolis_matrix, model._gravity
    # Skip the (kernel, parameter) pairs that vanish at seeded random points: an analytic
    # function linear in θ that is zero there is zero everywhere (almost surely).
    rng = np.random.default_rng(11)
    probes = [tuple(rng.standard_normal(model.n_dof) for _ in range(2)) for _ in range(3)]
    uses = {
        name: [k for k in range(p) if any(np.any(np.asarray(fn(q, qd, units[k])) != 0.0) for q, qd in probes)]
        for name, fn in (
            ("M", lambda q, qd, th: mass(q, th)),
            ("C", lambda q, qd, th: cor(q, qd, th)),
            ("G", lambda q, qd, th: grav(q, th)),
        )
    }
    n = model.n_dof

    def regressor(q: np.ndarray, qd: np.ndarray, v: np.ndarray, a: np.ndarray) -> np.ndarray:
        out = np.zeros((n, p))
        for k in uses["M"]:
            out[:, k] = np.asarray(mass(q, units[k]), dtype=float) @ a
        for k in uses["C"]:
            out[:, k] += np.asarray(cor(q, qd, units[k]), dtype=float) @ v
        for k in uses["G"]:
            out[:, k] += np.asarray(grav(q, units[k]), dtype=float)
        return out

    return regressor


def _check_linear(model: EulerLagrangeModel, regressor: Regressor) -> None:
    """Raise unless Y θ reproduces M a + C v + G (+ F(q̇)) at a few seeded random points."""
    rng = np.random.default_rng(7)
    n, p = model.n_dof, model.n_params
    for _ in range(3):
        q, qd, v, a = (rng.standard_normal(n) for _ in range(4))
        theta = rng.standard_normal(p)
        Y = np.asarray(regressor(q, qd, v, a), dtype=float)
        if Y.shape != (n, p):
            raise InvalidArgumentError(f"regressor must return shape ({n}, {p}), got {Y.shape}")
        # M a + C v + (the bias minus C q̇): G, and the joint friction F(q̇) of a model that has it.
        mass, bias = model._mass_and_bias(q, qd, theta)
        coriolis = model._coriolis_matrix(q, qd, theta)
        direct = mass @ a + coriolis @ v + (bias - coriolis @ qd)
        if not np.allclose(Y @ theta, direct, rtol=1e-9, atol=1e-9 * (1.0 + np.abs(direct).max())):
            raise InvalidArgumentError(
                f"{type(model).__name__}: M a + C v + G is not Y θ for the regressor (the model is not "
                "linear in its parameters, or the regressor is wrong); pass a correct regressor="
            )


class SlotineLiController(HybridIOSystem):
    """Slotine–Li adaptive tracking controller as a block (module docstring).

    States: ``theta[p]`` for the unknown parameters (continuously adapted, so *not*
    held states). Inputs: ``q, qd`` and the reference ``q_des, qd_des, qdd_des``.
    Outputs: ``tau``, the errors ``e_q, e_qd`` and ``{p}_hat`` for every parameter (known
    ones constant), so it plugs into the same diagrams and reports as the
    certainty-equivalence controller with the BaLSI identifier.

    Parameters
    ----------
    model : EulerLagrangeModel
        The model the controller is designed for.
    theta0 : array_like
        Initial estimate of the full θ (known entries are used as given).
    unknown : sequence of str or int, optional
        Adapted parameters (default all).
    lam : array_like
        Λ ≻ 0, the sliding-surface gain [1/s] (scalar, diagonal or matrix).
    kd : array_like
        K_D ≻ 0, the damping gain [N·m·s/rad].
    gamma : array_like
        Γ ≻ 0, the adaptation gain (scalar, length-p_u diagonal or matrix).
    regressor : callable, optional
        Hook ``Y(q, qd, v, a)`` replacing :func:`inverse_dynamics_regressor`.
    name : str
        Block name.

    Examples
    --------
    >>> from balsi.models import TwoLinkArm
    >>> arm = TwoLinkArm()
    >>> ctrl = SlotineLiController(arm, arm.base_parameters(), unknown=["a1", "a2"])
    >>> ctrl.state_labels, ctrl.output_labels[:2]
    (['theta[a1]', 'theta[a2]'], ['tau1', 'tau2'])
    """

    def __init__(
        self,
        model: EulerLagrangeModel,
        theta0: Any,
        *,
        unknown: Sequence[str | int] | None = None,
        lam: Any = 1.0,
        kd: Any = 5.0,
        gamma: Any = 1.0,
        regressor: Regressor | None = None,
        name: str = "controller",
        **kwargs: Any,
    ) -> None:
        reject_unknown(kwargs, "SlotineLiController")
        if not isinstance(model, EulerLagrangeModel):
            raise WrongTypeError(f"model must be an EulerLagrangeModel, got {type(model).__name__}")
        n, names = model.n_dof, tuple(model.parameter_names)
        p = len(names)
        theta0 = as_vector(theta0, "theta0", p)
        unk = np.array(indices_of(names if unknown is None else unknown, names, "unknown"), dtype=int)
        if unk.size == 0:
            raise InvalidArgumentError("unknown must name at least one parameter")
        known = np.array([i for i in range(p) if i not in set(unk.tolist())], dtype=int)
        self.model = model
        self.lam = as_gain_matrix(lam, "lam", n)
        self.kd = as_gain_matrix(kd, "kd", n)
        self.gamma = as_gain_matrix(gamma, "gamma", unk.size)
        if regressor is not None and not callable(regressor):
            raise InvalidArgumentError("regressor must be a callable Y(q, qd, v, a)")
        self._user_regressor = regressor is not None
        self._unknown_idx, self._known_idx = unk, known
        Y = inverse_dynamics_regressor(model) if regressor is None else regressor
        _check_linear(model, Y)
        self.regressor = Y
        self.theta0 = theta0
        self.parameter_names = names
        self.unknown = tuple(names[i] for i in unk)
        theta_full0 = theta0.copy()
        self._theta_full0 = theta_full0
        # The law as stated in law_equations (interpreted), around the regressor Y.
        law = _LAW
        lam_l, kd_l, gam_l = self.lam.ravel().tolist(), self.kd.ravel().tolist(), self.gamma.ravel().tolist()
        unk_l, known_l, th0_l = unk.astype(float).tolist(), known.astype(float).tolist(), theta0.tolist()

        def signals(u: np.ndarray) -> tuple[np.ndarray, list[float], list[float]]:
            w = u.tolist()
            e, s, v, a = [0.0] * (2 * n), [0.0] * n, [0.0] * n, [0.0] * n
            law["slotine_li_signals"](w[:n], w[n : 2 * n], w[2 * n : 3 * n], w[3 * n : 4 * n], w[4 * n : 5 * n],
                                      lam_l, e, s, v, a)
            return np.asarray(Y(u[:n], u[n : 2 * n], np.array(v), np.array(a)), dtype=float), s, e

        def outfcn(t: float, x: np.ndarray, u: np.ndarray, params: Any) -> np.ndarray:
            reg, s, e = signals(u)
            tau = [0.0] * n
            law["slotine_li_torque"](reg, s, x.tolist(), unk_l, known_l, th0_l, kd_l, tau)
            theta = theta_full0.copy()
            theta[unk] = x
            return np.concatenate([tau, e, theta])

        def updfcn(t: float, x: np.ndarray, u: np.ndarray, params: Any) -> np.ndarray:
            reg, s, _ = signals(u)
            w, dx = [0.0] * len(unk_l), [0.0] * len(unk_l)
            law["slotine_li_adaptation"](reg, s, unk_l, gam_l, w, dx)
            return np.array(dx)

        sig = model.signals
        super().__init__(
            updfcn,
            outfcn,
            inputs=sig["q"] + sig["qd"] + sig["q_des"] + sig["qd_des"] + sig["qdd_des"],
            outputs=sig["tau"] + sig["e_q"] + sig["e_qd"] + estimate_names(names),
            states=[f"theta[{names[i]}]" for i in unk],
            name=name,
            feedthrough=True,
            default_state=theta0[unk],
        )

    def compiled_kernel(self, params: Mapping[str, Any]) -> BlockKernel | None:
        """The compiled output and adaptation law (:func:`balsi.control.kernels.slotine_li_kernels`).

        None when a ``regressor`` hook was given (it runs in Python) or the model has no
        compiled ``regressor`` kernel.

        Parameters
        ----------
        params : mapping
            The block's parameters (unused, as by the Python callbacks).

        Examples
        --------
        >>> from balsi.models import TwoLinkArm
        >>> arm = TwoLinkArm()
        >>> k = SlotineLiController(arm, arm.base_parameters(), unknown=["a1"]).compiled_kernel({})
        >>> k.params.size  # Λ, K_D (2 x 2 each), Γ (1 x 1), indices (1 + 6), θ0 (7), σ
        24
        """
        model = self.model
        kernel = model.active_model_kernel()
        if self._user_regressor or kernel is None or kernel.regressor is None:
            return None
        from .kernels import slotine_li_kernels

        n_unknown = int(self._unknown_idx.size)
        output, derivative = slotine_li_kernels(kernel, model.n_dof, model.n_params, n_unknown)
        data = (
            self.lam.ravel(), self.kd.ravel(), self.gamma.ravel(), self._unknown_idx.astype(float),
            self._known_idx.astype(float), self._theta_full0, kernel.constants,
        )
        return BlockKernel(output=output, derivative=derivative, params=np.concatenate(data))

    def error_dynamics(self) -> np.ndarray:
        """A of the nominal (θ̂ = θ) error dynamics d/dt [e, ė] at a configuration with mass matrix I.

        With exact parameters M ṡ + (C + K_D) s = 0; near rest (C ≈ 0) and for M = I this is
        d/dt [e, ė] = [[0, I], [−K_D Λ, −(K_D + Λ)]]. For a general M use K_D → M⁻¹K_D.

        Examples
        --------
        >>> from balsi.models import TwoLinkArm
        >>> arm = TwoLinkArm()
        >>> A = SlotineLiController(arm, arm.base_parameters(), lam=1.0, kd=2.0).error_dynamics()
        >>> sorted(np.linalg.eigvals(A).real.round(6).tolist())
        [-2.0, -2.0, -1.0, -1.0]
        """
        n = self.model.n_dof
        return np.block([[np.zeros((n, n)), np.eye(n)], [-self.kd @ self.lam, -(self.kd + self.lam)]])
