"""FMUs as blocks of a balsi diagram: :func:`load` and the two block classes.

:class:`ModelExchangeBlock`
    A continuous :class:`~balsi.core.HybridIOSystem` whose states are the FMU's
    continuous states. The update function sets time, states and inputs and returns
    the derivatives; it is called by the ODE solver at trial points, also backwards
    in time within a step. Each event indicator is a ``StateEvent`` (direction 0,
    kind ``"fmu_state"``) and the FMU's next time event a ``TimedEvent`` (kind
    ``"fmu_time"``); both resets run the FMU's event iteration (enterEventMode,
    newDiscreteStates/updateDiscreteStates until done, enterContinuousTimeMode) and
    return its re-initialised states.

    FMUs that declare ``needsCompletedIntegratorStep`` (FMI 2.0:
    ``completedIntegratorStepNotNeeded="false"``, read from the XML for both
    standards) get ``completedIntegratorStep`` after every accepted step of the
    simulator's solver: the block's ``step_event`` guard is evaluated at the end of
    each accepted step, which registers that point, and the call is made (at that
    time, state and input) as soon as the solver evaluates the block beyond it, i.e.
    once the step is known to stand; a step cut short by an event gets the call at
    the event, before ``enterEventMode``. A step event it requests
    (``enterEventMode``) is taken as an event just after that step end.

A loaded FMU that asks to terminate (in its event iteration, in
completedIntegratorStep, or a co-simulation ``doStep`` that returns
``terminateSimulation`` / ``fmi2Discard`` with ``fmi2Terminated``) ends the
simulation gracefully: the block's terminal ``terminate`` event fires at that
time and the result holds everything up to it; its event record carries
``info["reason"]`` (which FMU, when, its last log messages).

:class:`CoSimulationBlock`
    A sampled block: its outputs are held states, constant between communication
    points t_k = t0 + k h. Two timed events at each t_k implement the master:

    1. ``publish`` (priority ``priorities[0]``, default -1000, before any other
       event at t_k): the held outputs become the FMU's outputs at t_k;
    2. ``step`` (priority ``priorities[1]``, default +1000, after every other event):
       the inputs are sampled from the diagram (the simulator recomputes them after
       the earlier resets, so they see the new outputs and, e.g., a new estimate),
       set into the FMU and held by it over [t_k, t_k + h] (zero-order hold), then
       ``doStep(t_k, h)``. For an FMU whose outputs depend directly on its inputs
       the held outputs are re-read after the inputs are set, so they are the
       outputs at t_k for the inputs at t_k.

    The first ``doStep(t0, h)`` is made by the initializer with the inputs at t0.
    Extra held states ``comm_t0`` and ``comm_count`` give t_k without accumulating
    rounding.

    Besides the held outputs the block outputs what it knows about the step it made
    last, [t_k, t_k + h]: ``{input}_held``, the input the FMU held over it (the torque the
    plant applied), and, for each pair ``derivatives={output: its derivative}`` given to
    :func:`load`, ``{output}_hermite`` and ``{derivative}_hermite``: the pair along the cubic
    Hermite interpolant through both ends of the step (the end read right after
    ``doStep``; :mod:`balsi.fmi.hermite`). The identifier reads these to be exact around
    a sampled plant (docs/method.md, "A co-simulation plant").

Signals: the block's inputs are the FMU's scalar real inputs, or those ``inputs=`` names
(other inputs keep their start values; non-real ones with an :class:`FMUImportWarning`);
its outputs are the scalar numeric outputs (Integer, Boolean, Enumeration as floats). Signal and state names are the
FMU's variable names with ``.`` replaced by ``_`` (python-control forbids dots), or
as given by ``rename``; ``block.signal_map`` maps them back.

Each block owns one FMU instance: load the FMU twice for two instances. Close a
block (``block.close()`` or ``with load(...) as block:``) to unload the library
and remove its extraction folder; otherwise this happens when it is garbage
collected or at exit.
"""

from __future__ import annotations

import math
import os
import re
import warnings
import weakref
from collections.abc import Callable, Mapping, Sequence
from typing import Any

import numpy as np

from ..core.blocks import HybridIOSystem
from ..core.checks import as_positive_scalar, reject_unknown
from ..core.errors import BalsiError, FMUError, InvalidArgumentError, SimulationError
from ..core.events import StateEvent, TimedEvent
from ..core.kernels import BlockKernel
from .cosim_driver import SampledFMU
from .hermite import hermite
from .instance import FMUInstance, numeric_variables, real_variables
from .safety import ExtractedFMU, extract_fmu, list_problems

__all__ = ["load", "FMUBlock", "ModelExchangeBlock", "CoSimulationBlock", "FMUImportWarning"]


class FMUImportWarning(UserWarning):
    """An FMU feature balsi does not drive (non-real inputs, step events, ...).

    Examples
    --------
    >>> import warnings
    >>> warnings.simplefilter("error", FMUImportWarning)  # refuse such FMUs instead
    >>> warnings.resetwarnings()
    """


def _release(instance: FMUInstance, fmu: ExtractedFMU) -> None:
    try:
        instance.free()
    finally:
        fmu.cleanup()


class _Resource:
    """The FMU instance and its extraction folder; released once, on close or collection."""

    def __init__(self, fmu: ExtractedFMU, instance: FMUInstance) -> None:
        self.fmu, self.instance = fmu, instance
        self._finalizer = weakref.finalize(self, _release, instance, fmu)

    def close(self) -> None:
        self._finalizer()

    @property
    def closed(self) -> bool:
        return not self._finalizer.alive


def _identifier(text: str) -> str:
    name = re.sub(r"[^A-Za-z0-9_]", "_", text).strip("_")
    return name if name and not name[0].isdigit() else f"fmu_{name}"


