"""A one-link pendulum driven at its pivot: the smallest Euler–Lagrange model."""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

from ..core.errors import InvalidArgumentError
from .described import DescribedModel
from .friction import COULOMB_VELOCITY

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
    friction : mapping, optional
        Keyword only. ``{"joint1": {"viscous": f_v, "coulomb": f_c}}`` (the pivot is
        ``"joint1"``): adds ``joint1_fv``, ``joint1_fc`` to θ (:mod:`balsi.models.friction`).
    armature : mapping, optional
        Keyword only. ``{"joint1": i_a}``: it only ever appears with J, so it is regrouped onto
        it (J then stands for J + joint1_ia).
    coulomb_velocity : float
        Keyword only. v_c of the Coulomb term (rad/s).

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
    friction: Any = field(default=None, kw_only=True)
    armature: Any = field(default=None, kw_only=True)
    coulomb_velocity: float = field(default=COULOMB_VELOCITY, kw_only=True)

    parameter_names = ("J", "mgl")
    #: The joint's name (friction and armature key): the pivot.
    joint_names = ("joint1",)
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
        super().__post_init__()
