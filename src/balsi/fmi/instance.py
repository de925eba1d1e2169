"""One FMU instance behind a uniform FMI 2.0 / 3.0 interface (on top of fmpy).

fmpy loads the library and wraps the FMI calls; this module adds what a block
needs on its hot path: direct ctypes calls into preallocated numpy buffers for
``setTime``, ``setContinuousStates``, ``set/getReal``, ``getDerivatives`` and
``getEventIndicators`` (fmpy's wrappers allocate per call), and uniform, typed
errors (:class:`~balsi.FMUError` with the FMU's last log messages) for every
failing call.
"""

from __future__ import annotations

import ctypes
import itertools
import logging as _logging
import math
import weakref
from collections import deque
from collections.abc import Iterator, Mapping, Sequence
from contextlib import contextmanager
from ctypes import POINTER, c_double, c_int, c_size_t, c_uint, c_void_p
from dataclasses import dataclass
from typing import Any

import numpy as np

from ..core.errors import FMUError, InvalidArgumentError
from .capabilities import read_capabilities
from .safety import ExtractedFMU

__all__ = [
    "FMUInstance",
    "EventInfo",
    "RealChannel",
    "OutputSet",
    "real_variables",
    "numeric_variables",
    "is_real",
    "is_numeric",
]

_log = _logging.getLogger("balsi.fmi")
_STATUS = ("OK", "Warning", "Discard", "Error", "Fatal", "Pending")

# FMI 2.0 loggers are variadic; fmpy's native proxy formats the message and calls one
# Python callback. All instances share that callback and are told apart by the
# componentEnvironment pointer, which carries a key into _FMI2_SINKS.
_FMI2_SINKS: weakref.WeakValueDictionary[int, FMUInstance] = weakref.WeakValueDictionary()
_KEYS = itertools.count(1)


def _fmi2_logger(env: Any, name: bytes, status: int, category: bytes, message: bytes) -> None:
    inst = _FMI2_SINKS.get(int(env or 0))
    if inst is not None:
        inst._record(status, category, message)


_FMI2_CALLBACK: Any = None


def _fmi2_callbacks(key: int) -> Any:
    global _FMI2_CALLBACK
    from fmpy import calloc, free
    from fmpy.fmi2 import (
        fmi2CallbackAllocateMemoryTYPE,
        fmi2CallbackFreeMemoryTYPE,
        fmi2CallbackFunctions,
        fmi2CallbackLoggerTYPE,
    )

    if _FMI2_CALLBACK is None:
        _FMI2_CALLBACK = (
            fmi2CallbackLoggerTYPE(_fmi2_logger),
            fmi2CallbackAllocateMemoryTYPE(calloc),
            fmi2CallbackFreeMemoryTYPE(free),
        )
    cb = fmi2CallbackFunctions()
    cb.logger, cb.allocateMemory, cb.freeMemory = _FMI2_CALLBACK
    cb.componentEnvironment = key
    try:
        from fmpy.logging import addLoggerProxy

        addLoggerProxy(ctypes.byref(cb))
    except Exception:  # noqa: BLE001 - without the proxy, messages keep their format string
        pass
    return cb


def is_real(variable: Any) -> bool:
    """Whether an fmpy model variable is a scalar Real/Float64.

    Examples
    --------
    >>> class V: type, dimensions = "Float64", []
    >>> is_real(V())
    True
    """
    return variable.type in ("Real", "Float64") and not getattr(variable, "dimensions", None)


_NUMERIC = {
    "Real", "Float64", "Float32", "Integer", "Enumeration", "Boolean",
    "Int8", "UInt8", "Int16", "UInt16", "Int32", "UInt32", "Int64", "UInt64",
}


def is_numeric(variable: Any) -> bool:
    """Whether an fmpy model variable is a scalar of a numeric or Boolean type.

    Examples
    --------
    >>> class V: type, dimensions = "Int32", []
    >>> is_numeric(V())
    True
    """
    return variable.type in _NUMERIC and not getattr(variable, "dimensions", None)


def numeric_variables(model_description: Any, causality: str) -> tuple[list[Any], list[Any]]:
    """(scalar numeric/Boolean variables, other variables) of a causality, in order.

    Examples
    --------
    >>> class MD: modelVariables = []
    >>> numeric_variables(MD(), "output")
    ([], [])
    """
    chosen = [v for v in model_description.modelVariables if v.causality == causality]
    return [v for v in chosen if is_numeric(v)], [v for v in chosen if not is_numeric(v)]


