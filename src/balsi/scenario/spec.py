"""The typed, frozen description of a closed loop: one dataclass per TOML section.

This module is data only: it imports none of the modules that read, write or build a
scenario (they import it). The operations live on :class:`~balsi.scenario.Scenario`,
the subclass of :class:`ScenarioSpec` defined above them.

Every generic default of a scenario is a field default here (the built-in scenarios'
own values are in their TOML files). "No periodic update" is ``None`` in Python and the
string ``"none"`` in TOML; every other optional setting that is ``None`` is simply
absent from the TOML text.
"""

from __future__ import annotations

import copy
from collections.abc import Iterator, Mapping
from dataclasses import dataclass, field
from typing import Any, Self

from ..control.lyapunov import QuadraticMargin, TrackingLyapunov
from ..core.errors import InvalidArgumentError
from ..hybrid.options import SimulationOptions
from ..identify.update import ExactUpdate, RelaxedUpdate
from .registry import builtin_models

__all__ = [
    "FrozenDict",
    "FRICTION_FIELDS",
    "physical_fields",
    "Gain",
    "ModelSpec",
    "PlantSpec",
    "ReferenceSpec",
    "ControllerSpec",
    "IdentifierSpec",
    "InitialSpec",
    "SimulationSpec",
    "NoiseSpec",
    "ScenarioSpec",
    "SECTIONS",
    "BUILTIN_PREFIX",
]

#: A controller gain: a scalar (times the identity), a per-joint diagonal or a matrix.
Gain = float | tuple[float, ...] | tuple[tuple[float, ...], ...]


class FrozenDict(Mapping[str, Any]):
    """An immutable, hashable, picklable mapping (parameter tables of a scenario).

    Parameters
    ----------
    data : mapping, optional
        The entries; their order is kept.

    Examples
    --------
    >>> d = FrozenDict({"m1": 1.0})
    >>> d["m1"], d == {"m1": 1.0}, hash(d) == hash(FrozenDict(m1=1.0))
    (1.0, True, True)
    """

    __slots__ = ("_data",)
    _data: dict[str, Any]

    def __init__(self, data: Mapping[str, Any] | None = None, **kwargs: Any) -> None:
        object.__setattr__(self, "_data", dict(data or {}, **kwargs))

    def __getitem__(self, key: str) -> Any:
        return self._data[key]

    def __iter__(self) -> Iterator[str]:
        return iter(self._data)

    def __len__(self) -> int:
        return len(self._data)

    def __hash__(self) -> int:
        return hash(tuple(self._data.items()))

    def __eq__(self, other: object) -> bool:
        return isinstance(other, Mapping) and dict(self._data) == dict(other)

    def __repr__(self) -> str:
        return f"FrozenDict({self._data!r})"

    def __reduce__(self) -> tuple[Any, ...]:
        return (FrozenDict, (self._data,))

    def __setattr__(self, name: str, value: Any) -> None:
        raise AttributeError("FrozenDict is immutable")


#: How a scenario names a file that comes with balsi (``"builtin:ur5_like"``, ``"builtin:TwoLinkArm-fmi2"``).
BUILTIN_PREFIX = "builtin:"

