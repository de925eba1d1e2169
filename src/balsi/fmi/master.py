"""A plain co-simulation master for connected FMUs (fmpy underneath, no balsi blocks).

At every communication point t_k = t0 + k h the units are visited in the given
order (Gauss–Seidel): each gets its connected inputs from the current outputs of
their sources, so a unit placed after its sources sees their outputs for the
inputs already set at t_k. Then every unit does ``doStep(t_k, h)``. Inputs are held
over the step (zero-order hold). For a controller FMU and a plant FMU, list the
controller first: it reads the plant's outputs at t_k and its torque is then set
into the plant for [t_k, t_k + h].
"""

from __future__ import annotations

import math
import os
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from ..core.checks import as_positive_scalar, reject_unknown
from ..core.errors import InvalidArgumentError
from .instance import FMUInstance, numeric_variables, real_variables
from .safety import extract_fmu
from .ssp import check_step_fits

__all__ = ["cosimulate", "CosimulationResult", "connect_by_name"]


@dataclass
class CosimulationResult:
    """Recorded signals of :func:`cosimulate`.

    Parameters
    ----------
    time : ndarray
        The communication points t0, t0 + h, ..., t_end.
    signals : dict
        ``{"unit.variable": ndarray}``: every numeric output of every unit (as float) at each time,
        after the inputs of that time were set.
    stop_reason : str or None
        Why the run ended before ``stop_time`` (a unit asked to terminate); None if it did not.
        The recorded signals then end at the last communication point reached.

    Examples
    --------
    >>> res = CosimulationResult(np.array([0.0, 0.1]), {"arm.q1": np.array([0.0, 0.01])})
    >>> res["arm.q1"][-1]
    np.float64(0.01)
    """

    time: np.ndarray
    signals: dict[str, np.ndarray] = field(default_factory=dict)
    stop_reason: str | None = None

    def __getitem__(self, key: str) -> np.ndarray:
        try:
            return self.signals[key]
        except KeyError:
            raise InvalidArgumentError(f"no recorded signal {key!r}; recorded: {sorted(self.signals)}") from None


def connect_by_name(outputs: Mapping[str, Sequence[str]], inputs: Mapping[str, Sequence[str]]) -> list[tuple[str, str]]:
    """Connect every input to the output of the same name of another unit.

    Parameters
    ----------
    outputs, inputs : mapping
        ``{unit: [variable names]}``.

    Raises
    ------
    InvalidArgumentError
        If an input name is an output of more than one other unit.

    Examples
    --------
    >>> connect_by_name({"c": ["tau1"], "p": ["q1"]}, {"c": ["q1", "q1_des"], "p": ["tau1"]})
    [('p.q1', 'c.q1'), ('c.tau1', 'p.tau1')]
    """
    out = []
    for unit, names in inputs.items():
        for name in names:
            sources = [u for u, outs in outputs.items() if u != unit and name in outs]
            if len(sources) > 1:
                raise InvalidArgumentError(f"input {unit}.{name} matches outputs of {sources}; connect it explicitly")
            if sources:
                out.append((f"{sources[0]}.{name}", f"{unit}.{name}"))
    return out


def _split(ref: str, units: Mapping[str, Any]) -> tuple[str, str]:
    unit, sep, name = ref.partition(".")
    if not sep or unit not in units:
        raise InvalidArgumentError(f"connection end {ref!r} must be 'unit.variable' with unit in {list(units)}")
    return unit, name


