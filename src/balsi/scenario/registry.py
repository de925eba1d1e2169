"""The built-in models and scenarios, and :func:`load_scenario`."""

from __future__ import annotations

import os
from functools import cache, lru_cache
from pathlib import Path
from typing import Any

from ..core.errors import ScenarioError
from .spec import Scenario

__all__ = ["builtin_models", "builtin_scenarios", "builtin_path", "builtin_text", "load_scenario"]

_BUILTIN_DIR = Path(__file__).resolve().parent / "builtin"


def builtin_models() -> dict[str, type]:
    """Model names usable as ``[plant] model = NAME`` (or in ``[model]``), with their classes.

    Examples
    --------
    >>> sorted(builtin_models())
    ['pendulum', 'two_link']
    """
    from ..models.pendulum import Pendulum
    from ..models.two_link import TwoLinkArm

    return {"two_link": TwoLinkArm, "pendulum": Pendulum}


def builtin_path(name: str) -> Path:
    """The TOML file of a built-in scenario.

    Parameters
    ----------
    name : str
        A name from :func:`builtin_scenarios`.

    Examples
    --------
    >>> builtin_path("paper").name
    'paper.toml'
    """
    path = _BUILTIN_DIR / f"{name}.toml"
    if not isinstance(name, str) or "/" in name or not path.is_file():
        names = ", ".join(builtin_scenarios())
        raise ScenarioError(
            f"scenario: no built-in scenario {name!r}; expected one of {names}, or a path to a .toml file"
        )
    return path


def builtin_text(name: str) -> str:
    """The TOML text of a built-in scenario, comments included (a starting point to copy).

    Parameters
    ----------
    name : str
        A name from :func:`builtin_scenarios`.

    Examples
    --------
    >>> builtin_text("pendulum").startswith("#")
    True
    """
    return builtin_path(name).read_text(encoding="utf-8")


def builtin_scenarios() -> dict[str, str]:
    """The built-in scenarios: name -> one-line description.

    Examples
    --------
    >>> list(builtin_scenarios())[:2]
    ['paper', 'paper-fmu']
    """
    return dict(_descriptions())


@lru_cache(maxsize=1)
def _descriptions() -> tuple[tuple[str, str], ...]:
    import tomllib

    out = []
    order = {"paper": 0, "paper-fmu": 1}
    for path in sorted(_BUILTIN_DIR.glob("*.toml"), key=lambda p: (order.get(p.stem, 2), p.stem)):
        doc: dict[str, Any] = tomllib.loads(path.read_text(encoding="utf-8"))
        out.append((path.stem, str(doc.get("description", ""))))
    return tuple(out)


def load_scenario(source: str | Path, *, trust: bool = False) -> Scenario:
    """A scenario from a built-in name or a path to a ``.toml`` file.

    Reading runs no code. Building a scenario whose factory is not balsi's, or whose
    plant is an FMU file, runs code; it is refused unless the scenario is trusted.

    Parameters
    ----------
    source : str or path-like
        ``"paper"``, ``"pendulum"``, ... or a file; a string ending in ``.toml`` or
        containing a path separator is a file.
    trust : bool
        Allow this scenario (and those :meth:`~Scenario.replace` makes from it) to run
        its factories' and FMUs' code when built (:attr:`Scenario.trusted`). Nothing of
        it is saved: a recorded scenario file read back is not trusted.

    Raises
    ------
    ScenarioError
        Unknown name, unreadable file or invalid content.

    Examples
    --------
    >>> load_scenario("paper").simulation.horizon
    20.0
    """
    if not isinstance(source, (str, os.PathLike)) or not str(source).strip():
        got = repr(source) if isinstance(source, str) else type(source).__name__
        raise ScenarioError(f"scenario: expected a built-in scenario's name or a path to a .toml file, got {got}")
    text = str(source)
    as_path = isinstance(source, os.PathLike) or text.endswith(".toml") or "/" in text or "\\" in text
    if not as_path and text not in builtin_scenarios() and Path(text).exists():
        as_path = True  # a file in the working folder whose name does not end in .toml
    if as_path:
        path = Path(source)
        if path.is_dir():
            raise ScenarioError(f"scenario: expected a .toml file, got the folder {text!r}")
        if path.exists() and not path.is_file():
            raise ScenarioError(f"scenario: expected a .toml file, got {text!r}, which is not a regular file")
        if not path.is_file():
            raise ScenarioError(f"scenario: no such file {text!r}")
        return Scenario.from_toml(path).trust(trust)
    return _builtin(text).trust(trust)


@cache
def _builtin(name: str) -> Scenario:
    # Scenarios are immutable, so one parse per built-in is enough.
    return Scenario.from_toml(builtin_path(name))
