"""The built-in models and scenario files (what ``model = NAME`` and a scenario's name refer to)."""

from __future__ import annotations

from functools import lru_cache
from pathlib import Path
from typing import Any

from ..core.errors import ScenarioError

__all__ = ["builtin_models", "builtin_scenarios", "builtin_path", "builtin_text"]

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
