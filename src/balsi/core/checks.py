"""Argument checks shared by the public API: clear, typed errors at the boundary."""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import numpy as np

from .errors import InvalidArgumentError, SizeLimitError

__all__ = [
    "check_output_size",
    "check_figure_size",
    "MAX_OUTPUT_BYTES",
    "MAX_FIGURE_PIXELS",
    "as_vector",
    "as_matrix",
    "as_gain_matrix",
    "as_positive_scalar",
    "reject_unknown",
    "indices_of",
]


#: Largest recorded trajectory accepted up front (bytes of float64 samples): 4 GiB.
MAX_OUTPUT_BYTES = 4 * 2**30
#: Largest figure accepted up front (pixels): 100 megapixels, 10000 x 10000.
MAX_FIGURE_PIXELS = 10**8


def _format_bytes(n: float) -> str:
    for unit in ("B", "KiB", "MiB", "GiB", "TiB", "PiB"):
        if n < 1024 or unit == "PiB":
            return f"{n:.3g} {unit}"
        n /= 1024
    return f"{n:.3g} PiB"  # pragma: no cover


def check_output_size(
    horizon: Any, output_step: Any, n_signals: int, *, limit: float = MAX_OUTPUT_BYTES, what: str = "--output-step"
) -> int:
    """Refuse up front a recording grid that cannot fit; return the number of samples.

    The recorded trajectory holds ``horizon / output_step + 1`` samples of ``n_signals``
    float64 values (states, outputs and inputs) each.

    Parameters
    ----------
    horizon, output_step : float
        Simulated time and the spacing of the recorded samples (s), both positive.
    n_signals : int
        Values recorded per sample.
    limit : float
        Largest size accepted, in bytes (default :data:`MAX_OUTPUT_BYTES`).
    what : str
        How to name the spacing in messages.

    Returns
    -------
    int
        The number of samples.

    Raises
    ------
    SizeLimitError
        When the samples would need more than ``limit`` bytes; the message gives the size.

    Examples
    --------
    >>> check_output_size(20.0, 0.01, 49)
    2001
    >>> try:
    ...     check_output_size(1e6, 1e-6, 49)
    ... except SizeLimitError as exc:
    ...     print("1e+12 samples" in str(exc), "357 TiB" in str(exc))
    True True
    """
    horizon = as_positive_scalar(horizon, "horizon")
    output_step = as_positive_scalar(output_step, what)
    if isinstance(n_signals, bool) or not isinstance(n_signals, (int, np.integer)) or n_signals < 1:
        raise InvalidArgumentError(f"n_signals must be a positive int, got {n_signals!r}")
    samples = horizon / output_step + 1.0
    need = samples * int(n_signals) * 8.0
    if need > limit:
        raise SizeLimitError(
            f"a horizon of {horizon:g} s recorded every {output_step:g} s is {samples:.3g} samples of "
            f"{n_signals} values: {_format_bytes(need)} of memory, more than the limit of {_format_bytes(limit)}; "
            f"use a coarser {what} (at least {horizon * n_signals * 8.0 / limit:.3g} s) or a shorter horizon"
        )
    return int(round(samples))


def check_figure_size(
    width: Any, height: Any, dpi: Any, *, limit: float = MAX_FIGURE_PIXELS, what: str = "--dpi"
) -> tuple[int, int]:
    """Refuse up front a figure whose pixels cannot fit; return (width, height) in pixels.

    Parameters
    ----------
    width, height : float
        Figure size in inches, positive.
    dpi : float
        Dots per inch, positive.
    limit : float
        Largest number of pixels accepted (default :data:`MAX_FIGURE_PIXELS`).
    what : str
        How to name the resolution in messages.

    Returns
    -------
    tuple of int
        The size in pixels.

    Raises
    ------
    SizeLimitError
        When the figure would have more than ``limit`` pixels; the message gives the size.

    Examples
    --------
    >>> check_figure_size(8.0, 4.5, 150)
    (1200, 675)
    >>> try:
    ...     check_figure_size(8.0, 4.5, 1e5)
    ... except SizeLimitError as exc:
    ...     print("800000 x 450000 pixels" in str(exc), "--dpi 1666 or less" in str(exc))
    True True
    """
    width = as_positive_scalar(width, "figure width")
    height = as_positive_scalar(height, "figure height")
    dpi = as_positive_scalar(dpi, what)
    px_w, px_h = width * dpi, height * dpi
    if px_w * px_h > limit:
        max_dpi = (limit / (width * height)) ** 0.5
        raise SizeLimitError(
            f"a {width:g} x {height:g} in figure at {dpi:g} dpi is {px_w:.0f} x {px_h:.0f} pixels "
            f"({px_w * px_h * 4 / 2**30:.3g} GiB as RGBA), more than the limit of {limit:.3g} pixels; "
            f"use {what} {int(max_dpi)} or less"
        )
    return int(round(px_w)), int(round(px_h))


def _numbers(value: Any) -> np.ndarray:
    """``value`` as a float array; text ("1.5") and booleans are not numbers here."""
    if isinstance(value, (str, bytes)):
        raise ValueError("text")
    arr = np.asarray(value)
    if arr.dtype == bool or arr.dtype.kind in "USO" and any(isinstance(v, (str, bytes, bool)) for v in arr.flat):
        raise ValueError("not numbers")
    return np.asarray(value, dtype=float)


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
        arr = _numbers(value)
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
        arr = _numbers(value)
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
    try:  # numbers only: not text, not booleans (True is not a gain of 1)
        arr = _numbers(value)
    except (TypeError, ValueError):
        arr = None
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
        arr = _numbers(value)
        if arr.size != 1:
            raise ValueError("not one number")
        val = float(arr.reshape(-1)[0])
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
