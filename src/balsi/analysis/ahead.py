"""Plan a study's runs before they spread out: which backend, and in this process or on workers.

A study's runs share one diagram shape. On the compiled backend a process pays a fixed price
before its first run of a shape: numba and the kernel modules are imported and the cached
module is loaded (:data:`MODULE_LOAD_SECONDS`), and a shape new to this machine is compiled
first (seconds to minutes of CPU, then cached on disk for every later process). A worker
process pays its own start too (:data:`WORKER_START_SECONDS`). For a handful of short runs
these prices exceed the runs themselves, so :func:`plan_backend` measures before it decides:

1. The parent simulates the first run itself, on the Python path (``backend = "auto"``, the
   study default, or ``"python"``), which gives the cost ``t`` of a run; with
   ``backend = "compiled"`` the first run compiles a new shape here, once, never in each
   worker, and a second run gives ``t``.
2. ``auto`` chooses by the expected work of the ``r`` runs left:

   - when even a compiled shape would not repay loading it,
     ``r × t × (1 − 1/EXPECTED_SPEEDUP) ≤ MODULE_LOAD_SECONDS``, the runs stay on the Python
     path (nothing about the compiled backend is even looked up);
   - a shape compiled on this machine already runs compiled;
   - a new shape is compiled only if the runs left repay the expected compile time ``C``
     (:func:`~balsi.hybrid.compiled.ledger.compile_estimate`):
     ``r × t × (1 − 1/EXPECTED_SPEEDUP) / workers > C`` (when no shape of its number of states is
     compiled here and ``C`` is too large, this is known before numba is imported or the fused code
     generated, which costs about half a second). It is compiled in a background process
     (:class:`~balsi.analysis.background.BackgroundCompile`) while the runs go on on the Python
     path; the runs that start after the module is on disk run compiled;
   - else (or when the shape cannot run compiled) the runs stay on the Python path.

3. When the number of workers was left to balsi (``workers=None``), the runs left go on in
   this process unless workers finish them sooner:
   ``r × t > WORKER_START + r × t / workers`` (plus the module load where the runs are compiled).

All prices are CPU seconds, scaled by the first run's wall/CPU ratio on a loaded machine. Every
decision is said on the progress stream, a compilation with its expected time and the folder it
is cached in.
"""

from __future__ import annotations

import dataclasses
import math
import time
from collections.abc import Callable, Sequence
from typing import Any

from .background import BackgroundCompile
from .design import RunSpec
from .study import STUDY_BACKEND, ScenarioTask

__all__ = ["plan_backend", "EXPECTED_SPEEDUP", "MODULE_LOAD_SECONDS", "WORKER_START_SECONDS", "Plan"]

#: How many times faster than the Python path a compiled run is assumed to be when deciding
#: whether compiling pays (measured warm: 8–12× on the paper case, about 5× on the pendulum).
EXPECTED_SPEEDUP = 5.0
#: CPU seconds a process spends before its first run of a shape that is compiled on this machine:
#: importing numba and the kernel modules and loading the cached module (measured 0.8–1.2 s for the
#: pendulum and three-link with ``benchmarks/bench_warm.py``).
MODULE_LOAD_SECONDS = 1.0
#: CPU seconds of starting one worker process: a fresh interpreter importing balsi, SciPy and
#: python-control (measured 2.9–3.4 s with ``benchmarks/bench_warm.py``).
WORKER_START_SECONDS = 3.0

Say = Callable[[str], None]


