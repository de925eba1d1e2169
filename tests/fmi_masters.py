"""Small co-simulation masters written on fmpy's low-level FMI calls (not balsi's master).

They exist to check the FMUs under the schedules other hosts use:

- ``"jacobi"``: at every communication point read the outputs of every unit, then set
  every connected input from those values, then step every unit (all units see the
  others' outputs of the same instant, computed from the inputs of the previous step;
  libcosim's fixed-step algorithm behaves the same way);
- ``("gauss-seidel", order)``: the units in ``order``, one after the other: set the
  unit's inputs from the latest outputs of its sources, step it (a unit after its
  source sees the source's outputs at the end of the step).

Inputs are held over a step (zero-order hold), as FMI co-simulation prescribes.
"""

from __future__ import annotations

import math
import shutil
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from fmpy import extract, read_model_description
from fmpy.fmi2 import FMU2Slave
from fmpy.fmi3 import FMU3Slave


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

    def outputs(self) -> list[str]:
        return [v.name for v in self.md.modelVariables if v.causality == "output"]

    def inputs(self) -> list[str]:
        return [v.name for v in self.md.modelVariables if v.causality == "input"]

    def _set(self, name: str, value: Any) -> None:
        v = self.vars[name]
        kind = v.type
        if kind == "Boolean":
            self.fmu.setBoolean([v.valueReference], [bool(value)])
        elif kind in ("Real", "Float64"):
            (self.fmu.setFloat64 if self.v3 else self.fmu.setReal)([v.valueReference], [float(value)])
        else:
            (self.fmu.setInt32 if self.v3 else self.fmu.setInteger)([v.valueReference], [int(value)])

    def get(self, names: Sequence[str]) -> list[float]:
        out = []
        for n in names:
            v = self.vars[n]
            if v.type in ("Real", "Float64"):
                out.append((self.fmu.getFloat64 if self.v3 else self.fmu.getReal)([v.valueReference])[0])
            elif v.type == "Boolean":
                out.append(float(self.fmu.getBoolean([v.valueReference])[0]))
            else:
                out.append(float((self.fmu.getInt32 if self.v3 else self.fmu.getInteger)([v.valueReference])[0]))
        return out

    def set_inputs(self, values: Mapping[str, float]) -> None:
        for n, x in values.items():
            self._set(n, x)

    def initialize(self, t0: float, stop: float, start: Mapping[str, Any]) -> None:
        self.fmu.instantiate()
        if self.v3:
            for n, x in start.items():
                self._set(n, x)
            self.fmu.enterInitializationMode(startTime=t0, stopTime=stop)
        else:
            self.fmu.setupExperiment(startTime=t0, stopTime=stop)
            for n, x in start.items():
                self._set(n, x)
            self.fmu.enterInitializationMode()
        self.fmu.exitInitializationMode()

    def step(self, t: float, h: float) -> bool:
        if self.v3:
            return bool(self.fmu.doStep(currentCommunicationPoint=t, communicationStepSize=h)[1])
        self.fmu.doStep(currentCommunicationPoint=t, communicationStepSize=h)
        return False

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


def run(units: Mapping[str, Any], connections: Sequence[tuple[str, str]], schedule: Any, h: float, stop: float,
        start: Mapping[str, Mapping[str, Any]] | None = None) -> MasterResult:
    """Run the connected FMUs to ``stop`` with step ``h``; record every output at each point.

    ``schedule`` is ``"jacobi"`` or ``("gauss-seidel", [unit, ...])``. The recorded
    value at t_k is the output after the step that ended at t_k (before new inputs).
    """
    start = start or {}
    inst = {}
    try:
        for name, path in units.items():
            inst[name] = Unit(path, name)
        sources: dict[str, list[tuple[str, str, str]]] = {u: [] for u in units}
        for src, dst in connections:
            su, sv = src.split(".", 1)
            du, dv = dst.split(".", 1)
            sources[du].append((su, sv, dv))
        for name, u in inst.items():
            u.initialize(0.0, stop, start.get(name, {}))
        names = {u: inst[u].outputs() for u in units}
        n = int(round(stop / h))
        record = {u: [inst[u].get(names[u])] for u in units}
        for k in range(n):
            t = k * h
            if schedule == "jacobi":
                current = {u: dict(zip(names[u], inst[u].get(names[u]))) for u in units}
                for u in units:
                    inst[u].set_inputs({dv: current[su][sv] for su, sv, dv in sources[u]})
                for u in units:
                    if inst[u].step(t, h):
                        raise RuntimeError(f"{u} asked to terminate at {t}")
            else:
                _, order = schedule
                for u in order:
                    inst[u].set_inputs({dv: inst[su].get([sv])[0] for su, sv, dv in sources[u]})
                    if inst[u].step(t, h):
                        raise RuntimeError(f"{u} asked to terminate at {t}")
            for u in units:
                record[u].append(inst[u].get(names[u]))
        signals = {}
        for u in units:
            data = np.array(record[u])
            for j, nm in enumerate(names[u]):
                signals[f"{u}.{nm}"] = data[:, j]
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
