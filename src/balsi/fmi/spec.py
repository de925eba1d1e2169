"""FMU model specifications: the ``model.toml`` next to each model's C file.

One specification per model is the single source of the variables: the build
generates both ``modelDescription.xml`` files (FMI 2.0 and 3.0) and the C header
``model_config.h`` (value references, counts) from it, so the XML and the binary
cannot disagree. The format is documented in ``fmus/README.md``.
"""

from __future__ import annotations

import math
import re
import tomllib
from collections.abc import Mapping
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

from ..core.errors import FMUError

__all__ = ["VariableSpec", "ModelSpec", "read_spec", "with_start_values", "CS_STEP_NAME"]

#: Name of the parameter added to every co-simulation model with continuous states:
#: the largest step of the internal RK4 integrator.
CS_STEP_NAME = "cs_step"

_TYPES = ("Real", "Integer", "Boolean")
_CAUSALITIES = ("parameter", "calculatedParameter", "input", "output", "local")
_VARIABILITIES = ("constant", "fixed", "tunable", "discrete", "continuous")
_INITIALS = ("exact", "approx", "calculated")
_KINDS = ("dependent", "constant", "fixed", "tunable", "discrete")
_BASE_UNITS = ("kg", "m", "s", "A", "K", "mol", "cd", "rad")
_NAME = re.compile(r"^(der\()?[A-Za-z_][A-Za-z0-9_]*\)?$")


@dataclass(frozen=True)
class VariableSpec:
    """One scalar variable of a model.

    Attributes
    ----------
    name : str
        Variable name (``der(x)`` for a derivative).
    vr : int
        Value reference (1, 2, ... in declaration order; 0 is time).
    type : {"Real", "Integer", "Boolean"}
        Base type (``Float64``/``Int32``/``Boolean`` in FMI 3.0).
    causality, variability : str
        FMI causality and variability.
    initial : str or None
        FMI ``initial`` (None for inputs).
    start : float, int, bool or None
        Start value.
    unit : str or None
        Unit name, one of the model's ``[units]``.
    min, max : float or None
        Bounds.
    description : str
        Text for the model description.
    state : bool
        A continuous state.
    derivative_of : str or None
        For a derivative variable, the state it is the derivative of.
    event_indicator : bool
        An event indicator.
    depends : dict or None
        For outputs and derivatives: ``{known name: dependency kind}``; None means
        "depends on every known" (no ``dependencies`` attribute).

    Examples
    --------
    >>> VariableSpec("u", 1, "Real", "input", "continuous", None, 0.0).c_name
    'vr_u'
    """

    name: str
    vr: int
    type: str
    causality: str
    variability: str
    initial: str | None
    start: float | int | bool | None
    unit: str | None = None
    min: float | None = None
    max: float | None = None
    description: str = ""
    state: bool = False
    derivative_of: str | None = None
    event_indicator: bool = False
    depends: dict[str, str] | None = None

    @property
    def c_name(self) -> str:
        """The C enumerator of the value reference, ``vr_<name>``."""
        return "vr_" + re.sub(r"[^A-Za-z0-9_]", "_", self.name).strip("_").replace("__", "_")

    @property
    def settable_start(self) -> bool:
        """Whether an importer (or an export) may give this variable a start value."""
        return self.causality == "input" or (
            self.variability != "constant" and self.initial in ("exact", "approx")
        )


