"""Designs of studies: Monte Carlo draws crossed with a grid, over dotted scenario keys.

A design varies settings of a base :class:`~balsi.scenario.Scenario` by dotted key
(``identifier.period``, ``controller.alpha``, ...). Each varied key has a
*distribution* written in a small grammar (:func:`parse_distribution`):

========================== ======== ==================================================
text                       kind     value of a run
========================== ======== ==================================================
``uniform(LO, HI)``        random   uniform in [LO, HI]
``loguniform(LO, HI)``     random   log-uniform in [LO, HI] (0 < LO)
``normal(MEAN, STD)``      random   normal
``choice(V1, V2, ...)``    random   one of the values, equally likely
``grid(LO, HI, K)``        grid     each of K equally spaced values from LO to HI
``loggrid(LO, HI, K)``     grid     each of K geometrically spaced values
``values(V1, V2, ...)``    grid     each of the values
``scale(D)``               either   the base scenario's value at the key times D; a
                                    vector (or matrix, or table of numbers) gets one
                                    random draw per element, or a common grid factor
``scale(D, common)``       either   one factor for the whole vector
========================== ======== ==================================================

Values V are TOML values (``1``, ``2.5``, ``"none"``, ``[1, 2]``); a bare word is a
string (``choice(exact, relaxed)``). Grid keys are crossed (a full factorial); random
keys are drawn for each of the ``n`` replicates. Replicate r draws key k from
``numpy.random.default_rng([seed, r, crc32(k)])``, so

- a run's settings depend only on (seed, r, key, cell), not on which runs already
  finished, the executor or the order of completion (resumable and reproducible);
- every grid cell sees the same draws (common random numbers), and adding a key to
  a design does not change the draws of the others.

``run_id = cell * n + r``, cells in the order of :meth:`SweepDesign.cells`.
"""

from __future__ import annotations

import itertools
import json
import math
import re
import tomllib
import zlib
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from ..core.errors import InvalidArgumentError

__all__ = ["Distribution", "parse_distribution", "SweepDesign", "RunSpec", "DISTRIBUTIONS"]

#: Names of the grammar's distributions and whether each is a grid (crossed) or random.
DISTRIBUTIONS = {"uniform": "random", "loguniform": "random", "normal": "random", "choice": "random",
                 "grid": "grid", "loggrid": "grid", "values": "grid", "scale": "either"}

_CALL = re.compile(r"^\s*([A-Za-z_]\w*)\s*\((.*)\)\s*$", re.DOTALL)


def _split_args(text: str, where: str) -> list[str]:
    """Split at top-level commas (not inside brackets, parentheses or quotes)."""
    out, depth, quote, cur = [], 0, "", []
    for ch in text:
        if quote:
            cur.append(ch)
            if ch == quote:
                quote = ""
            continue
        if ch in "\"'":
            quote = ch
        elif ch in "([{":
            depth += 1
        elif ch in ")]}":
            depth -= 1
            if depth < 0:
                raise InvalidArgumentError(f"{where}: unbalanced brackets")
        elif ch == "," and depth == 0:
            out.append("".join(cur).strip())
            cur = []
            continue
        cur.append(ch)
    if quote or depth:
        raise InvalidArgumentError(f"{where}: unbalanced quotes or brackets")
    last = "".join(cur).strip()
    if last or out:
        out.append(last)
    if any(not a for a in out):
        raise InvalidArgumentError(f"{where}: empty argument")
    return out


def _literal(text: str, where: str) -> Any:
    """A TOML value; a bare word is a string."""
    if re.fullmatch(r"[A-Za-z_][\w.\-]*", text) and text not in ("true", "false", "inf", "nan"):
        return text
    try:
        return tomllib.loads(f"v = {text}")["v"]
    except tomllib.TOMLDecodeError as exc:
        raise InvalidArgumentError(f"{where}: {text!r} is not a TOML value") from exc