def _signal_names(variables: Sequence[Any], rename: Mapping[str, str], where: str) -> list[str]:
    """Block signal names for FMU variables: ``rename`` first, else '.' -> '_' (python-control
    does not allow dots in signal names; Modelica variables have them)."""
    names = [rename.get(v.name, v.name.replace(".", "_")) for v in variables]
    for n in names:
        if not isinstance(n, str) or not n or "." in n:
            raise InvalidArgumentError(f"rename: signal names must be non-empty strings without '.', got {n!r}")
    dup = sorted({n for n in names if names.count(n) > 1})
    if dup:
        raise InvalidArgumentError(f"{where}: signal names {dup} are not unique after renaming; pass rename=")
    return names


def _settable(v: Any) -> bool:
    if v.causality in ("independent",) or v.variability == "constant":
        return False
    if v.causality == "input":
        return True
    return v.initial in ("exact", "approx")


def _feedthrough(outputs: Sequence[Any], md: Any, inputs: Sequence[Any]) -> bool:
    if not inputs:
        return False
    by_var = {u.variable.name: u for u in md.outputs}
    names = {v.name for v in inputs}
    for v in outputs:
        unknown = by_var.get(v.name)
        if unknown is None or unknown.dependencies is None:
            return True  # no dependency information: assume it depends on every input
        if any(d.name in names for d in unknown.dependencies):
            return True
    return False


_EPS = float(np.finfo(float).eps)


class _StepTracker:
    """Per-block bookkeeping of accepted steps (completedIntegratorStep) and termination requests.

    A request found while the solver is already past its time (completedIntegratorStep
    is called when the solver first evaluates beyond the step end) becomes a guard
    ``t - t_request - δ`` that crosses zero just after ``t_request``; a request made in
    an event iteration fires at the same instant (the guard jumps to +1).
    """

    def __init__(self) -> None:
        self.restart(0.0)

    def restart(self, t0: float) -> None:
        self.pending: tuple[float, np.ndarray, np.ndarray | None] | None = None
        self.done = float(t0)
        self.reason: str | None = None
        self.t_request = math.inf
        self.now = False
        self.t_step_event = math.inf

    @staticmethod
    def crossing(t: float, t_request: float) -> float:
        if not math.isfinite(t_request):
            return -1.0
        return t - t_request - 4.0 * _EPS * max(1.0, abs(t_request))

    def terminate_event(self, sync: Any) -> StateEvent:
        def guard(t: float, x: np.ndarray, u: np.ndarray, params: Any) -> float:
            if self.reason is None:
                return -1.0
            return 1.0 if self.now else self.crossing(t, self.t_request)

        def reset(t: float, x: np.ndarray, u: np.ndarray, params: Any) -> tuple[np.ndarray, dict]:
            return np.array(x, dtype=float), {"terminated": True, "reason": self.reason}

        return StateEvent("terminate", guard, reset, direction=1, terminal=True, kind="fmu_terminate")


#: ``sync(t, x, u)``: bring the instance to a point (``u`` None: leave the inputs as they are).
_Sync = Callable[[float, np.ndarray, "np.ndarray | None"], None]


def _point_sync(
    inst: FMUInstance, in_ch: Any, nu: int, steps: _StepTracker
) -> tuple[_Sync, Callable[[], None]]:
    """``sync`` and ``invalidate`` for a Model Exchange instance.

    ``in_ch`` is the instance's input channel (``inst.channel``). ``sync`` sets only what differs
    from the last point set (time, states, inputs), after flushing a registered step end the
    solver has moved past; ``invalidate`` forgets the last point (after anything that changed
    the instance behind ``sync``'s back).
    """
    nx = inst.nx
    cache_t = [math.nan]
    cache_x = np.full(max(nx, 1), np.nan)
    cache_u = np.full(max(nu, 1), np.nan)

    def invalidate() -> None:
        cache_t[0] = math.nan
        cache_x[:] = np.nan
        cache_u[:] = np.nan

    def flush() -> None:
        """completedIntegratorStep for the registered step end (the solver has moved past it)."""
        tp, xp, up = steps.pending  # type: ignore[misc]
        steps.pending = None
        inst.set_time(tp)
        if nx:
            inst.set_states(xp)
        if up is not None and nu:
            in_ch.set(up)
        invalidate()
        enter, terminate = inst.completed_step()
        steps.done = tp
        if terminate and steps.reason is None:
            steps.reason, steps.t_request = inst.termination_reason(tp), tp
        if enter:
            steps.t_step_event = tp

    def sync(t: float, x: np.ndarray, u: np.ndarray | None) -> None:
        if steps.pending is not None and t > steps.pending[0]:
            flush()
        if t != cache_t[0]:
            inst.set_time(t)
            cache_t[0] = t
        if nx and not np.array_equal(x, cache_x[:nx]):
            inst.set_states(x)
            cache_x[:nx] = x
        if u is not None and nu and not np.array_equal(u, cache_u[:nu]):
            in_ch.set(u)
            cache_u[:nu] = u

    return sync, invalidate


