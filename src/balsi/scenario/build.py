"""From a scenario's values (:class:`~balsi.scenario.ScenarioSpec`) to a runnable
:class:`Case`: plant, reference, controller, identifier.

The diagram is ``[plant, reference, controller, estimator]`` connected by signal name
(the model's standard names, :func:`balsi.models.signal_names`). Errors that depend on
the model (lengths of vectors, parameter names, gains) are found here and name the
scenario key.
"""

from __future__ import annotations

import functools
import importlib
import importlib.util
import inspect
import sys
from pathlib import Path
from typing import Any

import control as ct
import numpy as np

from ..control.certainty_equivalence import CertaintyEquivalenceController, estimate_names
from ..control.lyapunov import QuadraticMargin, TrackingLyapunov
from ..control.references import ConstantReference, MinimumJerkReference, Reference, SinusoidalReference
from ..core.checks import as_gain_matrix
from ..core.errors import BalsiError, InvalidArgumentError, ScenarioError
from ..core.wiring import connect_by_name
from ..hybrid.options import SimulationOptions
from ..hybrid.routing import initial_state
from ..identify.fixed import FixedEstimate
from ..identify.identifier import BaLSIIdentifier
from ..identify.parameter_sets import Box, ParameterSet, TwoLinkConsistentSet, WholeSpace
from ..identify.regression import MomentumRegression
from ..identify.resolution import Resolution, run_resolution
from ..identify.update import ExactUpdate, RelaxedUpdate
from ..models.euler_lagrange import EulerLagrangeModel
from .case import Case
from .guesses import initial_estimate
from .signals import plant_rename, rename_block_signals
from .spec import BUILTIN_PREFIX, FrozenDict, ModelSpec, PlantSpec, ScenarioSpec

__all__ = ["build_case", "make_model", "make_plant", "sampled_signals", "call_factory", "is_builtin_factory",
           "code_keys", "refuse_code", "BUILTIN_FACTORY_PACKAGE"]

#: Block names of the diagram.
PLANT, REFERENCE, CONTROLLER, IDENTIFIER, ESTIMATE = "plant", "reference", "controller", "identifier", "estimate"


#: The package whose public callables (its modules' ``__all__``) a scenario may name as a
#: factory without allowing code: balsi's own models.
BUILTIN_FACTORY_PACKAGE = "balsi.models"

#: How to allow code, as the refusal tells it.
_HOW_TO_ALLOW = ("a scenario's factory or FMU runs code on this machine; if you trust this scenario, "
                 "pass --allow-code (balsi commands) or trust=True (load_scenario, Scenario.build, build_case)")


def is_builtin_factory(text: str) -> bool:
    """Whether a factory string names a module of balsi's models (decided without importing it).

    Parameters
    ----------
    text : str
        ``"package.module:function"`` or ``"path/file.py:function"``.

    Examples
    --------
    >>> is_builtin_factory("balsi.models:Pendulum"), is_builtin_factory("os:system")
    (True, False)
    >>> is_builtin_factory("balsi.models_extra:f"), is_builtin_factory("/tmp/balsi/models.py:f")
    (False, False)
    """
    module = text.rpartition(":")[0]
    return module == BUILTIN_FACTORY_PACKAGE or module.startswith(BUILTIN_FACTORY_PACKAGE + ".")


def code_keys(sc: ScenarioSpec) -> list[str]:
    """The keys of a scenario that would run code not shipped with balsi (refused unless allowed).

    These are a ``factory`` outside :data:`BUILTIN_FACTORY_PACKAGE` (importing a module runs
    its top-level code, and the function can do anything) and an FMU plant that is not a
    built-in (loading it runs the shared library inside it).

    Parameters
    ----------
    sc : ScenarioSpec
        The scenario.

    Examples
    --------
    >>> from balsi.scenario import load_scenario
    >>> code_keys(load_scenario("paper-fmu"))
    []
    >>> code_keys(load_scenario("pendulum").replace("plant", {"factory": "os:system", "command": "true"}))
    ['plant.factory']
    """
    from .fmu_cache import PREFIX

    keys = [f"{name}.factory" for name in ("plant", "model")
            if getattr(sc, name) is not None and getattr(sc, name).kind == "factory"
            and not is_builtin_factory(str(getattr(sc, name).factory))]
    if sc.plant.kind == "fmu" and not str(sc.plant.fmu).startswith(PREFIX):
        keys.insert(0, "plant.fmu")
    return keys


