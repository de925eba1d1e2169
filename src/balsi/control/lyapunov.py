"""The trigger's Lyapunov function V(θ̂, e) and margin a(e) (eq. (11)).

The error vector is e = [e1, e2] with e1 = q − q_des and e2 = q̇ − q̇_des, for any number
of joints. Any callable
``V(theta_hat, e) -> float`` and ``a(e) -> float`` can replace these objects.

The formulas are those of :mod:`balsi.control.law_equations`, which this module runs
interpreted; each object also names its compiled twin: ``kernel()`` returns
``("module:function", p)`` for the same function under numba, ``V(theta, e, p)`` or
``a(e, p)`` (:func:`balsi.control.levels.level_module`; a user callable has none and runs
in Python). The controller FMU compiles their C.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

from ..core.checks import as_gain_matrix, as_positive_scalar
from ..core.equations import interpreted
from ..core.errors import InvalidArgumentError
from .law_equations import LEVEL_FUNCTIONS

__all__ = ["TrackingLyapunov", "BacksteppingLyapunov", "QuadraticMargin"]

_LEVELS = interpreted(LEVEL_FUNCTIONS)


def _compiled(function: str) -> str:
    from .levels import level_module

    return f"{level_module(load=False)}:{function}"  # numba is imported by whoever resolves it


@dataclass(frozen=True)
class TrackingLyapunov:
    """V(θ̂, e) = ½ (w_p |e1|² + w_v |e2|²); the paper's trigger uses w_p = 1, w_v = 2.5.

    Parameters
    ----------
    position_weight, velocity_weight : float
        Positive weights w_p and w_v.

    Examples
    --------
    >>> V = TrackingLyapunov()
    >>> V(None, np.array([1.0, 0.0, 0.0, 2.0]))
    5.5
    """

    position_weight: float = 1.0
    velocity_weight: float = 2.5

    def __post_init__(self) -> None:
        as_positive_scalar(self.position_weight, "position_weight")
        as_positive_scalar(self.velocity_weight, "velocity_weight")

    def kernel(self) -> tuple[str, np.ndarray]:
        """The compiled V(theta, e, p): ``("<module>:tracking_lyapunov", [w_p, w_v])``.

        Examples
        --------
        >>> name, p = TrackingLyapunov().kernel()
        >>> name.endswith(":tracking_lyapunov"), p.tolist()
        (True, [1.0, 2.5])
        """
        return _compiled("tracking_lyapunov"), np.array([self.position_weight, self.velocity_weight], dtype=float)

    def __call__(self, theta_hat: Any, e: np.ndarray) -> float:
        w = [float(self.position_weight), float(self.velocity_weight)]
        return float(_LEVELS["tracking_lyapunov"](None, np.asarray(e, dtype=float).tolist(), w))


@dataclass(frozen=True)
class BacksteppingLyapunov:
    """The backstepping function (37): V = ½|e1|² + ½|z|², z = e2 + α e1.

    Parameters
    ----------
    alpha : array_like
        The controller's α (scalar, diagonal or matrix).
    n_dof : int, optional
        Number of joints. By default it is the size of a diagonal or matrix ``alpha``; a
        scalar ``alpha`` then applies to any number of joints (the size of e).

    Raises
    ------
    InvalidArgumentError
        If ``alpha`` is not a positive definite gain, or (when called) e does not have
        length 2·n_dof.

    Examples
    --------
    >>> V = BacksteppingLyapunov(alpha=1.0)
    >>> V(None, np.array([1.0, -1.0]))
    0.5
    >>> BacksteppingLyapunov(alpha=[1.0, 2.0, 3.0]).n_dof
    3
    """

    alpha: Any = 1.0
    n_dof: int | None = None
    _alpha: Any = field(init=False, repr=False, compare=False)
    _p: list[float] = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        arr = np.asarray(self.alpha, dtype=float) if not isinstance(self.alpha, str) else None
        n = self.n_dof
        if n is None and arr is not None and arr.ndim > 0:
            n = int(arr.shape[0])
            object.__setattr__(self, "n_dof", n)
        if n is None:  # a scalar gain, for any number of joints
            object.__setattr__(self, "_alpha", float(as_gain_matrix(self.alpha, "alpha", 1)[0, 0]))
        else:
            object.__setattr__(self, "_alpha", as_gain_matrix(self.alpha, "alpha", n))
        object.__setattr__(self, "_p", self._data().tolist())

    def kernel(self) -> tuple[str, np.ndarray]:
        """The compiled V(theta, e, p): ``p = [0, α]`` for a scalar α, else ``[n_dof, α (row-major)]``.

        Examples
        --------
        >>> BacksteppingLyapunov(alpha=[1.0, 2.0]).kernel()[1].tolist()
        [2.0, 1.0, 0.0, 0.0, 2.0]
        """
        return _compiled("backstepping_lyapunov"), self._data()

    def _data(self) -> np.ndarray:
        if self.n_dof is None:
            return np.array([0.0, self._alpha])
        return np.concatenate(([float(self.n_dof)], np.asarray(self._alpha, dtype=float).ravel()))

    def __call__(self, theta_hat: Any, e: np.ndarray) -> float:
        e = np.asarray(e, dtype=float)
        if self.n_dof is not None and e.shape[0] != 2 * self.n_dof:
            raise InvalidArgumentError(f"e must have length {2 * self.n_dof} (2 n_dof), got {e.shape[0]}")
        return float(_LEVELS["backstepping_lyapunov"](None, e.tolist(), self._p))


@dataclass(frozen=True)
class QuadraticMargin:
    """a(e) = c |e|²; the paper uses c = 0.8.

    Parameters
    ----------
    gain : float
        Positive c.

    Examples
    --------
    >>> QuadraticMargin()(np.array([1.0, 1.0]))
    1.6
    """

    gain: float = 0.8

    def __post_init__(self) -> None:
        as_positive_scalar(self.gain, "gain")

    def kernel(self) -> tuple[str, np.ndarray]:
        """The compiled a(e, p): ``("balsi.control.kernels:quadratic_margin", [c])``.

        Examples
        --------
        >>> name, p = QuadraticMargin(0.5).kernel()
        >>> name.endswith(":quadratic_margin"), p.tolist()
        (True, [0.5])
        """
        return _compiled("quadratic_margin"), np.array([float(self.gain)])

    def __call__(self, e: np.ndarray) -> float:
        return float(_LEVELS["quadratic_margin"](np.asarray(e, dtype=float).tolist(), [float(self.gain)]))