class FMUBlock(HybridIOSystem):
    """Common part of the FMU blocks: the owned instance, start values, closing.

    Made by :func:`load`; the constructor arguments are those of
    :class:`~balsi.core.HybridIOSystem`.

    Parameters
    ----------
    updfcn, outfcn : callable
        As for :class:`~balsi.core.HybridIOSystem`.
    **kwargs
        As for :class:`~balsi.core.HybridIOSystem`.

    Attributes
    ----------
    path : pathlib.Path
        The FMU file.
    interface : str
        ``"me"`` or ``"cs"``.
    fmi_version : str
        ``"2.0"`` or ``"3.0"``.
    model_description : fmpy.model_description.ModelDescription
        The validated model description.
    fmu_feedthrough : bool
        Whether an FMU output depends directly on an input (from the model structure).

    Examples
    --------
    >>> with load("LinearSystem-fmi3.fmu", "me") as block:  # doctest: +SKIP
    ...     print(block.fmi_version, block.fmu_feedthrough, block.start_values)
    3.0 True {}
    """

    def _setup_common(self, res: _Resource, start_values: Mapping[str, Any] | None) -> None:
        self._res = res
        self.path = res.fmu.path
        self.interface = res.fmu.interface
        self.fmi_version = res.fmu.fmi_version
        self.model_description = res.fmu.model_description
        self._start: dict[str, Any] = {}
        if start_values:
            self._start.update(self._check_start_values(start_values, "start_values"))

    # -- start values -------------------------------------------------------------

    def _check_start_values(self, values: Mapping[str, Any], what: str) -> dict[str, Any]:
        if not isinstance(values, Mapping):
            raise InvalidArgumentError(
                f"{what} must be a mapping of variable names to values, got {type(values).__name__}"
            )
        variables = self._res.instance.variables
        signal_map = getattr(self, "signal_map", {})
        out = {}
        for name, value in values.items():
            if name not in variables and name in signal_map:  # a block signal or state name
                name = signal_map[name]
            v = variables.get(name)
            if v is None:
                raise InvalidArgumentError(f"{what}: {self.path.name} has no variable {name!r}")
            if not _settable(v):
                raise InvalidArgumentError(
                    f"{what}: variable {name!r} of {self.path.name} has causality={v.causality}, "
                    f"variability={v.variability}, initial={v.initial} and cannot be given a start value"
                )
            if v.type in ("Real", "Float64", "Float32"):
                try:
                    value = float(value)
                except (TypeError, ValueError):
                    raise InvalidArgumentError(f"{what}: {name!r} needs a number, got {value!r}") from None
                if not math.isfinite(value):
                    raise InvalidArgumentError(f"{what}: {name!r} must be finite, got {value!r}")
            elif v.type == "Boolean":
                if not isinstance(value, (bool, np.bool_)):
                    raise InvalidArgumentError(f"{what}: {name!r} is Boolean and needs True or False, got {value!r}")
                value = bool(value)
            elif v.type != "String":
                whole = isinstance(value, (int, np.integer)) and not isinstance(value, (bool, np.bool_))
                whole = whole or (isinstance(value, (float, np.floating)) and float(value).is_integer())
                if not whole:
                    raise InvalidArgumentError(f"{what}: {name!r} is an {v.type} and needs an integer, got {value!r}")
                value = int(value)
            out[name] = value
        return out

    @property
    def start_values(self) -> dict[str, Any]:
        """The start values this block sets before initialising the FMU (a copy)."""
        return dict(self._start)

    def set_start_values(self, values: Mapping[str, Any]) -> None:
        """Add or change start values (parameters, inputs, states) for later simulations.

        Parameters
        ----------
        values : mapping
            ``{variable name: value}``; only variables that may be set before initialisation.

        Raises
        ------
        InvalidArgumentError
            For an unknown or unsettable variable, or a bad value.
        """
        self._start.update(self._check_start_values(values, "set_start_values"))
        self._probe()

    def set_initial_state(self, values: Mapping[str, Any]) -> None:
        """Set start values of state (or any settable) variables by name.

        ``balsi.cases.paper`` calls this with ``{"q1": .., "q2": .., "qd1": .., "qd2": ..}``.

        Examples
        --------
        >>> arm = load("TwoLinkArm-fmi2.fmu", "cs", step=1e-3)  # doctest: +SKIP
        >>> arm.set_initial_state({"q1": 0.0, "q2": 0.5, "qd1": 0.0, "qd2": 0.0})  # doctest: +SKIP
        """
        self._start.update(self._check_start_values(values, "set_initial_state"))
        self._probe()

    # -- resources --------------------------------------------------------------------

    @property
    def instance(self) -> FMUInstance:
        """The FMU instance (raises FMUError once closed)."""
        if self._res.closed:
            raise FMUError(f"{self.path.name}: block {self.name!r} has been closed")
        return self._res.instance

    @property
    def closed(self) -> bool:
        """Whether :meth:`close` was called."""
        return self._res.closed

    @property
    def extraction_folder(self) -> str:
        """Where the FMU is unpacked (removed by :meth:`close`)."""
        return str(self._res.fmu.directory)

    def close(self) -> None:
        """Free the instance, unload the library and remove the extraction folder."""
        self._res.close()

    def __enter__(self) -> FMUBlock:
        return self

    def __exit__(self, *exc: Any) -> None:
        self.close()

    def _probe(self) -> None:  # pragma: no cover - overridden
        raise NotImplementedError