def refuse_code(key: str, what: str, got: str) -> ScenarioError:
    """The error of a scenario key that would run code while code is not allowed.

    Examples
    --------
    >>> print(str(refuse_code("plant.factory", "a public callable of balsi.models", "os:system"))[:75])
    plant.factory: expected a public callable of balsi.models, got 'os:system';
    """
    return ScenarioError(f"{key}: expected {what}, got {got!r}; {_HOW_TO_ALLOW}")


def _import_factory(module_name: str, key: str) -> Any:
    try:
        if module_name.endswith(".py"):
            path = Path(module_name)
            spec = importlib.util.spec_from_file_location(f"balsi_factory_{abs(hash(path))}", path)
            if spec is None or spec.loader is None or not path.is_file():
                raise ImportError(f"no such file {path}")
            module = importlib.util.module_from_spec(spec)
            spec.loader.exec_module(module)
            return module
        return importlib.import_module(module_name)
    except (Exception, SystemExit) as exc:  # noqa: BLE001 - any import failure is the scenario's to report
        raise ScenarioError(f"{key}: cannot import {module_name!r}: {type(exc).__name__}: {exc}") from exc


def call_factory(text: str, kwargs: Any, key: str, *, trust: bool = False, terms: Any = None) -> Any:
    """Import ``"package.module:function"`` (or ``"/path/file.py:function"``) and call it.

    Without ``trust`` only a public callable of :data:`BUILTIN_FACTORY_PACKAGE` (one listed
    in its module's ``__all__``) is accepted; anything else is refused before it is imported.

    Parameters
    ----------
    text : str
        The factory string.
    kwargs : mapping
        Keyword arguments (the other keys of the section); checked against the
        function's signature first.
    key : str
        The scenario key, for error messages.
    trust : bool
        Allow a factory from any module or file (it runs that code).
    terms : mapping, optional
        ``friction``, ``armature``, ``coulomb_velocity``: passed as keywords when the function
        takes them, else added to the model it returns with ``with_friction``.

    Raises
    ------
    ScenarioError
        Code not allowed, an import that fails, arguments that do not fit, or the factory
        raising (its error is chained as the cause).

    Examples
    --------
    >>> call_factory("balsi.models:Pendulum", {"m": 2.0}, "plant.factory").m
    2.0
    """
    if not isinstance(trust, bool):
        raise InvalidArgumentError(f"trust: expected True or False, got {trust!r}")
    module_name, _, attr = text.rpartition(":")
    builtin = is_builtin_factory(text)
    if not (trust or builtin):
        raise refuse_code(key, f"a public callable of {BUILTIN_FACTORY_PACKAGE}", text)
    module = _import_factory(module_name, key)
    if builtin and not trust and attr not in getattr(module, "__all__", ()):
        raise refuse_code(key, f"a public callable of {BUILTIN_FACTORY_PACKAGE} (one in {module_name}.__all__)",
                          text)
    func = getattr(module, attr, None)
    if not callable(func):
        raise ScenarioError(f"{key}: {module_name!r} has no callable {attr!r}")
    kwargs = {k: _thaw(v) for k, v in dict(kwargs).items()}
    terms = dict(terms or {})
    section = key.rpartition(".")[0]
    try:
        signature = inspect.signature(func)
        try:  # a factory that takes the friction keywords gets them; another's model gets with_friction
            signature.bind(**kwargs, **terms)
            kwargs, terms = {**kwargs, **terms}, {}
        except TypeError:
            signature.bind(**kwargs)
    except TypeError as exc:
        raise ScenarioError(f"{section}: the arguments do not fit {text}: {exc}") from exc
    except ValueError:  # no signature (a builtin): let the call decide
        kwargs, terms = {**kwargs, **terms}, {}
    try:
        made = func(**kwargs)
        if not terms:
            return made
        if not isinstance(made, EulerLagrangeModel):
            raise ScenarioError(f"{section}: {', '.join(terms)}: expected a factory that takes them or returns an "
                                f"EulerLagrangeModel, got {text} returning {type(made).__name__}")
        return made.with_friction(**terms)
    except ScenarioError:
        raise
    except BalsiError as exc:
        raise ScenarioError(f"{section}: {text} refused its arguments: {exc}") from exc
    except (Exception, SystemExit) as exc:  # noqa: BLE001 - the factory's own failure, reported as such
        raise ScenarioError(f"{key}: the factory {text} raised {type(exc).__name__}: {exc}") from exc


