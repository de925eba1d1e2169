"""Regression models: the linear-in-θ identity p(t, s) = q(t, s) θ behind BaLSI.

A regression model gives, at each instant, an *algebraic* part and an *integrand*
part of two signals (docs/method.md, "the momentum form"):

    Φ(t) = Φ_alg(t) + ∫_{t0}^t Φ_int dr,      P(t) = P_alg(t) + ∫_{t0}^t P_int dr,

such that P(t) − P(s) = (Φ(t) − Φ(s)) θ for all s, t. The identifier integrates the
integrands and forms the moments of Φ and P; it never needs accelerations.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from collections.abc import Callable, Sequence
from typing import Any

import numpy as np

from ..core.checks import as_vector
from ..core.errors import InvalidArgumentError, WrongTypeError
from ..models.euler_lagrange import EulerLagrangeModel

__all__ = ["RegressionModel", "MomentumRegression", "StateSpaceRegression"]

Terms = tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]


class RegressionModel(ABC):
    """Interface of a regression model; subclass it to identify your own system.

    Attributes
    ----------
    parameter_names : tuple of str
        Names of the entries of θ (length p).
    signal_names : tuple of str
        Names of the measured signals the identifier block takes as inputs, in order.
    n_equations : int
        Number of rows m of Φ and P.
    trigger_signals : tuple of str
        Default names of the error signals the regulation trigger reads.
    trigger_scales : tuple of str
        Measured signals, one per trigger signal, whose size sets how finely the integrator
        resolves that error (for e = q − q_des: q); empty: the error signals themselves.

    Examples
    --------
    A scalar plant ẋ = −a x + u, θ = [a], in the state form Φ = ∫(−x), P = x − ∫u:

    >>> class Decay(RegressionModel):
    ...     parameter_names, signal_names, n_equations = ("a",), ("x", "u"), 1
    ...     def terms(self, t, s):
    ...         return np.zeros((1, 1)), np.array([[-s[0]]]), s[:1], -s[1:]
    >>> Decay().augmented_terms(0.0, np.array([2.0, 1.0]))
    array([[ 0.,  2.],
           [-2., -1.]])
    """

    parameter_names: tuple[str, ...] = ()
    signal_names: tuple[str, ...] = ()
    n_equations: int = 0
    trigger_signals: tuple[str, ...] = ()
    trigger_scales: tuple[str, ...] = ()

    @abstractmethod
    def terms(self, t: float, signals: np.ndarray) -> Terms:
        """Return ``(phi_alg, phi_int, p_alg, p_int)`` at time ``t``.

        Shapes are (m, p), (m, p), (m,), (m,). ``signals`` is the vector of measured
        signals in the order of :attr:`signal_names`.
        """

    def augmented_terms(self, t: float, signals: np.ndarray) -> np.ndarray:
        """The same as :meth:`terms` in one array: [[Φ_alg, P_alg], [Φ_int, P_int]], (2m, p+1).

        The identifier calls this on its hot path; override it when that array is cheaper
        to build directly.
        """
        phi_a, phi_i, p_a, p_i = self.terms(t, signals)
        return np.block([[phi_a, np.reshape(p_a, (-1, 1))], [phi_i, np.reshape(p_i, (-1, 1))]])

    @property
    def n_params(self) -> int:
        """Length of θ."""
        return len(self.parameter_names)

    def terms_kernel(self) -> tuple[str, np.ndarray] | None:
        """A compiled ``terms(t, signals, p, A)`` writing :meth:`augmented_terms` into A,
        with its parameter vector p; None (the default): the identifier runs in Python.

        Examples
        --------
        >>> StateSpaceRegression(lambda t, x, u: -x, lambda t, x, u: [[1.0]], ["x"], ["u"], ["b"]).terms_kernel()
        """
        return None

    def residual(self, t: Any, signals: Any, theta: Any) -> np.ndarray:
        """Check helper: P(t) − Φ(t) θ along a sampled trajectory (constant if the model holds).

        Parameters
        ----------
        t : array_like, shape (N,)
            Increasing sample times.
        signals : array_like, shape (N, len(signal_names))
            Measured signals at those times.
        theta : array_like
            Parameter vector.

        Returns
        -------
        ndarray, shape (N, m)
            P(t_k) − Φ(t_k) θ with the integrals by the trapezoidal rule.
        """
        t = as_vector(t, "t")
        sig = np.asarray(signals, dtype=float)
        if sig.shape != (t.size, len(self.signal_names)):
            raise InvalidArgumentError(
                f"signals must have shape ({t.size}, {len(self.signal_names)}), got {sig.shape}"
            )
        th = as_vector(theta, "theta", self.n_params)
        parts = [self.terms(tk, sk) for tk, sk in zip(t, sig)]
        phi_a = np.array([p[0] for p in parts])
        phi_i = np.array([p[1] for p in parts])
        p_a = np.array([p[2] for p in parts])
        p_i = np.array([p[3] for p in parts])
        dt = np.diff(t)[:, None]
        cum_phi = np.concatenate(
            [np.zeros((1,) + phi_i.shape[1:]), np.cumsum(0.5 * (phi_i[1:] + phi_i[:-1]) * dt[:, :, None], axis=0)]
        )
        cum_p = np.concatenate([np.zeros((1, p_i.shape[1])), np.cumsum(0.5 * (p_i[1:] + p_i[:-1]) * dt, axis=0)])
        return (p_a + cum_p) - np.einsum("kij,j->ki", phi_a + cum_phi, th)


class MomentumRegression(RegressionModel):
    """The momentum form for an Euler–Lagrange model (docs/method.md, "the momentum form").

    Φ = Y_M(q, q̇) − ∫ Y_CG dr and P = ∫ τ dr, from
    d/dt (M q̇) = τ + Cᵀ q̇ − G. Signals: ``q1..qn, qd1..qdn, tau1..taun``.

    Parameters
    ----------
    model : EulerLagrangeModel
        The manipulator model.

    Examples
    --------
    >>> from balsi.models import TwoLinkArm
    >>> reg = MomentumRegression(TwoLinkArm())
    >>> reg.signal_names
    ('q1', 'q2', 'qd1', 'qd2', 'tau1', 'tau2')
    """

    def __init__(self, model: EulerLagrangeModel) -> None:
        if not isinstance(model, EulerLagrangeModel):
            raise WrongTypeError(f"model must be an EulerLagrangeModel, got {type(model).__name__}")
        self.model = model
        n = model.n_dof
        sig = model.signals
        self.parameter_names = tuple(model.parameter_names)
        self.signal_names = tuple(sig["q"] + sig["qd"] + sig["tau"])
        self.n_equations = n
        self.trigger_signals = tuple(sig["e_q"] + sig["e_qd"])
        self.trigger_scales = tuple(sig["q"] + sig["qd"])
        self._n = n
        self._zero = np.zeros(n)

    def terms(self, t: float, signals: np.ndarray) -> Terms:
        n = self._n
        q, qd = signals[:n], signals[n : 2 * n]
        model = self.model
        return (
            model._momentum_regressor(q, qd),
            -model._momentum_rate_regressor(q, qd),
            self._zero,
            signals[2 * n : 3 * n],
        )

    def augmented_terms(self, t: float, signals: np.ndarray) -> np.ndarray:
        n = self._n
        return self.model._momentum_equation(signals[:n], signals[n : 2 * n], signals[2 * n : 3 * n])

    def terms_kernel(self) -> tuple[str, np.ndarray] | None:
        """The model's momentum-equation kernel as a terms kernel (None without one).

        Examples
        --------
        >>> from balsi.models import TwoLinkArm
        >>> ref, params = MomentumRegression(TwoLinkArm()).terms_kernel()
        >>> ref.endswith(":terms")
        True
        """
        from .kernels import momentum_terms_kernel

        return momentum_terms_kernel(self.model)


class StateSpaceRegression(RegressionModel):
    """The paper's state form ẋ = f(t, x, u) + g(t, x, u) θ, eq. (3).

    Φ = ∫ g dr and P = x − ∫ f dr (eqs. (13)–(14)). Signals: the states, then the inputs.

    Parameters
    ----------
    f : callable
        ``f(t, x, u) -> (n,)``.
    g : callable
        ``g(t, x, u) -> (n, p)``.
    state_names, input_names : sequence of str
        Names of the measured states and inputs.
    parameter_names : sequence of str
        Names of θ.
    trigger_signals : sequence of str, optional
        Signals the regulation trigger reads (default: the states).

    Examples
    --------
    >>> reg = StateSpaceRegression(lambda t, x, u: u, lambda t, x, u: [[-x[0]]],
    ...                            ["x"], ["u"], ["a"])
    >>> reg.terms(0.0, np.array([2.0, 1.0]))[1]
    array([[-2.]])
    """

    def __init__(
        self,
        f: Callable[[float, np.ndarray, np.ndarray], Any],
        g: Callable[[float, np.ndarray, np.ndarray], Any],
        state_names: Sequence[str],
        input_names: Sequence[str],
        parameter_names: Sequence[str],
        trigger_signals: Sequence[str] | None = None,
    ) -> None:
        if not callable(f) or not callable(g):
            raise InvalidArgumentError("f and g must be callables (t, x, u) -> array")
        self.f, self.g = f, g
        self.parameter_names = tuple(parameter_names)
        self.signal_names = tuple(state_names) + tuple(input_names)
        if len(set(self.signal_names)) != len(self.signal_names):
            raise InvalidArgumentError(f"state and input names must be distinct, got {self.signal_names}")
        self.n_equations = len(state_names)
        self.trigger_signals = tuple(state_names if trigger_signals is None else trigger_signals)
        self._nx = len(state_names)
        self._zero_phi = np.zeros((self._nx, len(self.parameter_names)))
        probe_x, probe_u = np.zeros(self._nx), np.zeros(len(input_names))
        fx = np.asarray(f(0.0, probe_x, probe_u), dtype=float)
        gx = np.asarray(g(0.0, probe_x, probe_u), dtype=float)
        if fx.shape != (self._nx,):
            raise InvalidArgumentError(f"f must return shape ({self._nx},), got {fx.shape}")
        if gx.shape != self._zero_phi.shape:
            raise InvalidArgumentError(f"g must return shape {self._zero_phi.shape}, got {gx.shape}")

    def terms(self, t: float, signals: np.ndarray) -> Terms:
        nx = self._nx
        x, u = signals[:nx], signals[nx:]
        return (
            self._zero_phi,
            np.asarray(self.g(t, x, u), dtype=float),
            x,
            -np.asarray(self.f(t, x, u), dtype=float),
        )