@dataclasses.dataclass
class Plan:
    """What :func:`plan_backend` decided, and the rows it computed itself.

    Parameters
    ----------
    rows : list of dict
        Rows of runs simulated here (the measured ones), to be recorded with the others.
    done : set of int
        Their ``run_id``.
    note : str
        The backend decision, as said on the progress stream ("" when there was nothing to decide).
    task : callable or None
        The task the remaining runs take instead of the study's (one pinned to the Python path), if any.
    in_process : bool
        The remaining runs go on in this process (starting workers does not pay).
    pace : float
        Expected wall-clock seconds of one remaining run in one process (NaN: not measured).
    startup : float
        Expected wall-clock seconds before workers (when the runs go to workers) finish their first runs:
        their start, and loading compiled code where the runs are compiled.
    compiler : BackgroundCompile or None
        The compilation running in the background; once it is done the runs take ``after``.
    after : callable or None
        The task of the runs that start after ``compiler`` is done.
    """

    rows: list[dict[str, Any]] = dataclasses.field(default_factory=list)
    done: set[int] = dataclasses.field(default_factory=set)
    note: str = ""
    task: Any = None
    in_process: bool = False
    pace: float = math.nan
    startup: float = 0.0
    compiler: BackgroundCompile | None = None
    after: Any = None

    def add(self, row: dict[str, Any], spec: RunSpec) -> None:
        """Keep a row simulated here."""
        self.rows.append(row)
        self.done.add(spec.run_id)

    def task_now(self, study_task: Any, say: Say) -> Any:
        """The task of the next run to start: the compiled one once the background compile is done."""
        if self.compiler is not None and self.compiler.finished:
            say(self.compiler.outcome())
            if self.compiler.poll():
                self.task = self.after
            self.compiler.stop()
            self.compiler = None
        return study_task if self.task is None else self.task

    def finish(self, say: Say) -> None:
        """Stop a background compile that the runs outlasted (the shape then stays new)."""
        if self.compiler is None:
            return
        if self.compiler.finished:
            say(self.compiler.outcome().split(";")[0])
        else:
            say("the runs finished before the background compile; it was stopped (the shape stays new here)")
        self.compiler.stop()
        self.compiler = None


def _measure(task: Any, spec: RunSpec) -> tuple[dict[str, Any], float, float]:
    """Run ``spec`` here: its row, its wall-clock seconds, and the machine's wall/CPU ratio (≥ 1)."""
    t0, c0 = time.perf_counter(), time.process_time()
    row = task(spec)
    wall, cpu = time.perf_counter() - t0, time.process_time() - c0
    return row, wall, max(1.0, wall / cpu) if cpu > 0 else 1.0


def _new_and_not_worth_it(task: ScenarioTask, spec: RunSpec, saved: float, load: float) -> str:
    """Why a shape is new here and compiling it cannot pay, found without importing numba or
    generating the fused code: no shape of its number of states is compiled on this machine, and the
    estimate for that many states exceeds ``saved`` (else "": ask :func:`_readiness`)."""
    from ..core.kernels import kernel_cache_dir
    from ..hybrid.compiled import ledger
    from ..hybrid.routing import FlatDiagram

    try:
        nx = FlatDiagram(task.scenario_of(spec).build().system).nx
    except Exception:  # noqa: BLE001 - the run itself reports what is wrong with its case
        return ""
    folder = kernel_cache_dir()
    for path in folder.glob(f"*{ledger.RECORD_SUFFIX}") if folder.is_dir() else ():
        record = ledger.record_of(path.name[: -len(ledger.RECORD_SUFFIX)])
        if record is not None and record.get("nx") == nx:
            return ""  # a shape of this size is compiled here: it may be this one
    estimate, _ = ledger.compile_estimate(nx)
    return f"{estimate * load:.0f}" if estimate * load >= saved else ""


def _readiness(task: ScenarioTask, spec: RunSpec) -> Any:
    from ..hybrid.simulator import readiness_of

    try:
        return readiness_of(task.scenario_of(spec).build())
    except Exception:  # noqa: BLE001 - the run itself reports what is wrong with its case
        return None