@dataclass(frozen=True)
class ModelSpec:
    """A model: its interfaces, units, experiment and variables.

    Attributes
    ----------
    name : str
        Model name and model identifier (the shared library's name).
    description : str
        Text for the model description.
    interfaces : tuple of str
        ``"me"`` and/or ``"cs"``.
    directional_derivatives : bool
        The model implements ``model_directional_derivative``.
    custom_do_step : bool
        The model implements ``model_do_step`` (co-simulation without the shared integrator).
    data_header : str or None
        Header defining the model's ``ModelData`` struct (else an empty one is generated).
    sources : tuple of str
        The model's C files.
    experiment : dict
        ``start``, ``stop``, ``step``, ``tolerance`` (each optional).
    units : dict
        ``{unit name: {base unit: exponent}}``.
    variables : tuple of VariableSpec
        In declaration order.
    directory : pathlib.Path
        The folder holding ``model.toml`` and the sources.

    Examples
    --------
    >>> import balsi.fmi.build as b
    >>> spec = read_spec(b.sources_root() / "models" / "TwoLinkArm")
    >>> [v.name for v in spec.states]
    ['q1', 'q2', 'qd1', 'qd2']
    """

    name: str
    description: str
    interfaces: tuple[str, ...]
    directional_derivatives: bool
    custom_do_step: bool
    data_header: str | None
    sources: tuple[str, ...]
    experiment: dict[str, float]
    units: dict[str, dict[str, float]]
    variables: tuple[VariableSpec, ...]
    directory: Path = field(compare=False)
    #: The model implements ``model_completed_integrator_step`` and needs the call after
    #: every accepted step of a Model Exchange importer's integrator.
    completed_integrator_step: bool = False
    #: The model implements ``model_cs_step_end``, called at the end of every doStep.
    cs_step_end: bool = False

    def variable(self, name: str) -> VariableSpec:
        """The variable with the given name.

        Raises
        ------
        FMUError
            If there is none.
        """
        for v in self.variables:
            if v.name == name:
                return v
        raise FMUError(f"model {self.name} has no variable {name!r}")

    @property
    def derivatives(self) -> tuple[VariableSpec, ...]:
        """Derivative variables in state order (the order of the state vector)."""
        return tuple(v for v in self.variables if v.derivative_of is not None)

    @property
    def states(self) -> tuple[VariableSpec, ...]:
        """Continuous states in the order of the state vector."""
        return tuple(self.variable(d.derivative_of) for d in self.derivatives)  # type: ignore[arg-type]

    @property
    def event_indicators(self) -> tuple[VariableSpec, ...]:
        """Event indicator variables in order."""
        return tuple(v for v in self.variables if v.event_indicator)

    @property
    def n_vr(self) -> int:
        """Size of the value arrays in C (largest value reference + 1)."""
        return max(v.vr for v in self.variables) + 1


def _fail(where: str, message: str) -> FMUError:
    return FMUError(f"{where}: {message}")


def _choice(
    table: Mapping[str, Any], key: str, allowed: tuple[str, ...], default: str | None, where: str
) -> str | None:
    value = table.get(key, default)
    if value is not None and value not in allowed:
        raise _fail(where, f"{key} must be one of {allowed}, got {value!r}")
    return value


def _number(value: Any, where: str, key: str) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(float(value)):
        raise _fail(where, f"{key} must be a finite number, got {value!r}")
    return float(value)


def _start(value: Any, vtype: str, where: str) -> float | int | bool:
    if vtype == "Boolean":
        if not isinstance(value, bool):
            raise _fail(where, f"start of a Boolean must be true or false, got {value!r}")
        return value
    if vtype == "Integer":
        if isinstance(value, bool) or not isinstance(value, int) or not -(2**31) <= value < 2**31:
            raise _fail(where, f"start of an Integer must be a 32-bit integer, got {value!r}")
        return value
    return _number(value, where, "start")


_VAR_KEYS = {
    "name", "type", "causality", "variability", "initial", "start", "unit", "min", "max",
    "description", "state", "derivative_of", "event_indicator", "depends",
}


