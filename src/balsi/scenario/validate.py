"""From a TOML document to a scenario's values (:class:`~balsi.scenario.ScenarioSpec`) and
back, its TOML text and digest, and dotted-key access.

The functions take any :class:`~balsi.scenario.ScenarioSpec` and make scenarios of the
class they are given (:class:`~balsi.scenario.Scenario` when it calls them), so this module
needs only the data, never the class that calls it.

Every error is a :class:`~balsi.core.errors.ScenarioError` whose message starts with
the dotted key path, then says what was expected and what was found:
``identifier.period: expected a positive number or "none", got -1``.
"""

from __future__ import annotations

import dataclasses
import hashlib
import math
import re
from collections.abc import Callable, Mapping
from pathlib import Path
from typing import Any, TypeVar, overload

import numpy as np

from ..core.errors import InvalidArgumentError, ScenarioError
from ..identify.update import FALLBACKS
from ..models.friction import FRICTION_KEYS
from ..models.noise import MAX_COMPONENTS
from .guesses import MODEL_GUESS
from .registry import builtin_models, builtin_path
from .spec import (
    BUILTIN_PREFIX,
    FRICTION_FIELDS,
    SECTIONS,
    ControllerSpec,
    FrozenDict,
    IdentifierSpec,
    InitialSpec,
    ModelSpec,
    NoiseSpec,
    PlantSpec,
    ReferenceSpec,
    ScenarioSpec,
    SimulationSpec,
    physical_fields,
)
from .toml_io import dumps_toml, format_value, read_toml_file

__all__ = [
    "scenario_from_doc",
    "doc_from_scenario",
    "toml_from_scenario",
    "scenario_digest",
    "get_key",
    "replace_keys",
    "NO_PERIOD",
    "MODEL_GUESS",
    "show",
]

#: The class of scenario a function makes: the one it was given.
S = TypeVar("S", bound=ScenarioSpec)

#: The TOML spelling of "no periodic update" (None in Python).
NO_PERIOD = "none"

#: Samples a run may record before it is refused as too large.
MAX_SAMPLES = 10_000_000

_NAME = re.compile(r"^[A-Za-z0-9][A-Za-z0-9_.-]*$")
_FACTORY = re.compile(
    r"^(?P<module>[A-Za-z_][A-Za-z0-9_]*(\.[A-Za-z_][A-Za-z0-9_]*)*|.+\.py):(?P<attr>[A-Za-z_][A-Za-z0-9_]*)$"
)
_SOURCE_KINDS = ("model", "factory", "urdf")
_SIGNAL = re.compile(r"^[A-Za-z_][A-Za-z0-9_]*$")
#: The keys of a body's guess in physical form, as a payload is given.
_BODY_GUESS_KEYS = ("mass", "com", "inertia")
_REFERENCE_KEYS = {
    "constant": ("q_des",),
    "sinusoid": ("amplitude", "frequency", "phase", "offset"),
    "minimum_jerk": ("q_start", "q_end", "duration", "t_start"),
}
_REFERENCE_REQUIRED = {
    "constant": (), "sinusoid": ("amplitude", "frequency"), "minimum_jerk": ("q_start", "q_end", "duration"),
}
_PARAMETER_SETS = ("whole", "two_link_consistent", "consistent", "box")
_MARGIN_SETS = ("two_link_consistent", "consistent")


def show(value: Any) -> str:
    """How a value is quoted in an error message (strings as in TOML).

    Examples
    --------
    >>> show("x"), show(-1), show(float("nan")), show(["a", True])
    ('"x"', '-1', 'nan', '["a", true]')
    """
    if isinstance(value, (str, bool, list, tuple, Mapping)):
        try:
            return format_value(value)  # as the user wrote it in TOML
        except ScenarioError:
            pass
    return repr(value)


def _fail(key: str, expected: str, value: Any) -> ScenarioError:
    return ScenarioError(f"{key}: expected {expected}, got {show(value)}")


# -- value checks ------------------------------------------------------------------------


def _plain(value: Any) -> Any:
    """numpy values and tuples as the TOML-level Python types (lists, floats, dicts)."""
    if isinstance(value, np.ndarray):
        return _plain(value.tolist())
    if isinstance(value, np.bool_):
        return bool(value)
    if isinstance(value, np.integer):
        return int(value)
    if isinstance(value, np.floating):
        return float(value)
    if isinstance(value, (list, tuple)):
        return [_plain(v) for v in value]
    if isinstance(value, Mapping):
        return {str(k): _plain(v) for k, v in value.items()}
    return value


def _is_number(value: Any) -> bool:
    return isinstance(value, (int, float)) and not isinstance(value, bool)


def _number(value: Any, key: str, *, low: str = "", allow_inf: bool = False) -> float:
    """A float; ``low`` is "" (any), "positive" or "non-negative"."""
    what = {"": "a number", "positive": "a positive number", "non-negative": "a non-negative number"}[low]
    if not _is_number(value):
        raise _fail(key, what, value)
    val = float(value)
    if math.isnan(val) or (math.isinf(val) and not allow_inf):
        raise _fail(key, f"{what} (finite)" if not allow_inf else what, value)
    if (low == "positive" and not val > 0.0) or (low == "non-negative" and not val >= 0.0):
        raise _fail(key, what, value)
    return val