class ModelExchangeBlock(FMUBlock):
    """An FMU for Model Exchange as a continuous block (see the module docstring).

    Build it with :func:`load` (``interface="me"``). States are named after the FMU's
    state variables, inputs and outputs after its real inputs and outputs.

    Parameters
    ----------
    res : object
        The owned FMU instance and extraction folder (made by :func:`load`).
    name : str
        Block name.
    start_values : mapping or None
        Start values set before every initialisation.
    tolerance : float or None
        Tolerance passed at initialisation.
    rename : mapping
        FMU variable name to signal name.
    driven : sequence of str, optional
        The FMU inputs that become block inputs (default: every scalar real input).

    Examples
    --------
    >>> arm = load("TwoLinkArm-fmi3.fmu", "me", name="arm")  # doctest: +SKIP
    >>> arm.state_labels  # doctest: +SKIP
    ['q1', 'q2', 'qd1', 'qd2']
    """

    def __init__(
        self,
        res: _Resource,
        name: str,
        start_values: Mapping[str, Any] | None,
        tolerance: float | None,
        rename: Mapping[str, str],
        driven: Sequence[str] | None = None,
    ) -> None:
        inst = res.instance
        md = res.fmu.model_description
        inputs, other_in = _block_inputs(md, driven)
        outputs, other_out = numeric_variables(md, "output")
        _warn_unused(res.fmu, other_in, other_out)
        state_vars = [d.variable.derivative for d in md.derivatives]
        self.fmu_feedthrough = feedthrough = _feedthrough(outputs, md, inputs)
        in_ch = inst.channel([v.name for v in inputs])
        out_ch = inst.outputs([v.name for v in outputs])
        inst.set_tolerance(tolerance)
        nx = inst.nx
        if nx != len(state_vars):
            raise FMUError(f"{res.fmu.path.name}: {nx} continuous states but {len(state_vars)} derivatives listed")
        self._inputs, self._outputs = in_ch, out_ch
        self._next_time = math.inf
        steps = _StepTracker()
        sync, invalidate = _point_sync(inst, in_ch, len(inputs), steps)
        self._invalidate = invalidate

        def updfcn(t: float, x: np.ndarray, u: np.ndarray, params: Any) -> np.ndarray:
            sync(t, x, u)
            return inst.get_derivatives()

        def outfcn(t: float, x: np.ndarray, u: np.ndarray, params: Any) -> np.ndarray:
            # Outputs without direct feedthrough do not depend on u: leave the inputs alone
            # (the diagram evaluates such blocks with a placeholder input).
            sync(t, x, u if feedthrough else None)
            return out_ch.get()

        events, initializer = self._events(res, in_ch, steps, sync, invalidate)
        self._state_names = [v.name for v in state_vars]
        where = res.fmu.path.name
        self.signal_map = _map(inputs, outputs, state_vars, rename, where)
        super().__init__(
            updfcn if nx else None,
            outfcn,
            inputs=_signal_names(inputs, rename, where),
            outputs=_signal_names(outputs, rename, where),
            states=_signal_names(state_vars, rename, where) if nx else None,
            name=name,
            events=events,
            feedthrough=feedthrough,
            initializer=initializer,
        )
        self._setup_common(res, start_values)
        exp = md.defaultExperiment
        self._default_probe_time = float(exp.startTime) if exp is not None and exp.startTime is not None else 0.0
        self._probe()

    def _events(
        self, res: _Resource, in_ch: Any, steps: _StepTracker, sync: _Sync, invalidate: Callable[[], None]
    ) -> tuple[list[StateEvent | TimedEvent], Callable[..., np.ndarray]]:
        """The FMU's events (indicators, time events, step events, termination) and the initializer."""
        inst = res.instance
        nx, nz = inst.nx, inst.nz
        needs_step = inst.needs_completed_step

        def reset(t: float, x: np.ndarray, u: np.ndarray, params: Any) -> tuple[np.ndarray, dict]:
            steps.pending = None  # the step ends here: completedIntegratorStep comes with the event
            sync(t, x, u)
            info = inst.handle_event(completed=needs_step and t > steps.done)
            steps.done = max(steps.done, t)
            steps.t_step_event = math.inf
            invalidate()
            if info.terminate and steps.reason is None:
                steps.reason, steps.t_request, steps.now = inst.termination_reason(t), t, True
            self._next_time = info.next_time
            x_new = inst.get_states() if nx else np.zeros(0)
            return x_new, {"next_event_time": info.next_time, "values_changed": info.values_changed}

        def indicator_guard(k: int) -> Any:
            def guard(t: float, x: np.ndarray, u: np.ndarray, params: Any) -> float:
                sync(t, x, u)
                return float(inst.get_event_indicators()[k])

            return guard

        def next_event(t: float, x: Any, u: Any, params: Any) -> float:
            return self._next_time

        def register(t: float, x: np.ndarray, u: np.ndarray) -> None:
            # The simulator evaluates every state-event guard once at the end of each accepted
            # step; the latest such point is flushed when the solver evaluates past it.
            if needs_step and t > steps.done:
                steps.pending = (t, np.array(x[:nx] if nx else x, dtype=float), np.array(u, dtype=float))

        def step_event_guard(t: float, x: np.ndarray, u: np.ndarray, params: Any) -> float:
            sync(t, x, u)
            register(t, x, u)
            return steps.crossing(t, steps.t_step_event)

        def initializer(t0: float, x: np.ndarray, u: np.ndarray, params: Any) -> np.ndarray:
            overrides = self._state_overrides(x)
            steps.restart(t0)
            info = inst.initialize(t0, {**self._start, **overrides}, in_ch, u)
            invalidate()
            if info.terminate:
                raise SimulationError(f"FMU {res.fmu.path.name} asked to terminate during initialisation")
            self._next_time = info.next_time
            return inst.get_states() if nx else np.zeros(0)

        ind_names = _indicator_names(res.fmu.model_description, nz)
        events: list[StateEvent | TimedEvent] = [
            StateEvent(ind_names[k], indicator_guard(k), reset, direction=0, kind="fmu_state") for k in range(nz)
        ]
        events.append(TimedEvent("time_event", next_event, reset, kind="fmu_time"))
        if needs_step:
            events.append(StateEvent("step_event", step_event_guard, reset, direction=1, kind="fmu_step"))
        events.append(steps.terminate_event(lambda t, x, u: sync(t, x, u)))
        return events, initializer

    def linearize(self, x0: Any, u0: Any = None, t: float = 0.0, params: Any = None, eps: float = 1e-6,
                  copy_names: bool = False, **kwargs: Any) -> Any:
        """The block's linearisation as a ``control.StateSpace`` (``control.linearize`` calls this).

        Uses the FMU's directional derivatives when it provides them, central differences
        with relative step ``eps`` otherwise (see :func:`balsi.fmi.jacobian.fmu_jacobian`;
        ``method=`` forces one).

        Parameters
        ----------
        x0, u0, t, params, eps, copy_names, **kwargs
            As for ``control.NonlinearIOSystem.linearize``; ``method`` in ``kwargs`` is
            passed to :func:`~balsi.fmi.jacobian.fmu_jacobian`.

        Examples
        --------
        >>> import control as ct
        >>> with load("TwoLinkArm-fmi3.fmu", "me") as arm:  # doctest: +SKIP
        ...     lin = ct.linearize(arm, [-1.57, 0, 0, 0], [0, 0])
        """
        import control as ct

        from .jacobian import fmu_jacobian

        J = fmu_jacobian(self, float(t), x0, u0, method=kwargs.pop("method", "auto"), eps=eps)
        linsys = ct.StateSpace(J.A, J.B, J.C, J.D, self.dt, remove_useless_states=False)
        if copy_names:
            linsys._copy_names(self, prefix_suffix_name="linearized")
        return ct.StateSpace(linsys, **kwargs)

    def _state_overrides(self, x: np.ndarray) -> dict[str, float]:
        """Start values for the states where ``x`` differs from the FMU's own initial state."""
        out = {}
        for k, name in enumerate(self._state_names):
            if x[k] != self.default_state[k]:
                v = self.instance.variables[name]
                if not _settable(v):
                    raise FMUError(
                        f"{self.path.name}: state {name} has initial={v.initial} and cannot be given the initial "
                        f"value {x[k]!r}; the FMU computes it"
                    )
                out[name] = float(x[k])
        return out

    def _probe(self) -> None:
        """Initialise once with the start values to learn the initial state (and fail early)."""
        inst = self.instance
        info = inst.initialize(self._default_probe_time, self._start, None, None)
        self._invalidate()
        self._next_time = info.next_time
        self.default_state = inst.get_states() if inst.nx else np.zeros(0)