def _thaw(value: Any) -> Any:
    if isinstance(value, tuple):
        return [_thaw(v) for v in value]
    if hasattr(value, "items"):
        return {k: _thaw(v) for k, v in value.items()}
    return value


def _builtin_model(cls: Any, spec: ModelSpec, key: str) -> EulerLagrangeModel:
    """A built-in model from its table; an error names the key (``plant.m1``), not the class field."""
    try:
        model = cls(**dict(spec.parameters), **spec.friction_arguments)
    except InvalidArgumentError as exc:
        field, _, rest = str(exc).partition(" ")
        owner, dot, name = field.partition(".")
        if dot and owner == cls.__name__ and name in spec.parameters:
            raise ScenarioError(f"{key}.{name}: {rest}") from exc
        raise ScenarioError(f"{key}: {exc}") from exc
    theta = model.base_parameters()
    if not np.all(np.isfinite(theta)):  # finite inputs whose products overflow (a mass of 1e308)
        raise ScenarioError(f"{key}: expected physical parameters of a finite size; they give the base parameters "
                            f"{dict(zip(model.parameter_names, theta.tolist()))}")
    return model


def make_model(spec: ModelSpec, key: str = "model", *, trust: bool = False) -> Any:
    """The object a model section describes: an EulerLagrangeModel (or, from a plant
    factory, possibly a block).

    Parameters
    ----------
    spec : ModelSpec or PlantSpec
        A section of kind ``model``, ``factory`` or ``urdf``.
    key : str
        Its name in the scenario.
    trust : bool
        Allow a factory that is not balsi's (see :func:`call_factory`).

    Examples
    --------
    >>> make_model(ModelSpec(model="pendulum")).base_parameters().tolist()
    [0.5, 4.905]
    """
    from .registry import builtin_models

    if spec.kind == "model":
        return _builtin_model(builtin_models()[spec.model], spec, key)  # type: ignore[index]
    if spec.kind == "factory":
        return call_factory(spec.factory, spec.parameters, f"{key}.factory", trust=trust,  # type: ignore[arg-type]
                            terms=spec.friction_arguments)
    if spec.kind == "urdf":
        try:
            from ..models import RigidBodyModel
        except ImportError as exc:
            raise ScenarioError(f"{key}.urdf: URDF models need balsi.models.RigidBodyModel, "
                                "which this installation lacks") from exc
        locked = spec.locked_joints
        kwargs: dict[str, Any] = {"locked_joints": dict(locked) if isinstance(locked, FrozenDict) else tuple(locked)}
        if spec.gravity is not None:
            kwargs["gravity"] = tuple(spec.gravity)
        kwargs.update(spec.friction_arguments)  # RigidBodyModel.from_urdf's friction=, armature=
        try:
            path = spec.urdf
            assert path is not None  # spec.kind == "urdf"
            if path.startswith(BUILTIN_PREFIX):
                from ..models.robots import robot_path

                path = str(robot_path(path[len(BUILTIN_PREFIX):]))
            robot = RigidBodyModel.from_urdf(path, **kwargs)
        except (BalsiError, OSError) as exc:
            raise ScenarioError(f"{key}.urdf: {exc}") from exc
        except TypeError as exc:  # a RigidBodyModel without the friction keywords
            given = ", ".join(f"{key}.{k}" for k in spec.friction_arguments)
            raise ScenarioError(f"{given}: this installation's URDF models do not take them ({exc})") from exc
        if spec.payload is not None:
            p = spec.payload
            try:
                robot = robot.with_payload(p["link"], p["mass"], list(p["com"]), np.array(p["inertia"], dtype=float),
                                           **({"name": p["name"]} if "name" in p else {}))
            except BalsiError as exc:
                raise ScenarioError(f"{key}.payload: {exc}") from exc
        if spec.estimate:
            try:
                robot = robot.with_unknown(list(spec.estimate))
            except BalsiError as exc:
                raise ScenarioError(f"{key}.estimate: {exc}") from exc
        return robot
    raise ScenarioError(f"{key}: a {spec.kind} section does not describe a model")