def _integer(value: Any, key: str, minimum: int) -> int:
    if not isinstance(value, int) or isinstance(value, bool) or value < minimum:
        raise _fail(key, f"an integer >= {minimum}", value)
    return int(value)


def _string(value: Any, key: str, choices: tuple[str, ...] | None = None) -> str:
    if not isinstance(value, str):
        raise _fail(key, "a string" if choices is None else "one of " + ", ".join(show(c) for c in choices), value)
    if choices is not None and value not in choices:
        raise _fail(key, "one of " + ", ".join(show(c) for c in choices), value)
    return value


def _boolean(value: Any, key: str) -> bool:
    if not isinstance(value, bool):
        raise _fail(key, "true or false", value)
    return value


def _vector(value: Any, key: str, *, scalar_ok: bool = False, low: str = "") -> tuple[float, ...]:
    if scalar_ok and _is_number(value):
        return (_number(value, key, low=low),)
    if not isinstance(value, list):
        raise _fail(key, "a list of numbers" + (" or a number" if scalar_ok else ""), value)
    return tuple(_number(v, f"{key}[{i}]", low=low) for i, v in enumerate(value))


def _names(value: Any, key: str) -> tuple[str, ...]:
    if isinstance(value, str):
        value = [value]
    if not isinstance(value, list) or not value or not all(isinstance(v, str) and v.strip() for v in value):
        raise _fail(key, "a non-empty list of names", value)
    if len(set(value)) != len(value):
        raise _fail(key, "names without repeats", value)
    return tuple(value)


def _gain(value: Any, key: str) -> Any:
    """A scalar, a per-joint list or a (square) matrix as nested lists."""
    expected = "a positive number, a per-joint list or a matrix (a list of rows)"
    if _is_number(value):
        val = _number(value, key)
        if not val > 0.0:
            raise _fail(key, expected, value)
        return val
    if isinstance(value, list) and value and all(_is_number(v) for v in value):
        return tuple(_number(v, f"{key}[{i}]") for i, v in enumerate(value))
    if (isinstance(value, list) and value and all(isinstance(r, list) for r in value)
            and len({len(r) for r in value}) == 1 and len(value) == len(value[0])):
        return tuple(tuple(_number(v, f"{key}[{i}][{j}]") for j, v in enumerate(r)) for i, r in enumerate(value))
    raise _fail(key, expected, value)


def _period(value: Any, key: str) -> float | None:
    if value == NO_PERIOD and isinstance(value, str):
        return None
    if _is_number(value) and math.isfinite(float(value)) and float(value) > 0.0:
        return float(value)
    raise _fail(key, f'a positive number or "{NO_PERIOD}"', value)


def _table(value: Any, key: str) -> dict[str, Any]:
    if not isinstance(value, Mapping):
        raise _fail(key, "a table", value)
    return dict(value)


def _freeze(value: Any) -> Any:
    """Lists as tuples and tables as FrozenDicts (hashable, immutable values)."""
    if isinstance(value, list):
        return tuple(_freeze(v) for v in value)
    if isinstance(value, Mapping):
        return FrozenDict({k: _freeze(v) for k, v in value.items()})
    return value


def _number_table(value: Any, key: str) -> FrozenDict:
    table = _table(value, key)
    return FrozenDict({k: _number(v, f"{key}.{k}") for k, v in table.items()})


def _path(value: Any, key: str, base_dir: Path | None) -> str:
    text = _string(value, key)
    if not text:
        raise _fail(key, "a path", value)
    path = Path(text).expanduser()
    if not path.is_absolute():
        path = (base_dir if base_dir is not None else Path.cwd()) / path
    return str(path.resolve())


def _reject_unknown(table: Mapping[str, Any], key: str, allowed: tuple[str, ...] | list[str]) -> None:
    for k in table:
        if k not in allowed:
            where = f"{key}.{k}" if key else k
            raise ScenarioError(f"{where}: unknown key; expected one of {', '.join(allowed)}")


# -- sections ----------------------------------------------------------------------------


def _model_parameters(name: str, table: dict[str, Any], key: str) -> FrozenDict:
    """The physical parameters of built-in model ``name``, checked against its fields."""
    cls = builtin_models()[name]
    fields = {f.name: f for f in physical_fields(cls)}
    _reject_unknown(table, key, ["model", *fields, *FRICTION_FIELDS])
    out = {}
    for k, f in fields.items():  # every parameter explicit: equal models compare equal
        if k not in table:
            out[k] = float(f.default) if isinstance(f.default, float) else f.default
    for k, v in table.items():
        if k == "model":
            continue
        default = fields[k].default
        if isinstance(default, bool):
            out[k] = _boolean(v, f"{key}.{k}")
        elif isinstance(default, int):
            if not isinstance(v, int) or isinstance(v, bool):
                raise _fail(f"{key}.{k}", "an integer", v)
            out[k] = v
        else:
            out[k] = _number(v, f"{key}.{k}")
    return FrozenDict({k: out[k] for k in fields})


def _joint_key(joint: str, key: str, joints: tuple[str, ...] | None) -> None:
    if joints is not None and joint not in joints:
        raise ScenarioError(f"{key}.{joint}: unknown joint; expected one of {', '.join(joints)}")


