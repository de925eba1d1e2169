"""Compile a study's diagram shape once, in the parent, when the study repays it.

A study's runs share one diagram shape. On the compiled backend each new shape costs one numba
compilation (seconds to a minute of CPU, then cached on disk for every later process). Before
a study's workers start, :func:`plan_backend` decides where its runs go:

- the scenario asks for the Python path: nothing to do;
- the shape is compiled on this machine already, or cannot run compiled: the runs' own
  ``auto`` choice stands (compiled, resp. Python);
- ``backend = "compiled"`` and the shape is new: it is compiled here, once, so the workers load
  it from the disk cache instead of each compiling it at the same moment;
- ``auto`` (the study default) and the shape is new: the first run is simulated here on the
  Python path, which gives its cost t; the shape is compiled here only if the runs still to do
  repay the expected compile time C (:func:`~balsi.hybrid.compiled.ledger.compile_estimate`, in
  CPU seconds, times the first run's wall/CPU ratio on a loaded machine):
  ``remaining × t × (1 − 1/EXPECTED_SPEEDUP) / workers > C``. Otherwise the runs stay on the
  Python path (the shape stays new).

Every decision is said on the progress stream, the compilation with its expected time and the
folder it is cached in.
"""

from __future__ import annotations

import dataclasses
import time
from collections.abc import Callable, Sequence
from typing import Any

from .design import RunSpec
from .study import STUDY_BACKEND, ScenarioTask

__all__ = ["plan_backend", "EXPECTED_SPEEDUP", "Plan"]

#: How many times faster than the Python path a compiled run is assumed to be when deciding
#: whether compiling pays (measured warm: 8–12× on the paper case, about 5× on the pendulum).
EXPECTED_SPEEDUP = 5.0


@dataclasses.dataclass
class Plan:
    """What :func:`plan_backend` did: the rows it computed itself, and why.

    Parameters
    ----------
    rows : list of dict
        Rows of runs simulated here (the measured first run), to be recorded with the others.
    done : set of int
        Their ``run_id``.
    note : str
        The decision, as said on the progress stream ("" when there was nothing to decide).
    task : callable or None
        The task the runs take instead of the study's (one that stays on the Python path), if any.
    """

    rows: list[dict[str, Any]] = dataclasses.field(default_factory=list)
    done: set[int] = dataclasses.field(default_factory=set)
    note: str = ""
    task: Any = None


def _compile(task: ScenarioTask, spec: RunSpec, say: Callable[[str], None], estimate: float, cache: str) -> None:
    from ..hybrid.simulator import simulate

    say(f"compiling the loop for this shape once (~{estimate:.0f} s, cached in {cache})")
    t0 = time.perf_counter()
    try:
        simulate(task.scenario_of(spec).build(), backend="compiled")  # compiles every function the runs call
    except Exception as exc:  # noqa: BLE001 - each run then reports its own failure, as data
        say(f"compiling stopped with {type(exc).__name__}: {exc}")
        return
    say(f"compiled in {time.perf_counter() - t0:.1f} s; the runs load it from the cache")


def plan_backend(task: Any, specs: Sequence[RunSpec], workers: int, say: Callable[[str], None]) -> Plan:
    """Decide (and prepare) the backend of a study's runs before its workers start (module docstring).

    Parameters
    ----------
    task : callable
        The study's task; only a :class:`~balsi.analysis.study.ScenarioTask` is planned.
    specs : sequence of RunSpec
        The runs still to do.
    workers : int
        How many run at the same time.
    say : callable
        Writes one line on the progress stream.

    Returns
    -------
    Plan
    """
    if not isinstance(task, ScenarioTask) or not specs:
        return Plan()
    from ..hybrid.simulator import readiness_of

    scenario = task.scenario
    backend = scenario.simulation.backend or STUDY_BACKEND
    if backend == "python":
        return Plan()
    try:
        ready = readiness_of(task.scenario_of(specs[0]).build())
    except Exception:  # noqa: BLE001 - the run itself reports what is wrong with its case
        return Plan()
    if not ready.compilable or ready.compiled:
        return Plan()
    if backend == "compiled":
        _compile(task, specs[0], say, ready.estimate, ready.cache)
        return Plan(note="compiled ahead")
    t0, c0 = time.perf_counter(), time.process_time()
    row = dataclasses.replace(task, backend="python")(specs[0])
    cost, cpu = time.perf_counter() - t0, time.process_time() - c0
    remaining = len(specs) - 1
    saved = remaining * cost * (1.0 - 1.0 / EXPECTED_SPEEDUP) / max(workers, 1)
    # The estimate is of CPU seconds, the saving of wall-clock ones: on a loaded machine the compile's
    # wall time grows as the run's did, by the run's wall/CPU ratio.
    load = max(1.0, cost / cpu) if cpu > 0 else 1.0
    expected = ready.estimate * load
    plan = Plan([row], {specs[0].run_id})
    if remaining and saved > expected:
        plan.note = (f"compiling pays: {remaining} runs of ~{cost:.2f} s on {workers} workers save ~{saved:.0f} s, "
                     f"compiling takes ~{expected:.0f} s ({ready.basis})")
        say(plan.note)
        _compile(task, specs[min(1, remaining)], say, expected, ready.cache)
    else:
        plan.note = (f"running on the Python path: this loop shape is not compiled on this machine yet, and "
                     f"compiling it (~{expected:.0f} s) would cost more than the {remaining} runs left of "
                     f"~{cost:.2f} s save (~{saved:.1f} s on {workers} workers)")
        say(plan.note)
    return plan