@dataclass(frozen=True)
class ModelSpec:
    """An Euler–Lagrange model: a built-in by name, a Python factory or a URDF file.

    Exactly one of ``model``, ``factory`` and ``urdf`` is set. In TOML the physical
    parameters (or the factory's keyword arguments) are keys of the same table.

    Parameters
    ----------
    model : str, optional
        A built-in model (see :func:`balsi.scenario.registry.builtin_models`).
    factory : str, optional
        ``"package.module:function"`` (or ``"path/to/file.py:function"``); called with
        ``parameters`` as keyword arguments, it returns an
        :class:`~balsi.models.EulerLagrangeModel` (or, for a plant, a block).
    urdf : str, optional
        Path to a URDF file (absolute once read from a file), or ``"builtin:NAME"`` for a
        robot of :mod:`balsi.models.robots`.
    gravity : tuple of float, optional
        Gravity vector of a URDF model (default: the URDF loader's).
    locked_joints : tuple of str or FrozenDict
        Joints of a URDF model held fixed (at 0, or ``{joint: position}``).
    estimate : tuple of str
        URDF models only: standard parameters (``"payload.m"``) or whole bodies
        (``"payload"``) estimated apart from the rest (``RigidBodyModel.with_unknown``);
        ``identifier.unknown`` then defaults to their base parameters.
    payload : FrozenDict, optional
        A rigid payload on a URDF model: ``link``, ``mass`` [kg], ``com`` [m] and
        ``inertia`` [kg·m²] (3 diagonal values or a 3x3 matrix), as
        ``RigidBodyModel.with_payload`` takes them.
    parameters : FrozenDict
        Physical parameters of a built-in model, or the factory's keyword arguments.
    friction : FrozenDict, optional
        Joint friction, ``{joint: {"viscous": f_v, "coulomb": f_c}}`` (either key may be
        left out), passed to the model as ``friction=`` (see :mod:`balsi.models.friction`).
    armature : FrozenDict, optional
        Rotor inertias ``{joint: i_a}``, passed as ``armature=``.
    coulomb_velocity : float, optional
        v_c of the Coulomb term, passed as ``coulomb_velocity=`` (None: the model's default).

    Examples
    --------
    >>> ModelSpec(model="pendulum").kind
    'model'
    """

    model: str | None = None
    factory: str | None = None
    urdf: str | None = None
    gravity: tuple[float, ...] | None = None
    locked_joints: tuple[str, ...] | FrozenDict = ()
    payload: FrozenDict | None = None
    estimate: tuple[str, ...] = ()
    parameters: FrozenDict = field(default_factory=FrozenDict)
    friction: FrozenDict | None = None
    armature: FrozenDict | None = None
    coulomb_velocity: float | None = None

    @property
    def friction_arguments(self) -> dict[str, Any]:
        """The keyword arguments ``friction``, ``armature``, ``coulomb_velocity`` that are set.

        Examples
        --------
        >>> ModelSpec(model="pendulum", armature=FrozenDict(joint1=0.1)).friction_arguments
        {'armature': {'joint1': 0.1}}
        """
        out: dict[str, Any] = {}
        if self.friction is not None:
            out["friction"] = {j: dict(v) for j, v in self.friction.items()}
        if self.armature is not None:
            out["armature"] = dict(self.armature)
        if self.coulomb_velocity is not None:
            out["coulomb_velocity"] = self.coulomb_velocity
        return out

    @property
    def kind(self) -> str:
        """Which of ``model``, ``factory``, ``urdf`` (or ``fmu`` for a plant) is set."""
        for name in ("model", "factory", "urdf", "fmu"):
            if getattr(self, name, None) is not None:
                return name
        return "none"


@dataclass(frozen=True)
class PlantSpec(ModelSpec):
    """The simulated plant: a model (as :class:`ModelSpec`) or an FMU.

    Parameters
    ----------
    model, factory, urdf, gravity, locked_joints, parameters
        As for :class:`ModelSpec`.
    fmu : str, optional
        Path to an ``.fmu`` file, or ``"builtin:NAME-fmi2"`` / ``"builtin:NAME-fmi3"``
        for an FMU of this repository's ``fmus/models`` built on first use.
    interface : {"me", "cs"}
        FMU interface: Model Exchange or Co-Simulation.
    step : float, optional
        Co-simulation communication step [s] (default: the FMU's own).
    start_values : FrozenDict
        FMU start values (parameters, initial states) by variable name.
    theta_true : str or FrozenDict, optional
        The true θ of an FMU plant, which balsi cannot compute: ``"model"`` (the FMU's
        parameters are the identification model's) or ``{name: value}`` for every
        parameter. None: unknown.
    signals : FrozenDict
        ``{balsi signal: plant variable}`` for an FMU or a factory's block whose inputs and
        outputs have other names (``{"tau1": "M_A", "q1": "phiA", "qd1": "wA"}``); a balsi
        signal not listed must exist under its own name. FMU inputs not mapped keep their
        start values.
    validate : bool
        Refuse an FMU whose model description does not conform to the standard (True), or
        load it with the problems listed in one warning (False).

    Examples
    --------
    >>> PlantSpec(fmu="arm.fmu").kind
    'fmu'
    """

    fmu: str | None = None
    interface: str = "me"
    step: float | None = None
    start_values: FrozenDict = field(default_factory=FrozenDict)
    theta_true: str | FrozenDict | None = None
    signals: FrozenDict = field(default_factory=FrozenDict)
    validate: bool = True