def _friction_keys(table: dict[str, Any], key: str, joints: tuple[str, ...] | None) -> dict[str, Any]:
    """``friction``, ``armature`` and ``coulomb_velocity`` of a model section, taken out of
    ``table`` and checked (joint names too when the model's are known before it is built)."""
    out: dict[str, Any] = {}
    if "friction" in table:
        raw = _table(table.pop("friction"), f"{key}.friction")
        friction = {}
        for joint, entry in raw.items():
            _joint_key(joint, f"{key}.friction", joints)
            where = f"{key}.friction.{joint}"
            terms = _table(entry, where)
            _reject_unknown(terms, where, list(FRICTION_KEYS))
            if not terms:
                raise ScenarioError(f"{where}: expected viscous and/or coulomb, got an empty table (leave the "
                                    "joint out for no friction)")
            friction[joint] = FrozenDict({k: _number(v, f"{where}.{k}", low="non-negative") for k, v in terms.items()})
        out["friction"] = FrozenDict(friction)
    if "armature" in table:
        raw = _table(table.pop("armature"), f"{key}.armature")
        for joint in raw:
            _joint_key(joint, f"{key}.armature", joints)
        out["armature"] = FrozenDict({j: _number(v, f"{key}.armature.{j}", low="non-negative") for j, v in raw.items()})
    if "coulomb_velocity" in table:
        out["coulomb_velocity"] = _number(table.pop("coulomb_velocity"), f"{key}.coulomb_velocity", low="positive")
    return out


def _source(raw: Any, key: str, base_dir: Path | None, *, plant: bool) -> ModelSpec:
    table = _table(raw, key)
    if "fmu" in table:
        friction: dict[str, Any] = {}
    else:
        name = table.get("model")
        model: Any = builtin_models().get(name) if isinstance(name, str) else None
        friction = _friction_keys(table, key, tuple(model.joint_names) if model is not None else None)
    kinds = _SOURCE_KINDS + (("fmu",) if plant else ())
    given = [k for k in kinds if k in table]
    listing = ", ".join(f"{key}.{k}" for k in kinds)
    if not given:
        raise ScenarioError(f"{key}: missing required key, one of {listing}")
    if len(given) > 1:
        raise ScenarioError(f"{key}: expected exactly one of {listing}, got {', '.join(given)}")
    kind = given[0]
    cls = PlantSpec if plant else ModelSpec
    if kind == "model":
        models = tuple(builtin_models())
        name = _string(table["model"], f"{key}.model", models)
        return cls(model=name, parameters=_model_parameters(name, table, key), **friction)
    if kind == "factory":
        text = _string(table["factory"], f"{key}.factory")
        match = _FACTORY.match(text)
        if not match:
            raise _fail(f"{key}.factory", '"package.module:function" (or "path/to/file.py:function")', text)
        if match.group("module").endswith(".py"):
            text = _path(match.group("module"), f"{key}.factory", base_dir) + ":" + match.group("attr")
        params = {k: v for k, v in table.items() if k != "factory" and not (plant and k == "signals")}
        if plant and "signals" in table:
            return PlantSpec(factory=text, parameters=_freeze(params), signals=_signals(table["signals"], key),
                             **friction)
        return cls(factory=text, parameters=_freeze(params), **friction)
    if kind == "urdf":
        _reject_unknown(table, key, ["urdf", "gravity", "locked_joints", "payload", "estimate"])
        gravity = _vector(table["gravity"], f"{key}.gravity") if "gravity" in table else None
        if gravity is not None and len(gravity) != 3:
            raise _fail(f"{key}.gravity", "3 numbers", table["gravity"])
        raw_locked = table.get("locked_joints", [])
        locked: tuple[str, ...] | FrozenDict = ()
        if isinstance(raw_locked, Mapping):
            locked = _number_table(raw_locked, f"{key}.locked_joints")
        elif raw_locked != []:
            locked = _names(raw_locked, f"{key}.locked_joints")
        payload = _payload(table["payload"], f"{key}.payload") if "payload" in table else None
        estimate = _names(table["estimate"], f"{key}.estimate") if "estimate" in table else ()
        text = _string(table["urdf"], f"{key}.urdf")
        urdf = text if text.startswith(BUILTIN_PREFIX) else _path(text, f"{key}.urdf", base_dir)
        return cls(urdf=urdf, gravity=gravity, locked_joints=locked, payload=payload, estimate=estimate, **friction)
    _reject_unknown(table, key, ["fmu", "interface", "step", "start_values", "theta_true", "signals", "validate"])
    text = _string(table["fmu"], f"{key}.fmu")
    fmu = text if text.startswith(BUILTIN_PREFIX) else _path(text, f"{key}.fmu", base_dir)
    interface = _string(table.get("interface", "me"), f"{key}.interface", ("me", "cs"))
    step = None
    if "step" in table:
        if interface != "cs":
            raise ScenarioError(f'{key}.step: the communication step applies to {key}.interface = "cs" only')
        step = _number(table["step"], f"{key}.step", low="positive")
    start = _table(table.get("start_values", {}), f"{key}.start_values")
    for k, v in start.items():
        if not (_is_number(v) or isinstance(v, bool)):
            raise _fail(f"{key}.start_values.{k}", "a number or a boolean", v)
    truth: str | FrozenDict | None = None
    if "theta_true" in table:
        value = table["theta_true"]
        truth = "model" if value == "model" else _number_table(value, f"{key}.theta_true") \
            if isinstance(value, Mapping) else None
        if truth is None:
            raise _fail(f"{key}.theta_true", '"model" or a table of every parameter\'s true value', value)
    signals = _signals(table.get("signals", {}), key)
    validate = _boolean(table.get("validate", True), f"{key}.validate")
    return PlantSpec(fmu=fmu, interface=interface, step=step, start_values=FrozenDict(start), theta_true=truth,
                     signals=signals, validate=validate)


