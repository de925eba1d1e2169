"""Argument types shared by the sub-commands."""

from __future__ import annotations

import argparse
from collections.abc import Sequence
from pathlib import Path
from typing import Any, NamedTuple

import numpy as np

from ..core.errors import InvalidArgumentError

__all__ = ["floats", "names", "some_names", "gain", "add_scenario_arguments", "scenario_from_args", "parse_setting",
           "Setting", "output_folder", "input_file", "add_overwrite_argument", "program"]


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


def some_names(text: str) -> list[str]:
    """argparse type: at least one name, separated by commas, none twice.

    Parameters
    ----------
    text : str
        The option's value.

    Examples
    --------
    >>> some_names("TwoLinkArm, BouncingBall")
    ['TwoLinkArm', 'BouncingBall']
    """
    out = names(text)
    if not out:
        raise argparse.ArgumentTypeError(f"expected at least one name (comma-separated), got {text!r}")
    repeated = sorted({v for v in out if out.count(v) > 1})
    if repeated:
        raise argparse.ArgumentTypeError(f"expected names without repeats, got {text!r} ({', '.join(repeated)} "
                                         "more than once)")
    return out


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


def program(text: str) -> str:
    """argparse type of a program option (``--cc``): a non-empty name or path.

    An empty value would silently mean the default compiler.

    Examples
    --------
    >>> program("x86_64-w64-mingw32-gcc")
    'x86_64-w64-mingw32-gcc'
    >>> program("")
    Traceback (most recent call last):
    ...
    argparse.ArgumentTypeError: expected a program name or path, got an empty one
    """
    if not text.strip():
        raise argparse.ArgumentTypeError("expected a program name or path, got an empty one")
    return text


def output_folder(text: str) -> Path:
    """argparse type of ``--out``: a non-empty path (an empty one would mean the working folder).

    Parameters
    ----------
    text : str
        The option's value.

    Examples
    --------
    >>> output_folder("results/run")
    PosixPath('results/run')
    >>> output_folder(" ")
    Traceback (most recent call last):
    ...
    argparse.ArgumentTypeError: expected a folder, got an empty path (use . for the working folder)
    """
    if not text.strip():
        raise argparse.ArgumentTypeError("expected a folder, got an empty path (use . for the working folder)")
    return Path(text)


def input_file(text: str) -> Path:
    """argparse type of a file to read (an FMU, a URDF): a non-empty path (an empty one would mean
    the working folder).

    Parameters
    ----------
    text : str
        The argument's value.

    Examples
    --------
    >>> input_file("arm.fmu")
    PosixPath('arm.fmu')
    >>> input_file("")
    Traceback (most recent call last):
    ...
    argparse.ArgumentTypeError: expected a file, got an empty path
    """
    if not text.strip():
        raise argparse.ArgumentTypeError("expected a file, got an empty path")
    return Path(text)


def add_overwrite_argument(parser: argparse.ArgumentParser, what: str = "the result of another command") -> None:
    """Add ``--overwrite``: replace what ``--out`` holds that this command would otherwise refuse to replace.

    Parameters
    ----------
    parser : argparse.ArgumentParser
        The sub-command's parser.
    what : str
        What ``--out`` may hold that ``--overwrite`` replaces, for the help text.

    Examples
    --------
    >>> p = argparse.ArgumentParser()
    >>> add_overwrite_argument(p)
    >>> p.parse_args(["--overwrite"]).overwrite
    True
    """
    parser.add_argument("--overwrite", action="store_true",
                        help=f"replace {what} in --out (without it, balsi refuses to replace it)")


class Setting(NamedTuple):
    """One ``--set KEY=VALUE``: a dotted scenario key and its parsed value."""

    key: str
    value: Any


def parse_setting(text: str) -> Setting:
    """argparse type of ``--set``: ``KEY=VALUE``, VALUE a TOML value (a bare word is a string).

    ``1.5,0.5`` and ``a1,a2`` are lists (see :func:`balsi.scenario.toml_io.parse_value`).

    Parameters
    ----------
    text : str
        The option's value.

    Examples
    --------
    >>> parse_setting("identifier.period=none")
    Setting(key='identifier.period', value='none')
    >>> parse_setting("controller.alpha=[2, 3]").value
    [2, 3]
    """
    from ..core.errors import ScenarioError
    from ..scenario.toml_io import parse_value

    key, sep, value = text.partition("=")
    key = key.strip()
    if not sep or not key:
        raise argparse.ArgumentTypeError(f"expected KEY=VALUE (e.g. identifier.period=3), got {text[:200]!r}")
    try:
        return Setting(key, parse_value(value, key))
    except ScenarioError as exc:
        raise argparse.ArgumentTypeError(str(exc)) from None


def add_scenario_arguments(parser: argparse.ArgumentParser, default: str | None = None) -> None:
    """Add the positional ``SCENARIO``, the repeatable ``--set KEY=VALUE`` and ``--allow-code``.

    Parameters
    ----------
    parser : argparse.ArgumentParser
        The sub-command's parser.
    default : str, optional
        A built-in scenario used when SCENARIO is left out (then it is optional).

    Examples
    --------
    >>> p = argparse.ArgumentParser()
    >>> add_scenario_arguments(p)
    >>> args = p.parse_args(["pendulum", "--set", "identifier.period=3"])
    >>> args.scenario, args.set, args.allow_code
    ('pendulum', [Setting(key='identifier.period', value=3)], False)
    """
    text = "a built-in scenario (balsi scenarios lists them) or a path to a .toml file"
    if default is None:
        parser.add_argument("scenario", metavar="SCENARIO", help=text)
    else:
        parser.add_argument("scenario", metavar="SCENARIO", nargs="?", default=default,
                            help=f"{text} (default: {default})")
    parser.add_argument(
        "--set", metavar="KEY=VALUE", type=parse_setting, action="append", default=[],
        help="change a scenario setting by dotted key, e.g. identifier.period=3, controller.alpha=2, "
        "identifier.period=none; VALUE is a TOML value (a bare word is a string); repeatable",
    )
    parser.add_argument(
        "--allow-code", action="store_true",
        help="let the scenario run code that is not balsi's: a factory from another module or a .py file, "
        "an FMU file (its shared library); without it such a scenario is refused. Only for files you trust",
    )


def scenario_from_args(args: argparse.Namespace, extra: Sequence[tuple[str, Any]] = ()) -> Any:
    """The scenario named by ``args.scenario`` with ``args.set`` (then ``extra``) applied.

    Parameters
    ----------
    args : argparse.Namespace
        Parsed by a parser with :func:`add_scenario_arguments`.
    extra : sequence of (key, value)
        More settings (a command's own options), applied after ``--set``.

    Returns
    -------
    Scenario
        Trusted (:attr:`Scenario.trusted`) when ``args.allow_code`` is set.

    Examples
    --------
    >>> ns = argparse.Namespace(scenario="paper", set=[Setting("simulation.horizon", 2)])
    >>> scenario_from_args(ns).simulation.horizon
    2.0
    """
    from ..scenario import load_scenario

    sc = load_scenario(args.scenario, trust=bool(getattr(args, "allow_code", False)))
    changes = {s.key: s.value for s in getattr(args, "set", []) or []}
    changes.update(dict(extra))
    return sc.replace(changes) if changes else sc