class CoSimulationBlock(FMUBlock):
    """An FMU for Co-Simulation as a sampled block (see the module docstring).

    Build it with :func:`load` (``interface="cs"``, ``step=h``). States are the held
    outputs (named after them), the outputs at the end of the last step (``end[y]``), the
    inputs held over it (``held[u]``), then ``comm_t0`` and ``comm_count``. Outputs are the
    held outputs, ``{u}_held`` for each input and the ``_hermite`` signals of ``derivatives``.

    Parameters
    ----------
    res : object
        The owned FMU instance and extraction folder (made by :func:`load`).
    name : str
        Block name.
    start_values : mapping or None
        Start values set before every initialisation.
    tolerance : float or None
        Tolerance passed at initialisation.
    step : float
        Communication step h.
    priorities : (int, int)
        Priorities of the ``publish`` and ``step`` events.
    rename : mapping
        FMU variable name to signal name.
    derivatives : mapping
        ``{output: the output that is its time derivative}`` by signal name.

    driven : sequence of str, optional
        The FMU inputs that become block inputs (default: every scalar real input).

    Attributes
    ----------
    held_inputs : dict
        ``{input signal: the signal of its held value}``.
    interpolated : dict
        ``{output signal: its Hermite signal}`` for the outputs of ``derivatives``.

    Examples
    --------
    >>> arm = load("TwoLinkArm-fmi2.fmu", "cs", step=1e-3, name="arm",
    ...            derivatives={"q1": "qd1", "q2": "qd2"})  # doctest: +SKIP
    >>> arm.state_labels[-2:], arm.held_inputs["tau1"], arm.interpolated["qd1"]  # doctest: +SKIP
    (['comm_t0', 'comm_count'], 'tau1_held', 'qd1_hermite')
    """

    def __init__(
        self,
        res: _Resource,
        name: str,
        start_values: Mapping[str, Any] | None,
        tolerance: float | None,
        step: float,
        priorities: tuple[int, int],
        rename: Mapping[str, str],
        derivatives: Mapping[str, str],
        driven: Sequence[str] | None = None,
    ) -> None:
        inst = res.instance
        md = res.fmu.model_description
        inputs, other_in = _block_inputs(md, driven)
        outputs, other_out = numeric_variables(md, "output")
        _warn_unused(res.fmu, other_in, other_out)
        self.fmu_feedthrough = _feedthrough(outputs, md, inputs)
        in_ch = inst.channel([v.name for v in inputs])
        out_ch = inst.outputs([v.name for v in outputs])
        inst.set_tolerance(tolerance)
        self._inputs, self._outputs = in_ch, out_ch
        self.step = step
        ny, nu = len(outputs), len(inputs)
        out_names, in_names, extra, pairs = self._name_signals(inputs, outputs, rename, derivatives,
                                                               res.fmu.path.name)
        t_name, n_name = "comm_t0", "comm_count"
        while t_name in out_names or n_name in out_names:
            t_name, n_name = "_" + t_name, "_" + n_name
        i_end, i_held = ny, 2 * ny
        i_t0, i_n = 2 * ny + nu, 2 * ny + nu + 1
        nxb = i_n + 1
        feedthrough = self.fmu_feedthrough
        self._kernel_params = np.array([ny, nu, step, len(pairs)] + [i for ab in pairs for i in ab], dtype=float)

        def outfcn(t: float, x: np.ndarray, u: Any, params: Any) -> np.ndarray:
            y = np.empty(ny + nu + 2 * len(pairs))
            y[:ny] = x[:ny]
            y[ny : ny + nu] = x[i_held : i_held + nu]
            s = (t - (x[i_t0] + (x[i_n] - 1.0) * step)) / step  # in the step made last
            for j, (a, b) in enumerate(pairs):
                y[ny + nu + 2 * j : ny + nu + 2 * j + 2] = hermite(s, step, x[a], x[b], x[i_end + a], x[i_end + b])
            return y

        def updfcn(t: float, x: np.ndarray, u: Any, params: Any) -> np.ndarray:
            return np.zeros(nxb)

        def next_point(t: float, x: np.ndarray, u: Any, params: Any) -> float:
            return float(x[i_t0] + x[i_n] * step)

        def publish(t: float, x: np.ndarray, u: np.ndarray, params: Any) -> np.ndarray:
            x = np.array(x, dtype=float)
            x[:ny] = out_ch.get()
            return x

        def held(x: np.ndarray, u: np.ndarray) -> None:
            """After a doStep: the outputs at its end and the inputs it held."""
            x[i_end : i_end + ny] = out_ch.get()
            x[i_held : i_held + nu] = u[:nu]

        def do_step(t: float, x: np.ndarray, u: np.ndarray, params: Any) -> np.ndarray:
            x = np.array(x, dtype=float)
            in_ch.set(u)
            if feedthrough:
                x[:ny] = out_ch.get()
            t_k = float(x[i_t0] + x[i_n] * step)
            if inst.do_step(t_k, step):
                # the FMU could not complete [t_k, t_k + h]: the result ends at t_k
                steps.reason, steps.t_request, steps.now = inst.termination_reason(t_k), t_k, True
                return x
            held(x, u)
            x[i_n] += 1.0
            return x

        def initializer(t0: float, x: np.ndarray, u: np.ndarray, params: Any) -> np.ndarray:
            steps.restart(t0)
            inst.initialize(t0, self._start, in_ch, u)
            x = np.zeros(nxb)
            x[:ny] = out_ch.get()
            x[i_t0] = t0
            if inst.do_step(t0, step):
                raise SimulationError(f"FMU {res.fmu.path.name} asked to terminate at its first step")
            held(x, u)
            x[i_n] = 1.0
            return x

        p_pub, p_step = priorities
        steps = self._steps = _StepTracker()
        events: list[StateEvent | TimedEvent] = [
            TimedEvent("publish", next_point, publish, priority=p_pub, kind="communication"),
            TimedEvent("step", next_point, do_step, priority=p_step, kind="communication"),
            steps.terminate_event(None),
        ]
        states = (out_names + [f"end[{n}]" for n in out_names] + [f"held[{n}]" for n in in_names]
                  + [t_name, n_name])
        super().__init__(
            updfcn,
            outfcn,
            inputs=in_names,
            outputs=out_names + extra,
            states=states,
            name=name,
            events=events,
            held_states=states,
            feedthrough=False,
            initializer=initializer,
        )
        self._setup_common(res, start_values)
        self._probe()

    def _name_signals(self, inputs: Sequence[Any], outputs: Sequence[Any], rename: Mapping[str, str],
                      derivatives: Mapping[str, str],
                      where: str) -> tuple[list[str], list[str], list[str], list[tuple[int, int]]]:
        """Output and input names, the extra signals (held inputs, Hermite pairs) and the pairs' indices."""
        out_names = _signal_names(outputs, rename, where)
        in_names = _signal_names(inputs, rename, where)
        self.signal_map = _map(inputs, outputs, [], rename, where)
        self.held_inputs = {u: f"{u}_held" for u in in_names}
        self.derivatives, pairs = _pairs(derivatives, out_names, where)
        self.interpolated = {n: f"{n}_hermite" for ab in self.derivatives.items() for n in ab}
        extra = list(self.held_inputs.values()) + list(self.interpolated.values())
        taken = sorted(set(extra) & set(out_names + in_names))
        if taken:
            raise InvalidArgumentError(f"{where}: the block's signals {taken} would be named twice (an FMU variable "
                                       "has that name); pass rename= to rename the FMU's variable")
        return out_names, in_names, extra, pairs

    def compiled_kernel(self, params: Mapping[str, Any]) -> BlockKernel:
        """Held outputs and inputs, and the interpolated pairs, between communication points; the
        FMU itself is stepped by the resets (or, on the compiled backend, by :meth:`sampled_interface`).

        Parameters
        ----------
        params : mapping
            Unused (an FMU has its own parameters).

        Examples
        --------
        >>> arm = load("TwoLinkArm-fmi2.fmu", "cs", step=1e-3)  # doctest: +SKIP
        >>> arm.compiled_kernel({}).output  # doctest: +SKIP
        'balsi.fmi.cosim_kernels:cs_outputs'
        """
        generic = "balsi.hybrid.compiled.generic"
        return BlockKernel(output="balsi.fmi.cosim_kernels:cs_outputs", derivative=f"{generic}:zero_derivative",
                           guards=(f"{generic}:never",), params=self._kernel_params.copy())

    def sampled_interface(self) -> SampledFMU | None:
        """The raw FMI calls that let compiled code step this FMU at its communication
        points (None when the outputs are not all reals or depend on the inputs).

        Examples
        --------
        >>> arm = load("TwoLinkArm-fmi2.fmu", "cs", step=1e-3)  # doctest: +SKIP
        >>> arm.sampled_interface().step  # doctest: +SKIP
        0.001
        """
        inst = self.instance
        if self.fmu_feedthrough or not self._outputs.all_real:
            return None
        prefix = "fmi3" if inst.v3 else "fmi2"
        kind = "Float64" if inst.v3 else "Real"
        setter, getter, stepper = (inst.address(f"{prefix}{name}") for name in (f"Set{kind}", f"Get{kind}", "DoStep"))
        ny = self._outputs.n
        steps, h = self._steps, self.step

        def step_failed(t: float, status: int) -> str:
            asked = status == 1000
            if not asked and not inst.v3 and status == 2:  # fmi2Discard: did it terminate?
                from fmpy.fmi2 import fmi2Terminated

                try:
                    asked = bool(inst._fmu.getBooleanStatus(fmi2Terminated))
                except Exception:  # noqa: BLE001 - an FMU without the status query did not terminate
                    asked = False
            if not asked:
                raise inst.error(f"doStep({t:.12g}, {h:.6g})", status)
            steps.reason, steps.t_request, steps.now = inst.termination_reason(t), t, True
            return steps.reason

        return SampledFMU(
            fmi3=inst.v3, component=int(inst._c.value if hasattr(inst._c, "value") else inst._c),
            set_reals=setter, get_reals=getter, do_step=stepper,
            input_refs=np.array(list(self._inputs.vr)[: self._inputs.n], dtype=np.uint32),
            output_refs=np.array(list(self._outputs.real.vr)[:ny], dtype=np.uint32),
            step=self.step, n_outputs=ny, i_end=ny, i_held=2 * ny, i_t0=2 * ny + self._inputs.n,
            i_count=2 * ny + self._inputs.n + 1,
            step_failed=step_failed, io_failed=lambda status, what: inst.error(what, status),
        )

    def _probe(self) -> None:
        """Initialise once with the start values: the default state holds the initial outputs."""
        inst = self.instance
        inst.initialize(0.0, self._start, None, None)
        x = np.zeros(self.nstates)
        ny = self._outputs.n
        x[:ny] = x[ny : 2 * ny] = self._outputs.get()
        self.default_state = x


