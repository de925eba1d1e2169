"""Smooth, reproducible measurement noise for adaptive-step simulations.

An adaptive ODE solver cannot integrate white noise drawn at each call: the right-hand
side would not be a function of time, and a rejected step would see different
values. The noise here is a *fixed function of time*: per channel a sum of K cosines
with seeded random frequencies (uniform in (0, bandwidth]) and phases,

    n(t) = σ · sqrt(2 / K) · Σ_k cos(2π f_k t + φ_k),

whose time-averaged power is σ² and whose spectrum is confined to the band. It is
smooth (the solver's error control stays meaningful), identical for every
re-evaluation at the same t, and identical across processes for the same seed.

:func:`noisy_plant` fuses the noise with the plant: the block's state is the true
(q, q̇) and its outputs are the measurements q + n_q(t), q̇ + n_q̇(t), which both the
controller and the identifier read. The applied torque is exact (it is the computed
command), so the identifier's P = ∫τ is noise-free and Φ carries the noise
(errors in the regressors). The response's *states* remain the truth.

The noise is data (amplitudes, frequencies, phases), so a noisy plant compiles whenever
its plant does: its compiled output adds the same sums of cosines.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from ..core.blocks import HybridIOSystem
from ..core.checks import as_vector
from ..core.errors import InvalidArgumentError, SizeLimitError
from ..core.kernels import BlockKernel
from .euler_lagrange import EulerLagrangeModel

__all__ = ["BandLimitedNoise", "noisy_plant", "MAX_COMPONENTS"]

#: The most cosines per channel (each costs one cosine per channel and evaluation).
MAX_COMPONENTS = 100_000


@dataclass(frozen=True)
class BandLimitedNoise:
    """A seeded band-limited noise signal n(t) (module docstring).

    Parameters
    ----------
    std : float or sequence of float
        RMS σ of each channel (a scalar applies to all channels); 0 gives silence.
    n_channels : int
        Number of channels.
    bandwidth : float
        Highest frequency [Hz].
    components : int
        Cosines per channel K.
    seed : int
        Seed of the frequencies and phases.

    Examples
    --------
    >>> n = BandLimitedNoise(0.01, 2, bandwidth=5.0, seed=3)
    >>> bool(np.array_equal(n(1.25), BandLimitedNoise(0.01, 2, bandwidth=5.0, seed=3)(1.25)))
    True
    >>> t = np.linspace(0.0, 200.0, 20001)
    >>> round(float(np.sqrt(np.mean(n.sample(t)[0] ** 2))), 3)
    0.01
    """

    std: Any
    n_channels: int
    bandwidth: float = 2.0
    components: int = 16
    seed: int = 0
    _amp: np.ndarray = field(init=False, repr=False, compare=False)
    _omega: np.ndarray = field(init=False, repr=False, compare=False)
    _phase: np.ndarray = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        if not isinstance(self.n_channels, int) or self.n_channels < 1:
            raise InvalidArgumentError(f"n_channels must be a positive int, got {self.n_channels!r}")
        if np.ndim(self.std) == 0:
            std = np.full(self.n_channels, as_vector(self.std, "std", 1, finite=False)[0])
        else:
            std = as_vector(self.std, "std", self.n_channels, finite=False)
        if np.any(std < 0) or not np.all(np.isfinite(std)):
            raise InvalidArgumentError(f"std must be finite and >= 0, got {self.std!r}")
        bw = float(self.bandwidth)
        if not (bw > 0.0 and math.isfinite(bw)):
            raise InvalidArgumentError(f"bandwidth must be a positive number of Hz, got {self.bandwidth!r}")
        if not isinstance(self.components, int) or isinstance(self.components, bool) or self.components < 1:
            raise InvalidArgumentError(f"components must be a positive int, got {self.components!r}")
        if self.components > MAX_COMPONENTS:
            raise SizeLimitError(f"components: expected at most {MAX_COMPONENTS:,} cosines per channel, "
                                 f"got {self.components:,}")
        if not isinstance(self.seed, (int, np.integer)) or isinstance(self.seed, bool):
            raise InvalidArgumentError(f"seed must be an int, got {self.seed!r}")
        rng = np.random.default_rng([int(self.seed), 0x6E6F6973])  # 'nois': keep streams apart
        k = self.components
        freq = bw * (1.0 - rng.random((self.n_channels, k)))  # uniform in (0, bw]
        object.__setattr__(self, "_omega", 2.0 * math.pi * freq)
        object.__setattr__(self, "_phase", 2.0 * math.pi * rng.random((self.n_channels, k)))
        object.__setattr__(self, "_amp", std * math.sqrt(2.0 / k))

    def __call__(self, t: float) -> np.ndarray:
        """The noise at time ``t``, shape (n_channels,)."""
        return self._amp * np.cos(self._omega * t + self._phase).sum(axis=1)

    def sample(self, t: Any) -> np.ndarray:
        """The noise at several times, shape (n_channels, len(t)).

        Examples
        --------
        >>> BandLimitedNoise(0.01, 3).sample([0.0, 1.0, 2.0]).shape
        (3, 3)
        """
        t = as_vector(t, "t")
        return self._amp[:, None] * np.cos(self._omega[:, :, None] * t + self._phase[:, :, None]).sum(axis=1)


def noisy_plant(
    model: EulerLagrangeModel,
    angle_std: float,
    rate_std: float | None = None,
    *,
    bandwidth: float = 2.0,
    components: int = 16,
    seed: int = 0,
    name: str = "arm",
    theta: Any = None,
) -> HybridIOSystem:
    """The model's plant block with band-limited noise added to its measured outputs.

    Parameters
    ----------
    model : EulerLagrangeModel
        The plant model.
    angle_std : float
        RMS of the angle noise [rad].
    rate_std : float, optional
        RMS of the rate noise [rad/s] (default ``angle_std``).
    bandwidth, components, seed
        See :class:`BandLimitedNoise`; the rate channels use an independent stream.
    name : str
        Block name (``"arm"`` makes it a drop-in for :func:`balsi.cases.paper`'s ``plant``).
    theta : array_like, optional
        The plant's parameters (default the true ones).

    Returns
    -------
    HybridIOSystem
        The noisy plant; it has a compiled kernel when ``model.plant()`` has one.

    Examples
    --------
    >>> from balsi.models import TwoLinkArm
    >>> blk = noisy_plant(TwoLinkArm(), 1e-3, seed=1)
    >>> y = blk.outfcn(0.5, np.zeros(4), np.zeros(2), {})
    >>> bool(0 < np.abs(y).max() < 1e-2), blk.state_labels == blk.output_labels
    (True, True)
    """
    if not isinstance(model, EulerLagrangeModel):
        raise TypeError(f"model must be an EulerLagrangeModel, got {type(model).__name__}")
    n = model.n_dof
    rate_std = angle_std if rate_std is None else rate_std
    nq = BandLimitedNoise(angle_std, n, bandwidth, components, seed=2 * int(seed))
    nqd = BandLimitedNoise(rate_std, n, bandwidth, components, seed=2 * int(seed) + 1)
    base = model.plant(name=name, theta=theta)

    def outfcn(t: float, x: np.ndarray, u: Any, params: Any) -> np.ndarray:
        out = np.array(x, dtype=float)
        out[:n] += nq(t)
        out[n:] += nqd(t)
        return out

    def kernel(params: Mapping[str, Any]) -> BlockKernel | None:
        plant = base.compiled_kernel(params)
        if plant is None or plant.output is not None:
            return None  # the plant runs in Python, or its outputs are not its state
        from .kernels import noisy_output

        # Both noises as one of 2n channels: the angles' rows, then the rates'.
        amp = np.concatenate((nq._amp, nqd._amp))
        omega = np.concatenate((nq._omega, nqd._omega))
        phase = np.concatenate((nq._phase, nqd._phase))
        return BlockKernel(
            output=noisy_output(plant.params.size, 2 * n, components),
            derivative=plant.derivative,
            params=np.concatenate((plant.params, amp, omega.ravel(), phase.ravel())),
        )

    blk = HybridIOSystem(
        base.updfcn,
        outfcn,
        inputs=list(base.input_labels),
        outputs=list(base.output_labels),
        states=list(base.state_labels),
        name=name,
        feedthrough=False,
        kernel=kernel,
    )
    blk.noise = (nq, nqd)
    return blk
