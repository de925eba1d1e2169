"""A one-link pendulum driven at its pivot: the smallest Euler–Lagrange model."""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from ..core.errors import InvalidArgumentError
from .euler_lagrange import EulerLagrangeModel

if TYPE_CHECKING:
    from .kernels import ModelKernel

__all__ = ["Pendulum"]


@dataclass(frozen=True)
class Pendulum(EulerLagrangeModel):
    """A rigid link on a motor-driven pivot, angle q measured from the downward vertical.

    J q̈ + m g lc sin q = τ with J = I + m lc² (inertia about the pivot). The base
    parameters are θ = [J, mgl] with mgl = m g lc; M = [J], C = [0], G = [mgl sin q],
    U = −mgl cos q, so q = 0 hangs down (stable) and q = π points up (unstable).

    Parameters
    ----------
    m : float
        Mass of the link [kg].
    lc : float
        Distance from the pivot to the centre of mass [m].
    I : float
        Inertia about the centre of mass [kg·m²].
    g : float
        Gravitational acceleration [m/s²].

    Examples
    --------
    >>> p = Pendulum()
    >>> p.base_parameters().tolist()
    [0.5, 4.905]
    >>> p.gravity([math.pi / 2]).round(3).tolist()
    [4.905]
    """

    m: float = 1.0
    lc: float = 0.5
    I: float = 0.25  # noqa: E741 - the usual symbol of an inertia
    g: float = 9.81

    parameter_names = ("J", "mgl")
    #: Units of the entries of θ (used in reports and CSV headers).
    parameter_units = {"J": "kg*m^2", "mgl": "N*m"}
    n_dof = 1

    def __post_init__(self) -> None:
        for name in ("m", "lc", "I", "g"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
                raise InvalidArgumentError(f"Pendulum.{name} must be a finite number, got {value!r}")
        if self.m <= 0:
            raise InvalidArgumentError(f"Pendulum.m must be positive, got {self.m!r}")
        for name in ("lc", "I", "g"):
            if getattr(self, name) < 0:
                raise InvalidArgumentError(f"Pendulum.{name} must be >= 0, got {getattr(self, name)!r}")
        if self.I + self.m * self.lc**2 <= 0:
            raise InvalidArgumentError("Pendulum: the inertia about the pivot I + m lc² must be positive")

    def base_parameters(self) -> np.ndarray:
        """The true θ = [J, mgl]."""
        return np.array([self.I + self.m * self.lc**2, self.m * self.g * self.lc])

    def model_kernel(self) -> ModelKernel:
        """The compiled kernels (:mod:`balsi.models.kernels`); no constants (g is in θ).

        Examples
        --------
        >>> Pendulum().model_kernel().mass_and_bias
        'balsi.models.kernels:pendulum_mass_and_bias'
        """
        from .kernels import ModelKernel

        return ModelKernel(
            mass_and_bias="balsi.models.kernels:pendulum_mass_and_bias",
            momentum_equation="balsi.models.kernels:pendulum_momentum_equation",
            regressor="balsi.models.kernels:pendulum_regressor",
        )

    def _mass_matrix(self, q: np.ndarray, theta: np.ndarray) -> np.ndarray:
        return np.array([[theta[0]]])

    def _coriolis_matrix(self, q: np.ndarray, qd: np.ndarray, theta: np.ndarray) -> np.ndarray:
        return np.zeros((1, 1))

    def _gravity(self, q: np.ndarray, theta: np.ndarray) -> np.ndarray:
        return np.array([theta[1] * math.sin(q[0])])

    def _momentum_regressor(self, q: np.ndarray, qd: np.ndarray) -> np.ndarray:
        return np.array([[qd[0], 0.0]])

    def _momentum_rate_regressor(self, q: np.ndarray, qd: np.ndarray) -> np.ndarray:
        return np.array([[0.0, -math.sin(q[0])]])

    def _potential_energy(self, q: np.ndarray, theta: np.ndarray) -> float:
        return -float(theta[1]) * math.cos(q[0])