def _signals(raw: Any, key: str) -> FrozenDict:
    """``{balsi signal: plant variable}``: names on both sides, no plant variable twice."""
    key = f"{key}.signals"
    table = _table(raw, key)
    seen: dict[str, str] = {}
    for name, target in table.items():
        if not _SIGNAL.match(name):
            raise _fail(f"{key}.{name}", "a balsi signal name (tau1, q1, qd1, ...) as the key", name)
        if not isinstance(target, str) or not target:
            raise _fail(f"{key}.{name}", "the name of a plant variable (a non-empty string)", target)
        if target in seen:
            raise ScenarioError(f"{key}.{name}: {show(target)} is already the plant variable of {key}.{seen[target]}; "
                                "each plant variable carries one balsi signal")
        seen[target] = name
    return FrozenDict(table)


def _payload(raw: Any, key: str) -> FrozenDict:
    table = _table(raw, key)
    _reject_unknown(table, key, ["link", "mass", "com", "inertia", "name"])
    for req in ("link", "mass", "com", "inertia"):
        if req not in table:
            raise ScenarioError(f"{key}.{req}: missing required key")
    out: dict[str, Any] = {"link": _string(table["link"], f"{key}.link"),
                           "mass": _number(table["mass"], f"{key}.mass", low="positive")}
    com = _vector(table["com"], f"{key}.com")
    if len(com) != 3:
        raise _fail(f"{key}.com", "3 numbers", table["com"])
    out["com"] = com
    out["inertia"] = _inertia(table["inertia"], f"{key}.inertia")
    if "name" in table:
        out["name"] = _string(table["name"], f"{key}.name")
    return FrozenDict(out)


def _inertia(inertia: Any, key: str) -> tuple[Any, ...]:
    """3 diagonal values or a 3x3 matrix (rows), of a rigid body about its centre of mass."""
    if isinstance(inertia, list) and inertia and all(isinstance(r, list) for r in inertia):
        rows = tuple(_vector(r, f"{key}[{i}]") for i, r in enumerate(inertia))
        if len(rows) != 3 or any(len(r) != 3 for r in rows):
            raise _fail(key, "3 diagonal values or a 3x3 matrix", inertia)
        _physical_inertia(np.array(rows, dtype=float), key, inertia)
        return rows
    diag = _vector(inertia, key)
    if len(diag) != 3:
        raise _fail(key, "3 diagonal values or a 3x3 matrix", inertia)
    _physical_inertia(np.diag(np.array(diag, dtype=float)), key, inertia)
    return diag


def _physical_inertia(matrix: np.ndarray, key: str, given: Any) -> None:
    """A rigid body's inertia: symmetric, principal moments ≥ 0, each at most the sum of the other
    two (else no mass distribution has it, and the identifier's consistent set refuses it later,
    naming only the whole θ)."""
    scale = float(np.max(np.abs(matrix))) or 1.0
    if not np.allclose(matrix, matrix.T, rtol=0.0, atol=1e-12 * scale):
        raise _fail(key, "a symmetric 3x3 matrix", given)
    moments = np.linalg.eigvalsh(matrix)
    tol = 1e-12 * scale
    if moments[0] < -tol or moments[2] > moments[0] + moments[1] + tol:
        raise _fail(key, "the inertia of a rigid body about its centre of mass (principal moments "
                         f"{', '.join(f'{m:g}' for m in moments)} must be >= 0, each at most the sum of the other two)",
                    given)


def _body_guess(value: Mapping[str, Any], where: str) -> FrozenDict:
    """A body's guess in physical form; the values given are checked before the keys left out,
    so that a wrong value is said first."""
    _reject_unknown(value, where, list(_BODY_GUESS_KEYS))
    checked: dict[str, Any] = {}
    if "mass" in value:
        checked["mass"] = _number(value["mass"], f"{where}.mass", low="positive")
    if "com" in value:
        checked["com"] = _vector(value["com"], f"{where}.com")
        if len(checked["com"]) != 3:
            raise _fail(f"{where}.com", "3 numbers", value["com"])
    if "inertia" in value:
        checked["inertia"] = _inertia(value["inertia"], f"{where}.inertia")
    for req in _BODY_GUESS_KEYS:
        if req not in value:
            raise ScenarioError(f"{where}.{req}: missing required key (a body's guess is its mass, centre of "
                                "mass and inertia about the centre of mass)")
    return FrozenDict({k: checked[k] for k in _BODY_GUESS_KEYS})