def _number(text: str, where: str) -> float:
    val = _literal(text, where)
    if isinstance(val, bool) or not isinstance(val, (int, float)) or not math.isfinite(val):
        raise InvalidArgumentError(f"{where}: expected a finite number, got {text!r}")
    return float(val)


@dataclass(frozen=True)
class Distribution:
    """One parsed distribution of the grammar (module docstring).

    Parameters
    ----------
    kind : str
        The function name (``uniform``, ``grid``, ``scale``, ...).
    args : tuple
        Its numeric or literal arguments.
    inner : Distribution or None
        The distribution inside ``scale``.
    common : bool
        ``scale(D, common)``: one factor for a whole vector.
    text : str
        The canonical text (what the sweep's manifest stores).

    Examples
    --------
    >>> d = parse_distribution("grid(0, 1, 3)")
    >>> d.is_grid, d.grid_values()
    (True, [0.0, 0.5, 1.0])
    """

    kind: str
    args: tuple[Any, ...]
    inner: Distribution | None = None
    common: bool = False
    text: str = ""

    @property
    def is_grid(self) -> bool:
        """Whether the key is crossed (grid) rather than drawn per replicate."""
        if self.kind == "scale" and self.inner is not None:
            return self.inner.is_grid
        return DISTRIBUTIONS[self.kind] == "grid"

    def grid_values(self) -> list[Any]:
        """The values of a grid distribution (for ``scale``: the factors)."""
        if self.kind == "scale" and self.inner is not None:
            return self.inner.grid_values()
        if self.kind == "grid":
            lo, hi, k = self.args
            return [float(v) for v in np.linspace(lo, hi, int(k))]
        if self.kind == "loggrid":
            lo, hi, k = self.args
            return [float(v) for v in np.geomspace(lo, hi, int(k))]
        if self.kind == "values":
            return list(self.args)
        raise InvalidArgumentError(f"{self.text} is not a grid distribution")

    def draw(self, rng: np.random.Generator, size: int | None = None) -> Any:
        """One random value (or ``size`` of them, as a list) of a random distribution."""
        kind, a = self.kind, self.args
        if kind == "uniform":
            u = rng.random(size)
            v = a[0] + (a[1] - a[0]) * u
        elif kind == "loguniform":
            u = rng.random(size)
            v = np.exp(math.log(a[0]) + (math.log(a[1]) - math.log(a[0])) * u)
        elif kind == "normal":
            v = a[0] + a[1] * rng.standard_normal(size)
        elif kind == "choice":
            idx = rng.integers(0, len(a), size)
            return a[int(idx)] if size is None else [a[int(i)] for i in idx]
        else:
            raise InvalidArgumentError(f"{self.text} is not a random distribution")
        return float(v) if size is None else [float(x) for x in np.atleast_1d(v)]

    def bounds(self) -> list[Any]:
        """Representative values to validate against the scenario up front (the support's ends)."""
        if self.kind in ("uniform", "loguniform"):
            return [float(self.args[0]), float(self.args[1])]
        if self.kind == "normal":
            return [float(self.args[0])]
        if self.kind == "choice":
            return list(self.args)
        return self.grid_values()