def _pairs(derivatives: Mapping[str, str], outputs: Sequence[str],
           where: str) -> tuple[dict[str, str], list[tuple[int, int]]]:
    """``derivatives`` checked against the block's output names, and the pairs as indices."""
    if not isinstance(derivatives, Mapping):
        raise InvalidArgumentError(f"derivatives: expected a mapping of output names to the names of their "
                                   f"derivatives, got {derivatives!r}")
    seen: list[str] = []
    for a, b in derivatives.items():
        for n in (a, b):
            if n not in outputs:
                raise InvalidArgumentError(f"derivatives: expected output signal names of {where} "
                                           f"({', '.join(outputs)}), got {n!r}")
            if n in seen:
                raise InvalidArgumentError(f"derivatives: expected each output in one pair only, got {n!r} twice")
            seen.append(n)
    pairs = dict(derivatives)
    return pairs, [(outputs.index(a), outputs.index(b)) for a, b in pairs.items()]


def _map(inputs: Sequence[Any], outputs: Sequence[Any], states: Sequence[Any], rename: Mapping[str, str],
         where: str) -> dict[str, str]:
    """``{block signal or state name: FMU variable name}``."""
    out: dict[str, str] = {}
    for group in (inputs, outputs, states):
        out.update(zip(_signal_names(group, rename, where), (v.name for v in group)))
    return out


