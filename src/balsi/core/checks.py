"""Argument checks shared by the public API: clear, typed errors at the boundary."""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import numpy as np

from .errors import InvalidArgumentError

__all__ = [
    "as_vector",
    "as_matrix",
    "as_gain_matrix",
    "as_positive_scalar",
    "reject_unknown",
    "indices_of",
]


def as_vector(value: Any, name: str, size: int | None = None, *, finite: bool = True) -> np.ndarray:
    """Return ``value`` as a 1-D float array, or raise naming ``name``.

    Parameters
    ----------
    value : array_like
        The value to convert; a scalar is accepted when ``size`` is 1 or None.
    name : str
        The argument's name, used in the error message.
    size : int, optional
        The required length.
    finite : bool, optional
        Require every entry to be finite (default True).
    """
    try:
        arr = np.asarray(value, dtype=float)
    except (TypeError, ValueError) as exc:
        raise InvalidArgumentError(f"{name} must be a vector of numbers, got {value!r}") from exc
    arr = np.atleast_1d(arr)
    if arr.ndim != 1:
        raise InvalidArgumentError(f"{name} must be a 1-D vector, got shape {arr.shape}")
    if size is not None and arr.size != size:
        raise InvalidArgumentError(f"{name} must have length {size}, got length {arr.size}")
    if finite and not np.all(np.isfinite(arr)):
        raise InvalidArgumentError(f"{name} must be finite, got {arr}")
    return arr


def as_matrix(value: Any, name: str, shape: tuple[int, int] | None = None) -> np.ndarray:
    """Return ``value`` as a finite 2-D float array, or raise naming ``name``."""
    try:
        arr = np.asarray(value, dtype=float)
    except (TypeError, ValueError) as exc:
        raise InvalidArgumentError(f"{name} must be a matrix of numbers, got {value!r}") from exc
    if arr.ndim != 2:
        raise InvalidArgumentError(f"{name} must be a 2-D matrix, got shape {arr.shape}")
    if shape is not None and arr.shape != shape:
        raise InvalidArgumentError(f"{name} must have shape {shape}, got {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise InvalidArgumentError(f"{name} must be finite")
    return arr


def as_gain_matrix(value: Any, name: str, n: int) -> np.ndarray:
    """Return an ``n`` x ``n`` positive definite gain from a scalar, a diagonal or a matrix.

    A matrix is accepted when its symmetric part is positive definite, which is
    what the Lyapunov argument of the backstepping design uses.
    """
    if value is None:
        return np.eye(n)
    arr = np.asarray(value, dtype=float) if not isinstance(value, str) else None
    if arr is None or arr.ndim > 2:
        raise InvalidArgumentError(f"{name} must be a scalar, a length-{n} diagonal or an {n}x{n} matrix")
    if arr.ndim == 0:
        arr = float(arr) * np.eye(n)
    elif arr.ndim == 1:
        if arr.size != n:
            raise InvalidArgumentError(f"{name} as a diagonal must have length {n}, got {arr.size}")
        arr = np.diag(arr)
    elif arr.shape != (n, n):
        raise InvalidArgumentError(f"{name} must be {n}x{n}, got shape {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise InvalidArgumentError(f"{name} must be finite")
    sym = 0.5 * (arr + arr.T)
    smallest = float(np.min(np.linalg.eigvalsh(sym)))
    if smallest <= 0.0:
        raise InvalidArgumentError(
            f"{name} must be positive definite; its symmetric part has eigenvalue {smallest:.3g}"
        )
    return arr


def as_positive_scalar(value: Any, name: str, *, allow_inf: bool = False) -> float:
    """Return ``value`` as a float > 0, or raise naming ``name``."""
    try:
        val = float(value)
    except (TypeError, ValueError) as exc:
        raise InvalidArgumentError(f"{name} must be a positive number, got {value!r}") from exc
    if not (val > 0.0) or (np.isinf(val) and not allow_inf) or np.isnan(val):
        raise InvalidArgumentError(f"{name} must be a positive finite number, got {value!r}")
    return val


def reject_unknown(kwargs: Mapping[str, Any], where: str) -> None:
    """Raise ``TypeError`` naming the first unexpected keyword argument."""
    if kwargs:
        names = ", ".join(sorted(kwargs))
        raise TypeError(f"{where} got unexpected keyword argument(s): {names}")


def indices_of(names: Any, universe: tuple[str, ...], what: str) -> tuple[int, ...]:
    """Map parameter/signal names (or integer indices) to sorted unique indices into ``universe``."""
    if isinstance(names, str):
        names = [names]
    out = []
    for item in names:
        if isinstance(item, (int, np.integer)) and not isinstance(item, bool):
            if not 0 <= int(item) < len(universe):
                raise InvalidArgumentError(f"{what}: index {item} out of range 0..{len(universe) - 1}")
            out.append(int(item))
        elif isinstance(item, str):
            if item not in universe:
                raise InvalidArgumentError(f"{what}: unknown name {item!r}; expected one of {universe}")
            out.append(universe.index(item))
        else:
            raise InvalidArgumentError(f"{what}: expected names or indices, got {item!r}")
    if len(set(out)) != len(out):
        raise InvalidArgumentError(f"{what}: repeated entries in {list(names)}")
    return tuple(sorted(out))