def _choose_auto(task: ScenarioTask, specs: Sequence[RunSpec], workers: int, say: Say, plan: Plan,
                 cost: float, load: float) -> bool:
    """``auto``'s choice for the runs left after the measured first one; True if they run compiled."""
    python = dataclasses.replace(task, backend="python")
    plan.task = python
    left = len(specs) - len(plan.done)
    gain = left * cost * (1.0 - 1.0 / EXPECTED_SPEEDUP)
    if gain <= MODULE_LOAD_SECONDS * load:
        plan.note = (f"running on the Python path: the {left} runs left of ~{cost:.2f} s would save less than "
                     f"loading the compiled code costs (~{MODULE_LOAD_SECONDS * load:.1f} s)")
        return False
    saved = gain / max(workers, 1)
    expected_new = _new_and_not_worth_it(task, specs[0], saved, load)
    if expected_new:
        plan.note = _stay_new(expected_new, left, cost, saved, workers)
        return False
    ready = _readiness(task, specs[0])
    if ready is None or not ready.compilable:
        plan.task = None  # each run says why it cannot run compiled
        return False
    if ready.compiled:
        plan.task = None  # auto: compiled, the shape is on disk
        plan.note = f"running compiled: this loop shape is compiled on this machine ({ready.module})"
        return True
    from ..hybrid.backends import compile_notice

    expected = ready.estimate * load
    if saved > expected:
        plan.note = (f"compiling pays: {left} runs of ~{cost:.2f} s on {workers} workers save ~{saved:.0f} s, "
                     f"compiling takes ~{expected:.0f} s ({ready.basis}); "
                     + compile_notice(ready, expected) + " in a background process, the runs go on on the "
                     "Python path meanwhile")
        try:
            plan.compiler = BackgroundCompile(task, specs[0], ready.module)  # the shape readiness looked at
        except Exception as exc:  # noqa: BLE001 - e.g. a main script read from stdin cannot be spawned
            plan.note += f"; it could not start ({type(exc).__name__}: {exc}), so the runs stay on the Python path"
        else:
            plan.after = task
    else:
        plan.note = _stay_new(f"{expected:.0f}", left, cost, saved, workers)
    return False


def _stay_new(expected: str, left: int, cost: float, saved: float, workers: int) -> str:
    return (f"running on the Python path: this loop shape is not compiled on this machine yet, and compiling it "
            f"(~{expected} s) would cost more than the {left} runs left of ~{cost:.2f} s save "
            f"(~{saved:.1f} s on {workers} workers)")


def _place(plan: Plan, left: int, workers: int, load_here: bool, load_there: bool, load: float) -> None:
    """Run the ``left`` runs here when workers would not finish them sooner (rule 3); ``load_here``,
    ``load_there``: whether this process, resp. each worker, still has to load compiled code."""
    if left <= 0 or workers <= 1:
        plan.in_process = left > 0
        return
    module = MODULE_LOAD_SECONDS * load
    here = left * plan.pace + (module if load_here else 0.0)
    startup = WORKER_START_SECONDS * load + (module if load_there else 0.0)
    plan.in_process = here <= startup + left * plan.pace / workers
    plan.startup = 0.0 if plan.in_process else startup


def plan_backend(task: Any, specs: Sequence[RunSpec], workers: int, say: Say, flexible: bool = False) -> Plan:
    """Decide (and prepare) the backend and the place of a study's runs (module docstring).

    Parameters
    ----------
    task : callable
        The study's task; only a :class:`~balsi.analysis.study.ScenarioTask` is planned.
    specs : sequence of RunSpec
        The runs still to do.
    workers : int
        How many run at the same time on the study's executor.
    say : callable
        Writes one line on the progress stream.
    flexible : bool
        The number of workers was left to balsi: the runs may go on in this process instead.

    Returns
    -------
    Plan
    """
    if not isinstance(task, ScenarioTask) or not specs:
        return Plan()
    from ..hybrid.backends import compile_notices

    backend = task.backend or task.scenario.simulation.backend or STUDY_BACKEND
    plan = Plan()
    compiled = backend == "compiled"
    if compiled:
        with compile_notices(say):  # a new shape is compiled here by the first run, once
            row, cost, load = _measure(task, specs[0])
        plan.add(row, specs[0])
        if len(specs) > 1:  # the first run paid the load (and any compile): the second one is the pace
            row, cost, load = _measure(task, specs[1])
            plan.add(row, specs[1])
    else:
        row, cost, load = _measure(dataclasses.replace(task, backend="python"), specs[0])
        plan.add(row, specs[0])
        if backend == "auto":
            compiled = _choose_auto(task, specs, workers, say, plan, cost, load)
            if plan.note:
                say(plan.note)
    chose = compiled and backend == "auto"  # the runs left go compiled, and this process has not loaded it
    plan.pace = cost / EXPECTED_SPEEDUP if chose else cost
    if flexible:
        _place(plan, len(specs) - len(plan.done), workers, chose, compiled, load)
    return plan