def make_plant(spec: PlantSpec, model: EulerLagrangeModel, plant_object: Any = None, *, trust: bool = False) -> Any:
    """The plant block of a plant section (``plant_object``: what :func:`make_model` gave).

    Parameters
    ----------
    spec : PlantSpec
        The plant section.
    model : EulerLagrangeModel
        The identification model (its signal names are the plant's).
    plant_object : EulerLagrangeModel or block, optional
        An already made plant model or block.
    trust : bool
        Allow an FMU that is not a built-in (loading it runs its shared library) and a
        factory that is not balsi's.

    Examples
    --------
    >>> from balsi.models import Pendulum
    >>> make_plant(PlantSpec(model="pendulum"), Pendulum()).state_labels
    ['q1', 'qd1']
    """
    if spec.kind == "fmu":
        from ..fmi import load
        from .fmu_cache import PREFIX, builtin_fmu

        text = str(spec.fmu)
        path = builtin_fmu(text) if text.startswith(PREFIX) else Path(text)
        if not path.is_file():
            raise ScenarioError(f"plant.fmu: no such file {str(path)!r}")
        if not (trust or text.startswith(PREFIX)):
            raise refuse_code("plant.fmu", f'a built-in FMU ("{PREFIX}NAME")', text)
        kwargs: dict[str, Any] = {}
        if spec.interface == "cs":  # q̇ is q's derivative: the identifier reads both between the points
            sig = model.signals
            kwargs = {"step": spec.step, "derivatives": dict(zip(sig["q"], sig["qd"]))}
        if spec.start_values:
            kwargs["start_values"] = dict(spec.start_values)
        kwargs["rename"], kwargs["inputs"] = _fmu_wiring(spec, path, model)
        try:
            return load(path, spec.interface, name=PLANT, validate=spec.validate, **kwargs)
        except BalsiError as exc:
            raise ScenarioError(f"plant.fmu: {exc}") from exc
    obj = make_model(spec, "plant", trust=trust) if plant_object is None else plant_object
    if isinstance(obj, EulerLagrangeModel):
        if spec.signals:
            raise ScenarioError(f"plant.signals: applies to an FMU or a factory's block, not to a plant.{spec.kind} "
                                "model (its signals are balsi's already)")
        return obj.plant(name=PLANT)
    if isinstance(obj, ct.InputOutputSystem):
        return rename_block_signals(obj, spec.signals, model.signals) if spec.signals else obj
    raise ScenarioError(
        f"plant.factory: expected the factory to return an EulerLagrangeModel or a python-control "
        f"block, got {type(obj).__name__}"
    )


@functools.lru_cache(maxsize=32)
def _declared(path: str, mtime_ns: int, size: int) -> tuple[tuple[str, str, bool], ...]:
    """(name, causality, scalar real?) of an FMU's variables, from its model description (its binary is
    not loaded). Cached by file and version: a sweep builds the same plant many times."""
    from ..fmi.instance import is_real
    from ..fmi.safety import extract_fmu

    with extract_fmu(path, None, validate=False) as probe:
        return tuple((v.name, v.causality, is_real(v)) for v in probe.model_description.modelVariables)