def real_variables(model_description: Any, causality: str) -> tuple[list[Any], list[Any]]:
    """(scalar real variables, other variables) of a causality, in model-description order.

    Examples
    --------
    >>> class MD: modelVariables = []
    >>> real_variables(MD(), "input")
    ([], [])
    """
    chosen = [v for v in model_description.modelVariables if v.causality == causality]
    return [v for v in chosen if is_real(v)], [v for v in chosen if not is_real(v)]


@dataclass(frozen=True)
class EventInfo:
    """Result of an event iteration.

    Attributes
    ----------
    terminate : bool
        The FMU asks to end the simulation.
    next_time : float
        The next time event (``inf`` if none).
    values_changed : bool
        The continuous states were re-initialised.

    Examples
    --------
    >>> EventInfo(False, math.inf, True).next_time
    inf
    """

    terminate: bool
    next_time: float
    values_changed: bool


class RealChannel:
    """A fixed list of real value references with preallocated buffers.

    Built by :meth:`FMUInstance.channel`; ``set`` and ``get`` call the FMU directly.

    Examples
    --------
    >>> inputs = instance.channel(["tau1", "tau2"])  # doctest: +SKIP
    >>> inputs.set([0.0, 1.0])  # doctest: +SKIP
    """

    def __init__(self, inst: FMUInstance, vrs: Sequence[int], names: Sequence[str]) -> None:
        self.inst, self.names, self.n = inst, tuple(names), len(vrs)
        self.vr = (c_uint * max(self.n, 1))(*vrs)
        self.buf = np.zeros(max(self.n, 1))
        self.ptr = self.buf.ctypes.data_as(POINTER(c_double))

    def set(self, values: Any) -> None:
        """Set the variables to ``values``."""
        if self.n:
            self.buf[: self.n] = values
            self.inst._set_reals(self)

    def get(self) -> np.ndarray:
        """The current values (a new array)."""
        if not self.n:
            return np.zeros(0)
        self.inst._get_reals(self)
        return self.buf[: self.n].copy()


class OutputSet:
    """Read a list of output variables of any numeric type as one float array.

    Reals go through a :class:`RealChannel`; Integer, Enumeration, Boolean and the
    other FMI 3.0 numeric types through fmpy's typed getters (converted to float).

    Examples
    --------
    >>> outs = instance.outputs(["h", "impacts"])  # doctest: +SKIP
    >>> outs.get()  # doctest: +SKIP
    array([1., 0.])
    """

    def __init__(self, inst: FMUInstance, variables: Sequence[Any]) -> None:
        self.inst = inst
        self.names = tuple(v.name for v in variables)
        self.n = len(variables)
        reals = [k for k, v in enumerate(variables) if is_real(v)]
        self.real_pos = np.array(reals, dtype=int)
        self.real = RealChannel(inst, [variables[k].valueReference for k in reals], [variables[k].name for k in reals])
        groups: dict[str, list[int]] = {}
        for k, v in enumerate(variables):
            if not is_real(v):
                kind = v.type
                if kind == "Enumeration":
                    kind = "Int64" if inst.v3 else "Integer"
                groups.setdefault(kind, []).append(k)
        self.others = [(np.array(pos, dtype=int), kind, [variables[k].valueReference for k in pos])
                       for kind, pos in groups.items()]
        self.all_real = not self.others

    def get(self) -> np.ndarray:
        """The current values, in the order given (a new array)."""
        if self.all_real:
            return self.real.get()
        out = np.empty(self.n)
        if self.real.n:
            out[self.real_pos] = self.real.get()
        fmu = self.inst._fmu
        for pos, kind, vrs in self.others:
            with self.inst.calling(f"get{kind}"):
                out[pos] = np.asarray(getattr(fmu, "get" + kind)(vrs), dtype=float)
        return out


