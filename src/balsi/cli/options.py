"""Argument types shared by the sub-commands."""

from __future__ import annotations

import argparse
from typing import Any

import numpy as np

from ..core.errors import InvalidArgumentError

__all__ = ["floats", "names", "gain"]


def floats(text: str) -> list[float]:
    """argparse type: numbers separated by commas or spaces.

    Parameters
    ----------
    text : str
        The option's value.

    Examples
    --------
    >>> floats("0.5, 1,2")
    [0.5, 1.0, 2.0]
    """
    try:
        vals = [float(v) for v in text.replace(",", " ").split()]
    except ValueError as exc:
        raise argparse.ArgumentTypeError(f"expected numbers separated by commas, got {text!r}") from exc
    if not vals:
        raise argparse.ArgumentTypeError("expected at least one number")
    return vals


def names(text: str) -> list[str]:
    """argparse type: names separated by commas.

    Parameters
    ----------
    text : str
        The option's value.

    Examples
    --------
    >>> names("a1, a2,,a3")
    ['a1', 'a2', 'a3']
    """
    return [v.strip() for v in text.split(",") if v.strip()]


def gain(values: list[float] | None, option: str) -> Any:
    """A 2x2 gain from 1 value (scalar), 2 (diagonal) or 4 (row-major matrix); None stays None.

    Parameters
    ----------
    values : list of float or None
        Parsed by :func:`floats`.
    option : str
        The option's name, for the error message.

    Examples
    --------
    >>> gain([1.0, 2.0], "alpha")
    array([1., 2.])
    """
    if values is None:
        return None
    if len(values) == 1:
        return values[0]
    if len(values) == 2:
        return np.array(values)
    if len(values) == 4:
        return np.array(values).reshape(2, 2)
    raise InvalidArgumentError(f"--{option} takes 1, 2 or 4 values, got {len(values)}")