def _fmu_wiring(spec: PlantSpec, path: Path, model: EulerLagrangeModel) -> tuple[dict[str, str], list[str]]:
    """``plant.signals`` checked against the FMU's declared variables, as ``load``'s ``rename``, and
    the inputs the diagram drives: the torques only, so that the FMU's other inputs keep their
    start values (an unconnected block input would be 0)."""
    try:
        stat = path.stat()
        variables = _declared(str(path), stat.st_mtime_ns, stat.st_size)
    except BalsiError as exc:
        raise ScenarioError(f"plant.fmu: {exc}") from exc
    inputs = [name for name, causality, _ in variables if causality == "input"]
    rename: dict[str, str] = {}
    if spec.signals:
        outputs = [name for name, causality, _ in variables if causality == "output"]
        others = [name for name, causality, _ in variables if causality not in ("input", "output")]
        rename = plant_rename(spec.signals, model.signals, inputs, outputs, path.name, others)
    torques = set(model.signals["tau"])
    driven = [name for name, causality, real in variables
              if causality == "input" and real and rename.get(name, name) in torques]
    return rename, driven


def _vector(values: tuple[float, ...], key: str, n: int, default: float = 0.0) -> np.ndarray:
    if not values:
        return np.full(n, default)
    if len(values) == 1 and n > 1 and key.startswith("reference.") and key.rsplit(".", 1)[1] in (
            "amplitude", "frequency", "phase", "offset"):
        return np.full(n, values[0])
    if len(values) != n:
        raise ScenarioError(f"{key}: expected {n} value{'s' if n > 1 else ''} (one per joint), got {len(values)}")
    return np.array(values, dtype=float)


def _reference(sc: ScenarioSpec, n: int) -> Reference:
    ref = sc.reference
    if ref.kind == "constant":
        return ConstantReference(_vector(ref.q_des, "reference.q_des", n), name=REFERENCE)
    if ref.kind == "sinusoid":
        return SinusoidalReference(
            _vector(ref.amplitude, "reference.amplitude", n), _vector(ref.frequency, "reference.frequency", n),
            _vector(ref.phase, "reference.phase", n), _vector(ref.offset, "reference.offset", n), name=REFERENCE,
        )
    return MinimumJerkReference(
        _vector(ref.q_start, "reference.q_start", n), _vector(ref.q_end, "reference.q_end", n),
        ref.duration, ref.t_start, name=REFERENCE,
    )


def _gain(value: Any, key: str, n: int) -> np.ndarray:
    try:
        return as_gain_matrix(np.asarray(value, dtype=float), key, n)
    except InvalidArgumentError as exc:
        raise ScenarioError(str(exc)) from exc


def _parameter_set(sc: ScenarioSpec, model: EulerLagrangeModel) -> ParameterSet:
    ident = sc.identifier
    names = tuple(model.parameter_names)
    margin: dict[str, Any] = {} if ident.set_margin is None else {"margin": ident.set_margin}
    if ident.parameter_set == "whole":
        return WholeSpace()
    if ident.parameter_set == "two_link_consistent":
        if names[:4] != ("a1", "a2", "a3", "a4"):
            raise ScenarioError(
                'identifier.parameter_set: "two_link_consistent" needs a two-link model (a1..a4 first), '
                f"got parameters {list(names)}"
            )
        return TwoLinkConsistentSet(**margin)
    if ident.parameter_set == "consistent":
        if not hasattr(model, "standard_parameter_names"):
            raise ScenarioError(
                'identifier.parameter_set: "consistent" needs a rigid-body model (plant.urdf or model.urdf), '
                f"got {type(model).__name__}"
            )
        from ..identify.consistent_set import PhysicallyConsistentSet

        try:
            return PhysicallyConsistentSet(model, **margin)
        except BalsiError as exc:
            raise ScenarioError(f"identifier.parameter_set: {exc}") from exc
    for name in ident.bounds:
        if name not in names:
            raise ScenarioError(f"identifier.bounds.{name}: unknown parameter; expected one of {', '.join(names)}")
    return Box.from_bounds({k: tuple(v) for k, v in ident.bounds.items()}, names)