def _block_inputs(md: Any, driven: Sequence[str] | None) -> tuple[list[Any], list[Any]]:
    """(the inputs the block drives, the non-real ones it cannot): scalar real inputs, or those of
    ``driven``; the other real inputs keep their start values, as asked."""
    inputs, other = real_variables(md, "input")
    if driven is None:
        return inputs, other
    return [v for v in inputs if v.name in driven], other


def _indicator_names(md: Any, nz: int) -> list[str]:
    names = []
    for k in range(nz):
        var = md.eventIndicators[k].variable if k < len(getattr(md, "eventIndicators", [])) else None
        names.append(f"z[{var.name}]" if var is not None else f"z[{k}]")
    return names


def _warn_unused(fmu: ExtractedFMU, other_in: list[Any], other_out: list[Any]) -> None:
    if other_in:
        warnings.warn(
            f"{fmu.path.name}: inputs {[v.name for v in other_in]} are not scalar reals; they keep their start values",
            FMUImportWarning, stacklevel=4,
        )
    if other_out:
        warnings.warn(
            f"{fmu.path.name}: outputs {[v.name for v in other_out]} are not numeric scalars and are not block outputs",
            FMUImportWarning, stacklevel=4,
        )


def _check_driven(inputs: Sequence[str] | None, md: Any, where: str) -> list[str] | None:
    if inputs is None:
        return None
    real = [v.name for v in real_variables(md, "input")[0]]
    if isinstance(inputs, str) or not all(isinstance(n, str) for n in inputs):
        raise InvalidArgumentError(f"inputs must be a list of FMU input names, got {inputs!r}")
    wrong = [n for n in inputs if n not in real]
    if wrong:
        raise InvalidArgumentError(f"inputs: {where} has no scalar real inputs {wrong}; its inputs are {real}")
    return list(inputs)