@dataclass(frozen=True)
class ReferenceSpec:
    """The reference the joints track.

    Parameters
    ----------
    kind : {"constant", "sinusoid", "minimum_jerk"}
        A set-point, offset + amplitude·sin(frequency·t + phase), or a quintic move.
    q_des : tuple of float
        Set-point of ``"constant"`` [rad] (empty: zeros).
    amplitude, frequency, phase, offset : tuple of float
        Per joint (one value applies to every joint) for ``"sinusoid"``; frequency in rad/s.
    q_start, q_end : tuple of float
        Ends of a ``"minimum_jerk"`` move [rad].
    duration, t_start : float
        Length and start time of the move [s].

    Examples
    --------
    >>> ReferenceSpec(q_des=(0.5,)).kind
    'constant'
    """

    kind: str = "constant"
    q_des: tuple[float, ...] = ()
    amplitude: tuple[float, ...] = ()
    frequency: tuple[float, ...] = ()
    phase: tuple[float, ...] = (0.0,)
    offset: tuple[float, ...] = (0.0,)
    q_start: tuple[float, ...] = ()
    q_end: tuple[float, ...] = ()
    duration: float = 1.0
    t_start: float = 0.0


@dataclass(frozen=True)
class ControllerSpec:
    """The certainty-equivalence backstepping controller's gains.

    Parameters
    ----------
    alpha, beta : float, tuple of float or tuple of tuple of float
        Positive definite gains: a scalar (times the identity), a per-joint diagonal, or
        a matrix.

    Examples
    --------
    >>> ControllerSpec().alpha
    1.0
    """

    alpha: Gain = 1.0
    beta: Gain = 1.0


@dataclass(frozen=True)
class IdentifierSpec:
    """The BaLSI identifier and its update trigger.

    Parameters
    ----------
    unknown : tuple of str, optional
        Estimated parameters (None: all); the others are known and take the
        identification model's value.
    theta_hat0 : FrozenDict or str
        Initial estimate of every unknown parameter by name (leaving one out is an
        error), or ``"model"`` to start at the identification model's values. On a
        rigid-body model a body's guess may be given in physical form,
        ``{body: {mass, com, inertia}}`` (inertia about the centre of mass, as a payload
        is given), for every base parameter that combines only that body's parameters.
    parameter_set : {"whole", "two_link_consistent", "consistent", "box"}
        Θ: the whole space, the two-link arm's physically consistent set, the physically
        consistent set of a URDF robot (pseudo-inertia LMIs), or a box.
    set_margin : float, optional
        Margin ε ≥ 0 of ``"two_link_consistent"`` or ``"consistent"`` (None: the set's
        own default).
    bounds : FrozenDict
        ``{name: (lower, upper)}`` of ``"box"`` (unlisted parameters are unbounded).
    update : {"exact", "relaxed"}
        Update law: exact least squares, or the relaxed law with ``gamma``.
    gamma : float
        γ of the relaxed law: θ̂ is taken to be known to within |θ| / √γ (its trust, scale-free).
    fallback : {"relaxed", "error"}
        What the exact law does at an event where it has no solution in Θ (noisy data):
        use the relaxed law for that event (recorded in the event log) or stop.
    period : float or None
        T, the longest time between updates [s]; None (TOML ``"none"``): no periodic update.
    trigger : bool
        Whether the regulation trigger V ≥ V(τ) + a(e(τ)) is armed.
    margin : float
        c of the trigger margin a(e) = c |e|².
    lyapunov : tuple of float
        Weights (w_p, w_v) of the trigger's V = ½ (w_p |e1|² + w_v |e2|²).
    method : {"auto", "closed-form", "cvxpy"}
        How the update problem is solved.

    Examples
    --------
    >>> IdentifierSpec(period=None).period is None
    True
    """

    unknown: tuple[str, ...] | None = None
    theta_hat0: FrozenDict | str = field(default_factory=FrozenDict)
    parameter_set: str = "whole"
    set_margin: float | None = None
    bounds: FrozenDict = field(default_factory=FrozenDict)
    update: str = "exact"
    gamma: float = RelaxedUpdate.gamma
    fallback: str = ExactUpdate.fallback
    period: float | None = 5.0
    trigger: bool = True
    margin: float = QuadraticMargin.gain
    lyapunov: tuple[float, float] = (TrackingLyapunov.position_weight, TrackingLyapunov.velocity_weight)
    method: str = "auto"


