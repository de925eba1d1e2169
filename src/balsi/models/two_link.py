"""The planar two-link arm of the source paper, eqs. (43)–(45)."""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from ..core.checks import as_vector
from ..core.errors import InvalidArgumentError
from .described import DescribedModel
from .friction import COULOMB_VELOCITY

__all__ = ["TwoLinkArm"]


@dataclass(frozen=True)
class TwoLinkArm(DescribedModel):
    """Planar two-link manipulator with a payload-carrying second link.

    Its equations are :mod:`balsi.models.two_link_equations` (Python, compiled and FMU
    paths all run them).

    The base parameters are θ = [a1, a2, a3, a4, b1, b2c, b2s] with

    - a1 = I1 + m1 lc1² + Ie + me lce² + me l1², a2 = Ie + me lce²,
    - a3 = me l1 lce cos δe, a4 = me l1 lce sin δe,
    - b1 = (m1 lc1 + me l1) g, b2c = me lce g cos δe, b2s = me lce g sin δe.

    M = [[a1 + 2a3 c2 + 2a4 s2, a2 + a3 c2 + a4 s2], [·, a2]],
    C = [[−q̇2 h, −(q̇1 + q̇2) h], [q̇1 h, 0]] with h = a3 s2 − a4 c2, and
    G = σ [b1 cos q1 + b2c cos q12 + b2s sin q12, b2c cos q12 + b2s sin q12].

    Conventions: joint angles are measured from the x axis; the centre of mass of link 2
    sits at distance lce from joint 2 at angle −δe from the link's axis, i.e. at absolute
    angle q1 + q2 − δe. The potential energy is U = −σ g · (mass-weighted height) with
    σ = ``gravity_sign``: σ = +1 is gravity along −y (the usual picture); the paper's
    eq. (45) has σ = −1 (gravity along +y), for which the fully extended unstable
    equilibrium is q = (−π/2, 0).

    Parameters
    ----------
    m1, l1, lc1, I1 : float
        Mass, length, centre-of-mass distance and inertia (about its centre of mass) of link 1.
    me, lce, Ie : float
        The same for link 2 with its payload.
    delta_e : float
        Angle of link 2's centre of mass from the link's axis (rad).
    g : float
        Gravitational acceleration (m/s²).
    gravity_sign : {-1, 1}
        σ above; −1 is eq. (45) as printed.
    friction : mapping, optional
        Keyword only. ``{joint: {"viscous": f_v, "coulomb": f_c}}`` for the joints ``"joint1"``
        (the shoulder, q1) and ``"joint2"`` (the elbow, q2): adds f_v q̇_j + f_c tanh(q̇_j / v_c)
        to joint j's torque balance and ``joint{j}_fv``, ``joint{j}_fc`` to θ
        (:mod:`balsi.models.friction`).
    armature : mapping, optional
        Keyword only. ``{joint: i_a}``: rotor inertia on M's diagonal. ``joint1_ia`` only ever
        appears with a1, so it is regrouped onto it (a1 then stands for a1 + joint1_ia,
        :meth:`describe_base`); ``joint2_ia`` gets an entry of its own.
    coulomb_velocity : float
        Keyword only. v_c of the Coulomb term (rad/s).

    Examples
    --------
    >>> arm = TwoLinkArm()
    >>> arm.base_parameters()[:4].round(3).tolist()
    [3.34, 0.97, 1.2, 0.0]
    >>> arm.mass_matrix([0.0, 0.0])
    array([[5.74, 2.17],
           [2.17, 0.97]])
    """

    m1: float = 1.0
    l1: float = 1.0
    lc1: float = 0.5
    I1: float = 0.12
    me: float = 2.0
    lce: float = 0.6
    Ie: float = 0.25
    delta_e: float = 0.0
    g: float = 9.81
    gravity_sign: int = -1
    friction: Any = field(default=None, kw_only=True)
    armature: Any = field(default=None, kw_only=True)
    coulomb_velocity: float = field(default=COULOMB_VELOCITY, kw_only=True)

    parameter_names = ("a1", "a2", "a3", "a4", "b1", "b2c", "b2s")
    n_dof = 2
    #: The joints' names (friction and armature keys): the shoulder and the elbow.
    joint_names = ("joint1", "joint2")
    equations = "balsi.models.two_link_equations"

    def __post_init__(self) -> None:
        for name in ("m1", "l1", "lc1", "I1", "me", "lce", "Ie", "delta_e", "g"):
            value = getattr(self, name)
            if not isinstance(value, (int, float)) or not math.isfinite(value):
                raise InvalidArgumentError(f"TwoLinkArm.{name} must be a finite number, got {value!r}")
        for name in ("m1", "l1", "me"):
            if getattr(self, name) <= 0:
                raise InvalidArgumentError(f"TwoLinkArm.{name} must be positive, got {getattr(self, name)!r}")
        for name in ("lc1", "I1", "lce", "Ie", "g"):
            if getattr(self, name) < 0:
                raise InvalidArgumentError(f"TwoLinkArm.{name} must be >= 0, got {getattr(self, name)!r}")
        if self.gravity_sign not in (-1, 1):
            raise InvalidArgumentError(f"TwoLinkArm.gravity_sign must be -1 or 1, got {self.gravity_sign!r}")
        super().__post_init__()

    # -- the paper's parametrisation -------------------------------------------------

    @staticmethod
    def seed_theta(theta: Any) -> np.ndarray:
        """The paper's θ = [a1, a2, a3² − a4², a3·a4] from the base parameters.

        Parameters
        ----------
        theta : array_like
            Base parameters (at least a1..a4; longer vectors are accepted).

        Examples
        --------
        >>> TwoLinkArm.seed_theta([3.34, 0.97, 1.2, 0.0])
        array([3.34, 0.97, 1.44, 0.  ])
        """
        th = np.asarray(theta, dtype=float).reshape(-1)
        if th.size < 4:
            raise InvalidArgumentError(f"theta must hold at least a1..a4, got length {th.size}")
        a1, a2, a3, a4 = th[:4]
        return np.array([a1, a2, a3 * a3 - a4 * a4, a3 * a4])

    @staticmethod
    def from_seed_theta(seed: Any) -> np.ndarray:
        """Invert :meth:`seed_theta`: [a1, a2, a3, a4] with a3 > 0 (or a3 = 0 when both vanish).

        With s = a3² − a4² and p = a3·a4, a3² = (s + √(s² + 4p²)) / 2.

        Examples
        --------
        >>> np.round(TwoLinkArm.from_seed_theta([2.338, 0.291, 0.72, 0.2]), 4)
        array([2.338 , 0.291 , 0.8785, 0.2277])
        """
        s = as_vector(seed, "seed", 4)
        a1, a2, diff, prod = s
        a3_sq = 0.5 * (diff + math.hypot(diff, 2.0 * prod))
        if a3_sq <= 0.0:
            if prod != 0.0:
                raise InvalidArgumentError("seed theta has no real a3 > 0")
            return np.array([a1, a2, 0.0, math.sqrt(max(-diff, 0.0))])
        a3 = math.sqrt(a3_sq)
        return np.array([a1, a2, a3, prod / a3])
