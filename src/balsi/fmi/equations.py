"""C headers that an FMU's sources include, generated from a model's Python equations.

A model folder's ``model.toml`` may name the equations its C uses::

    [model.equations]
    module = "balsi.models.two_link_equations"   # FUNCTIONS, PHYSICAL, CONSTANTS
    header = "two_link_equations.h"              # the file model.c includes
    prefix = "two_link_"                          # C name of each function
    tangents = ["mass_and_bias"]                  # also <prefix><name>_d (directional derivatives)

At build time :func:`generated_headers` translates the module's ``FUNCTIONS``
(:func:`balsi.core.equations_c.c_source`) and adds, from ``PHYSICAL`` and ``CONSTANTS``
(names of FMU variables), the initialisers ``<PREFIX>PHYSICAL`` and ``<PREFIX>CONSTANTS``
(``{R(m1), R(l1), ...}``) and their lengths. The header goes into the FMU's ``sources/``,
so the archive rebuilds without Python.
"""

from __future__ import annotations

import importlib
import tomllib
from collections.abc import Sequence

from ..core.equations import parse_all
from ..core.equations_c import c_source
from ..core.errors import FMUError, InvalidArgumentError
from .spec import ModelSpec

__all__ = ["generated_headers"]

_ACCESSOR = {"Real": "R({})", "Integer": "(double)I({})", "Boolean": "(double)B({})"}


def _initialiser(spec: ModelSpec, names: Sequence[str], what: str) -> str:
    items = []
    for n in names:
        try:
            var = spec.variable(n)
        except (KeyError, InvalidArgumentError, FMUError) as exc:
            raise FMUError(f"model {spec.name}: the equations' {what} names {n!r}, which is not a variable") from exc
        items.append(_ACCESSOR[var.type].format(n))
    return "{" + ", ".join(items) + "}"


def generated_headers(spec: ModelSpec) -> dict[str, str]:
    """``{file name: C source}`` of the headers the model's ``[model.equations]`` asks for.

    Parameters
    ----------
    spec : ModelSpec
        The model (its ``model.toml`` is read again for the ``[model.equations]`` table).

    Returns
    -------
    dict
        Empty when the model names no equations.

    Raises
    ------
    FMUError
        If the table is malformed, the module cannot be imported, or it names variables the
        model does not have.

    Examples
    --------
    >>> from balsi.fmi import build as b
    >>> from balsi.fmi.spec import read_spec
    >>> sorted(generated_headers(read_spec(b.sources_root() / "models" / "TwoLinkArm")))
    ['two_link_equations.h']
    """
    where = spec.directory / "model.toml"
    table = tomllib.loads(where.read_text(encoding="utf-8")).get("model", {}).get("equations")
    if table is None:
        return {}
    keys = {"module", "header", "prefix", "tangents"}
    if not isinstance(table, dict) or not {"module", "header", "prefix"} <= set(table) or set(table) - keys:
        raise FMUError(f"{where}: [model.equations] needs module, header and prefix (and optionally tangents), "
                       f"got {table!r}")
    header, prefix = str(table["header"]), str(table["prefix"])
    if not header.endswith(".h") or "/" in header:
        raise FMUError(f"{where}: [model.equations] header must be a file name ending .h, got {header!r}")
    try:
        module = importlib.import_module(str(table["module"]))
        functions = module.FUNCTIONS
    except (ImportError, AttributeError) as exc:
        raise FMUError(f"{where}: [model.equations] module {table['module']!r}: {exc}") from exc
    try:
        source = c_source(parse_all(functions), prefix, tangents=list(table.get("tangents", [])))
    except InvalidArgumentError as exc:
        raise FMUError(f"{where}: [model.equations]: {exc}") from exc
    macro = prefix.upper()
    lines = []
    for what in ("PHYSICAL", "CONSTANTS"):
        names = tuple(getattr(module, what, ()))
        if names:
            lines.append(f"#define {macro}{what} {_initialiser(spec, names, what)}")
            lines.append(f"#define {macro}N_{what} {len(names)}")
    body = source.rstrip().rpartition("\n")
    return {header: body[0] + "\n" + "\n".join(lines) + "\n\n" + body[2] + "\n"}