def load(
    path: str | os.PathLike[str],
    interface: str = "me",
    *,
    name: str | None = None,
    step: float | None = None,
    start_values: Mapping[str, Any] | None = None,
    tolerance: float | None = None,
    priorities: tuple[int, int] = (-1000, 1000),
    rename: Mapping[str, str] | None = None,
    derivatives: Mapping[str, str] | None = None,
    inputs: Sequence[str] | None = None,
    workdir: str | os.PathLike[str] | None = None,
    validate: bool = True,
    logging_on: bool = False,
    **kwargs: Any,
) -> ModelExchangeBlock | CoSimulationBlock:
    """Load an FMI 2.0 or 3.0 FMU as a block of a balsi diagram.

    The archive is checked before anything native is loaded (see
    :mod:`balsi.fmi.safety`), then instantiated and initialised once with the start
    values (to learn its initial state and fail early). Every :func:`balsi.simulate`
    re-initialises it at the start time with the diagram's inputs.

    Parameters
    ----------
    path : path-like
        The ``.fmu`` file.
    interface : {"me", "cs"}
        Model Exchange (a continuous block) or Co-Simulation (a sampled block).
    name : str, optional
        Block name (default: the model name).
    step : float
        Communication step h for ``"cs"`` (default the model's ``DefaultExperiment``
        step size); not allowed for ``"me"``.
    start_values : mapping, optional
        ``{variable name: value}`` set before every initialisation (parameters,
        start values of states, inputs); block signal names are accepted too.
    tolerance : float, optional
        Tolerance passed to the FMU at initialisation.
    priorities : (int, int)
        Co-simulation: priorities of the ``publish`` and ``step`` events.
    rename : mapping, optional
        ``{FMU variable name: block signal name}`` for inputs, outputs and states (to
        connect an FMU by name to other blocks). Other names are kept, with ``.``
        replaced by ``_`` (python-control signal names cannot contain dots);
        ``block.signal_map`` gives the correspondence.
    derivatives : mapping, optional
        Co-simulation: ``{output: the output that is its time derivative}`` by signal name
        (``{"q1": "qd1", "q2": "qd2"}`` for a mechanical plant). Each pair gets the signals
        ``{output}_hermite`` and ``{derivative}_hermite``: the pair along the cubic Hermite
        interpolant of the current step from its two ends (see :class:`CoSimulationBlock`).
    inputs : sequence of str, optional
        FMU input variables that become block inputs (default: every scalar real input).
        The others keep their start values (``start_values`` or the FMU's own): an input
        of a block left unconnected in a diagram would be driven with 0 instead.
    workdir : path-like, optional
        Where to unpack the FMU (default the system temporary folder).
    validate : bool
        Refuse FMUs whose model description does not validate (default True). With
        False such an FMU (many tools' exports do not conform in details) is loaded, and
        its problems are listed in one :class:`FMUImportWarning`.
    logging_on : bool
        Ask the FMU for debug messages (to the ``balsi.fmi`` logger).

    Returns
    -------
    ModelExchangeBlock or CoSimulationBlock

    Raises
    ------
    FMUError
        Unsafe or invalid archive, unsupported FMI version, missing interface or
        binary, or a failing FMU; the extraction folder is removed.
    InvalidArgumentError
        Bad ``interface``, ``step``, ``start_values`` or ``priorities``.
    TypeError
        Unknown keyword arguments.

    Examples
    --------
    >>> import tempfile, balsi
    >>> from balsi.fmi import build_fmu
    >>> path = build_fmu("BouncingBall", tempfile.mkdtemp(), "2.0").path
    >>> with balsi.fmi.load(path, "me", name="ball") as ball:
    ...     res = balsi.simulate(ball, None, 1.0)
    >>> round(res.events[0].t, 6)  # the first impact, sqrt(2 h0 / g)
    0.451524
    """
    reject_unknown(kwargs, "balsi.fmi.load")
    if interface not in ("me", "cs"):
        raise InvalidArgumentError(
            f"interface must be 'me' (Model Exchange) or 'cs' (Co-Simulation), got {interface!r}"
        )
    if interface == "me" and step is not None:
        raise InvalidArgumentError("step is the co-simulation communication step; it applies to interface='cs' only")
    if interface == "me" and derivatives:
        raise InvalidArgumentError("derivatives: expected None for interface='me' (a Model Exchange block's "
                                   "outputs are continuous already), got a mapping")
    if tolerance is not None:
        tolerance = as_positive_scalar(tolerance, "tolerance")
    if (not isinstance(priorities, tuple) or len(priorities) != 2
            or not all(isinstance(p, int) and not isinstance(p, bool) for p in priorities)
            or priorities[0] >= priorities[1]):
        raise InvalidArgumentError(f"priorities must be two increasing ints (publish, step), got {priorities!r}")
    if name is not None and (not isinstance(name, str) or not name):
        raise InvalidArgumentError(f"name must be a non-empty string, got {name!r}")
    rename = {} if rename is None else rename
    if not isinstance(rename, Mapping):
        raise InvalidArgumentError(f"rename must be a mapping of FMU variable names to signal names, got {rename!r}")
    if not isinstance(validate, bool):
        raise InvalidArgumentError(f"validate must be True or False, got {validate!r}")
    fmu = extract_fmu(path, interface, workdir=workdir, validate=validate)
    if fmu.problems:
        warnings.warn(f"{fmu.path.name}: the model description does not validate, loaded anyway (validate=False): "
                      f"{list_problems(fmu.problems)}", FMUImportWarning, stacklevel=2)
    try:
        md = fmu.model_description
        if interface == "cs":
            if step is None:
                exp = md.defaultExperiment
                if exp is None or exp.stepSize is None:
                    raise InvalidArgumentError(f"step is required: {fmu.path.name} has no default step size")
                step = float(exp.stepSize)
            step = as_positive_scalar(step, "step")
        block_name = name or _identifier(md.modelName)
        instance = FMUInstance(fmu, block_name, logging_on=logging_on)
    except BaseException:
        fmu.cleanup()
        raise
    res = _Resource(fmu, instance)
    try:
        unknown = sorted(set(rename) - set(instance.variables))
        if unknown:
            signals = sorted(v.name for v in instance.variables.values() if v.causality in ("input", "output"))
            raise InvalidArgumentError(f"rename: {fmu.path.name} has no variables {unknown}; its inputs and "
                                       f"outputs are {signals}")
        driven = _check_driven(inputs, md, fmu.path.name)
        if interface == "me":
            return ModelExchangeBlock(res, block_name, start_values, tolerance, dict(rename), driven)
        return CoSimulationBlock(res, block_name, start_values, tolerance, step, priorities,  # type: ignore[arg-type]
                                 dict(rename), {} if derivatives is None else derivatives, driven)
    except BalsiError:
        res.close()
        raise
    except BaseException as exc:
        res.close()
        if isinstance(exc, Exception):
            raise FMUError(f"{fmu.path.name}: cannot load as a {interface.upper()} block: {exc}") from exc
        raise
