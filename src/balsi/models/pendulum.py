"""A one-link pendulum driven at its pivot: the smallest Euler–Lagrange model."""

from __future__ import annotations

import math
from dataclasses import dataclass

from ..core.errors import InvalidArgumentError
from .described import DescribedModel

__all__ = ["Pendulum"]


@dataclass(frozen=True)
class Pendulum(DescribedModel):
    """A rigid link on a motor-driven pivot, angle q measured from the downward vertical.

    J q̈ + m g lc sin q = τ with J = I + m lc² (inertia about the pivot). The base
    parameters are θ = [J, mgl] with mgl = m g lc; M = [J], C = [0], G = [mgl sin q],
    U = −mgl cos q, so q = 0 hangs down (stable) and q = π points up (unstable). Its
    equations are :mod:`balsi.models.pendulum_equations`.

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
    equations = "balsi.models.pendulum_equations"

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