class FMUInstance:
    """One instance of an extracted FMU for its interface (``fmu.interface``).

    Parameters
    ----------
    fmu : ExtractedFMU
        From :func:`balsi.fmi.safety.extract_fmu`.
    instance_name : str
        Instance name passed to the FMU.
    logging_on : bool
        Ask the FMU for debug messages (forwarded to the ``balsi.fmi`` logger).

    Raises
    ------
    FMUError
        If the shared library cannot be loaded or lacks FMI functions.

    Examples
    --------
    >>> from balsi.fmi.safety import extract_fmu
    >>> inst = FMUInstance(extract_fmu("Arm.fmu", "me"), "arm")  # doctest: +SKIP
    """

    def __init__(self, fmu: ExtractedFMU, instance_name: str, *, logging_on: bool = False) -> None:
        from fmpy.fmi2 import FMU2Model, FMU2Slave
        from fmpy.fmi3 import FMU3Model, FMU3Slave

        if fmu.library is None or fmu.model_identifier is None:
            # extract_fmu(path) without an interface only reads the description: nothing to load
            raise InvalidArgumentError(
                f"FMUInstance: fmu must be extracted for one interface ('me' or 'cs'), got {fmu.path.name} "
                "extracted with interface=None"
            )
        self.fmu, self.name, self.logging_on = fmu, instance_name, logging_on
        self.md = fmu.model_description
        self.v3 = fmu.fmi_version == "3.0"
        self.me = fmu.interface == "me"
        self.messages: deque[str] = deque(maxlen=20)
        self._key = next(_KEYS)
        self.instantiated = False
        self.closed = False
        # fmpy does not read FMI 3.0's flags: read them from the XML
        self.capabilities = read_capabilities(fmu.directory / "modelDescription.xml", fmu.interface or "cs")
        self.needs_completed_step = self.capabilities.needs_completed_integrator_step
        self._tolerance: float | None = None
        self._t0 = 0.0
        cls = {(False, True): FMU2Model, (False, False): FMU2Slave, (True, True): FMU3Model, (True, False): FMU3Slave}
        kwargs = dict(
            guid=self.md.guid, modelIdentifier=fmu.model_identifier, unzipDirectory=str(fmu.directory),
            instanceName=instance_name,
        )
        try:
            self._fmu = cls[(self.v3, self.me)](**kwargs)
        except Exception as exc:  # noqa: BLE001 - fmpy raises plain exceptions here
            raise FMUError(f"{fmu.path}: cannot load the shared library {fmu.library.name}: {exc}") from exc
        self.nx = int(self.md.numberOfContinuousStates) if self.me else 0
        self.nz = int(self.md.numberOfEventIndicators) if self.me else 0
        self._bind_fast_calls()
        self.x_buf = np.zeros(max(self.nx, 1))
        self.x_ptr = self.x_buf.ctypes.data_as(POINTER(c_double))
        self.dx_buf = np.zeros(max(self.nx, 1))
        self.dx_ptr = self.dx_buf.ctypes.data_as(POINTER(c_double))
        self.z_buf = np.zeros(max(self.nz, 1))
        self.z_ptr = self.z_buf.ctypes.data_as(POINTER(c_double))
        self.variables = {v.name: v for v in self.md.modelVariables}

    # -- messages and errors -------------------------------------------------------

    def _record(self, status: int, category: bytes | str, message: bytes | str) -> None:
        cat = category.decode("utf-8", "replace") if isinstance(category, bytes) else str(category)
        msg = message.decode("utf-8", "replace") if isinstance(message, bytes) else str(message)
        label = _STATUS[status] if 0 <= status < len(_STATUS) else str(status)
        self.messages.append(f"[{label}] {msg}")
        _log.log(_logging.DEBUG if status == 0 else _logging.WARNING, "%s (%s) [%s] %s", self.name, cat, label, msg)

    def _fmi3_log(self, env: Any, status: int, category: bytes, message: bytes) -> None:
        self._record(status, category, message)

    def error(self, what: str, status: int | None = None) -> FMUError:
        """An FMUError for a failed call, with the FMU's last messages."""
        if status is None:
            label = ""
        else:
            label = f" with status {_STATUS[status] if 0 <= status < len(_STATUS) else status}"
        recent = "; ".join(list(self.messages)[-5:])
        tail = f" (FMU messages: {recent})" if recent else ""
        return FMUError(f"{self.fmu.path.name}: {what} failed{label}{tail}")

    @contextmanager
    def calling(self, what: str) -> Iterator[None]:
        """Turn fmpy's exceptions inside the block into FMUError naming ``what``."""
        from fmpy.fmi1 import FMICallException

        self._check_open()
        try:
            yield
        except FMICallException as exc:
            raise self.error(what, exc.status) from exc
        except FMUError:
            raise
        except Exception as exc:  # noqa: BLE001 - fmpy raises plain exceptions
            recent = "; ".join(list(self.messages)[-5:])
            tail = f" (FMU messages: {recent})" if recent else ""
            raise FMUError(f"{self.fmu.path.name}: {what} failed: {exc}{tail}") from exc

    def _check_open(self) -> None:
        if self.closed:
            raise FMUError(f"{self.fmu.path.name}: the FMU instance {self.name!r} has been closed")

    # -- fast calls ------------------------------------------------------------------

    def address(self, name: str) -> int:
        """The address of one of the library's FMI functions (for compiled callers).

        Examples
        --------
        >>> instance.address("fmi2DoStep") > 0  # doctest: +SKIP
        True
        """
        try:
            addr = ctypes.cast(getattr(self._fmu.dll, name), c_void_p).value
        except AttributeError as exc:
            raise FMUError(f"{self.fmu.path.name}: the library does not export {name}") from exc
        if not addr:
            raise FMUError(f"{self.fmu.path.name}: the library exports {name} as a null pointer")
        return int(addr)

    def _raw(self, name: str, *argtypes: Any) -> Any:
        return ctypes.CFUNCTYPE(c_int, *argtypes)(self.address(name))

    def _bind_fast_calls(self) -> None:
        dp, up = POINTER(c_double), POINTER(c_uint)
        p = "fmi3" if self.v3 else "fmi2"
        if self.v3:
            self._f_set_reals = self._raw("fmi3SetFloat64", c_void_p, up, c_size_t, dp, c_size_t)
            self._f_get_reals = self._raw("fmi3GetFloat64", c_void_p, up, c_size_t, dp, c_size_t)
        else:
            self._f_set_reals = self._raw("fmi2SetReal", c_void_p, up, c_size_t, dp)
            self._f_get_reals = self._raw("fmi2GetReal", c_void_p, up, c_size_t, dp)
        if self.me:
            self._f_set_time = self._raw(f"{p}SetTime", c_void_p, c_double)
            self._f_set_x = self._raw(f"{p}SetContinuousStates", c_void_p, dp, c_size_t)
            self._f_get_x = self._raw(f"{p}GetContinuousStates", c_void_p, dp, c_size_t)
            self._f_get_dx = self._raw("fmi3GetContinuousStateDerivatives" if self.v3 else "fmi2GetDerivatives",
                                       c_void_p, dp, c_size_t)
            self._f_get_z = self._raw(f"{p}GetEventIndicators", c_void_p, dp, c_size_t)

    @property
    def _c(self) -> Any:
        return self._fmu.component

    def _status(self, status: int, what: str) -> None:
        if status > 1:
            raise self.error(what, status)

    def channel(self, names: Sequence[str]) -> RealChannel:
        """A :class:`RealChannel` for real variables given by name."""
        vrs = []
        for n in names:
            v = self.variables.get(n)
            if v is None or not is_real(v):
                raise InvalidArgumentError(f"{self.fmu.path.name} has no scalar real variable {n!r}")
            vrs.append(v.valueReference)
        return RealChannel(self, vrs, names)

    def outputs(self, names: Sequence[str]) -> OutputSet:
        """An :class:`OutputSet` for scalar numeric variables given by name."""
        chosen = []
        for n in names:
            v = self.variables.get(n)
            if v is None or not is_numeric(v):
                raise InvalidArgumentError(f"{self.fmu.path.name} has no scalar numeric variable {n!r}")
            chosen.append(v)
        return OutputSet(self, chosen)

    def _set_reals(self, ch: RealChannel) -> None:
        if self.v3:
            s = self._f_set_reals(self._c, ch.vr, ch.n, ch.ptr, ch.n)
        else:
            s = self._f_set_reals(self._c, ch.vr, ch.n, ch.ptr)
        if s > 1:
            raise self.error(f"setting {', '.join(ch.names)}", s)

    def _get_reals(self, ch: RealChannel) -> None:
        if self.v3:
            s = self._f_get_reals(self._c, ch.vr, ch.n, ch.ptr, ch.n)
        else:
            s = self._f_get_reals(self._c, ch.vr, ch.n, ch.ptr)
        if s > 1:
            raise self.error(f"getting {', '.join(ch.names)}", s)

    def set_time(self, t: float) -> None:
        """setTime (model exchange)."""
        self._status(self._f_set_time(self._c, t), f"setTime({t:.17g})")

    def set_states(self, x: Any) -> None:
        """setContinuousStates (model exchange)."""
        self.x_buf[: self.nx] = x
        self._status(self._f_set_x(self._c, self.x_ptr, self.nx), "setContinuousStates")

    def get_states(self) -> np.ndarray:
        """getContinuousStates (model exchange), a new array."""
        self._status(self._f_get_x(self._c, self.x_ptr, self.nx), "getContinuousStates")
        return self.x_buf[: self.nx].copy()

    def get_derivatives(self) -> np.ndarray:
        """getDerivatives (model exchange), a new array."""
        self._status(self._f_get_dx(self._c, self.dx_ptr, self.nx), "getDerivatives")
        return self.dx_buf[: self.nx].copy()

    def get_event_indicators(self) -> np.ndarray:
        """getEventIndicators (model exchange), a view valid until the next call."""
        self._status(self._f_get_z(self._c, self.z_ptr, self.nz), "getEventIndicators")
        return self.z_buf[: self.nz]

    # -- life cycle ----------------------------------------------------------------------

    def instantiate(self) -> None:
        """Instantiate, or reset an existing instance to the instantiated state."""
        if self.instantiated:
            with self.calling("reset"):
                self._fmu.reset()
            return
        with self.calling("instantiate"):
            if self.v3:
                if self.me:
                    self._fmu.instantiate(loggingOn=self.logging_on, logMessage=self._fmi3_log)
                else:
                    self._fmu.instantiate(loggingOn=self.logging_on, logMessage=self._fmi3_log)
            else:
                _FMI2_SINKS[self._key] = self
                self._fmu.instantiate(callbacks=_fmi2_callbacks(self._key), loggingOn=self.logging_on)
        self.instantiated = True

    def set_start_values(self, values: Mapping[str, Any]) -> None:
        """Set variables by name with the setter of their type (before initialisation)."""
        for name, value in values.items():
            v = self.variables[name]
            vr = [v.valueReference]
            kind = v.type
            if kind == "Enumeration":
                kind = "Int64" if self.v3 else "Integer"
            with self.calling(f"setting the start value of {name}"):
                if kind == "Boolean":
                    self._fmu.setBoolean(vr, [bool(value)])
                elif kind in ("Real", "Float64", "Float32"):
                    getattr(self._fmu, "set" + kind)(vr, [float(value)])
                elif kind == "String":
                    self._fmu.setString(vr, [str(value)])
                else:
                    getattr(self._fmu, "set" + kind)(vr, [int(value)])

    def initialize(self, t0: float, values: Mapping[str, Any], inputs: RealChannel | None, u: Any) -> EventInfo:
        """Instantiate (or reset), set ``values``, initialise at ``t0`` with inputs ``u``.

        Model exchange ends in continuous-time mode after the initial event iteration;
        co-simulation in step mode. Returns the event information (model exchange).
        """
        self.instantiate()
        self._t0 = float(t0)
        with self.calling("setupExperiment / enterInitializationMode"):
            if not self.v3:
                self._fmu.setupExperiment(tolerance=self._tolerance, startTime=t0)
            self.set_start_values(values)
            if self.v3:
                self._fmu.enterInitializationMode(tolerance=self._tolerance, startTime=t0)
            else:
                self._fmu.enterInitializationMode()
        if inputs is not None and u is not None:
            inputs.set(u)
        with self.calling("exitInitializationMode"):
            self._fmu.exitInitializationMode()
        if not self.me:
            return EventInfo(False, math.inf, False)
        info = self.event_iteration()
        with self.calling("enterContinuousTimeMode"):
            self._fmu.enterContinuousTimeMode()
        return info

    def set_tolerance(self, tolerance: float | None) -> None:
        """Tolerance passed at initialisation (None: not defined)."""
        self._tolerance = tolerance

    def event_iteration(self) -> EventInfo:
        """newDiscreteStates / updateDiscreteStates until no further update is needed (event mode)."""
        values_changed, terminate, next_time = False, False, math.inf
        with self.calling("the event iteration"):
            for _ in range(1000):
                out = self._fmu.updateDiscreteStates() if self.v3 else self._fmu.newDiscreteStates()
                needed, terminate, _, changed, defined, t_next = out
                values_changed = values_changed or bool(changed)
                next_time = float(t_next) if defined else math.inf
                if terminate or not needed:
                    break
            else:
                raise FMUError(f"{self.fmu.path.name}: the event iteration did not converge in 1000 steps")
        return EventInfo(bool(terminate), next_time, values_changed)

    def completed_step(self) -> tuple[bool, bool]:
        """completedIntegratorStep at the current time and states: (enterEventMode, terminateSimulation)."""
        with self.calling("completedIntegratorStep"):
            enter, terminate = self._fmu.completedIntegratorStep()
        return bool(enter), bool(terminate)

    def termination_reason(self, t: float) -> str:
        """The text recorded when the FMU asks to end the simulation at ``t`` (with its last messages)."""
        recent = "; ".join(list(self.messages)[-3:])
        return f"FMU {self.fmu.path.name} asked to terminate the simulation at t={t:.12g}" + (
            f" (FMU messages: {recent})" if recent else "")

    def handle_event(self, completed: bool = False) -> EventInfo:
        """From continuous-time mode: enter event mode, iterate, return to continuous-time mode.

        ``completed``: call completedIntegratorStep first (the step that ends here was accepted).
        """
        terminate = False
        if completed:
            terminate = self.completed_step()[1]
        with self.calling("enterEventMode"):
            self._fmu.enterEventMode()
        info = self.event_iteration()
        with self.calling("enterContinuousTimeMode"):
            self._fmu.enterContinuousTimeMode()
        return EventInfo(info.terminate or terminate, info.next_time, info.values_changed)

    def do_step(self, t: float, h: float) -> bool:
        """doStep(t, h) (co-simulation); returns whether the FMU asks to terminate."""
        from fmpy.fmi1 import FMICallException

        self._check_open()
        try:
            if self.v3:
                _, terminate, _, _ = self._fmu.doStep(currentCommunicationPoint=t, communicationStepSize=h)
                return bool(terminate)
            self._fmu.doStep(currentCommunicationPoint=t, communicationStepSize=h)
            return False
        except FMICallException as exc:
            if not self.v3 and exc.status == 2:  # fmi2Discard: did it terminate?
                from fmpy.fmi2 import fmi2Terminated

                try:
                    if self._fmu.getBooleanStatus(fmi2Terminated):
                        return True
                except Exception:  # noqa: BLE001
                    pass
            raise self.error(f"doStep({t:.12g}, {h:.6g})", exc.status) from exc

    def get_fmu_state(self) -> Any:
        """getFMUState (needs canGetAndSetFMUstate)."""
        with self.calling("getFMUState"):
            return self._fmu.getFMUState()

    def set_fmu_state(self, state: Any) -> None:
        """setFMUState."""
        with self.calling("setFMUState"):
            self._fmu.setFMUState(state)

    def free_fmu_state(self, state: Any) -> None:
        """freeFMUState."""
        with self.calling("freeFMUState"):
            self._fmu.freeFMUState(state)

    @property
    def raw(self) -> Any:
        """The underlying fmpy object (FMU2Model, FMU2Slave, FMU3Model or FMU3Slave)."""
        self._check_open()
        return self._fmu

    def free(self) -> None:
        """Terminate, free the instance and unload the library (idempotent; errors ignored)."""
        if self.closed:
            return
        self.closed = True

        def closed(*args: Any) -> int:
            raise FMUError(f"{self.fmu.path.name}: the FMU instance {self.name!r} has been closed")

        # the library is about to be unloaded: its function pointers must never be called again
        for attr in ("_f_set_reals", "_f_get_reals", "_f_set_time", "_f_set_x", "_f_get_x", "_f_get_dx", "_f_get_z"):
            if hasattr(self, attr):
                setattr(self, attr, closed)
        fmu = self._fmu
        try:
            if self.instantiated:
                try:
                    fmu.terminate()
                except Exception:  # noqa: BLE001 - terminating a failed instance may fail
                    pass
                fmu.freeInstance()  # fmpy also unloads the library here
            else:
                fmu.freeLibrary()
        except Exception:  # noqa: BLE001 - nothing useful to do on a failing free
            pass
        _FMI2_SINKS.pop(self._key, None)
