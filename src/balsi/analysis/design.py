"""Designs of studies: Monte Carlo draws crossed with a grid, as a list of :class:`RunSpec`.

A design has ``n`` replicates per grid cell. Replicate r draws its random settings from
``numpy.random.default_rng([seed, r])`` in a fixed order (scales, q0, q̇0, α, β, noise
seed), whatever is enabled, so

- run settings depend only on (seed, r, cell), not on which runs already finished,
  the executor or the order of completion (resumable and reproducible);
- every grid cell sees the same draws (common random numbers: a noise-level grid
  compares the levels on the same initial guesses).

``run_id = cell * n + r``, cells in the order of :meth:`SweepDesign.cells`.
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Mapping, Sequence
from dataclasses import asdict, dataclass, field, replace
from typing import Any

import numpy as np

from ..core.checks import as_positive_scalar
from ..core.errors import InvalidArgumentError
from .study import RunSpec

__all__ = ["SweepDesign", "GRID_FIELDS"]

#: Settings a grid may vary (``scale`` sets one common factor for every unknown).
GRID_FIELDS = ("alpha", "beta", "period", "margin", "noise", "noise_rate", "gamma", "scale")


def _range(value: Any, name: str, *, positive: bool = False) -> tuple[float, float] | None:
    if value is None:
        return None
    try:
        lo, hi = (float(v) for v in value)
    except (TypeError, ValueError) as exc:
        raise InvalidArgumentError(f"{name} must be a pair (low, high), got {value!r}") from exc
    if not (math.isfinite(lo) and math.isfinite(hi) and lo <= hi):
        raise InvalidArgumentError(f"{name} must be finite with low <= high, got {value!r}")
    if positive and lo <= 0.0:
        raise InvalidArgumentError(f"{name} must be positive, got {value!r}")
    return lo, hi


@dataclass(frozen=True)
class SweepDesign:
    """A Monte Carlo design crossed with a grid over the paper scenario.

    Parameters
    ----------
    n : int
        Replicates (random draws) per grid cell.
    seed : int
        Seed of the draws.
    scale_range : (float, float) or None
        Each unknown's initial guess is its true value times a factor drawn uniformly
        from this range (None: the paper's initial guess).
    q0_spread, qd0_spread : float
        Half-widths of uniform perturbations of the paper's q(0) [rad] and q̇(0) [rad/s].
    alpha_range, beta_range : (float, float) or None
        Log-uniform ranges of the gains (None: ``base.alpha`` / ``base.beta``).
    grid : mapping of str to sequence of float
        Values of settings in :data:`GRID_FIELDS`, crossed (a full factorial).
    base : RunSpec
        Everything else (unknowns, horizon, update law, noise, solver, ...). A grid over
        ``noise`` also sets ``noise_rate`` to the same value, unless ``noise_rate`` is
        gridded too or ``base.noise_rate`` differs from ``base.noise``.

    Examples
    --------
    >>> d = SweepDesign(n=3, grid={"noise": [0.0, 0.01]})
    >>> runs = d.runs()
    >>> len(runs), runs[4].run_id, runs[4].noise, runs[4].scale == runs[1].scale
    (6, 4, 0.01, True)
    """

    n: int
    seed: int = 0
    scale_range: tuple[float, float] | None = (0.3, 1.0)
    q0_spread: float = 0.0
    qd0_spread: float = 0.0
    alpha_range: tuple[float, float] | None = None
    beta_range: tuple[float, float] | None = None
    grid: Mapping[str, Sequence[float]] = field(default_factory=dict)
    base: RunSpec = field(default_factory=RunSpec)

    def __post_init__(self) -> None:
        if not isinstance(self.n, int) or isinstance(self.n, bool) or self.n < 1:
            raise InvalidArgumentError(f"n must be a positive int, got {self.n!r}")
        if not isinstance(self.seed, int) or isinstance(self.seed, bool) or self.seed < 0:
            raise InvalidArgumentError(f"seed must be a non-negative int, got {self.seed!r}")
        object.__setattr__(self, "scale_range", _range(self.scale_range, "scale_range", positive=True))
        object.__setattr__(self, "alpha_range", _range(self.alpha_range, "alpha_range", positive=True))
        object.__setattr__(self, "beta_range", _range(self.beta_range, "beta_range", positive=True))
        for name in ("q0_spread", "qd0_spread"):
            val = float(getattr(self, name))
            if not (val >= 0.0 and math.isfinite(val)):
                raise InvalidArgumentError(f"{name} must be finite and >= 0, got {val!r}")
        if not isinstance(self.base, RunSpec):
            raise InvalidArgumentError(f"base must be a RunSpec, got {type(self.base).__name__}")
        grid = {}
        for key, values in dict(self.grid).items():
            if key not in GRID_FIELDS:
                raise InvalidArgumentError(f"grid: unknown setting {key!r}; choose from {GRID_FIELDS}")
            vals = tuple(float(v) for v in np.atleast_1d(np.asarray(values, dtype=float)))
            if not vals:
                raise InvalidArgumentError(f"grid: {key} has no values")
            if key in ("alpha", "beta", "period", "margin", "gamma", "scale"):
                for v in vals:
                    as_positive_scalar(v, f"grid {key}")
            grid[key] = vals
        object.__setattr__(self, "grid", grid)

    def cells(self) -> list[dict[str, float]]:
        """The grid cells (one empty cell without a grid)."""
        keys = list(self.grid)
        return [dict(zip(keys, combo)) for combo in itertools.product(*(self.grid[k] for k in keys))]

    @property
    def size(self) -> int:
        """Number of runs."""
        return self.n * len(self.cells())

    def _draw(self, r: int) -> dict[str, Any]:
        rng = np.random.default_rng([self.seed, r])
        base = self.base
        m = len(base.unknown)
        u_scale = rng.random(m)
        u_q0, u_qd0 = rng.random(2), rng.random(2)
        u_alpha, u_beta = rng.random(), rng.random()
        noise_seed = int(rng.integers(0, 2**31 - 1))
        out: dict[str, Any] = {"noise_seed": noise_seed}
        if self.scale_range is not None:
            lo, hi = self.scale_range
            out["scale"] = tuple(float(v) for v in lo + (hi - lo) * u_scale)
        out["q0"] = tuple(float(v) for v in np.asarray(base.q0) + self.q0_spread * (2.0 * u_q0 - 1.0))
        out["qd0"] = tuple(float(v) for v in np.asarray(base.qd0) + self.qd0_spread * (2.0 * u_qd0 - 1.0))
        for key, rng_range, u in (("alpha", self.alpha_range, u_alpha), ("beta", self.beta_range, u_beta)):
            if rng_range is not None:
                lo, hi = math.log(rng_range[0]), math.log(rng_range[1])
                out[key] = float(math.exp(lo + (hi - lo) * u))
        return out

    def runs(self) -> list[RunSpec]:
        """Every run, in ``run_id`` order."""
        draws = [self._draw(r) for r in range(self.n)]
        out = []
        for c, cell in enumerate(self.cells()):
            for r, draw in enumerate(draws):
                settings = dict(draw)
                for key, val in cell.items():
                    if key == "scale":
                        settings["scale"] = (val,) * len(self.base.unknown)
                    else:
                        settings[key] = val
                if "noise" in settings and "noise_rate" not in cell and self.base.noise_rate == self.base.noise:
                    settings["noise_rate"] = settings["noise"]  # rates as noisy as angles unless set
                out.append(replace(self.base, run_id=c * self.n + r, **settings))
        return out

    def to_dict(self) -> dict[str, Any]:
        """A JSON-ready description (stored next to a sweep's table, compared on resume).

        Examples
        --------
        >>> SweepDesign(n=2).to_dict()["scale_range"]
        [0.3, 1.0]
        """
        base = asdict(self.base)
        base.pop("run_id")
        base.pop("noise_seed")
        base.pop("scale")
        for key in ("q0", "qd0", "unknown"):
            base[key] = list(base[key])
        return {
            "n": self.n,
            "seed": self.seed,
            "scale_range": None if self.scale_range is None else list(self.scale_range),
            "q0_spread": float(self.q0_spread),
            "qd0_spread": float(self.qd0_spread),
            "alpha_range": None if self.alpha_range is None else list(self.alpha_range),
            "beta_range": None if self.beta_range is None else list(self.beta_range),
            "grid": {k: list(v) for k, v in self.grid.items()},
            "base": base,
        }
