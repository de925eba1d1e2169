"""The certainty-equivalence backstepping controller, eq. (42) of the paper."""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import numpy as np

from ..core.blocks import HybridIOSystem
from ..core.checks import as_gain_matrix, as_vector, reject_unknown
from ..core.equations import interpreted
from ..core.errors import WrongTypeError
from ..core.kernels import BlockKernel
from ..models.euler_lagrange import EulerLagrangeModel
from .law_equations import ce_command, ce_gains, tracking_errors

__all__ = ["CertaintyEquivalenceController", "estimate_names", "gain_matrix"]

_LAW = interpreted([tracking_errors, ce_command])


def gain_matrix(alpha: np.ndarray, beta: np.ndarray) -> np.ndarray:
    """K = [I + βα, α + β] (n × 2n) for n × n gains, by :func:`~balsi.control.law_equations.ce_gains`.

    Examples
    --------
    >>> gain_matrix(np.eye(2), 2.0 * np.eye(2)).tolist()
    [[3.0, 0.0, 3.0, 0.0], [0.0, 3.0, 0.0, 3.0]]
    """
    n = int(alpha.shape[0])
    K = [0.0] * (2 * n * n)
    interpreted([ce_gains], {"N": n})["ce_gains"](alpha.ravel().tolist(), beta.ravel().tolist(), K)
    return np.array(K).reshape(n, 2 * n)


def estimate_names(parameter_names: tuple[str, ...]) -> list[str]:
    """Signal names of the estimate θ̂: ``{name}_hat`` for each parameter.

    Parameters
    ----------
    parameter_names : tuple of str
        Names of θ.

    Examples
    --------
    >>> estimate_names(("a1", "a2"))
    ['a1_hat', 'a2_hat']
    """
    return [f"{p}_hat" for p in parameter_names]