def _declared_truth(truth: Any, model: EulerLagrangeModel) -> np.ndarray:
    """``plant.theta_true`` of an FMU plant as a vector in the model's parameter order."""
    if truth == "model":
        return np.asarray(model.base_parameters(), dtype=float)
    names = tuple(model.parameter_names)
    for name in truth:
        if name not in names:
            raise ScenarioError(f"plant.theta_true.{name}: unknown parameter; expected one of {', '.join(names)}")
    missing = [n for n in names if n not in truth]
    if missing:
        raise ScenarioError(f"plant.theta_true: expected a value for every parameter, missing {', '.join(missing)}")
    return np.array([truth[n] for n in names], dtype=float)


def _noisy(sc: ScenarioSpec, plant_object: Any) -> Any:
    noise = sc.noise
    if not isinstance(plant_object, EulerLagrangeModel):
        raise ScenarioError(
            "noise: measurement noise needs a plant given by a model (plant.model, plant.urdf or a "
            f"plant.factory returning an EulerLagrangeModel), not plant.{sc.plant.kind}"
        )
    # Imported here: the noise generator lives with the analysis tools that introduced it.
    from ..models.noise import noisy_plant

    return noisy_plant(plant_object, noise.angle, noise.rate, bandwidth=noise.bandwidth,
                       components=noise.components, seed=noise.seed, name=PLANT)


def _models(sc: ScenarioSpec, model: EulerLagrangeModel | None, trust: bool) -> tuple[Any, EulerLagrangeModel]:
    """The plant's model object (None for an FMU) and the identification model."""
    plant_object = None
    if sc.plant.kind != "fmu":
        # With a block given, the scenario's plant model still says what the block stands for.
        plant_object = make_model(sc.plant, "plant", trust=trust)
    if model is None:
        if sc.model is not None:
            model = make_model(sc.model, "model", trust=trust)
        elif isinstance(plant_object, EulerLagrangeModel):
            model = plant_object
        else:
            raise ScenarioError("model: required when the plant is not a model (name the identification model)")
    if not isinstance(model, EulerLagrangeModel):
        raise ScenarioError(f"model: expected an EulerLagrangeModel, got {type(model).__name__}")
    return plant_object, model


def _plant(sc: ScenarioSpec, plant: Any, model: EulerLagrangeModel, plant_object: Any,
           trust: bool) -> tuple[Any, np.ndarray | None]:
    """The plant block (checked against the model's signals) and the true θ, if known."""
    sig = model.signals
    names = tuple(model.parameter_names)
    if plant is None:
        plant = _noisy(sc, plant_object) if sc.noise.active else make_plant(sc.plant, model, plant_object,
                                                                            trust=trust)
    elif not (isinstance(plant, ct.InputOutputSystem) and hasattr(plant, "output_labels")):
        raise ScenarioError(f"plant: expected a python-control block, got {type(plant).__name__}")
    elif sc.noise.active:
        raise ScenarioError("noise: measurement noise cannot be added to a plant block given directly")
    missing = [s for s in sig["q"] + sig["qd"] if s not in plant.output_labels]
    missing += [s for s in sig["tau"] if s not in plant.input_labels]
    if missing:
        raise ScenarioError(f"plant: the plant block lacks the model's signals {missing} (its inputs are "
                            f"{list(plant.input_labels)}, its outputs {list(plant.output_labels)}); map them with "
                            "plant.signals = {{ tau1 = \"INPUT\", q1 = \"OUTPUT\", ... }}")
    theta_true = None
    if isinstance(plant_object, EulerLagrangeModel) and tuple(plant_object.parameter_names) == names:
        theta_true = np.asarray(plant_object.base_parameters(), dtype=float)
    elif sc.plant.kind == "fmu" and sc.plant.theta_true is not None:
        theta_true = _declared_truth(sc.plant.theta_true, model)
    return plant, theta_true


def _estimates(sc: ScenarioSpec, model: EulerLagrangeModel) -> tuple[tuple[str, ...], np.ndarray]:
    """The unknown parameters (in θ's order) and θ̂0."""
    ident = sc.identifier
    names = tuple(model.parameter_names)
    # Unset: what the model marks as estimated apart (a URDF model's `estimate`), else all.
    unknown = ident.unknown if ident.unknown is not None else (getattr(model, "unknown_parameters", ()) or names)
    for p in unknown:
        if p not in names:
            raise ScenarioError(f"identifier.unknown: unknown name {p!r}; expected one of {', '.join(names)}")
    unknown = tuple(p for p in names if p in unknown)  # in θ's order
    return unknown, initial_estimate(ident.theta_hat0, model, unknown)