def _variable(table: Mapping[str, Any], vr: int, where: str) -> VariableSpec:
    unknown = set(table) - _VAR_KEYS
    if unknown:
        raise _fail(where, f"unknown keys {sorted(unknown)}")
    name = table.get("name")
    if not isinstance(name, str) or not _NAME.match(name):
        raise _fail(where, f"name must be an identifier or der(identifier), got {name!r}")
    where = f"{where} ({name})"
    derivative_of = table.get("derivative_of")
    event_indicator = bool(table.get("event_indicator", False))
    defaults: tuple[str, str | None, str | None, str | None]
    if derivative_of is not None or event_indicator:
        defaults = ("Real", "local", "continuous", "calculated")
    else:
        defaults = ("Real", None, None, None)
    vtype = _choice(table, "type", _TYPES, defaults[0], where)
    causality = _choice(table, "causality", _CAUSALITIES, defaults[1], where)
    if causality is None:
        raise _fail(where, "causality is required")
    variability = _choice(table, "variability", _VARIABILITIES, defaults[2], where)
    if variability is None:
        variability = "fixed" if causality in ("parameter", "calculatedParameter") else "continuous"
    if vtype != "Real" and variability == "continuous":
        raise _fail(where, f"a {vtype} variable cannot be continuous")
    initial = _choice(table, "initial", _INITIALS, defaults[3], where)
    if causality == "input":
        if initial is not None:
            raise _fail(where, "inputs take no initial attribute")
    elif initial is None:
        initial = {"parameter": "exact", "calculatedParameter": "calculated"}.get(causality, "calculated")
    start = table.get("start")
    if start is not None:
        start = _start(start, vtype, where)  # type: ignore[arg-type]
    needs_start = causality in ("input", "parameter") or initial in ("exact", "approx")
    if needs_start and start is None:
        raise _fail(where, "a start value is required")
    if not needs_start and start is not None:
        raise _fail(where, f"initial={initial} variables take no start value")
    depends = table.get("depends")
    if depends is not None:
        if not isinstance(depends, Mapping) or any(k not in _KINDS for k in depends.values()):
            raise _fail(where, f"depends must map names to one of {_KINDS}")
        depends = dict(depends)
    for key in ("min", "max"):
        if key in table:
            _number(table[key], where, key)
    state = bool(table.get("state", False))
    if state and (vtype != "Real" or variability != "continuous"):
        raise _fail(where, "a state must be a continuous Real")
    if event_indicator and (vtype != "Real" or causality != "local" or initial != "calculated"):
        raise _fail(where, "an event indicator must be a local, calculated continuous Real")
    return VariableSpec(
        name=name, vr=vr, type=vtype, causality=causality, variability=variability, initial=initial,  # type: ignore[arg-type]
        start=start, unit=table.get("unit"), min=table.get("min"), max=table.get("max"),
        description=str(table.get("description", "")), state=state, derivative_of=derivative_of,
        event_indicator=event_indicator, depends=depends,
    )


def read_spec(directory: str | Path) -> ModelSpec:
    """Read and check ``model.toml`` in a model folder.

    Co-simulation models with continuous states that use the shared integrator get
    the parameter ``cs_step`` (largest RK4 step, default ``[model] cs_step``).

    Parameters
    ----------
    directory : path-like
        Folder with ``model.toml``.

    Returns
    -------
    ModelSpec

    Raises
    ------
    FMUError
        If the file is missing or inconsistent; the message names the file and the field.

    Examples
    --------
    >>> import balsi.fmi.build as b
    >>> read_spec(b.sources_root() / "models" / "TwoLinkArm").variable("cs_step").start
    0.001
    """
    directory = Path(directory)
    path = directory / "model.toml"
    try:
        data = tomllib.loads(path.read_text(encoding="utf-8"))
    except FileNotFoundError:
        raise FMUError(f"{path}: no model specification (model.toml) in {directory}") from None
    except tomllib.TOMLDecodeError as exc:
        raise FMUError(f"{path}: not valid TOML: {exc}") from exc
    where = str(path)
    model = data.get("model", {})
    name = model.get("name")
    if not isinstance(name, str) or not re.match(r"^[A-Za-z_][A-Za-z0-9_]*$", name):
        raise _fail(where, f"[model] name must be a C identifier, got {name!r}")
    interfaces = tuple(model.get("interfaces", ("me", "cs")))
    if not interfaces or any(i not in ("me", "cs") for i in interfaces):
        raise _fail(where, f"[model] interfaces must be a non-empty subset of ['me', 'cs'], got {list(interfaces)}")
    custom = bool(model.get("custom_do_step", False))
    units = {}
    for uname, bases in data.get("units", {}).items():
        if not isinstance(bases, Mapping) or any(b not in _BASE_UNITS for b in bases):
            raise _fail(where, f"[units] {uname}: base units must be among {_BASE_UNITS}")
        units[uname] = {b: _number(e, where, f"[units] {uname}.{b}") for b, e in bases.items()}
    variables: list[VariableSpec] = []
    for k, table in enumerate(data.get("variable", [])):
        variables.append(_variable(table, k + 1, f"{where} variable {k + 1}"))
    has_states = any(v.derivative_of for v in variables)
    if "cs" in interfaces and has_states and not custom:
        cs_step = _number(model.get("cs_step", 1e-3), where, "[model] cs_step")
        if cs_step <= 0:
            raise _fail(where, "[model] cs_step must be positive")
        units.setdefault("s", {"s": 1.0})
        variables.append(
            VariableSpec(
                CS_STEP_NAME, len(variables) + 1, "Real", "parameter", "tunable", "exact", cs_step, unit="s",
                min=0.0, description="largest step of the internal RK4 integrator (co-simulation only; "
                "ignored in model exchange)",
            )
        )
    spec = ModelSpec(
        name=name,
        description=str(model.get("description", name)),
        interfaces=interfaces,
        directional_derivatives=bool(model.get("directional_derivatives", False)),
        custom_do_step=custom,
        data_header=model.get("data_header"),
        sources=tuple(model.get("sources", ("model.c",))),
        experiment={k: _number(v, where, f"[experiment] {k}") for k, v in data.get("experiment", {}).items()},
        units=units,
        variables=tuple(variables),
        directory=directory,
        completed_integrator_step=bool(model.get("completed_integrator_step", False)),
        cs_step_end=bool(model.get("cs_step_end", False)),
    )
    _check_model(spec, where)
    return spec