class CertaintyEquivalenceController(HybridIOSystem):
    """Backstepping tracking controller with the model evaluated at the estimate θ̂.

    With e1 = q − q_des, e2 = q̇ − q̇_des and z = e2 + α e1, eq. (42) reads
    τ = M(q, θ̂) (h − (I + βα) e1 − (α + β) e2) with
    h = q̈_des + M(q, θ̂)⁻¹ (C q̇_des + G + C e2). Multiplying out, M M⁻¹ cancels:

        τ = M(q, θ̂) (q̈_des − (I + βα) e1 − (α + β) e2) + C(q, q̇, θ̂) q̇ + G(q, θ̂),

    which is what this block computes (stated once in :mod:`balsi.control.law_equations`,
    which the compiled path and the controller FMU's C run too); it needs no inverse of M(q, θ̂), so it stays
    defined when a poor estimate makes M(q, θ̂) singular. With θ̂ = θ the errors obey
    ė1 = −α e1 + z, ż = −e1 − β z.

    The block is static. Inputs: ``q1..qn, qd1..qdn`` (measured), ``q{i}_des,
    qd{i}_des, qdd{i}_des`` (reference) and ``{p}_hat`` for every parameter p.
    Outputs: ``tau1..taun`` and the errors ``e_q1..e_qn, e_qd1..e_qdn``, which the
    identifier's trigger reads. Signal names match the plant, the references and the
    identifier, so ``control.interconnect`` connects them by name.

    Parameters
    ----------
    model : EulerLagrangeModel
        The model whose M, C, G are evaluated at θ̂.
    alpha, beta : array_like, optional
        Positive definite gains (scalar, diagonal or matrix); default identity.
    name : str
        Block name.

    Examples
    --------
    >>> from balsi.models import TwoLinkArm
    >>> ctrl = CertaintyEquivalenceController(TwoLinkArm())
    >>> ctrl.output_labels[:2], ctrl.ninputs
    (['tau1', 'tau2'], 17)
    """

    def __init__(
        self, model: EulerLagrangeModel, alpha: Any = None, beta: Any = None, *, name: str = "controller", **kwargs: Any
    ) -> None:
        reject_unknown(kwargs, "CertaintyEquivalenceController")
        if not isinstance(model, EulerLagrangeModel):
            raise WrongTypeError(f"model must be an EulerLagrangeModel, got {type(model).__name__}")
        n = model.n_dof
        self.model = model
        self.alpha = as_gain_matrix(alpha, "alpha", n)
        self.beta = as_gain_matrix(beta, "beta", n)
        self._gains = gain_matrix(self.alpha, self.beta)
        self.position_gain = self._gains[:, :n].copy()
        self.velocity_gain = self._gains[:, n:].copy()
        gains = self._gains.ravel().tolist()
        torque = model._computed_torque
        command = _LAW["ce_command"]

        # The law's own part (e, v) as stated in law_equations, on plain Python floats; the
        # model's part M v + C q̇ + G is its _computed_torque (what law_equations.ce_output
        # composes from mass_and_bias on the compiled path and in C).
        def outfcn(t: float, x: Any, u: np.ndarray, params: Any) -> np.ndarray:
            s = u.tolist()
            e, v = [0.0] * (2 * n), [0.0] * n
            command(s[:n], s[n : 2 * n], s[2 * n : 3 * n], s[3 * n : 4 * n], s[4 * n : 5 * n], gains, e, v)
            return np.array([*torque(s[:n], s[n : 2 * n], v, s[5 * n :]), *e])

        sig = model.signals
        super().__init__(
            None,
            outfcn,
            inputs=sig["q"] + sig["qd"] + sig["q_des"] + sig["qd_des"] + sig["qdd_des"]
            + estimate_names(model.parameter_names),
            outputs=sig["tau"] + sig["e_q"] + sig["e_qd"],
            name=name,
            feedthrough=True,
        )

    def compiled_kernel(self, params: Mapping[str, Any]) -> BlockKernel | None:
        """The compiled output ``[τ, e]`` (:mod:`balsi.control.kernels`), or None.

        None when the model has no compiled kernels
        (:meth:`~balsi.models.EulerLagrangeModel.active_model_kernel`). The kernel
        parameters are the gains ``[I + βα, α + β]`` (row-major) and the model's constants.

        Parameters
        ----------
        params : mapping
            The block's parameters (unused, as by the Python output).

        Examples
        --------
        >>> from balsi.models import TwoLinkArm
        >>> CertaintyEquivalenceController(TwoLinkArm(), alpha=2.0).compiled_kernel({}).params.tolist()
        [3.0, 0.0, 3.0, 0.0, 0.0, 3.0, 0.0, 3.0, -1.0]
        """
        model = self.model
        kernel = model.active_model_kernel()
        if kernel is None:
            return None
        from .kernels import certainty_equivalence_output

        return BlockKernel(
            output=certainty_equivalence_output(kernel, model.n_dof, model.n_params),
            params=np.concatenate((self._gains.ravel(), kernel.constants)),
        )

    def torque(self, q: Any, qd: Any, q_des: Any, qd_des: Any, qdd_des: Any, theta_hat: Any) -> np.ndarray:
        """The control torque τ for the given signals (validated).

        Examples
        --------
        >>> from balsi.models import TwoLinkArm
        >>> arm = TwoLinkArm()
        >>> ctrl = CertaintyEquivalenceController(arm)
        >>> tau = ctrl.torque([0, 0], [0, 0], [0, 0], [0, 0], [0, 0], arm.base_parameters())
        >>> np.allclose(tau, arm.gravity([0, 0]))
        True
        """
        n, p = self.model.n_dof, self.model.n_params
        u = np.concatenate(
            [
                as_vector(q, "q", n),
                as_vector(qd, "qd", n),
                as_vector(q_des, "q_des", n),
                as_vector(qd_des, "qd_des", n),
                as_vector(qdd_des, "qdd_des", n),
                as_vector(theta_hat, "theta_hat", p),
            ]
        )
        return self.outfcn(0.0, None, u, {})[:n]

    def error_dynamics(self) -> np.ndarray:
        """The matrix A of the nominal error dynamics d/dt [e1, e2] = A [e1, e2] (θ̂ = θ).

        Examples
        --------
        >>> from balsi.models import TwoLinkArm
        >>> np.linalg.eigvals(CertaintyEquivalenceController(TwoLinkArm()).error_dynamics()).real
        array([-1., -1., -1., -1.])
        """
        n = self.model.n_dof
        return np.block([[np.zeros((n, n)), np.eye(n)], [-self.position_gain, -self.velocity_gain]])
