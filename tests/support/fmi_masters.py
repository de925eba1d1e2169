"""Small co-simulation masters written on fmpy's low-level FMI calls (not balsi's master).

They exist to check the FMUs under the schedules other hosts use:

- ``"jacobi"``: at every communication point read the outputs of every unit, then set
  every connected input from those values, then step every unit (all units see the
  others' outputs of the same instant, computed from the inputs of the previous step;
  libcosim's fixed-step algorithm behaves the same way);
- ``("gauss-seidel", order)``: the units in ``order``, one after the other: set the
  unit's inputs from the latest outputs of its sources, step it (a unit after its
  source sees the source's outputs at the end of the step).

Inputs are held over a step (zero-order hold), as FMI co-simulation prescribes. In
initialization mode the connected values are passed on twice (sources before sinks
whatever the order), as libcosim and other hosts do, so every unit starts from the
others' initial outputs.

The stepping loop is lean, for 200 000-step runs: the FMI functions are fmpy's ctypes
function pointers called directly (status checked here), with value-reference and value
arrays allocated once; per step it does only FMI calls and in-place numpy copies.
Connections carry Real (Float64) values; every Real and Integer (Int32) output is recorded.
"""

from __future__ import annotations

import ctypes
import math
import shutil
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from fmpy import extract, read_model_description
from fmpy.fmi2 import FMU2Slave
from fmpy.fmi3 import FMU3Slave

_REAL = ("Real", "Float64")
_INT = ("Integer", "Int32")
_WARNING = 1  # fmi2Warning == fmi3Warning; anything above is an error


_FMI2_LOGGING: Any = None


def fmi2_callbacks() -> Any:
    """FMI 2 callbacks whose logger lives as long as the process, registered with fmpy's proxy.

    fmpy's logging proxy (which formats the variadic message) calls one global logger: the last
    one registered. ``fmpy.simulate_fmu(logger=...)`` registers a logger that is freed when the
    call returns, so the next message of any FMU using fmpy's default callbacks would call freed
    memory (an intermittent segfault). Registering this one before each instantiation avoids it.
    """
    global _FMI2_LOGGING
    from fmpy import calloc, free
    from fmpy.fmi2 import (
        fmi2CallbackAllocateMemoryTYPE,
        fmi2CallbackFreeMemoryTYPE,
        fmi2CallbackFunctions,
        fmi2CallbackLoggerTYPE,
        printLogMessage,
    )
    from fmpy.logging import addLoggerProxy

    if _FMI2_LOGGING is None:
        _FMI2_LOGGING = (fmi2CallbackLoggerTYPE(printLogMessage), fmi2CallbackAllocateMemoryTYPE(calloc),
                         fmi2CallbackFreeMemoryTYPE(free))
    callbacks = fmi2CallbackFunctions()
    callbacks.logger, callbacks.allocateMemory, callbacks.freeMemory = _FMI2_LOGGING
    addLoggerProxy(ctypes.byref(callbacks))
    return callbacks


class FMIStepError(RuntimeError):
    """An FMI call of a unit returned an error status or asked to terminate."""