def _guess(value: Any, key: str) -> FrozenDict | str:
    """``identifier.theta_hat0``: ``"model"``, or numbers by parameter and bodies in physical form."""
    if isinstance(value, str):
        if value != MODEL_GUESS:
            raise _fail(key, f'a table of initial estimates or "{MODEL_GUESS}" (start at the model\'s values)', value)
        return value
    if not isinstance(value, Mapping):
        raise _fail(key, f'a table of initial estimates or "{MODEL_GUESS}" (start at the model\'s values)', value)
    out: dict[str, Any] = {}
    for name, v in value.items():
        if not isinstance(v, Mapping):
            out[name] = _number(v, f"{key}.{name}")
            continue
        where = f"{key}.{name}"
        out[name] = _body_guess(v, where)
    return FrozenDict(out)


def _reference(raw: Any) -> ReferenceSpec:
    key = "reference"
    table = _table(raw, key)
    kind = _string(table.get("kind", "constant"), f"{key}.kind", tuple(_REFERENCE_KEYS))
    _reject_unknown(table, key, ["kind", *_REFERENCE_KEYS[kind]])
    for req in _REFERENCE_REQUIRED[kind]:
        if req not in table:
            raise ScenarioError(f'{key}.{req}: missing required key (for {key}.kind = "{kind}")')
    out: dict[str, Any] = {"kind": kind}
    for k, v in table.items():
        if k in ("duration",):
            out[k] = _number(v, f"{key}.{k}", low="positive")
        elif k == "t_start":
            out[k] = _number(v, f"{key}.{k}")
        elif k != "kind":
            out[k] = _vector(v, f"{key}.{k}", scalar_ok=kind == "sinusoid")
    return ReferenceSpec(**out)


def _controller(raw: Any) -> ControllerSpec:
    table = _table(raw, "controller")
    _reject_unknown(table, "controller", ["alpha", "beta"])
    return ControllerSpec(**{k: _gain(v, f"controller.{k}") for k, v in table.items()})


def _identifier(raw: Any) -> IdentifierSpec:
    key = "identifier"
    table = _table(raw, key)
    allowed = [f.name for f in dataclasses.fields(IdentifierSpec)]
    _reject_unknown(table, key, allowed)
    checks: dict[str, Callable[[Any, str], Any]] = {
        "unknown": _names,
        "theta_hat0": _guess,
        "parameter_set": lambda v, k: _string(v, k, _PARAMETER_SETS),
        "set_margin": lambda v, k: _number(v, k, low="non-negative"),
        "bounds": _bounds,
        "update": lambda v, k: _string(v, k, ("exact", "relaxed")),
        "gamma": lambda v, k: _number(v, k, low="positive"),
        "fallback": lambda v, k: _string(v, k, FALLBACKS),
        "period": _period,
        "trigger": _boolean,
        "margin": lambda v, k: _number(v, k, low="positive"),
        "lyapunov": _weights,
        "method": lambda v, k: _string(v, k, ("auto", "closed-form", "cvxpy")),
    }
    out = {k: checks[k](v, f"{key}.{k}") for k, v in table.items()}
    pset = out.get("parameter_set", IdentifierSpec.parameter_set)
    if "set_margin" in out and pset not in _MARGIN_SETS:
        raise ScenarioError(
            f'{key}.set_margin: applies to {key}.parameter_set = "two_link_consistent" or "consistent" only'
        )
    if "bounds" in out and pset != "box":
        raise ScenarioError(f'{key}.bounds: applies to {key}.parameter_set = "box" only')
    if pset == "box" and "bounds" not in out:
        raise ScenarioError(f'{key}.bounds: missing required key (for {key}.parameter_set = "box")')
    if "gamma" in out and out.get("update", IdentifierSpec.update) != "relaxed":
        raise ScenarioError(f'{key}.gamma: applies to {key}.update = "relaxed" only')
    if "fallback" in out and out.get("update", IdentifierSpec.update) != "exact":
        raise ScenarioError(f'{key}.fallback: applies to {key}.update = "exact" only')
    return IdentifierSpec(**out)


def _bounds(value: Any, key: str) -> FrozenDict:
    table = _table(value, key)
    out = {}
    for k, v in table.items():
        pair = _vector(v, f"{key}.{k}") if isinstance(v, list) else None
        if pair is None or len(pair) != 2:
            raise _fail(f"{key}.{k}", "[lower, upper]", v)
        if any(math.isnan(b) for b in pair) or pair[0] > pair[1]:
            raise _fail(f"{key}.{k}", "[lower, upper] with lower <= upper", v)
        out[k] = pair
    return FrozenDict(out)


def _weights(value: Any, key: str) -> tuple[float, float]:
    vals = _vector(value, key, low="positive")
    if len(vals) != 2:
        raise _fail(key, "two positive weights [w_p, w_v]", value)
    return (vals[0], vals[1])


def _initial(raw: Any) -> InitialSpec:
    table = _table(raw, "initial")
    _reject_unknown(table, "initial", ["q", "qd"])
    return InitialSpec(**{k: _vector(v, f"initial.{k}") for k, v in table.items()})


