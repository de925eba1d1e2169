"""The scenario users handle: :class:`Scenario` (the values of :mod:`.spec` with their
operations) and :func:`load_scenario`.

The operations live here, above the modules that do the work (:mod:`.validate` reads and
writes TOML and dotted keys, :mod:`.build` makes the closed loop), so that those modules
need only the data (:class:`~balsi.scenario.ScenarioSpec`) and no import runs round.
"""

from __future__ import annotations

import os
from collections.abc import Mapping
from functools import cache
from pathlib import Path
from typing import Any

from ..core.errors import ScenarioError
from .build import build_case
from .case import Case
from .registry import builtin_path, builtin_scenarios
from .spec import ScenarioSpec
from .toml_io import read_toml_file, read_toml_text
from .validate import doc_from_scenario, get_key, replace_keys, scenario_digest, scenario_from_doc, toml_from_scenario

__all__ = ["Scenario", "load_scenario"]


class Scenario(ScenarioSpec):
    """Everything a run needs: plant, identification model, reference, controller,
    identifier, initial state, horizon, solver, output grid and noise.

    Build one from TOML (:meth:`from_toml`, :func:`load_scenario`), change it with
    :meth:`replace` by dotted key, and turn it into a runnable
    :class:`~balsi.scenario.Case` with :meth:`build`. Two scenarios are equal when
    their values are. It holds the fields of :class:`~balsi.scenario.ScenarioSpec`
    (with its :meth:`~balsi.scenario.ScenarioSpec.trust` and
    :attr:`~balsi.scenario.ScenarioSpec.trusted`) and adds no others, so it is made,
    compared, hashed, copied and pickled as that frozen dataclass is.

    Parameters
    ----------
    name, plant, description, model, reference, controller, identifier, initial, simulation, noise
        As :class:`~balsi.scenario.ScenarioSpec`'s.

    Examples
    --------
    >>> sc = load_scenario("pendulum")
    >>> sc.replace("identifier.period", 3.0).get("identifier.period")
    3.0
    >>> sc.replace("identifier.period", "none").identifier.period is None
    True
    >>> Scenario.from_toml_text(sc.to_toml()) == sc
    True
    """

    # -- TOML ------------------------------------------------------------------------

    @classmethod
    def from_toml(cls, path: str | Path) -> Scenario:
        """Read a scenario file; relative paths in it resolve against its folder.

        Parameters
        ----------
        path : path-like
            The ``.toml`` file.

        Examples
        --------
        >>> from balsi.scenario.registry import builtin_path
        >>> Scenario.from_toml(builtin_path("paper")).name
        'paper'
        """
        path = Path(path)
        return scenario_from_doc(read_toml_file(path), path.resolve().parent, cls)

    @classmethod
    def from_toml_text(cls, text: str, base_dir: str | Path | None = None) -> Scenario:
        """Parse scenario TOML text.

        Parameters
        ----------
        text : str
            The TOML document.
        base_dir : path-like, optional
            Folder that relative paths resolve against (default: the working folder).

        Examples
        --------
        >>> Scenario.from_toml_text('name = "p"\\n[plant]\\nmodel = "pendulum"\\n').plant.model
        'pendulum'
        """
        return scenario_from_doc(read_toml_text(text), None if base_dir is None else Path(base_dir), cls)

    def to_doc(self) -> dict[str, Any]:
        """The scenario as a TOML-ready dict (every value explicit, ``"none"`` for no period).

        Examples
        --------
        >>> load_scenario("paper").to_doc()["identifier"]["period"]
        5.0
        """
        return doc_from_scenario(self)

    def to_toml(self) -> str:
        """The canonical TOML text: every setting written out, floats exactly.

        Examples
        --------
        >>> print(load_scenario("pendulum").to_toml().splitlines()[0])
        name = "pendulum"
        """
        return toml_from_scenario(self)

    @property
    def digest(self) -> str:
        """SHA-256 (hex) of :meth:`to_toml`: equal scenarios have equal digests.

        Examples
        --------
        >>> len(load_scenario("paper").digest)
        64
        """
        return scenario_digest(self)

    # -- dotted keys -----------------------------------------------------------------

    def get(self, key: str) -> Any:
        """The value at a dotted key (``"identifier.period"``, ``"plant.m1"``), as in Python.

        Parameters
        ----------
        key : str
            Section and key, or a top-level key (``"name"``).

        Examples
        --------
        >>> load_scenario("paper").get("plant.me")
        2.0
        """
        return get_key(self, key)

    def replace(self, key: str | Mapping[str, Any], value: Any = None) -> Scenario:
        """A new scenario with values changed by dotted key, validated like TOML values.

        Parameters
        ----------
        key : str or mapping
            A dotted key, or ``{dotted key: value}`` applied together.
        value : Any
            The new value (TOML types: numbers, strings, booleans, lists, tables);
            ``"none"`` is the only "no periodic update".

        Examples
        --------
        >>> sc = load_scenario("paper").replace({"controller.alpha": 2.0, "simulation.horizon": 5})
        >>> sc.controller.alpha, sc.simulation.horizon
        (2.0, 5.0)
        """
        changes = dict(key) if isinstance(key, Mapping) else {key: value}
        return replace_keys(self, changes).trust(self.trusted)

    # -- running ---------------------------------------------------------------------

    def build(self, identify: bool = True, *, trust: bool | None = None) -> Case:
        """The closed loop as a runnable :class:`~balsi.scenario.Case`.

        Parameters
        ----------
        identify : bool
            With the BaLSI identifier (True) or with θ̂ fixed at θ̂0 throughout (False).
        trust : bool, optional
            Allow code that is not balsi's (see :func:`balsi.scenario.build.code_keys`);
            default: :attr:`trusted`.

        Examples
        --------
        >>> case = load_scenario("pendulum").build()
        >>> case.theta_names, case.x0.shape[0] > 2
        (('J', 'mgl'), True)
        """
        return build_case(self, identify=identify, trust=self.trusted if trust is None else trust)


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
        Allow this scenario (and those :meth:`Scenario.replace` makes from it) to run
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
