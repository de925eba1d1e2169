"""What an FMU declares, read from its model description without loading its binary.

:func:`describe_fmu` gathers the FMI version, the model and its tool, the interfaces,
the default experiment, the continuous states and every variable with its causality,
variability, type, unit and start value; :func:`format_description` prints it as a table.
This is what a user needs to write ``[plant] signals`` and ``start_values`` for an FMU
exported by a modelling tool. The archive goes through the same safety checks as a load
(:func:`balsi.fmi.safety.extract_fmu`) but nothing native runs, and a model description
that does not conform is described anyway, with its problems listed.
"""

from __future__ import annotations

import math
import os
from typing import Any

from .safety import INTERFACES, extract_fmu

__all__ = ["describe_fmu", "format_description", "CAUSALITY_ORDER"]

#: The order in which variables are listed: what connects first, internals last.
CAUSALITY_ORDER = ("input", "output", "parameter", "calculatedParameter", "structuralParameter", "local",
                   "independent")

_EXPERIMENT = (("start", "startTime"), ("stop", "stopTime"), ("step", "stepSize"), ("tolerance", "tolerance"))


def _number(text: Any) -> Any:
    """A start value or experiment setting as a number where it is one (fmpy keeps the XML text)."""
    if text is None or isinstance(text, (int, float)):
        return text
    try:
        value = float(text)
    except (TypeError, ValueError):
        return str(text)
    if not math.isfinite(value):
        return str(text)  # JSON has no inf or nan: the XML's own text
    return int(value) if value.is_integer() and "." not in str(text) and "e" not in str(text).lower() else value


def _variable(v: Any) -> dict[str, Any]:
    declared = getattr(v, "declaredType", None)
    unit = getattr(v, "unit", None) or (getattr(declared, "unit", None) if declared is not None else None)
    dims = getattr(v, "dimensions", None) or []
    return {
        "name": v.name,
        "causality": v.causality,
        "variability": v.variability,
        "type": v.type,
        "unit": unit,
        "start": _number(v.start),
        "initial": getattr(v, "initial", None),
        "shape": [int(getattr(d, "start", 0) or 0) for d in dims] if dims else None,
        "description": v.description,
    }


def describe_fmu(path: str | os.PathLike[str]) -> dict[str, Any]:
    """An FMU's declarations as plain data (JSON-ready); its binary is not loaded.

    Parameters
    ----------
    path : path-like
        The ``.fmu`` file.

    Returns
    -------
    dict
        ``path``, ``fmi_version``, ``model_name``, ``description``, ``generation_tool``,
        ``interfaces`` (``{"me"|"cs": model identifier}``), ``default_experiment``
        (``start``, ``stop``, ``step``, ``tolerance``; None where unset), ``states`` (the
        continuous states' names), ``event_indicators`` (how many), ``variables`` (each
        with ``name``, ``causality``, ``variability``, ``type``, ``unit``, ``start``,
        ``initial``, ``shape``, ``description``; inputs and outputs first) and
        ``problems`` (what fmpy's validation finds: empty for a conforming FMU).

    Raises
    ------
    FMUError
        An archive that fails the safety checks, or that is not an FMI 2.0/3.0 FMU.

    Examples
    --------
    >>> import tempfile
    >>> from balsi.fmi import build_fmu
    >>> d = describe_fmu(build_fmu("LinearSystem", tempfile.mkdtemp(), "3.0").path)
    >>> d["fmi_version"], sorted(d["interfaces"]), d["states"]
    ('3.0', ['cs', 'me'], ['x1', 'x2'])
    >>> [(v["name"], v["causality"]) for v in d["variables"][:3]]
    [('u', 'input'), ('y', 'output'), ('w', 'output')]
    """
    with extract_fmu(path, None, validate=False) as fmu:
        md = fmu.model_description
        problems = list(fmu.problems)
        version = fmu.fmi_version
    exp = md.defaultExperiment
    experiment = {k: (_number(getattr(exp, a, None)) if exp is not None else None) for k, a in _EXPERIMENT}
    rank = {c: i for i, c in enumerate(CAUSALITY_ORDER)}
    variables = sorted((_variable(v) for v in md.modelVariables),
                       key=lambda v: rank.get(v["causality"], len(rank)))  # stable: declaration order kept
    indicators = getattr(md, "eventIndicators", None)
    return {
        "path": str(path),
        "fmi_version": version,
        "model_name": md.modelName,
        "description": md.description,
        "generation_tool": md.generationTool,
        "interfaces": {k: getattr(md, attr).modelIdentifier for k, attr in (("me", "modelExchange"),
                                                                              ("cs", "coSimulation"))
                       if getattr(md, attr) is not None},
        "default_experiment": experiment,
        "states": [d.variable.derivative.name for d in md.derivatives if d.variable.derivative is not None],
        "event_indicators": len(indicators) if indicators else int(getattr(md, "numberOfEventIndicators", 0) or 0),
        "variables": variables,
        "problems": problems,
    }


def _table(rows: list[list[str]]) -> list[str]:
    widths = [max(len(r[k]) for r in rows) for k in range(len(rows[0]))]
    return ["  ".join(c.ljust(w) for c, w in zip(r, widths)).rstrip() for r in rows]


def format_description(d: dict[str, Any]) -> str:
    """The text ``balsi fmu describe`` prints for :func:`describe_fmu`'s result.

    Examples
    --------
    >>> d = {"path": "x.fmu", "fmi_version": "2.0", "model_name": "X", "description": None,
    ...      "generation_tool": None, "interfaces": {"cs": "X"}, "states": [], "event_indicators": 0,
    ...      "default_experiment": {"start": None, "stop": 1.0, "step": None, "tolerance": None},
    ...      "variables": [{"name": "u", "causality": "input", "variability": "continuous", "type": "Real",
    ...                     "unit": None, "start": 0.0, "description": "in"}], "problems": []}
    >>> print(format_description(d))
    x.fmu: FMI 2.0, model X
    interfaces: Co-Simulation (X)
    default experiment: stop 1.0
    continuous states: none; event indicators: 0
    name  causality  variability  type  unit  start  description
    u     input      continuous   Real  -     0.0    in
    """
    head = f"{d['path']}: FMI {d['fmi_version']}, model {d['model_name']}"
    if d.get("generation_tool"):
        head += f" (made by {d['generation_tool']})"
    lines = [head]
    if d.get("description"):
        lines.append(f"description: {d['description']}")
    lines.append("interfaces: " + (", ".join(f"{INTERFACES[k]} ({ident})" for k, ident in d["interfaces"].items())
                                   or "none"))
    exp = [f"{k} {v}" for k, v in d["default_experiment"].items() if v is not None]
    lines.append("default experiment: " + (", ".join(exp) if exp else "none"))
    lines.append(f"continuous states: {', '.join(d['states']) or 'none'}; event indicators: {d['event_indicators']}")
    rows = [["name", "causality", "variability", "type", "unit", "start", "description"]]
    for v in d["variables"]:
        rows.append([v["name"], v["causality"], v["variability"], v["type"], v["unit"] or "-",
                     "-" if v["start"] is None else str(v["start"]), v["description"] or ""])
    lines += _table(rows)
    if d["problems"]:
        lines.append(f"the model description does not conform ({len(d['problems'])} problems; load it with "
                     "validate=False, or plant.validate = false in a scenario):")
        lines += [f"  {p}" for p in d["problems"]]
    return "\n".join(lines)