def _check_model(spec: ModelSpec, where: str) -> None:
    names = [v.name for v in spec.variables]
    dup = sorted({n for n in names if names.count(n) > 1})
    if dup:
        raise _fail(where, f"variable names {dup} are not unique")
    cnames = [v.c_name for v in spec.variables]
    if len(set(cnames)) != len(cnames):
        raise _fail(where, "two variable names map to the same C identifier")
    by_name = {v.name: v for v in spec.variables}
    states = [v.name for v in spec.variables if v.state]
    of = [v.derivative_of for v in spec.variables if v.derivative_of]
    if sorted(states) != sorted(of) or len(set(of)) != len(of):
        raise _fail(where, f"each state needs exactly one derivative variable (states {states}, derivatives of {of})")
    for v in spec.variables:
        if v.unit is not None and v.unit not in spec.units:
            raise _fail(where, f"variable {v.name}: unit {v.unit!r} is not in [units]")
        if v.depends is not None:
            if v.causality != "output" and v.derivative_of is None:
                raise _fail(where, f"variable {v.name}: depends is for outputs and derivatives only")
            for dep in v.depends:
                known = by_name.get(dep)
                if known is None or not (known.state or known.causality == "input"):
                    raise _fail(where, f"variable {v.name}: depends on {dep!r}, which is neither an input nor a state")
    for fname in spec.sources + ((spec.data_header,) if spec.data_header else ()):
        if not (spec.directory / fname).is_file():
            raise _fail(where, f"source file {fname} not found in {spec.directory}")


def with_start_values(spec: ModelSpec, values: Mapping[str, Any]) -> ModelSpec:
    """A copy of ``spec`` with new start values (used to export a configured FMU).

    Parameters
    ----------
    spec : ModelSpec
        The model.
    values : mapping
        ``{variable name: start value}``; only variables with a settable start value.

    Raises
    ------
    FMUError
        For an unknown variable, one without a settable start, or a value of the wrong type.

    Examples
    --------
    >>> import balsi.fmi.build as b
    >>> spec = read_spec(b.sources_root() / "models" / "TwoLinkArm")
    >>> with_start_values(spec, {"m1": 1.5}).variable("m1").start
    1.5
    """
    new = []
    values = dict(values)
    for v in spec.variables:
        if v.name in values:
            if not v.settable_start:
                raise FMUError(f"model {spec.name}: variable {v.name} has no settable start value")
            v = replace(v, start=_start(values.pop(v.name), v.type, f"model {spec.name} variable {v.name}"))
        new.append(v)
    if values:
        raise FMUError(f"model {spec.name} has no variables {sorted(values)}")
    return replace(spec, variables=tuple(new))