@dataclass(frozen=True)
class InitialSpec:
    """The plant's initial state.

    Parameters
    ----------
    q, qd : tuple of float
        Joint angles [rad] and rates [rad/s] (empty: zeros).

    Examples
    --------
    >>> InitialSpec().q
    ()
    """

    q: tuple[float, ...] = ()
    qd: tuple[float, ...] = ()


@dataclass(frozen=True)
class SimulationSpec:
    """Horizon, output grid and ODE solver.

    Parameters
    ----------
    horizon : float
        Simulated time [s].
    output_step : float
        Spacing of the recorded samples [s].
    method : str
        scipy ODE method ("DOP853", "RK45", "Radau", ...).
    rtol, atol : float
        Solver tolerances.
    max_step : float
        Largest solver step [s] (``inf``: unlimited).
    backend : {"python", "compiled", "auto"} or None
        How :func:`balsi.simulate` integrates: the Python reference path, the compiled
        path (CVODE on the blocks' numba kernels; an error if a block has none), or the
        compiled path where possible. None (the default) leaves it to the command:
        ``run`` and ``paper`` take the Python path, ``sweep`` and ``tune`` "auto".

    Examples
    --------
    >>> SimulationSpec().method
    'DOP853'
    """

    horizon: float = 10.0
    output_step: float = 0.01
    method: str = SimulationOptions.method  # type: ignore[assignment]  # the defaults' one home
    rtol: float = SimulationOptions.rtol
    atol: float = SimulationOptions.atol  # type: ignore[assignment]
    max_step: float = SimulationOptions.max_step
    backend: str | None = None

    #: The keys of this section that are :class:`~balsi.hybrid.SimulationOptions` (validated there).
    OPTION_KEYS = ("method", "rtol", "atol", "max_step", "backend")

    def options(self, **overrides: Any) -> SimulationOptions:
        """These settings as :func:`balsi.simulate`'s options (what ``case.solver`` holds).

        A backend of None (the command decides) is the options' default unless given here.

        Examples
        --------
        >>> SimulationSpec(rtol=1e-6).options().rtol
        1e-06
        """
        values = {k: getattr(self, k) for k in self.OPTION_KEYS}
        values.update(overrides)
        return SimulationOptions.from_dict({k: v for k, v in values.items() if v is not None})


@dataclass(frozen=True)
class NoiseSpec:
    """Band-limited measurement noise on the measured angles and rates.

    Parameters
    ----------
    angle, rate : float
        RMS noise of the angles [rad] and rates [rad/s]; 0 is none.
    bandwidth : float
        Highest noise frequency [Hz].
    components : int
        Cosines per channel.
    seed : int
        Seed of the noise.

    Examples
    --------
    >>> NoiseSpec().angle
    0.0
    """

    angle: float = 0.0
    rate: float = 0.0
    bandwidth: float = 2.0
    components: int = 16
    seed: int = 0

    @property
    def active(self) -> bool:
        """Whether any channel is noisy."""
        return self.angle > 0.0 or self.rate > 0.0


#: A built-in model's fields that are a section's own keys, not physical parameters.
FRICTION_FIELDS = ("friction", "armature", "coulomb_velocity")


def physical_fields(cls: type) -> list[Any]:
    """The dataclass fields of built-in model ``cls`` that are physical parameters.

    Examples
    --------
    >>> from balsi.models import Pendulum
    >>> [f.name for f in physical_fields(Pendulum)]
    ['m', 'lc', 'I', 'g']
    """
    import dataclasses

    return [f for f in dataclasses.fields(cls) if f.name not in FRICTION_FIELDS]