def _simulation(raw: Any) -> SimulationSpec:
    from ..hybrid.options import BACKENDS, METHODS, SimulationOptions

    key = "simulation"
    table = _table(raw, key)
    _reject_unknown(table, key, [f.name for f in dataclasses.fields(SimulationSpec)])
    out: dict[str, Any] = {}
    for k, v in table.items():
        if k == "method":
            out[k] = _string(v, f"{key}.{k}", tuple(sorted(METHODS)))
        elif k == "backend":
            out[k] = _string(v, f"{key}.{k}", BACKENDS)
        else:
            out[k] = _number(v, f"{key}.{k}", low="positive", allow_inf=k == "max_step")
    for k in SimulationSpec.OPTION_KEYS:  # the options' own validation, named by key
        if out.get(k) is not None:
            try:
                SimulationOptions.from_dict({k: out[k]})
            except InvalidArgumentError as exc:
                raise ScenarioError(f"{key}.{k}: {exc}") from exc
    spec = SimulationSpec(**out)
    if spec.output_step > spec.horizon:
        raise _fail(f"{key}.output_step", f"at most simulation.horizon = {spec.horizon!r}", spec.output_step)
    n = spec.horizon / spec.output_step
    if n > MAX_SAMPLES:
        raise ScenarioError(
            f"{key}.output_step: {spec.output_step!r} s over {spec.horizon!r} s would record {n:.3g} samples "
            f"(at most {MAX_SAMPLES:.0e}); choose a larger step or a shorter horizon"
        )
    return spec


def _noise(raw: Any) -> NoiseSpec:
    key = "noise"
    table = _table(raw, key)
    _reject_unknown(table, key, [f.name for f in dataclasses.fields(NoiseSpec)])
    out: dict[str, Any] = {}
    for k, v in table.items():
        if k in ("angle", "rate"):
            out[k] = _number(v, f"{key}.{k}", low="non-negative")
        elif k == "bandwidth":
            out[k] = _number(v, f"{key}.{k}", low="positive")
        else:
            out[k] = _integer(v, f"{key}.{k}", 1 if k == "components" else 0)
    if out.get("components", 1) > MAX_COMPONENTS:
        raise _fail(f"{key}.components", f"at most {MAX_COMPONENTS:,} cosines per channel", out["components"])
    return NoiseSpec(**out)


def _extend(doc: dict[str, Any], base_dir: Path | None, depth: int) -> dict[str, Any]:
    """``doc`` merged over the scenario it ``extends`` (a built-in name or a .toml path).

    A section of ``doc`` is merged key by key into the base's, except that a plant or
    model table naming its kind (``model``, ``factory``, ``urdf``, ``fmu``) and a
    reference naming another ``kind`` replace the base's table whole.
    """
    if depth > 8:
        raise ScenarioError("extends: more than 8 levels of extends (a cycle?)")
    source = _string(doc["extends"], "extends")
    if source.endswith(".toml") or "/" in source:
        path = Path(_path(source, "extends", base_dir))
        if not path.is_file():
            raise _fail("extends", "a built-in scenario name or an existing .toml file", source)
    else:
        path = builtin_path(source)
    base = read_toml_file(path)
    if "extends" in base:
        base = _extend(base, path.parent, depth + 1)
    # The base's relative paths resolve against its own folder: validate it there first.
    merged = doc_from_scenario(scenario_from_doc({k: v for k, v in base.items() if k != "extends"}, path.parent))
    for key, value in doc.items():
        if key == "extends":
            continue
        old = merged.get(key)
        if not isinstance(value, Mapping) or not isinstance(old, dict):
            merged[key] = value
        elif key in ("plant", "model") and any(k in value for k in (*_SOURCE_KINDS, "fmu")):
            merged[key] = dict(value)
        elif key == "reference" and value.get("kind", old.get("kind")) != old.get("kind"):
            merged[key] = dict(value)
        else:
            merged[key] = {**old, **value}
    return merged


@overload
def scenario_from_doc(doc: Mapping[str, Any], base_dir: Path | None = None) -> ScenarioSpec: ...


@overload
def scenario_from_doc(doc: Mapping[str, Any], base_dir: Path | None, cls: type[S]) -> S: ...