def parse_distribution(text: str, key: str = "") -> Distribution:
    """Parse a distribution of the grammar (module docstring).

    Parameters
    ----------
    text : str
        For example ``"uniform(0.5, 1.5)"`` or ``"scale(uniform(0.3, 1))"``.
    key : str
        The dotted key it is for (starts every error message).

    Raises
    ------
    InvalidArgumentError
        With the key path, for an unknown function, a wrong argument count or a bad
        argument (LO > HI, STD < 0, K < 1, ...).

    Examples
    --------
    >>> parse_distribution("scale(uniform(0.3,1))", "identifier.theta_hat0").text
    'scale(uniform(0.3, 1.0))'
    >>> parse_distribution("choice(1, 2, none)").args
    (1, 2, 'none')
    """
    where = f"{key}: " if key else ""
    if not isinstance(text, str):
        raise InvalidArgumentError(f"{where}expected a distribution such as uniform(LO, HI), got {text!r}")
    m = _CALL.match(text)
    if not m:
        raise InvalidArgumentError(
            f"{where}expected a distribution such as uniform(LO, HI), grid(LO, HI, K) or choice(V1, V2), got {text!r} "
            f"(functions: {', '.join(DISTRIBUTIONS)}; use --set for a single value)"
        )
    kind, body = m.group(1), m.group(2)
    if kind not in DISTRIBUTIONS:
        raise InvalidArgumentError(f"{where}unknown distribution {kind!r}; choose from {', '.join(DISTRIBUTIONS)}")
    here = f"{where}{kind}()"
    args = _split_args(body, here)

    def need(count: int, names: str) -> None:
        if len(args) != count:
            raise InvalidArgumentError(f"{here} takes {count} arguments ({names}), got {len(args)}")

    if kind == "scale":
        if len(args) not in (1, 2) or (len(args) == 2 and args[1] != "common"):
            raise InvalidArgumentError(f"{here} takes a distribution and optionally the word common, got {body!r}")
        inner = parse_distribution(args[0], key)
        if inner.kind == "scale":
            raise InvalidArgumentError(f"{here}: scale() cannot be nested")
        for v in inner.bounds():
            if isinstance(v, bool) or not isinstance(v, (int, float)):
                raise InvalidArgumentError(f"{here}: the factors must be numbers, got {v!r}")
        common = len(args) == 2
        return Distribution("scale", (), inner, common, f"scale({inner.text}{', common' if common else ''})")
    if kind in ("uniform", "loguniform"):
        need(2, "LO, HI")
        lo, hi = (_number(a, here) for a in args)
        if lo > hi:
            raise InvalidArgumentError(f"{here}: expected LO <= HI, got {lo:g} > {hi:g}")
        if kind == "loguniform" and lo <= 0:
            raise InvalidArgumentError(f"{here}: expected 0 < LO, got {lo:g}")
        vals: tuple[Any, ...] = (lo, hi)
    elif kind == "normal":
        need(2, "MEAN, STD")
        mean, std = (_number(a, here) for a in args)
        if std < 0:
            raise InvalidArgumentError(f"{here}: expected STD >= 0, got {std:g}")
        vals = (mean, std)
    elif kind in ("grid", "loggrid"):
        need(3, "LO, HI, K")
        lo, hi, k = (_number(a, here) for a in args)
        if lo > hi:
            raise InvalidArgumentError(f"{here}: expected LO <= HI, got {lo:g} > {hi:g}")
        if k != int(k) or k < 1:
            raise InvalidArgumentError(f"{here}: expected a positive whole number of points K, got {args[2]}")
        if kind == "loggrid" and lo <= 0:
            raise InvalidArgumentError(f"{here}: expected 0 < LO, got {lo:g}")
        vals = (lo, hi, int(k))
    else:  # choice, values
        if not args:
            raise InvalidArgumentError(f"{here} needs at least one value")
        vals = tuple(_literal(a, here) for a in args)
    canon = f"{kind}({', '.join(json.dumps(v) if isinstance(v, str) else repr(v) for v in vals)})"
    return Distribution(kind, vals, None, False, canon)


def _scaled(base: Any, factor: Any, key: str) -> Any:
    """``base`` (number, nested list or table of numbers) times ``factor`` (scalar or per element)."""
    if isinstance(base, Mapping):
        items = list(base.items())
        f = factor if isinstance(factor, list) else [factor] * len(items)
        return {k: _scaled(v, fk, key) for (k, v), fk in zip(items, f)}
    try:
        arr = np.asarray(base, dtype=float)
    except (TypeError, ValueError):
        arr = None
    if arr is None or arr.dtype.kind not in "fiu" or (arr.size and not np.all(np.isfinite(arr))):
        raise InvalidArgumentError(f"{key}: scale() needs a number, a vector or a table of numbers at this key, "
                                   f"got {base!r}")
    mult: Any = np.asarray(factor, dtype=float).reshape(arr.shape) if isinstance(factor, list) else float(factor)
    out = arr * mult
    return float(out) if out.ndim == 0 else out.tolist()


