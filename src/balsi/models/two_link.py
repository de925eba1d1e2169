"""The planar two-link arm of the source paper, eqs. (43)–(45)."""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np

from ..core.checks import as_vector
from ..core.errors import InvalidArgumentError
from .euler_lagrange import EulerLagrangeModel

if TYPE_CHECKING:
    from .kernels import ModelKernel

__all__ = ["TwoLinkArm"]


@dataclass(frozen=True)
class TwoLinkArm(EulerLagrangeModel):
    """Planar two-link manipulator with a payload-carrying second link.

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

    parameter_names = ("a1", "a2", "a3", "a4", "b1", "b2c", "b2s")
    n_dof = 2

    def __post_init__(self) -> None:
        for field in ("m1", "l1", "lc1", "I1", "me", "lce", "Ie", "delta_e", "g"):
            value = getattr(self, field)
            if not isinstance(value, (int, float)) or not math.isfinite(value):
                raise InvalidArgumentError(f"TwoLinkArm.{field} must be a finite number, got {value!r}")
        for field in ("m1", "l1", "me"):
            if getattr(self, field) <= 0:
                raise InvalidArgumentError(f"TwoLinkArm.{field} must be positive, got {getattr(self, field)!r}")
        for field in ("lc1", "I1", "lce", "Ie", "g"):
            if getattr(self, field) < 0:
                raise InvalidArgumentError(f"TwoLinkArm.{field} must be >= 0, got {getattr(self, field)!r}")
        if self.gravity_sign not in (-1, 1):
            raise InvalidArgumentError(f"TwoLinkArm.gravity_sign must be -1 or 1, got {self.gravity_sign!r}")

    def base_parameters(self) -> np.ndarray:
        """The true θ = [a1, a2, a3, a4, b1, b2c, b2s]."""
        a2 = self.Ie + self.me * self.lce**2
        a1 = self.I1 + self.m1 * self.lc1**2 + a2 + self.me * self.l1**2
        k = self.me * self.l1 * self.lce
        ce, se = math.cos(self.delta_e), math.sin(self.delta_e)
        b1 = (self.m1 * self.lc1 + self.me * self.l1) * self.g
        bg = self.me * self.lce * self.g
        return np.array([a1, a2, k * ce, k * se, b1, bg * ce, bg * se])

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

    # -- kernels -----------------------------------------------------------------------

    def model_kernel(self) -> ModelKernel:
        """The compiled kernels (:mod:`balsi.models.kernels`); constants ``[gravity_sign]``.

        Examples
        --------
        >>> TwoLinkArm(gravity_sign=1).model_kernel().momentum_equation
        'balsi.models.kernels:two_link_momentum_equation'
        """
        from .kernels import ModelKernel

        return ModelKernel(
            mass_and_bias="balsi.models.kernels:two_link_mass_and_bias",
            momentum_equation="balsi.models.kernels:two_link_momentum_equation",
            regressor="balsi.models.kernels:two_link_regressor",
            constants=[float(self.gravity_sign)],
        )

    def _mass_matrix(self, q: np.ndarray, theta: np.ndarray) -> np.ndarray:
        a1, a2, a3, a4 = theta[0], theta[1], theta[2], theta[3]
        c2, s2 = math.cos(q[1]), math.sin(q[1])
        m12 = a2 + a3 * c2 + a4 * s2
        return np.array([[a1 + 2.0 * (a3 * c2 + a4 * s2), m12], [m12, a2]])

    def _coriolis_matrix(self, q: np.ndarray, qd: np.ndarray, theta: np.ndarray) -> np.ndarray:
        a3, a4 = theta[2], theta[3]
        c2, s2 = math.cos(q[1]), math.sin(q[1])
        h = a3 * s2 - a4 * c2
        return np.array([[-qd[1] * h, -(qd[0] + qd[1]) * h], [qd[0] * h, 0.0]])

    def _gravity(self, q: np.ndarray, theta: np.ndarray) -> np.ndarray:
        b1, b2c, b2s = theta[4], theta[5], theta[6]
        q12 = q[0] + q[1]
        g2 = b2c * math.cos(q12) + b2s * math.sin(q12)
        sg = self.gravity_sign
        return np.array([sg * (b1 * math.cos(q[0]) + g2), sg * g2])

    def _momentum_regressor(self, q: np.ndarray, qd: np.ndarray) -> np.ndarray:
        c2, s2 = math.cos(q[1]), math.sin(q[1])
        w1, w2 = qd[0], qd[1]
        r = 2.0 * w1 + w2
        return np.array(
            [[w1, w2, c2 * r, s2 * r, 0.0, 0.0, 0.0], [0.0, w1 + w2, c2 * w1, s2 * w1, 0.0, 0.0, 0.0]]
        )

    def _momentum_rate_regressor(self, q: np.ndarray, qd: np.ndarray) -> np.ndarray:
        c2, s2 = math.cos(q[1]), math.sin(q[1])
        q12 = q[0] + q[1]
        c12, s12 = math.cos(q12), math.sin(q12)
        w = qd[0] * (qd[0] + qd[1])
        sg = -self.gravity_sign
        return np.array(
            [
                [0.0, 0.0, 0.0, 0.0, sg * math.cos(q[0]), sg * c12, sg * s12],
                [0.0, 0.0, -s2 * w, c2 * w, 0.0, sg * c12, sg * s12],
            ]
        )

    def _potential_energy(self, q: np.ndarray, theta: np.ndarray) -> float:
        b1, b2c, b2s = theta[4], theta[5], theta[6]
        q12 = q[0] + q[1]
        return self.gravity_sign * (b1 * math.sin(q[0]) + b2c * math.sin(q12) - b2s * math.cos(q12))

    def _mass_and_bias(self, q: np.ndarray, qd: np.ndarray, theta: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        q1, q2, w1, w2 = np.r_[q, qd].tolist()
        m11, m12, m22, bias1, bias2 = self._scalars(q1, q2, w1, w2, np.asarray(theta, float).tolist())
        return np.array([[m11, m12], [m12, m22]]), np.array([bias1, bias2])

    def _scalars(self, q1: float, q2: float, w1: float, w2: float, theta: list[float]) -> tuple[float, ...]:
        """M11, M12, M22 and the bias C q̇ + G from floats (the blocks' hot path)."""
        a1, a2, a3, a4, b1, b2c, b2s = theta
        c2, s2 = math.cos(q2), math.sin(q2)
        q12 = q1 + q2
        g2 = b2c * math.cos(q12) + b2s * math.sin(q12)
        sg = self.gravity_sign
        k = a3 * c2 + a4 * s2
        h = a3 * s2 - a4 * c2
        bias1 = -h * w2 * (2.0 * w1 + w2) + sg * (b1 * math.cos(q1) + g2)
        return a1 + 2.0 * k, a2 + k, a2, bias1, h * w1 * w1 + sg * g2

    def _forward_dynamics(self, q: np.ndarray, qd: np.ndarray, tau: np.ndarray, theta: np.ndarray) -> np.ndarray:
        return self._state_derivative(np.concatenate((q, qd)), tau, theta)[2:]

    def _state_derivative(self, x: np.ndarray, tau: np.ndarray, theta: np.ndarray) -> np.ndarray:
        q1, q2, w1, w2 = x.tolist()
        m11, m12, m22, bias1, bias2 = self._scalars(q1, q2, w1, w2, theta.tolist())
        t1, t2 = tau.tolist()
        r1, r2 = t1 - bias1, t2 - bias2
        det = m11 * m22 - m12 * m12
        return np.array((w1, w2, (m22 * r1 - m12 * r2) / det, (m11 * r2 - m12 * r1) / det))

    def _computed_torque(self, q: Any, qd: Any, v: Any, theta: Any) -> tuple[float, float]:
        m11, m12, m22, bias1, bias2 = self._scalars(q[0], q[1], qd[0], qd[1], theta)
        v1, v2 = v
        return m11 * v1 + m12 * v2 + bias1, m12 * v1 + m22 * v2 + bias2

    def _momentum_equation(self, q: np.ndarray, qd: np.ndarray, tau: np.ndarray) -> np.ndarray:
        q1, q2 = q.tolist()
        w1, w2 = qd.tolist()
        t1, t2 = tau.tolist()
        c2, s2 = math.cos(q2), math.sin(q2)
        c12, s12 = math.cos(q1 + q2), math.sin(q1 + q2)
        r, w = 2.0 * w1 + w2, w1 * (w1 + w2)
        sg = self.gravity_sign  # −Y_CG carries +σ on the gravity columns
        g1, g12c, g12s = sg * math.cos(q1), sg * c12, sg * s12
        # A flat tuple builds the array faster than nested lists.
        return np.array(
            (
                w1, w2, c2 * r, s2 * r, 0.0, 0.0, 0.0, 0.0,
                0.0, w1 + w2, c2 * w1, s2 * w1, 0.0, 0.0, 0.0, 0.0,
                0.0, 0.0, 0.0, 0.0, g1, g12c, g12s, t1,
                0.0, 0.0, s2 * w, -c2 * w, 0.0, g12c, g12s, t2,
            )
        ).reshape(4, 8)