class Unit:
    """One co-simulation FMU instance driven through fmpy's FMU2Slave / FMU3Slave."""

    def __init__(self, path: Any, name: str) -> None:
        self.md = read_model_description(str(path))
        self.dir = extract(str(path))
        self.v3 = self.md.fmiVersion.startswith("3")
        cls = FMU3Slave if self.v3 else FMU2Slave
        self.fmu = cls(guid=self.md.guid, unzipDirectory=self.dir, modelIdentifier=self.md.coSimulation.modelIdentifier,
                       instanceName=name)
        self.vars = {v.name: v for v in self.md.modelVariables}
        self.name = name
        outs = [v for v in self.md.modelVariables if v.causality == "output"]
        self.real_names = [v.name for v in outs if v.type in _REAL]
        self.int_names = [v.name for v in outs if v.type in _INT]
        self._rvr = (ctypes.c_uint32 * len(self.real_names))(*[self.vars[n].valueReference for n in self.real_names])
        self._ivr = (ctypes.c_uint32 * len(self.int_names))(*[self.vars[n].valueReference for n in self.int_names])
        self._rbuf = (ctypes.c_double * len(self.real_names))()
        self._ibuf = (ctypes.c_int32 * len(self.int_names))()
        self.reals = np.ctypeslib.as_array(self._rbuf)  # views: the latest outputs read
        self.ints = np.ctypeslib.as_array(self._ibuf)
        self.inputs: list[tuple[Unit, np.ndarray, np.ndarray, Any, Any]] = []  # (source, src idx, dst view, vr, buf)

    def _set(self, name: str, value: Any) -> None:
        v = self.vars[name]
        if v.type == "Boolean":
            self.fmu.setBoolean([v.valueReference], [bool(value)])
        elif v.type in _REAL:
            (self.fmu.setFloat64 if self.v3 else self.fmu.setReal)([v.valueReference], [float(value)])
        else:
            (self.fmu.setInt32 if self.v3 else self.fmu.setInteger)([v.valueReference], [int(value)])

    def get(self, names: Sequence[str]) -> list[float]:
        """Values by name (fmpy's high-level calls: for single checks, not for the loop)."""
        out = []
        for n in names:
            v = self.vars[n]
            if v.type in _REAL:
                out.append((self.fmu.getFloat64 if self.v3 else self.fmu.getReal)([v.valueReference])[0])
            elif v.type == "Boolean":
                out.append(float(self.fmu.getBoolean([v.valueReference])[0]))
            else:
                out.append(float((self.fmu.getInt32 if self.v3 else self.fmu.getInteger)([v.valueReference])[0]))
        return out

    def set_inputs(self, values: Mapping[str, Any]) -> None:
        for n, x in values.items():
            self._set(n, x)

    def initialize(self, t0: float, stop: float, start: Mapping[str, Any]) -> None:
        """Instantiate and initialise this unit alone (no connections)."""
        _initialize({self.name: self}, stop, {self.name: start}, t0)

    def connect(self, source: Unit, pairs: Sequence[tuple[str, str]]) -> None:
        """Inputs ``dst`` of this unit fed from the Real outputs ``src`` of ``source``."""
        for src, dst in pairs:
            if self.vars[dst].type not in _REAL or source.vars[src].type not in _REAL:
                raise ValueError(f"only Real connections: {source.name}.{src} -> {self.name}.{dst}")
        vr = (ctypes.c_uint32 * len(pairs))(*[self.vars[d].valueReference for _, d in pairs])
        buf = (ctypes.c_double * len(pairs))()
        idx = np.array([source.real_names.index(s) for s, _ in pairs], dtype=np.intp)
        self.inputs.append((source, idx, np.ctypeslib.as_array(buf), vr, buf))

    def bind(self) -> None:
        """The raw FMI functions of the stepping loop (after instantiate)."""
        f, p = self.fmu._functions, "fmi3" if self.v3 else "fmi2"
        self._c = self.fmu.component
        self._get_real, self._set_real = f[p + ("GetFloat64" if self.v3 else "GetReal")], \
            f[p + ("SetFloat64" if self.v3 else "SetReal")]
        self._get_int, self._do_step = f[p + ("GetInt32" if self.v3 else "GetInteger")], f[p + "DoStep"]
        if self.v3:
            self._flags = [ctypes.c_bool() for _ in range(3)]
            self._last = ctypes.c_double()
            self._refs = [ctypes.byref(x) for x in self._flags] + [ctypes.byref(self._last)]

    def _check(self, status: int, what: str) -> None:
        if status > _WARNING:
            raise FMIStepError(f"{self.name}: {what} returned status {status}")

    def read(self) -> None:
        """Read every Real and Integer output into ``reals`` / ``ints``."""
        c, rvr, ivr, rbuf, ibuf = self._c, self._rvr, self._ivr, self._rbuf, self._ibuf
        if self.v3:
            status = max(self._get_real(c, rvr, len(rvr), rbuf, len(rbuf)),
                         self._get_int(c, ivr, len(ivr), ibuf, len(ibuf)))
        else:
            status = max(self._get_real(c, rvr, len(rvr), rbuf), self._get_int(c, ivr, len(ivr), ibuf))
        if status > _WARNING:
            self._check(status, "get")

    def write(self) -> None:
        """Set the connected inputs from the sources' latest outputs."""
        for source, idx, view, vr, buf in self.inputs:
            source.reals.take(idx, out=view)
            if self.v3:
                self._check(self._set_real(self._c, vr, len(vr), buf, len(buf)), "set")
            else:
                self._check(self._set_real(self._c, vr, len(vr), buf), "set")

    def step(self, t: float, h: float) -> None:
        if self.v3:
            self._check(self._do_step(self._c, t, h, True, *self._refs), "doStep")
            if self._flags[1].value:
                raise FMIStepError(f"{self.name} asked to terminate at {t}")
        else:
            self._check(self._do_step(self._c, t, h, 1), "doStep")

    def close(self) -> None:
        try:
            self.fmu.terminate()
            self.fmu.freeInstance()
        finally:
            shutil.rmtree(self.dir, ignore_errors=True)