def _element_count(base: Any) -> int:
    if isinstance(base, Mapping):
        return len(base)
    return int(np.asarray(base, dtype=object).size)


@dataclass(frozen=True)
class RunSpec:
    """One run of a study: its id and the overrides (dotted key, value) of the base scenario.

    Parameters
    ----------
    run_id : int
        Key of the run in the study.
    overrides : tuple of (str, value)
        Applied with :meth:`Scenario.replace <balsi.scenario.Scenario.replace>` in this order.

    Examples
    --------
    >>> RunSpec(3, (("identifier.period", 2.0),)).as_dict()
    {'identifier.period': 2.0}
    """

    run_id: int
    overrides: tuple[tuple[str, Any], ...] = ()

    def __post_init__(self) -> None:
        if not isinstance(self.run_id, int) or isinstance(self.run_id, bool) or self.run_id < 0:
            raise InvalidArgumentError(f"run_id must be a non-negative int, got {self.run_id!r}")
        object.__setattr__(self, "overrides", tuple((str(k), v) for k, v in self.overrides))

    def as_dict(self) -> dict[str, Any]:
        """The overrides as a dict (key to value)."""
        return dict(self.overrides)


@dataclass(frozen=True)
class SweepDesign:
    """A Monte Carlo design crossed with a grid, over dotted keys of a base scenario.

    Parameters
    ----------
    n : int
        Replicates (random draws) per grid cell.
    vary : mapping of str to str or Distribution
        Dotted key to distribution (module docstring), in order.
    seed : int
        Seed of the draws.
    base_values : mapping of str to value, optional
        The base scenario's value at each ``scale()`` key (see :meth:`for_scenario`).

    Examples
    --------
    >>> d = SweepDesign(n=3, vary={"identifier.period": "values(2, 5)", "controller.alpha": "uniform(0.5, 2)"})
    >>> runs = d.runs()
    >>> a, b = runs[4].as_dict(), runs[1].as_dict()
    >>> len(runs), a["identifier.period"], a["controller.alpha"] == b["controller.alpha"]
    (6, 5, True)
    """

    n: int
    vary: Mapping[str, Any] = field(default_factory=dict)
    seed: int = 0
    base_values: Mapping[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        if not isinstance(self.n, int) or isinstance(self.n, bool) or self.n < 1:
            raise InvalidArgumentError(f"n must be a positive int, got {self.n!r}")
        if not isinstance(self.seed, int) or isinstance(self.seed, bool) or self.seed < 0:
            raise InvalidArgumentError(f"seed must be a non-negative int, got {self.seed!r}")
        if not isinstance(self.vary, Mapping):
            raise InvalidArgumentError(f"vary must map dotted keys to distributions, got {type(self.vary).__name__}")
        parsed: dict[str, Distribution] = {}
        for key, dist in self.vary.items():
            if not isinstance(key, str) or not re.fullmatch(r"[A-Za-z_]\w*(\.[A-Za-z_]\w*)+", key):
                raise InvalidArgumentError(f"vary: expected a dotted key such as identifier.period, got {key!r}")
            parsed[key] = dist if isinstance(dist, Distribution) else parse_distribution(dist, key)
        object.__setattr__(self, "vary", parsed)
        base = dict(self.base_values)
        for key, dist in parsed.items():
            if dist.kind == "scale" and key not in base:
                raise InvalidArgumentError(f"{key}: scale() needs the base scenario's value; build the design "
                                           "with SweepDesign.for_scenario")
        object.__setattr__(self, "base_values", {k: base[k] for k in parsed if k in base})

    @classmethod
    def for_scenario(cls, scenario: Any, n: int, vary: Mapping[str, Any], seed: int = 0) -> SweepDesign:
        """A design whose ``scale()`` keys scale the values of ``scenario``.

        Parameters
        ----------
        scenario : Scenario
            The base scenario (its ``get`` gives the value at a dotted key).
        n, vary, seed
            As for the class.

        Examples
        --------
        >>> class Sc:
        ...     def get(self, key): return [1.0, 2.0]
        >>> d = SweepDesign.for_scenario(Sc(), 1, {"identifier.theta_hat0": "scale(values(0.5), common)"})
        >>> d.runs()[0].as_dict()
        {'identifier.theta_hat0': [0.5, 1.0]}
        """
        base = {}
        for key, dist in dict(vary).items():
            d = dist if isinstance(dist, Distribution) else parse_distribution(dist, key)
            if d.kind == "scale":
                base[key] = scenario.get(key)
        return cls(n=n, vary=vary, seed=seed, base_values=base)

    @property
    def grid(self) -> dict[str, list[Any]]:
        """The crossed keys and their values (for ``scale``: the factors)."""
        return {k: d.grid_values() for k, d in self.vary.items() if d.is_grid}

    @property
    def random(self) -> dict[str, Distribution]:
        """The keys drawn per replicate."""
        return {k: d for k, d in self.vary.items() if not d.is_grid}

    def cells(self) -> list[dict[str, Any]]:
        """The grid cells (one empty cell without a grid), as key to value applied."""
        grid = self.grid
        keys = list(grid)
        return [{k: self._value(k, v) for k, v in zip(keys, combo)}
                for combo in itertools.product(*(grid[k] for k in keys))]

    def _value(self, key: str, raw: Any) -> Any:
        dist = self.vary[key]
        return _scaled(self.base_values[key], raw, key) if dist.kind == "scale" else raw

    @property
    def size(self) -> int:
        """Number of runs."""
        return self.n * len(self.cells())

    def _draw(self, r: int) -> dict[str, Any]:
        out = {}
        for key, dist in self.random.items():
            rng = np.random.default_rng([self.seed, r, zlib.crc32(key.encode())])
            if dist.kind == "scale":
                inner = dist.inner
                assert inner is not None
                m = _element_count(self.base_values[key])
                factor = inner.draw(rng) if dist.common or np.ndim(self.base_values[key]) == 0 and not isinstance(
                    self.base_values[key], Mapping) else inner.draw(rng, m)
                out[key] = _scaled(self.base_values[key], factor, key)
            else:
                out[key] = dist.draw(rng)
        return out

    def runs(self) -> list[RunSpec]:
        """Every run, in ``run_id`` order; overrides in the order of ``vary``."""
        draws = [self._draw(r) for r in range(self.n)]
        out = []
        for c, cell in enumerate(self.cells()):
            for r, draw in enumerate(draws):
                values = {**draw, **cell}
                out.append(RunSpec(c * self.n + r, tuple((k, values[k]) for k in self.vary)))
        return out

    def samples(self) -> dict[str, list[Any]]:
        """Values of each key to check against the scenario before any run (support ends, grid values)."""
        out: dict[str, list[Any]] = {}
        for key, dist in self.vary.items():
            if dist.kind == "scale":
                inner = dist.inner
                assert inner is not None
                out[key] = [_scaled(self.base_values[key], f, key) for f in inner.bounds()]
            else:
                out[key] = dist.bounds()
        return out

    def to_dict(self) -> dict[str, Any]:
        """A JSON-ready description (stored next to a sweep's table, compared on resume).

        Examples
        --------
        >>> SweepDesign(n=2, vary={"controller.alpha": "grid(1,2,2)"}).to_dict()
        {'n': 2, 'seed': 0, 'vary': {'controller.alpha': 'grid(1.0, 2.0, 2)'}}
        """
        return {"n": self.n, "seed": self.seed, "vary": {k: d.text for k, d in self.vary.items()}}
