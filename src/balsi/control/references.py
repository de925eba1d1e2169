"""Reference generators: blocks that output q_des, q̇_des and q̈_des."""

from __future__ import annotations

import math
from abc import abstractmethod
from collections.abc import Callable, Mapping
from typing import Any

import numpy as np

from ..core.blocks import HybridIOSystem
from ..core.checks import as_positive_scalar, as_vector
from ..core.errors import InvalidArgumentError
from ..core.kernels import BlockKernel
from ..models.euler_lagrange import signal_names

__all__ = [
    "Reference",
    "ConstantReference",
    "SinusoidalReference",
    "MinimumJerkReference",
    "TrajectoryReference",
]


class Reference(HybridIOSystem):
    """Base class of reference blocks: no state, no input, outputs
    ``q{i}_des, qd{i}_des, qdd{i}_des``.

    Subclasses implement ``_evaluate(t)`` returning the stacked [q_des, qd_des, qdd_des].
    The built-in references (not :class:`TrajectoryReference`) have compiled kernels;
    a subclass that overrides ``_evaluate`` runs in Python.

    Parameters
    ----------
    n_dof : int
        Number of joints.
    name : str
        Block name.

    Examples
    --------
    >>> class Ramp(Reference):
    ...     def _evaluate(self, t):
    ...         return np.array([0.1 * t, 0.1, 0.0])
    >>> Ramp(1).evaluate(2.0)[0]
    array([0.2])
    """

    def __init__(self, n_dof: int, name: str = "reference") -> None:
        if not isinstance(n_dof, int) or n_dof < 1:
            raise InvalidArgumentError(f"n_dof must be a positive int, got {n_dof!r}")
        self.n_dof = n_dof
        sig = signal_names(n_dof)
        evaluate = self._evaluate

        def outfcn(t: float, x: Any, u: Any, params: Any) -> np.ndarray:
            return evaluate(t)

        super().__init__(
            None,
            outfcn,
            inputs=[],
            outputs=sig["q_des"] + sig["qd_des"] + sig["qdd_des"],
            name=name,
            feedthrough=False,
        )

    def evaluate(self, t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Return ``(q_des, qd_des, qdd_des)`` at time ``t``."""
        out = self._evaluate(float(t))
        n = self.n_dof
        return out[:n].copy(), out[n : 2 * n].copy(), out[2 * n :].copy()

    @abstractmethod
    def _evaluate(self, t: float) -> np.ndarray:
        """The stacked vector [q_des, qd_des, qdd_des] at ``t``."""

    def _output_kernel(self, owner: type, function: str, params: Any) -> BlockKernel | None:
        """The kernel ``balsi.control.kernels:function`` unless a subclass of ``owner``
        changed ``_evaluate``."""
        if type(self)._evaluate is not owner._evaluate:  # type: ignore[attr-defined]
            return None
        return BlockKernel(output=f"balsi.control.kernels:{function}", params=params)


class ConstantReference(Reference):
    """A constant set-point.

    Parameters
    ----------
    q_des : array_like
        Joint angles to hold.
    name : str
        Block name.

    Examples
    --------
    >>> ref = ConstantReference([-np.pi / 2, 0.0])
    >>> ref.evaluate(3.0)[0]
    array([-1.57079633,  0.        ])
    """

    def __init__(self, q_des: Any, name: str = "reference") -> None:
        q = as_vector(q_des, "q_des")
        self.q_des = q
        self._value = np.concatenate([q, np.zeros(2 * q.size)])
        super().__init__(q.size, name)

    def _evaluate(self, t: float) -> np.ndarray:
        return self._value

    def compiled_kernel(self, params: Mapping[str, Any]) -> BlockKernel | None:
        """The compiled output (:func:`balsi.control.kernels.constant_output`).

        Parameters
        ----------
        params : mapping
            The block's parameters (unused).

        Examples
        --------
        >>> ConstantReference([0.5]).compiled_kernel({}).params
        array([0.5, 0. , 0. ])
        """
        return self._output_kernel(ConstantReference, "constant_output", self._value)


class SinusoidalReference(Reference):
    """q_des(t) = offset + amplitude · sin(ω t + phase), per joint.

    Parameters
    ----------
    amplitude, frequency, phase, offset : array_like
        Per-joint vectors (or scalars broadcast to ``n_dof``); ``frequency`` ω is in rad/s.
    n_dof : int, optional
        Number of joints when all arguments are scalars.
    name : str
        Block name.

    Examples
    --------
    >>> ref = SinusoidalReference(amplitude=[0.5, 0.2], frequency=1.0)
    >>> np.round(ref.evaluate(0.0)[1], 3)
    array([0.5, 0.2])
    """

    def __init__(
        self,
        amplitude: Any,
        frequency: Any,
        phase: Any = 0.0,
        offset: Any = 0.0,
        *,
        n_dof: int | None = None,
        name: str = "reference",
    ) -> None:
        arrays = [np.atleast_1d(np.asarray(v, dtype=float)) for v in (amplitude, frequency, phase, offset)]
        n = n_dof if n_dof is not None else max(a.size for a in arrays)
        names = ("amplitude", "frequency", "phase", "offset")
        vals = []
        for arr, nm in zip(arrays, names):
            if arr.size == 1:
                arr = np.full(n, float(arr[0]))
            vals.append(as_vector(arr, nm, n))
        self.amplitude, self.frequency, self.phase, self.offset = vals
        super().__init__(n, name)

    def _evaluate(self, t: float) -> np.ndarray:
        arg = self.frequency * t + self.phase
        s, c = np.sin(arg), np.cos(arg)
        w = self.frequency
        return np.concatenate(
            [self.offset + self.amplitude * s, self.amplitude * w * c, -self.amplitude * w * w * s]
        )

    def compiled_kernel(self, params: Mapping[str, Any]) -> BlockKernel | None:
        """The compiled output (:func:`balsi.control.kernels.sinusoidal_output`).

        Parameters
        ----------
        params : mapping
            The block's parameters (unused).

        Examples
        --------
        >>> SinusoidalReference(0.5, 2.0).compiled_kernel({}).params.tolist()
        [0.5, 2.0, 0.0, 0.0]
        """
        data = np.concatenate((self.amplitude, self.frequency, self.phase, self.offset))
        return self._output_kernel(SinusoidalReference, "sinusoidal_output", data)


class MinimumJerkReference(Reference):
    """A quintic (minimum-jerk) move from ``q_start`` to ``q_end``, at rest at both ends.

    Parameters
    ----------
    q_start, q_end : array_like
        Start and end joint angles.
    duration : float
        Length of the move (s).
    t_start : float
        Time the move starts; before it the output is ``q_start``, after it ``q_end``.
    name : str
        Block name.

    Examples
    --------
    >>> ref = MinimumJerkReference([0.0], [1.0], duration=2.0)
    >>> ref.evaluate(1.0)[0]
    array([0.5])
    """

    def __init__(
        self, q_start: Any, q_end: Any, duration: float, t_start: float = 0.0, name: str = "reference"
    ) -> None:
        self.q_start = as_vector(q_start, "q_start")
        self.q_end = as_vector(q_end, "q_end", self.q_start.size)
        self.duration = as_positive_scalar(duration, "duration")
        self.t_start = float(t_start)
        if not math.isfinite(self.t_start):
            raise InvalidArgumentError(f"t_start must be finite, got {t_start!r}")
        super().__init__(self.q_start.size, name)

    def _evaluate(self, t: float) -> np.ndarray:
        s = min(max((t - self.t_start) / self.duration, 0.0), 1.0)
        d = self.q_end - self.q_start
        pos = s**3 * (10.0 - 15.0 * s + 6.0 * s * s)
        vel = 30.0 * s * s * (1.0 - s) ** 2 / self.duration
        acc = 60.0 * s * (1.0 - s) * (1.0 - 2.0 * s) / self.duration**2
        return np.concatenate([self.q_start + d * pos, d * vel, d * acc])

    def compiled_kernel(self, params: Mapping[str, Any]) -> BlockKernel | None:
        """The compiled output (:func:`balsi.control.kernels.minimum_jerk_output`).

        Parameters
        ----------
        params : mapping
            The block's parameters (unused).

        Examples
        --------
        >>> MinimumJerkReference([0.0], [1.0], duration=2.0).compiled_kernel({}).params.tolist()
        [0.0, 1.0, 2.0, 0.0]
        """
        data = np.concatenate((self.q_start, self.q_end, [self.duration, self.t_start]))
        return self._output_kernel(MinimumJerkReference, "minimum_jerk_output", data)


class TrajectoryReference(Reference):
    """A reference from user callables for the position and its two derivatives.

    Parameters
    ----------
    position, velocity, acceleration : callable
        Functions of time returning length-``n_dof`` arrays.
    n_dof : int
        Number of joints.
    name : str
        Block name.

    Examples
    --------
    >>> ref = TrajectoryReference(lambda t: [t * t], lambda t: [2 * t], lambda t: [2.0], n_dof=1)
    >>> ref.evaluate(3.0)[0]
    array([9.])
    """

    def __init__(
        self,
        position: Callable[[float], Any],
        velocity: Callable[[float], Any],
        acceleration: Callable[[float], Any],
        n_dof: int,
        name: str = "reference",
    ) -> None:
        for fn, nm in ((position, "position"), (velocity, "velocity"), (acceleration, "acceleration")):
            if not callable(fn):
                raise InvalidArgumentError(f"{nm} must be a callable of time")
        self._fns = (position, velocity, acceleration)
        super().__init__(n_dof, name)
        # Fail now, not deep inside a simulation, if the callables return the wrong size.
        for fn, nm in zip(self._fns, ("position", "velocity", "acceleration")):
            as_vector(fn(0.0), f"{nm}(0)", n_dof)

    def _evaluate(self, t: float) -> np.ndarray:
        return np.concatenate([np.asarray(fn(t), dtype=float).reshape(-1) for fn in self._fns])

    def compiled_kernel(self, params: Mapping[str, Any]) -> BlockKernel | None:
        """None: the user's callables run in Python.

        Parameters
        ----------
        params : mapping
            The block's parameters (unused).

        Examples
        --------
        >>> ref = TrajectoryReference(lambda t: [t], lambda t: [1.0], lambda t: [0.0], n_dof=1)
        >>> ref.compiled_kernel({}) is None
        True
        """
        return None