def sampled_signals(plant: Any, model: EulerLagrangeModel) -> dict[str, str]:
    """What the identifier reads from a co-simulation plant instead of the sampled outputs.

    The torque the plant held over each step (``tau1_held``) and, where the block
    interpolates them, q and q̇ along the step's cubic Hermite interpolant (``q1_hermite``,
    ``qd1_hermite``); empty for any other plant.

    Parameters
    ----------
    plant : block
        The plant block.
    model : EulerLagrangeModel
        The identification model (its signal names).

    Examples
    --------
    >>> from balsi.models import Pendulum
    >>> sampled_signals(Pendulum().plant(), Pendulum())
    {}
    """
    blocks = sys.modules.get("balsi.fmi.blocks")  # an FMU block exists only once balsi.fmi is imported
    if blocks is None or not isinstance(plant, blocks.CoSimulationBlock):
        return {}
    sig = model.signals
    wired = {s: plant.held_inputs[s] for s in sig["tau"] if s in plant.held_inputs}
    wired.update({s: plant.interpolated[s] for s in sig["q"] + sig["qd"] if s in plant.interpolated})
    return wired


def _estimator(sc: ScenarioSpec, model: EulerLagrangeModel, identify: bool, theta_hat0: np.ndarray,
               unknown: tuple[str, ...], update: Any, parameter_set: ParameterSet | None, lyapunov: Any,
               margin: Any, signals: dict[str, str]) -> Any:
    """The BaLSI identifier block, or the fixed estimate θ̂0 without identification."""
    ident = sc.identifier
    if not identify:
        return FixedEstimate(theta_hat0, tuple(model.parameter_names), name=ESTIMATE)
    if update is None:
        update = RelaxedUpdate(ident.gamma) if ident.update == "relaxed" else ExactUpdate(fallback=ident.fallback)
    pset = _parameter_set(sc, model) if parameter_set is None else parameter_set
    try:
        return BaLSIIdentifier(
            MomentumRegression(model), theta_hat0, unknown=unknown, parameter_set=pset, update=update,
            lyapunov=lyapunov, margin=margin, period=ident.period, trigger=ident.trigger,
            method=ident.method, signals=signals,  # type: ignore[arg-type]  # validated
            resolution=_resolution(sc, model.signals),
            name=IDENTIFIER,
        )
    except BalsiError as exc:
        raise ScenarioError(f"identifier: {exc}") from exc


def _start_and_grid(sc: ScenarioSpec, system: Any, plant: Any,
                    model: EulerLagrangeModel) -> tuple[Any, Any, SimulationOptions]:
    """The initial state of the whole diagram, the output grid and the solver options."""
    n, sig = model.n_dof, model.signals
    x_plant = np.concatenate([_vector(sc.initial.q, "initial.q", n), _vector(sc.initial.qd, "initial.qd", n)])
    if hasattr(plant, "set_initial_state"):  # FMU blocks take q(0), q̇(0) as start values
        try:
            plant.set_initial_state(dict(zip(sig["q"] + sig["qd"], x_plant.tolist())))
        except InvalidArgumentError as exc:  # e.g. an output the FMU calculates, not a state it starts from
            raise ScenarioError(f"initial: the plant cannot start there: {exc} (plant.signals should map the "
                                "angles and rates to outputs the FMU starts from, such as its states)") from exc
    plant_x0 = {plant.name: x_plant} if plant.nstates == 2 * n else {}
    x0 = initial_state(system, plant_x0)
    sim = sc.simulation
    n_out = int(round(sim.horizon / sim.output_step))
    return x0, np.linspace(0.0, sim.horizon, n_out + 1), sim.options()