def scenario_from_doc(doc: Mapping[str, Any], base_dir: Path | None = None, cls: type[Any] = ScenarioSpec) -> Any:
    """Validate a TOML document (a dict) into a scenario.

    Parameters
    ----------
    doc : mapping
        The parsed TOML.
    base_dir : Path, optional
        Folder relative paths resolve against (default: the working folder).
    cls : type
        The class of the result: :class:`~balsi.scenario.ScenarioSpec` or a
        subclass (:class:`~balsi.scenario.Scenario` reads its TOML through here).

    Raises
    ------
    ScenarioError
        Naming the key path of the first invalid value.
    InvalidArgumentError
        If ``cls`` is not :class:`~balsi.scenario.ScenarioSpec` or a subclass.

    Examples
    --------
    >>> sc = scenario_from_doc({"name": "p", "plant": {"model": "pendulum", "m": 2}})
    >>> sc.plant.parameters["m"]
    2.0
    >>> try:
    ...     scenario_from_doc({"name": "p", "plant": {"model": "pendulum"}, "identifier": {"period": -1}})
    ... except ScenarioError as exc:
    ...     print(exc)
    identifier.period: expected a positive number or "none", got -1
    """
    if not (isinstance(cls, type) and issubclass(cls, ScenarioSpec)):
        raise InvalidArgumentError(f"cls: expected ScenarioSpec or a subclass of it, got {cls!r}")
    doc = _table(doc, "scenario")
    if "extends" in doc:
        doc = _extend(doc, base_dir, depth=0)
    _reject_unknown(doc, "", ["name", "description", "extends", *SECTIONS])
    if "name" not in doc:
        raise ScenarioError("name: missing required key (a short name for the scenario)")
    name = _string(doc["name"], "name")
    if not _NAME.match(name):
        raise _fail("name", "letters, digits, '_', '-' or '.', starting with a letter or digit", name)
    description = _string(doc.get("description", ""), "description")
    if "plant" not in doc:
        raise ScenarioError("plant: missing required table [plant]")
    plant = _source(doc["plant"], "plant", base_dir, plant=True)
    assert isinstance(plant, PlantSpec)
    model = _source(doc["model"], "model", base_dir, plant=False) if "model" in doc else None
    if plant.kind == "fmu" and model is None:
        raise ScenarioError(
            "model: required for an FMU plant (plant.fmu): name the identification model, "
            'e.g. [model] model = "two_link"'
        )
    sections: dict[str, Callable[[Any], Any]] = {
        "reference": _reference, "controller": _controller, "identifier": _identifier,
        "initial": _initial, "simulation": _simulation, "noise": _noise,
    }
    parts: dict[str, Any] = {k: check(doc[k]) for k, check in sections.items() if k in doc}
    horizon = parts.get("simulation", SimulationSpec()).horizon
    if plant.step is not None and plant.step > horizon:  # not one communication point inside the run
        raise _fail("plant.step", f"at most simulation.horizon = {horizon!r}", plant.step)
    return cls(name=name, description=description, plant=plant, model=model, **parts)


# -- back to a document -----------------------------------------------------------------


def _doc_value(value: Any) -> Any:
    if isinstance(value, tuple):
        return [_doc_value(v) for v in value]
    if isinstance(value, Mapping):
        return {k: _doc_value(v) for k, v in value.items()}
    return value


def _source_doc(spec: ModelSpec) -> dict[str, Any]:
    out = _source_kind_doc(spec)
    for name in FRICTION_FIELDS:
        if getattr(spec, name, None) is not None:
            out[name] = _doc_value(getattr(spec, name))
    return out


def _source_kind_doc(spec: ModelSpec) -> dict[str, Any]:
    kind = spec.kind
    if kind == "fmu":
        assert isinstance(spec, PlantSpec)
        out: dict[str, Any] = {"fmu": spec.fmu, "interface": spec.interface}
        if spec.step is not None:
            out["step"] = spec.step
        if spec.start_values:
            out["start_values"] = _doc_value(spec.start_values)
        if spec.theta_true is not None:
            out["theta_true"] = _doc_value(spec.theta_true)
        if spec.signals:
            out["signals"] = dict(spec.signals)
        if not spec.validate:
            out["validate"] = False
        return out
    if kind == "urdf":
        out = {"urdf": spec.urdf}
        if spec.gravity is not None:
            out["gravity"] = list(spec.gravity)
        if spec.locked_joints:
            out["locked_joints"] = _doc_value(spec.locked_joints)
        if spec.payload is not None:
            out["payload"] = _doc_value(spec.payload)
        if spec.estimate:
            out["estimate"] = list(spec.estimate)
        return out
    out = {kind: getattr(spec, kind)}
    if kind == "model":
        # Every physical parameter written out: the file says the whole plant.
        cls = builtin_models()[spec.model]  # type: ignore[index]
        for f in physical_fields(cls):
            out[f.name] = spec.parameters.get(f.name, f.default)
            if isinstance(f.default, float):
                out[f.name] = float(out[f.name])
        return out
    out.update(_doc_value(spec.parameters))
    if isinstance(spec, PlantSpec) and spec.signals:
        out["signals"] = dict(spec.signals)
    return out


def doc_from_scenario(sc: ScenarioSpec) -> dict[str, Any]:
    """The TOML document of a scenario, every setting explicit (inverse of :func:`scenario_from_doc`).

    Parameters
    ----------
    sc : ScenarioSpec
        The scenario.

    Examples
    --------
    >>> from balsi.scenario import load_scenario
    >>> doc = doc_from_scenario(load_scenario("pendulum").replace("identifier.period", "none"))
    >>> doc["identifier"]["period"]
    'none'
    """
    doc: dict[str, Any] = {"name": sc.name, "description": sc.description, "plant": _source_doc(sc.plant)}
    if sc.model is not None:
        doc["model"] = _source_doc(sc.model)
    ref = sc.reference
    doc["reference"] = {"kind": ref.kind}
    for k in _REFERENCE_KEYS[ref.kind]:
        doc["reference"][k] = _doc_value(getattr(ref, k))
    doc["controller"] = {"alpha": _doc_value(sc.controller.alpha), "beta": _doc_value(sc.controller.beta)}
    ident = sc.identifier
    table: dict[str, Any] = {}
    for f in dataclasses.fields(IdentifierSpec):
        value = getattr(ident, f.name)
        if f.name == "unknown" and value is None:
            continue  # absent: every parameter is estimated
        if f.name == "set_margin" and (ident.parameter_set not in _MARGIN_SETS or value is None):
            continue
        if f.name == "bounds" and ident.parameter_set != "box":
            continue
        if f.name == "gamma" and ident.update != "relaxed":
            continue
        if f.name == "fallback" and (ident.update != "exact" or value == IdentifierSpec.fallback):
            continue  # the default is left out, so a later update = "relaxed" does not clash
        table[f.name] = NO_PERIOD if f.name == "period" and value is None else _doc_value(value)
    doc["identifier"] = table
    for section in ("initial", "simulation", "noise"):
        part = getattr(sc, section)
        # None is "the command decides" (simulation.backend): left out, as in the input.
        doc[section] = {
            f.name: _doc_value(getattr(part, f.name)) for f in dataclasses.fields(part)
            if getattr(part, f.name) is not None
        }
    return doc