def cosimulate(
    units: Mapping[str, str | os.PathLike[str]],
    stop_time: float,
    step: float,
    *,
    connections: Sequence[tuple[str, str]] | None = None,
    start_values: Mapping[str, Mapping[str, Any]] | None = None,
    start_time: float = 0.0,
    workdir: str | os.PathLike[str] | None = None,
    **kwargs: Any,
) -> CosimulationResult:
    """Co-simulate FMUs connected output-to-input with a fixed communication step.

    Parameters
    ----------
    units : mapping
        ``{unit name: FMU path}``, in the Gauss–Seidel order (see the module docstring).
    stop_time : float
        End time.
    step : float
        Communication step h.
    connections : sequence of (str, str), optional
        ``("unit.output", "unit.input")`` pairs; default :func:`connect_by_name`.
    start_values : mapping, optional
        ``{unit: {variable: value}}`` set before initialisation.
    start_time : float
        t0.
    workdir : path-like, optional
        Where the FMUs are unpacked.

    Returns
    -------
    CosimulationResult

    Raises
    ------
    FMUError
        For an unsafe or failing FMU (every instance is freed and every folder removed).
    InvalidArgumentError
        For bad connections, times or start values.

    Examples
    --------
    >>> res = cosimulate({"controller": "BaLSIController-fmi2.fmu", "arm": "TwoLinkArm-fmi2.fmu"},
    ...                  20.0, 1e-3, start_values={"arm": {"q2": 0.5}})  # doctest: +SKIP
    >>> res["controller.a1_hat"][-1]  # doctest: +SKIP
    3.34
    """
    reject_unknown(kwargs, "cosimulate")
    step = as_positive_scalar(step, "step")
    start_time = float(start_time)
    if not (math.isfinite(start_time) and float(stop_time) > start_time):
        raise InvalidArgumentError(f"need finite start_time < stop_time, got {start_time!r}, {stop_time!r}")
    if not units:
        raise InvalidArgumentError("units must name at least one FMU")
    start_values = dict(start_values or {})
    unknown = set(start_values) - set(units)
    if unknown:
        raise InvalidArgumentError(f"start_values for unknown units {sorted(unknown)}")
    n_steps = check_step_fits(step, start_time, float(stop_time))
    extracted, instances = [], {}
    try:
        for name, path in units.items():
            fmu = extract_fmu(path, "cs", workdir=workdir)
            extracted.append(fmu)
            instances[name] = FMUInstance(fmu, name)
        outs = {u: [v.name for v in numeric_variables(i.md, "output")[0]] for u, i in instances.items()}
        ins = {u: [v.name for v in real_variables(i.md, "input")[0]] for u, i in instances.items()}
        pairs = connect_by_name(outs, ins) if connections is None else list(connections)
        wiring: dict[str, list[tuple[str, str, str]]] = {u: [] for u in units}
        for src, dst in pairs:
            su, sn = _split(src, units)
            du, dn = _split(dst, units)
            if sn not in outs[su]:
                raise InvalidArgumentError(f"{src} is not an output of {su}")
            if dn not in ins[du]:
                raise InvalidArgumentError(f"{dst} is not a real input of {du}")
            wiring[du].append((dn, su, sn))
        in_ch = {u: instances[u].channel([d for d, _, _ in wiring[u]]) for u in units}
        src_of = {u: [(s, n) for _, s, n in wiring[u]] for u in units}
        out_ch = {u: instances[u].outputs(outs[u]) for u in units}
        for u, inst in instances.items():
            values = dict(start_values.get(u, {}))
            missing = [n for n in values if n not in inst.variables]
            if missing:
                raise InvalidArgumentError(f"start_values[{u!r}]: no variables {missing}")
            inst.initialize(start_time, values, None, None)
        times = start_time + step * np.arange(n_steps + 1)
        record: dict[str, list[np.ndarray]] = {u: [] for u in units}
        current: dict[str, np.ndarray] = {u: out_ch[u].get() for u in units}
        index = {u: {n: k for k, n in enumerate(outs[u])} for u in units}
        stop_reason = None
        for k, t in enumerate(times):
            for u in units:  # Gauss-Seidel: set inputs from the latest outputs, re-read outputs
                if src_of[u]:
                    in_ch[u].set([current[s][index[s][n]] for s, n in src_of[u]])
                current[u] = out_ch[u].get()
                record[u].append(current[u])
            if k == n_steps:
                break
            for u, inst in instances.items():
                if inst.do_step(float(t), step):
                    stop_reason = f"unit {u}: " + inst.termination_reason(float(t))
            if stop_reason is not None:
                times = times[: k + 1]
                break
            for u in units:
                current[u] = out_ch[u].get()
        signals = {}
        for u in units:
            data = np.array(record[u]).reshape(len(times), len(outs[u]))
            for j, n in enumerate(outs[u]):
                signals[f"{u}.{n}"] = data[:, j].copy()
        return CosimulationResult(times, signals, stop_reason)
    finally:
        for inst in instances.values():
            inst.free()
        for fmu in extracted:
            fmu.cleanup()