@dataclass
class MasterResult:
    time: np.ndarray
    signals: dict[str, np.ndarray]

    def __getitem__(self, key: str) -> np.ndarray:
        return self.signals[key]


def _initialize(units: Mapping[str, Unit], stop: float, start: Mapping[str, Mapping[str, Any]],
                t0: float = 0.0) -> None:
    for name, u in units.items():
        if u.v3:
            u.fmu.instantiate()
        else:
            u.fmu.instantiate(callbacks=fmi2_callbacks())  # fmpy keeps it on the FMU object
        u.bind()
        if u.v3:
            for n, x in start.get(name, {}).items():
                u._set(n, x)
            u.fmu.enterInitializationMode(startTime=t0, stopTime=stop)
        else:
            u.fmu.setupExperiment(startTime=t0, stopTime=stop)
            for n, x in start.get(name, {}).items():
                u._set(n, x)
            u.fmu.enterInitializationMode()
    for _ in range(2):  # no algebraic loop between two units: two sweeps reach every sink
        for u in units.values():
            for source, *_ in u.inputs:
                source.read()
            u.write()
    for u in units.values():
        u.fmu.exitInitializationMode()


def run(units: Mapping[str, Any], connections: Sequence[tuple[str, str]], schedule: Any, h: float, stop: float,
        start: Mapping[str, Mapping[str, Any]] | None = None) -> MasterResult:
    """Run the connected FMUs to ``stop`` with step ``h``; record every output at each point.

    ``schedule`` is ``"jacobi"`` or ``("gauss-seidel", [unit, ...])``. The recorded
    value at t_k is the output after the step that ended at t_k (before new inputs).
    """
    start = start or {}
    inst: dict[str, Unit] = {}
    try:
        for name, path in units.items():
            inst[name] = Unit(path, name)
        pairs: dict[tuple[str, str], list[tuple[str, str]]] = {}
        for src, dst in connections:
            su, sv = src.split(".", 1)
            du, dv = dst.split(".", 1)
            pairs.setdefault((su, du), []).append((sv, dv))
        for (su, du), p in pairs.items():
            inst[du].connect(inst[su], p)
        _initialize(inst, stop, start)
        n = int(round(stop / h))
        order = list(inst.values()) if schedule == "jacobi" else [inst[u] for u in schedule[1]]
        rec_r = {u: np.empty((n + 1, len(inst[u].real_names))) for u in units}
        rec_i = {u: np.empty((n + 1, len(inst[u].int_names)), dtype=np.int64) for u in units}
        rows = [(inst[u], rec_r[u], rec_i[u]) for u in units]
        for u, rr, ri in rows:
            u.read()
            rr[0] = u.reals
            ri[0] = u.ints
        jacobi = schedule == "jacobi"
        for k in range(n):
            t = k * h
            if jacobi:  # the outputs read at the end of the previous step are this point's
                for u in order:
                    u.write()
                for u in order:
                    u.step(t, h)
                for u in order:
                    u.read()
            else:
                for u in order:
                    u.write()
                    u.step(t, h)
                    u.read()
            for u, rr, ri in rows:
                rr[k + 1] = u.reals
                ri[k + 1] = u.ints
        signals = {}
        for name, u in inst.items():
            for j, nm in enumerate(u.real_names):
                signals[f"{name}.{nm}"] = rec_r[name][:, j]
            for j, nm in enumerate(u.int_names):
                signals[f"{name}.{nm}"] = rec_i[name][:, j]
        return MasterResult(np.arange(n + 1) * h, signals)
    finally:
        for u in inst.values():
            u.close()