def toml_from_scenario(sc: ScenarioSpec) -> str:
    """The canonical TOML text of a scenario: every setting written out, floats exactly.

    Parameters
    ----------
    sc : ScenarioSpec
        The scenario.

    Examples
    --------
    >>> from balsi.scenario import load_scenario
    >>> print(toml_from_scenario(load_scenario("pendulum")).splitlines()[0])
    name = "pendulum"
    """
    return dumps_toml(doc_from_scenario(sc))


def scenario_digest(sc: ScenarioSpec) -> str:
    """SHA-256 (hex) of :func:`toml_from_scenario`: equal scenarios have equal digests.

    Parameters
    ----------
    sc : ScenarioSpec
        The scenario.

    Examples
    --------
    >>> from balsi.scenario import load_scenario
    >>> len(scenario_digest(load_scenario("paper")))
    64
    """
    return hashlib.sha256(toml_from_scenario(sc).encode("utf-8")).hexdigest()


# -- dotted keys -------------------------------------------------------------------------


def _split(key: Any) -> list[str]:
    if not isinstance(key, str) or not key or any(not p for p in key.split(".")):
        raise ScenarioError(f"{key!s}: expected a dotted key such as identifier.period")
    parts = key.split(".")
    if parts[0] not in ("name", "description", *SECTIONS):
        raise ScenarioError(
            f"{key}: unknown key; expected name, description or a key of a section ({', '.join(SECTIONS)})"
        )
    return parts


def get_key(sc: ScenarioSpec, key: str) -> Any:
    """The value at a dotted key, as in Python (None for "no periodic update").

    Parameters
    ----------
    sc : ScenarioSpec
        The scenario.
    key : str
        ``section.key`` (physical parameters of a model are keys of its section;
        entries of a table are one level further, ``identifier.theta_hat0.a1``).

    Examples
    --------
    >>> from balsi.scenario import load_scenario
    >>> get_key(load_scenario("paper"), "initial.qd")
    (-0.4, -0.1)
    """
    parts = _split(key)
    obj: Any = sc
    for i, part in enumerate(parts):
        own = {f.name for f in dataclasses.fields(obj)} if dataclasses.is_dataclass(obj) else set()
        if isinstance(obj, ModelSpec) and part in obj.parameters and part not in own:
            obj = obj.parameters[part]
        elif dataclasses.is_dataclass(obj) and part in {f.name for f in dataclasses.fields(obj)}:
            obj = getattr(obj, part)
        elif isinstance(obj, Mapping) and part in obj:
            obj = obj[part]
        else:
            raise ScenarioError(f"{'.'.join(parts[: i + 1])}: unknown key (not set in this scenario)")
        if obj is None and i < len(parts) - 1:
            raise ScenarioError(f"{'.'.join(parts[: i + 1])}: not set in this scenario")
    return obj


def replace_keys(sc: S, changes: Mapping[str, Any]) -> S:
    """A new scenario of ``sc``'s class with ``{dotted key: value}`` applied, validated like TOML.

    The result is not trusted (see :attr:`~balsi.scenario.ScenarioSpec.trusted`)
    whatever ``sc`` is: the caller passes the trust on.

    Parameters
    ----------
    sc : ScenarioSpec
        The scenario to start from.
    changes : mapping
        Dotted keys and their TOML-typed values (numpy values are accepted).

    Examples
    --------
    >>> from balsi.scenario import load_scenario
    >>> replace_keys(load_scenario("paper"), {"plant.me": 2.5}).plant.parameters["me"]
    2.5
    >>> try:
    ...     replace_keys(load_scenario("paper"), {"identifier.perod": 1.0})
    ... except ScenarioError as exc:
    ...     print(str(exc).split(";")[0])
    identifier.perod: unknown key
    """
    doc = doc_from_scenario(sc)
    for key, value in changes.items():
        parts = _split(key)
        node = doc
        for i, part in enumerate(parts[:-1]):
            child = node.get(part)
            if child is None:
                child = node[part] = {}
            elif not isinstance(child, dict):
                raise ScenarioError(f"{'.'.join(parts[: i + 1])}: is a value, not a table; cannot set {key}")
            node = child
        node[parts[-1]] = _plain(value)
    return scenario_from_doc(doc, None, type(sc))