def _resolution(sc: ScenarioSpec, sig: dict[str, list[str]]) -> Resolution:
    """What the identifier's data resolve: the solver's tolerances and the measurement noise."""
    noise = sc.noise
    levels = {s: noise.angle for s in sig["q"] + sig["e_q"]} | {s: noise.rate for s in sig["qd"] + sig["e_qd"]}
    return run_resolution(
        sc.simulation.rtol, sc.simulation.atol, noise=levels if noise.active else {},
        noise_time=1.0 / (2.0 * noise.bandwidth) if noise.active else None,
    )


def build_case(
    sc: ScenarioSpec,
    identify: bool = True,
    *,
    plant: Any = None,
    model: EulerLagrangeModel | None = None,
    lyapunov: Any = None,
    margin: Any = None,
    update: ExactUpdate | RelaxedUpdate | None = None,
    parameter_set: ParameterSet | None = None,
    trust: bool = False,
) -> Case:
    """Build the closed loop of a scenario.

    Parameters
    ----------
    sc : ScenarioSpec
        The scenario.
    identify : bool
        With the BaLSI identifier (True) or with θ̂ = θ̂0 throughout (False).
    plant : control.InputOutputSystem, optional
        A ready plant block instead of the scenario's (inputs ``tau*``, outputs ``q*, qd*``),
        standing for the scenario's plant: the true θ is that plant model's (if any).
    model : EulerLagrangeModel, optional
        The identification model instead of the scenario's.
    lyapunov, margin : callable, optional
        V(θ̂, e) and a(e) instead of the scenario's quadratic ones.
    update : ExactUpdate or RelaxedUpdate, optional
        The update law instead of the scenario's.
    parameter_set : ParameterSet, optional
        Θ instead of the scenario's.
    trust : bool
        Allow the scenario to run code that is not balsi's: a factory from another module
        or file, an FMU that is not a built-in (see :func:`code_keys`). Without it such a
        scenario is refused with a :class:`ScenarioError` naming the key.

    Returns
    -------
    Case

    Examples
    --------
    >>> from balsi.scenario import load_scenario
    >>> case = build_case(load_scenario("pendulum"), identify=False)
    >>> case.estimator_block.name, case.theta_hat0.tolist()
    ('estimate', [0.3, 3.0])
    """
    plant_object, model = _models(sc, model, trust)
    plant, theta_true = _plant(sc, plant, model, plant_object, trust)
    unknown, theta_hat0 = _estimates(sc, model)
    ident = sc.identifier
    lyapunov = TrackingLyapunov(*ident.lyapunov) if lyapunov is None else lyapunov
    margin = QuadraticMargin(ident.margin) if margin is None else margin
    n, names, sig = model.n_dof, tuple(model.parameter_names), model.signals
    reference = _reference(sc, n)
    controller = CertaintyEquivalenceController(
        model, _gain(sc.controller.alpha, "controller.alpha", n), _gain(sc.controller.beta, "controller.beta", n),
        name=CONTROLLER,
    )
    estimator = _estimator(sc, model, identify, theta_hat0, unknown, update, parameter_set, lyapunov, margin,
                           sampled_signals(plant, model))
    hat = estimate_names(names)
    outputs = sig["q"] + sig["qd"] + sig["tau"] + sig["e_q"] + sig["e_qd"] + hat
    stem = sc.name.replace("-", "_").replace(".", "_")
    system = connect_by_name([plant, reference, controller, estimator], outputs,
                             name=stem if identify else f"{stem}_no_identifier")
    x0, t_eval, solver = _start_and_grid(sc, system, plant, model)
    signals = {k: tuple(v) for k, v in sig.items()}
    signals["theta_hat"] = tuple(hat)
    return Case(
        name=sc.name,
        scenario=sc,
        identify=identify,
        system=system,
        x0=x0,
        horizon=sc.simulation.horizon,
        t_eval=t_eval,
        solver=solver,
        model=model,
        plant_block=plant,
        controller_block=controller,
        reference_block=reference,
        estimator_block=estimator,
        theta_names=names,
        theta_true=theta_true,
        theta_hat0=theta_hat0,
        unknown=unknown,
        signals=signals,
        q_des=np.asarray(reference.evaluate(sc.simulation.horizon)[0], dtype=float),
        lyapunov=lyapunov,
        margin=margin,
        period=ident.period,
    )