def _complete(spec: ModelSpec) -> ModelSpec:
    """``spec`` with every physical parameter of its built-in model (defaults filled in)."""
    import dataclasses

    cls = builtin_models().get(str(spec.model))
    if cls is None:
        return spec  # an unknown name: validation (or the build) reports it
    params = {}
    for f in physical_fields(cls):
        value = spec.parameters.get(f.name, f.default)
        params[f.name] = float(value) if isinstance(f.default, float) and not isinstance(value, bool) else value
    return dataclasses.replace(spec, parameters=FrozenDict(params))


#: The sections of a scenario, in TOML order, with their dataclasses.
SECTIONS: dict[str, type] = {
    "plant": PlantSpec,
    "model": ModelSpec,
    "reference": ReferenceSpec,
    "controller": ControllerSpec,
    "identifier": IdentifierSpec,
    "initial": InitialSpec,
    "simulation": SimulationSpec,
    "noise": NoiseSpec,
}


@dataclass(frozen=True)
class ScenarioSpec:
    """The values of a scenario: plant, identification model, reference, controller,
    identifier, initial state, horizon, solver, output grid and noise.

    This is the data alone, which the modules that read, write and build a scenario
    take. Users handle :class:`~balsi.scenario.Scenario`, which is this with its
    operations (TOML, dotted keys, build); every function of balsi that makes a
    scenario returns one. Two scenarios are equal when their class and values are.

    Parameters
    ----------
    name : str
        Short name (used for file names and reports).
    plant : PlantSpec
        The simulated plant.
    description : str
        One line.
    model : ModelSpec, optional
        The identification model (None: the plant's own; required for an FMU plant).
    reference, controller, identifier, initial, simulation, noise
        The other sections.

    Examples
    --------
    >>> spec = ScenarioSpec(name="p", plant=PlantSpec(model="pendulum", parameters=FrozenDict(m=2)))
    >>> spec.plant.parameters["m"], sorted(spec.plant.parameters)
    (2.0, ['I', 'g', 'lc', 'm'])
    """

    name: str
    plant: PlantSpec
    description: str = ""
    model: ModelSpec | None = None
    reference: ReferenceSpec = field(default_factory=ReferenceSpec)
    controller: ControllerSpec = field(default_factory=ControllerSpec)
    identifier: IdentifierSpec = field(default_factory=IdentifierSpec)
    initial: InitialSpec = field(default_factory=InitialSpec)
    simulation: SimulationSpec = field(default_factory=SimulationSpec)
    noise: NoiseSpec = field(default_factory=NoiseSpec)

    def __post_init__(self) -> None:
        # A built-in model's parameters are stored complete, so that a scenario made in
        # Python equals the same scenario read from TOML (which writes every parameter).
        for name in ("plant", "model"):
            spec = getattr(self, name)
            if spec is not None and spec.kind == "model":
                object.__setattr__(self, name, _complete(spec))

    @property
    def trusted(self) -> bool:
        """Whether building it may run code that is not balsi's (a factory from another
        module or file, an FMU that is not a built-in). Kept by
        :meth:`Scenario.replace <balsi.scenario.Scenario.replace>`; never written to TOML,
        so a recorded scenario is not trusted when read back."""
        return bool(self.__dict__.get("_trusted", False))

    def trust(self, allow: bool = True) -> Self:
        """The same scenario, allowed (or not) to run its factories' and FMUs' code.

        Parameters
        ----------
        allow : bool
            Allow it (True) or not.

        Examples
        --------
        >>> from balsi.scenario import load_scenario
        >>> sc = load_scenario("pendulum")
        >>> sc.trust().trusted, sc.trusted, sc.trust() == sc
        (True, False, True)
        """
        if not isinstance(allow, bool):
            raise InvalidArgumentError(f"trust: expected True or False, got {allow!r}")
        if allow == self.trusted:
            return self
        out = copy.copy(self)
        object.__setattr__(out, "_trusted", bool(allow))
        return out