THETA = ("a1", "a2", "a3", "a4", "b1", "b2c", "b2s")
#: Connections of the closed loop, plant <-> controller (``tau_applied`` optional).
LOOP = [(f"arm.{n}", f"controller.{n}") for n in ("q1", "q2", "qd1", "qd2")] + \
       [(f"controller.{n}", f"arm.{n}") for n in ("tau1", "tau2")]
APPLIED = [(f"arm.tau{i}_applied", f"controller.tau{i}_applied") for i in (1, 2)]
SCHEDULES = {
    "jacobi": "jacobi",
    "gs-controller-first": ("gauss-seidel", ["controller", "arm"]),
    "gs-plant-first": ("gauss-seidel", ["arm", "controller"]),
}


def estimate_history(res: MasterResult) -> list[tuple[float, int, np.ndarray]]:
    """(time, kind, estimate after) of each identifier event of the controller."""
    n = res["controller.n_updates"]
    idx = np.flatnonzero(np.diff(n)) + 1
    return [(float(res["controller.last_update_time"][k]), int(res["controller.last_kind"][k]),
             np.array([res[f"controller.{p}_hat"][k] for p in THETA])) for k in idx]


def paper_start() -> dict[str, float]:
    return {"q1": 0.0, "q2": math.pi / 6, "qd1": -0.4, "qd2": -0.1}


def libcosim_paper_loop(controller_fmu: Any, arm_fmu: Any, h: float,
                        controller_flags: Mapping[str, bool] | None = None) -> tuple[Any, int, int, dict]:
    """The paper's closed loop in a libcosim execution with step ``h``, from the paper's start.

    Returns (execution, controller index, arm index, {index: {name: value reference}}), for
    the caller to add its observers to. ``controller_flags`` sets Boolean parameters of the
    controller FMU (``hold_compensation``, say).
    """
    from libcosimpy.CosimExecution import CosimExecution
    from libcosimpy.CosimLogging import CosimLogLevel, log_output_level
    from libcosimpy.CosimSlave import CosimLocalSlave

    log_output_level(CosimLogLevel.ERROR)
    ex = CosimExecution.from_step_size(int(round(h * 1e9)))
    c = ex.add_local_slave(CosimLocalSlave(fmu_path=str(controller_fmu), instance_name="controller"))
    a = ex.add_local_slave(CosimLocalSlave(fmu_path=str(arm_fmu), instance_name="arm"))
    vr = {i: {v.name.decode(): v.reference for v in ex.slave_variables(i)} for i in (c, a)}
    for src, dst in LOOP + APPLIED:
        (su, sn), (du, dn) = src.split("."), dst.split(".")
        si, di = (c if su == "controller" else a), (c if du == "controller" else a)
        ex.connect_real_variables(si, vr[si][sn], di, vr[di][dn])
    for n, x in paper_start().items():
        ex.real_initial_value(a, vr[a][n], x)
    for n, flag in (controller_flags or {}).items():
        ex.boolean_initial_value(c, vr[c][n], bool(flag))
    return ex, c, a, vr
