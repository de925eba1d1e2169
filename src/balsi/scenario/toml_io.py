"""TOML reading (tomllib) and a small canonical writer for the value types scenarios use.

The writer emits strings, booleans, integers, floats (``repr``, so every float reads
back bit for bit; ``inf`` and ``nan`` as TOML spells them), arrays, inline tables and,
at the top level, ``[section]`` tables. The same document always gives the same text,
which is what :attr:`Scenario.digest` hashes.
"""

from __future__ import annotations

import json
import math
import re
import tomllib
from collections.abc import Mapping
from pathlib import Path
from typing import Any

from ..core.errors import ScenarioError

__all__ = ["read_toml_text", "read_toml_file", "dumps_toml", "format_value", "parse_value", "MAX_DEPTH",
           "check_depth"]

_BARE_KEY = re.compile(r"^[A-Za-z0-9_-]+$")
#: The deepest nesting of tables and arrays accepted (a scenario needs 4: a section, a table
#: of matrices, a matrix, a row); deeper input is refused before it is validated.
MAX_DEPTH = 16


def check_depth(value: Any, where: str) -> None:
    """Refuse tables and arrays nested deeper than :data:`MAX_DEPTH` (checked without recursion).

    Parameters
    ----------
    value : Any
        A parsed document or value.
    where : str
        What to call it in the message.

    Examples
    --------
    >>> check_depth({"a": [[1, 2], [3, 4]]}, "x")
    >>> try:
    ...     check_depth([[[[[[[[[[[[[[[[[[1]]]]]]]]]]]]]]]]]], "--set v")
    ... except ScenarioError as exc:
    ...     print(exc)
    --set v: expected tables and arrays nested at most 16 deep, got deeper nesting
    """
    stack = [(value, 0)]
    while stack:
        node, depth = stack.pop()
        if isinstance(node, (dict, list, tuple)):
            if depth >= MAX_DEPTH:
                raise ScenarioError(f"{where}: expected tables and arrays nested at most {MAX_DEPTH} deep, "
                                    "got deeper nesting")
            stack.extend((v, depth + 1) for v in (node.values() if isinstance(node, dict) else node))


def read_toml_text(text: str, where: str = "TOML") -> dict[str, Any]:
    """Parse TOML text into a dict, or raise :class:`ScenarioError` saying where.

    Parameters
    ----------
    text : str
        The document.
    where : str
        What to call it in an error message.

    Examples
    --------
    >>> read_toml_text('a = 1\\n[b]\\nc = "x"\\n')
    {'a': 1, 'b': {'c': 'x'}}
    """
    try:
        doc = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ScenarioError(f"{where}: not valid TOML: {exc}") from exc
    except RecursionError:
        raise ScenarioError(f"{where}: expected tables and arrays nested at most {MAX_DEPTH} deep, "
                            "got nesting too deep to read") from None
    check_depth(doc, where)
    return doc


def read_toml_file(path: str | Path) -> dict[str, Any]:
    """Read and parse a TOML file.

    Parameters
    ----------
    path : path-like
        The file.

    Examples
    --------
    >>> from balsi.scenario.registry import builtin_path
    >>> read_toml_file(builtin_path("paper"))["name"]
    'paper'
    """
    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as exc:
        raise ScenarioError(f"{path}: cannot read the scenario file: {exc}") from exc
    return read_toml_text(text, str(path))


def _key(key: str) -> str:
    return key if _BARE_KEY.match(key) else json.dumps(key, ensure_ascii=False)


def format_value(value: Any) -> str:
    """One TOML value (no tables at this level except inline ones).

    Parameters
    ----------
    value : str, bool, int, float, sequence or mapping
        The value.

    Examples
    --------
    >>> format_value([0.1, float("inf"), "a", {"b": True}])
    '[0.1, inf, "a", { b = true }]'
    """
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, int):
        return str(value)
    if isinstance(value, float):
        if math.isnan(value):
            return "nan"
        if math.isinf(value):
            return "inf" if value > 0 else "-inf"
        return repr(value)
    if isinstance(value, str):
        # JSON's escapes (\", \\, \n, \uXXXX) are all valid in a TOML basic string; JSON
        # leaves DEL (U+007F) bare, which TOML forbids.
        return json.dumps(value, ensure_ascii=False).replace("\x7f", "\\u007f")
    if isinstance(value, Mapping):
        if not value:
            return "{}"
        return "{ " + ", ".join(f"{_key(k)} = {format_value(v)}" for k, v in value.items()) + " }"
    if isinstance(value, (list, tuple)):
        return "[" + ", ".join(format_value(v) for v in value) + "]"
    raise ScenarioError(f"cannot write a {type(value).__name__} as a TOML value: {value!r}")


def dumps_toml(doc: Mapping[str, Any]) -> str:
    """The canonical TOML text of a document: top-level values, then one table per section.

    Parameters
    ----------
    doc : mapping
        Top-level keys; mapping values become ``[section]`` tables (nested mappings
        inside them become inline tables).

    Examples
    --------
    >>> print(dumps_toml({"name": "x", "plant": {"model": "pendulum", "m": 1.0}}), end="")
    name = "x"
    <BLANKLINE>
    [plant]
    model = "pendulum"
    m = 1.0
    """
    lines = [f"{_key(k)} = {format_value(v)}" for k, v in doc.items() if not isinstance(v, Mapping)]
    for section, table in doc.items():
        if isinstance(table, Mapping):
            lines += ["", f"[{_key(section)}]"]
            lines += [f"{_key(k)} = {format_value(v)}" for k, v in table.items()]
    return "\n".join(lines) + "\n"


def parse_value(text: str, where: str = "--set value") -> Any:
    """A command-line value: a TOML value, else comma-separated TOML values, else a string.

    ``3``, ``2.5``, ``"none"``, ``[1, 2]``, ``true`` are TOML; ``1.5,0.5`` is a list of
    two numbers and ``a1,a2`` a list of two names; a bare word (``none``, ``relaxed``)
    is a string.

    Parameters
    ----------
    text : str
        The text after ``KEY=``.
    where : str
        What to call it in an error message (the key).

    Examples
    --------
    >>> parse_value("2.5"), parse_value("none"), parse_value("1.5,0.5"), parse_value("[[1, 0], [0, 2]]")
    (2.5, 'none', [1.5, 0.5], [[1, 0], [0, 2]])
    >>> parse_value("a1, a2")
    ['a1', 'a2']
    """
    text = text.strip()
    value = _toml_value(text, where)
    check_depth(value, where)
    if value is not _MISSING:
        return value
    if "," in text and not text.startswith(("[", "{")):
        items = [t.strip() for t in text.split(",")]
        values = [_toml_value(t, where) for t in items]
        return [t if v is _MISSING else v for t, v in zip(items, values)]
    return text


_MISSING = object()


def _toml_value(text: str, where: str) -> Any:
    try:
        return tomllib.loads(f"v = {text}")["v"]
    except tomllib.TOMLDecodeError:
        return _MISSING
    except RecursionError:
        raise ScenarioError(f"{where}: expected tables and arrays nested at most {MAX_DEPTH} deep, "
                            "got nesting too deep to read") from None
