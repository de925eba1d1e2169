"""Parameter sweeps and Monte Carlo studies: run many cases, keep every row on disk.

:func:`evaluate` runs a list of :class:`~balsi.analysis.design.RunSpec` with a task
(:class:`~balsi.analysis.study.ScenarioTask`) on any executor
(:mod:`balsi.analysis.executors`) and returns the rows. :func:`run_sweep` runs a
:class:`~balsi.analysis.design.SweepDesign` over a base scenario, with the bookkeeping
of a long study in a folder:

- ``sweep.json``: the design and the scenario's digest, ``scenario.toml``: the base
  scenario; a resumed sweep must have the same scenario and design (``n`` may grow);
- ``runs.csv``: one row per run, appended as each run finishes (flush + fsync, see
  :class:`~balsi.analysis.table.RunTable`), so an interrupted sweep loses only the
  runs in flight; ``resume=True`` skips the runs already in the file (failed ones too,
  unless ``retry_failed``); at the end the file is rewritten sorted by ``run_id``, so a
  resumed sweep's table equals an uninterrupted one's;
- ``summary.json`` and the summary figures;
- ``.balsi-sweep-lock``: held (``flock``) while a sweep runs in the folder, so a second
  sweep on the same folder is refused instead of interleaving rows; the system releases
  it when the process ends, however it ends, so a killed sweep can be resumed at once;
- ``.balsi-manifest.json``: marks the folder as a sweep's (kind ``sweep``) and lists its
  files, so no other command replaces them unasked, and a sweep replaces no other
  command's result unless ``overwrite=True`` (``--overwrite``).

A failing run is a row with ``status = "failed"`` and its error; the sweep goes on. A run
the executor lost (a worker that died, a lost connection: the run's own code never
reported) is run again on a fresh pool, up to :data:`INFRA_RETRIES` times; if it is still
lost, its row has ``status = "lost"``, :attr:`SweepResult.n_lost` counts it, and
``resume=True`` runs it again without ``retry_failed``.
Before any run starts, every varied key and the ends of its distribution are checked
against the scenario (a bad key or value is an error naming the key), and the first
run's case is built. A table that cannot be trusted (not text, another scenario's
rows, a status other than ok/failed) is refused with
:class:`~balsi.analysis.table.CorruptTableError`.
"""

from __future__ import annotations

import contextlib
import fcntl
import functools
import json
import math
import os
import time
from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from ..core.checks import check_figure_size
from ..core.errors import InvalidArgumentError, OutputError, SizeLimitError
from ..core.files import (
    MANIFEST_NAME as FOLDER_MANIFEST,
)
from ..core.files import (
    atomic_write,
    atomic_write_text,
    check_no_foreign,
    check_result_kind,
    read_manifest,
    read_manifest_kind,
    write_manifest,
)
from .ahead import plan_backend
from .design import RunSpec, SweepDesign
from .executors import SerialExecutor, using_executor
from .jsonio import dumps
from .progress import Progress
from .study import STATUSES, ScenarioTask, row_columns
from .table import RunTable

__all__ = ["evaluate", "run_sweep", "summarise", "load_table", "failure_report", "SweepResult", "TABLE_NAME",
           "MANIFEST_NAME", "SCENARIO_NAME", "check_design", "check_sweep_size", "planned_runs", "MAX_SWEEP_RUNS",
           "INFRA_RETRIES", "LOST", "KIND", "LOCK_NAME"]

TABLE_NAME = "runs.csv"
MANIFEST_NAME = "sweep.json"
SUMMARY_NAME = "summary.json"
SCENARIO_NAME = "scenario.toml"
LOCK_NAME = ".balsi-sweep-lock"
#: The kind of result a sweep folder holds (its manifest's ``kind``).
KIND = "sweep"
#: Files of a sweep folder (with the figures its summary lists).
_SWEEP_FILES = (TABLE_NAME, MANIFEST_NAME, SUMMARY_NAME, SCENARIO_NAME, ".lock")
#: The format of a sweep folder (3: rows say which backend ran them).
_FORMAT = 3
#: The most runs one sweep may plan: every run's spec (about 0.3 kB) and, while the table is sorted at the end,
#: every row (about 5 kB as text cells) are held in memory; 200 000 rows take about 0.9 GiB.
MAX_SWEEP_RUNS = 200_000
#: How many times a run the executor lost (a dead worker) is run again on a fresh pool.
INFRA_RETRIES = 2
#: Status of a row whose run the executor lost even after :data:`INFRA_RETRIES` retries.
LOST = "lost"

Task = Callable[[RunSpec], dict[str, Any]]
#: What a worker imports to run a scenario task (started ahead, see :meth:`Executor.start`).
_WORKER_MODULES = ("balsi.analysis.study", "balsi.hybrid.simulator", "balsi.scenario")


def _failed_row(task: Task, spec: RunSpec, exc: BaseException) -> dict[str, Any]:
    make = getattr(task, "failed_row", None)
    if make is not None:
        try:
            return make(spec, exc)
        except Exception:  # noqa: BLE001 - the error message is what matters here
            pass
    return {"run_id": spec.run_id, "status": "failed", "error": f"{type(exc).__name__}: {exc}"}


def _lost_row(task: Task, spec: RunSpec, exc: BaseException, attempts: int) -> dict[str, Any]:
    row = _failed_row(task, spec, exc)
    row["status"] = LOST
    row["error"] = (f"lost by the executor after {attempts} attempts (not the run's own failure): "
                    f"{type(exc).__name__}: {exc}")
    return row


def _run_chunk(task: Task, specs: Sequence[RunSpec]) -> list[dict[str, Any]]:
    """Run several specs in one task (fewer round trips); a failure stays with its run."""
    rows = []
    for spec in specs:
        try:
            rows.append(task(spec))
        except Exception as exc:  # noqa: BLE001 - a failing run is data
            rows.append(_failed_row(task, spec, exc))
    return rows


def evaluate(
    task: Task,
    specs: Sequence[RunSpec],
    *,
    executor: Any = None,
    workers: int | None = None,
    progress: bool | None = None,
    on_row: Callable[[dict[str, Any]], None] | None = None,
    desc: str = "runs",
    chunk: int = 1,
    collect: bool = True,
) -> list[dict[str, Any]]:
    """Run every spec; return the rows sorted by ``run_id``.

    Parameters
    ----------
    task : callable
        ``task(spec) -> row``, usually a :class:`~balsi.analysis.study.ScenarioTask`;
        must be picklable for process and Dask executors.
    specs : sequence of RunSpec
        The runs (distinct ``run_id``).
    executor : see :func:`~balsi.analysis.executors.resolve_executor`
        Where to run (default: local processes). An executor made here is closed here.
    workers : int, optional
        Local processes when ``executor`` is None.
    progress : bool, optional
        Draw a progress bar (default: when stderr is a terminal).
    on_row : callable, optional
        Called with each row as it arrives (in completion order).
    desc : str
        Label of the progress bar.
    chunk : int
        Runs per task. More than 1 saves the per-task cost of the executor (noticeable
        on Dask for runs of a few tens of milliseconds); the rows of a chunk arrive (and
        are written) together, so an interruption loses up to ``chunk`` runs per worker.
    collect : bool
        Keep the rows and return them (False: only ``on_row`` sees them, and the result is
        empty; a long sweep that writes its rows to disk then holds none in memory).

    Notes
    -----
    A task the executor loses (its worker died, ...) is submitted again, up to
    :data:`INFRA_RETRIES` times; after that its runs get rows of status :data:`LOST`.

    Examples
    --------
    >>> rows = evaluate(lambda spec: {"run_id": spec.run_id, "status": "ok", "x": 2 * spec.as_dict()["a.b"]},
    ...                 [RunSpec(1, (("a.b", 2.0),)), RunSpec(0, (("a.b", 1.0),))], executor="serial", progress=False)
    >>> [r["x"] for r in rows]
    [2.0, 4.0]
    """
    specs = list(specs)
    for s in specs:
        if not isinstance(s, RunSpec):
            raise InvalidArgumentError(f"specs must be RunSpec, got {type(s).__name__}")
    ids = [s.run_id for s in specs]
    if len(set(ids)) != len(ids):
        raise InvalidArgumentError("specs: run_id values must be distinct")
    if not isinstance(chunk, int) or isinstance(chunk, bool) or chunk < 1:
        raise InvalidArgumentError(f"chunk must be a positive int, got {chunk!r}")
    rows: list[dict[str, Any]] = []
    with using_executor(executor, workers=workers) as ex, _closing(Progress(len(specs), desc=desc,
                                                                             enabled=progress)) as bar:
        flexible = bool(getattr(ex, "flexible", False))
        if isinstance(task, ScenarioTask) and not flexible:
            ex.start(_WORKER_MODULES)  # they will be used: they start while the backend is planned
        plan = plan_backend(task, specs, ex.workers, bar.note, flexible)  # measure, choose, compile a new shape once
        try:
            for row in plan.rows:
                _record(row, rows if collect else None, bar, on_row, paced=False)
            runner = SerialExecutor() if plan.in_process else ex
            if plan.pace == plan.pace:  # measured: an ETA from the first run on
                bar.expect(plan.pace / runner.workers, plan.startup)
            todo = [s for s in specs if s.run_id not in plan.done]
            groups = [todo[k : k + chunk] for k in range(0, len(todo), chunk)]
            _evaluate_groups(runner, functools.partial(plan.task_now, task, bar.note), groups,
                             rows if collect else None, bar, on_row)
        finally:
            plan.finish(bar.note)
    return sorted(rows, key=lambda r: r["run_id"])


def _record(row: dict[str, Any], rows: list[dict[str, Any]] | None, bar: Progress,
            on_row: Callable[[dict[str, Any]], None] | None, paced: bool = True) -> None:
    if rows is not None:
        rows.append(row)
    if on_row is not None:
        on_row(row)
    bar.update(1, failed=int(row.get("status") != "ok"), paced=paced)


@contextlib.contextmanager
def _closing(bar: Progress) -> Iterator[Progress]:
    try:
        yield bar
    finally:
        bar.close()


def _run_item(item: tuple[Task, Sequence[RunSpec]]) -> list[dict[str, Any]]:
    """Run one group with the task it was given when it was submitted."""
    return _run_chunk(*item)


def _evaluate_groups(ex: Any, task_now: Callable[[], Task], groups: list[list[RunSpec]],
                     rows: list[dict[str, Any]] | None, bar: Progress,
                     on_row: Callable[[dict[str, Any]], None] | None) -> None:
    """Run the groups on ``ex``, each with the task ``task_now()`` gives when it is submitted (a background
    compile switches the backend mid-study); groups the executor lost are run again (:data:`INFRA_RETRIES`)."""

    def record(chunk_rows: list[dict[str, Any]]) -> None:
        for row in chunk_rows:
            if rows is not None:
                rows.append(row)
            if on_row is not None:
                on_row(row)
        bar.update(len(chunk_rows), failed=sum(int(r.get("status") != "ok") for r in chunk_rows))

    def items(batch: list[list[RunSpec]], made: list[tuple[Task, list[RunSpec]]]) -> Iterator[Any]:
        for group in batch:  # pulled as slots free up, so the task is chosen at submission
            made.append((task_now(), group))
            yield made[-1]

    for attempt in range(INFRA_RETRIES + 1):
        lost: list[tuple[list[RunSpec], BaseException]] = []
        # A crashed worker breaks the whole pool and takes every task in flight with it, so the
        # retries run the lost groups one at a time: a group that keeps crashing its worker is then
        # the only one it takes along, and the innocent ones finish.
        for batch in [groups] if attempt == 0 else [[g] for g in groups]:
            made: list[tuple[Task, list[RunSpec]]] = []
            for i, chunk_rows, exc in ex.map_unordered(_run_item, items(batch, made)):
                if exc is not None:  # the executor lost the task (a crashed worker, ...): not the runs' fault
                    lost.append((made[i][1], exc))
                else:
                    record(chunk_rows)
        if not lost:
            break
        if attempt == INFRA_RETRIES:
            record([_lost_row(task_now(), s, exc, attempt + 1) for group, exc in lost for s in group])
        groups = [group for group, _ in lost]


@dataclass(frozen=True)
class SweepResult:
    """What :func:`run_sweep` did.

    Parameters
    ----------
    table : pandas.DataFrame
        Every row of the sweep (this call's and earlier ones'), sorted by ``run_id``.
    summary : dict
        :func:`summarise` of the table.
    out : Path
        The sweep folder.
    n_executed, n_skipped : int
        Runs executed now, and runs found finished in the folder.
    n_lost : int
        Runs of the table the executor lost (status :data:`LOST`).
    elapsed : float
        Wall time of the runs executed now [s].
    figures : list of str
        Figure files written.

    Examples
    --------
    >>> import pandas as pd
    >>> r = SweepResult(pd.DataFrame({"status": ["failed"]}), {}, Path("."), 1, 0, 0.1, [], 0)
    >>> r.all_failed
    True
    """

    table: Any
    summary: dict[str, Any]
    out: Path
    n_executed: int
    n_skipped: int
    elapsed: float
    figures: list[str]
    n_lost: int = 0

    @property
    def all_failed(self) -> bool:
        """Whether the table has rows and none of them succeeded."""
        return bool(len(self.table) > 0 and not (self.table["status"] == "ok").any())


def load_table(path: str | Path) -> Any:
    """Read a sweep table (``runs.csv`` or its folder) into a pandas DataFrame.

    Parameters
    ----------
    path : path-like
        The table, or the sweep folder holding it.

    Examples
    --------
    >>> import tempfile, pathlib
    >>> d = pathlib.Path(tempfile.mkdtemp())
    >>> _ = (d / "runs.csv").write_text("run_id,status,error\\n0,ok,\\n")
    >>> load_table(d)["status"].tolist()
    ['ok']
    """
    import pandas as pd

    path = Path(path)
    if path.is_dir():
        path = path / TABLE_NAME
    if not path.exists():
        raise InvalidArgumentError(f"no sweep table at {path}")
    text_columns = {c: str for c in ("status", "error", "scenario_digest", "run_digest", "backend")}
    return pd.read_csv(path, keep_default_na=False, na_values=["nan", ""], dtype=text_columns)


def _stats(values: Any) -> dict[str, float]:
    v = np.asarray(values, dtype=float)
    v = v[np.isfinite(v)]
    if v.size == 0:
        return {"n": 0, "min": math.nan, "p05": math.nan, "median": math.nan, "p95": math.nan, "max": math.nan}
    p05, med, p95 = np.percentile(v, [5, 50, 95])
    return {"n": int(v.size), "min": float(v.min()), "p05": float(p05), "median": float(med),
            "p95": float(p95), "max": float(v.max())}


def failure_report(table: Any) -> dict[str, Any] | None:
    """The first failure (lowest ``run_id``) and how many runs failed the same way; None if none failed.

    Parameters
    ----------
    table : pandas.DataFrame
        Rows of a study.

    Examples
    --------
    >>> import pandas as pd
    >>> t = pd.DataFrame({"run_id": [0, 1, 2], "status": ["failed", "failed", "ok"],
    ...                   "error": ["ValueError: x", "ValueError: x", ""]})
    >>> failure_report(t)
    {'n_failed': 2, 'n_runs': 3, 'first_run_id': 0, 'first_error': 'ValueError: x', 'same_error': 2}
    """
    failed = table[table["status"] != "ok"].sort_values("run_id")
    if not len(failed):
        return None
    first = failed.iloc[0]
    errors = failed["error"].astype(str)
    return {"n_failed": int(len(failed)), "n_runs": int(len(table)), "first_run_id": int(first["run_id"]),
            "first_error": str(first["error"]), "same_error": int((errors == str(first["error"])).sum())}


def _setting(value: Any) -> Any:
    if isinstance(value, (bool, np.bool_)):
        return bool(value)
    if isinstance(value, (int, float, np.integer, np.floating)):
        return float(value)
    return str(value)


def summarise(table: Any, design: SweepDesign | None = None, *, tolerance: float = 1e-6) -> dict[str, Any]:
    """Distribution of the final errors and update counts, overall and per grid cell.

    For each group: the number of runs and failures; min, 5 %, median, 95 % and max of
    the final relative parameter error and of the final tracking error (the 5–95 %
    band is the error band of a noisy sweep); the histogram of update counts; and
    whether every run's parameter error is below ``tolerance``. The cells are those of
    the design's grid keys (``run_id // n`` is a run's cell).

    Parameters
    ----------
    table : pandas.DataFrame
        Rows of a sweep.
    design : SweepDesign, optional
        Gives the grid cells to group by.
    tolerance : float
        Threshold of the "converged" flag.

    Examples
    --------
    >>> import pandas as pd
    >>> t = pd.DataFrame({"run_id": [0, 1], "status": ["ok", "failed"], "error": ["", "X: y"],
    ...                   "final_param_error": [1e-9, float("nan")], "final_error": [1e-7, float("nan")],
    ...                   "n_updates": [1, float("nan")], "first_trigger_time": [1.7, float("nan")]})
    >>> s = summarise(t)
    >>> s["overall"]["n_failed"], s["overall"]["all_below_tolerance"], s["first_failure"]["first_error"]
    (1, True, 'X: y')
    """
    axes = list(design.grid) if design is not None else []

    def group(frame: Any) -> dict[str, Any]:
        ok = frame[frame["status"] == "ok"]
        counts: dict[str, int] = {}
        if "n_updates" in ok and len(ok):
            upd = ok["n_updates"].dropna().astype(int)
            counts = {str(k): int(v) for k, v in sorted(upd.value_counts().items())}
        perr = np.asarray(ok["final_param_error"] if "final_param_error" in ok else [], dtype=float)
        return {
            "n_runs": int(len(frame)),
            "n_ok": int(len(ok)),
            "n_failed": int(len(frame) - len(ok)),
            "final_param_error": _stats(perr),
            "final_error": _stats(ok["final_error"] if "final_error" in ok else []),
            "first_trigger_time": _stats(ok["first_trigger_time"] if "first_trigger_time" in ok else []),
            "n_updates": counts,
            "all_below_tolerance": bool(perr.size > 0 and np.all(perr < tolerance)),
        }

    failures = table[table["status"] != "ok"]
    out: dict[str, Any] = {
        "format": _FORMAT,
        "tolerance": tolerance,
        "overall": group(table),
        "first_failure": failure_report(table),
        "failures": [{"run_id": int(r["run_id"]), "error": str(r["error"])} for _, r in failures.head(50).iterrows()],
        "axes": axes,
        "cells": [],
    }
    if axes and design is not None:
        from .study import override_cell

        cell_of = table["run_id"].to_numpy(dtype=int) // design.n
        for c, cell in enumerate(design.cells()):
            frame = table[cell_of == c]
            if len(frame):
                settings = {a: _setting(override_cell(cell[a])) for a in axes}
                out["cells"].append({"settings": settings, **group(frame)})
    return out


def planned_runs(design: SweepDesign) -> int:
    """How many runs a design plans, computed without making them (or its grid).

    Examples
    --------
    >>> planned_runs(SweepDesign(n=10**9, vary={"controller.alpha": "grid(1, 2, 1000)"}))
    1000000000000
    """
    size = design.n
    for dist in design.vary.values():
        inner = dist.inner if dist.kind == "scale" and dist.inner is not None else dist
        if inner.is_grid:
            size *= int(inner.args[2]) if inner.kind in ("grid", "loggrid") else len(inner.args)
    return size


def check_sweep_size(design: SweepDesign, what: str = "design") -> int:
    """Refuse, before anything is allocated, a design of more than :data:`MAX_SWEEP_RUNS` runs.

    Parameters
    ----------
    design : SweepDesign
        The design.
    what : str
        How to name it in the message (the CLI: ``--n × --vary``).

    Returns
    -------
    int
        The number of runs.

    Raises
    ------
    SizeLimitError
        Giving the number of runs and the limit.

    Examples
    --------
    >>> check_sweep_size(SweepDesign(n=5, vary={"controller.alpha": "values(1, 2)"}))
    10
    """
    size = planned_runs(design)
    if size > MAX_SWEEP_RUNS:
        raise SizeLimitError(f"{what}: expected at most {MAX_SWEEP_RUNS:,} runs in one sweep, got {size:,} "
                             "(replicates times grid cells); split the study into several sweeps")
    return size


def _sweep_entries(out: Path) -> list[str]:
    """The entries of a sweep already in ``out``: its manifest's, or (an older sweep) its known files."""
    if read_manifest_kind(out) == KIND:
        return list(read_manifest(out) or [])
    names = [n for n in _SWEEP_FILES if (out / n).exists()]
    try:
        figures = json.loads((out / SUMMARY_NAME).read_text(encoding="utf-8")).get("figures", [])
    except (OSError, ValueError, AttributeError):
        figures = []
    return names + [f for f in figures if isinstance(f, str) and "/" not in f and (out / f).exists()]


def _remove_entries(out: Path, names: Sequence[str]) -> None:
    import shutil

    for name in names:
        target = out / name
        if target.is_dir() and not target.is_symlink():
            shutil.rmtree(target)
        elif target.exists() or target.is_symlink():
            target.unlink()
    (out / FOLDER_MANIFEST).unlink(missing_ok=True)


def _prepare_folder(out: Path, resume: bool, overwrite: bool, apply: bool) -> None:
    """Apply the folder rules (a sweep folder is a sweep's; nothing is replaced unasked); with
    ``apply``, remove what ``overwrite`` replaces, else only check."""
    if not out.is_dir():
        return
    has_sweep = (out / MANIFEST_NAME).exists()
    other = read_manifest(out) and read_manifest_kind(out) != KIND
    if other:
        check_result_kind(out, KIND, overwrite=overwrite, what="out")
        if apply:
            _remove_entries(out, read_manifest(out) or [])  # --overwrite: that result goes
    elif has_sweep and not resume:
        if not overwrite:
            raise InvalidArgumentError(
                f"out: {out} already holds a sweep; pass resume=True (--resume) to continue it, "
                "overwrite=True (--overwrite) to start it afresh, or choose another folder"
            )
        if apply:
            _remove_entries(out, _sweep_entries(out))
    keep = _sweep_entries(out) if (out / MANIFEST_NAME).exists() else []
    check_no_foreign(out, keep + ([] if apply else list(read_manifest(out) or [])), what="out:")


@contextlib.contextmanager
def _folder_lock(out: Path) -> Iterator[None]:
    """Hold an exclusive lock on ``out/.balsi-sweep-lock`` (refuse if another sweep holds it)."""
    fd = os.open(out / LOCK_NAME, os.O_RDWR | os.O_CREAT, 0o644)
    try:
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            raise InvalidArgumentError(
                f"out: another sweep is running in {out}; wait for it or stop it first"
            ) from None
        yield
    finally:
        os.close(fd)  # releases the lock


def _check_manifest(old: dict[str, Any], new: dict[str, Any], out: Path) -> None:
    if old.get("format") != new["format"]:
        raise InvalidArgumentError(f"resume: the sweep in {out} was written by another version of balsi "
                                   f"(format {old.get('format')!r}, this one writes {new['format']}); "
                                   "use another --out folder")
    if old.get("scenario", {}).get("digest") != new["scenario"]["digest"]:
        raise InvalidArgumentError(
            f"resume: the sweep in {out} was started on another scenario "
            f"(digest {str(old.get('scenario', {}).get('digest'))[:12]}…, "
            f"this one is {new['scenario']['digest'][:12]}…; see {out / SCENARIO_NAME}); "
            "use the same scenario and --set options or another --out folder"
        )
    a, b = dict(old.get("design", {})), dict(new["design"])
    a.pop("n", None)
    b.pop("n", None)
    if a != b:
        diff = sorted(k for k in set(a) | set(b) if a.get(k) != b.get(k))
        raise InvalidArgumentError(
            f"resume: the sweep in {out} was started with other settings (they differ in: {', '.join(diff)}); "
            "use the same options or another --out folder"
        )


def check_design(scenario: Any, design: SweepDesign) -> Any:
    """Check every varied key against the scenario; return the first run's case.

    Each key's representative values (:meth:`SweepDesign.samples`) must be accepted by
    :meth:`Scenario.replace <balsi.scenario.Scenario.replace>` (its errors name the
    key), and the first run's scenario must build.

    Parameters
    ----------
    scenario : Scenario
        The base scenario.
    design : SweepDesign
        The design.

    Examples
    --------
    >>> from balsi.scenario import load_scenario
    >>> sc = load_scenario("pendulum")
    >>> checked = check_design(sc, SweepDesign(n=1, vary={"controller.alpha": "uniform(1, 2)"}))
    >>> checked.theta_names == sc.build().theta_names
    True
    """
    for key, values in design.samples().items():
        for v in values:
            scenario.replace(key, v)
    first = design.runs()[0]
    return scenario.replace(dict(first.overrides)).build() if first.overrides else scenario.build()


def run_sweep(
    scenario: Any,
    design: SweepDesign,
    out: str | Path,
    *,
    executor: Any = None,
    workers: int | None = None,
    resume: bool = False,
    retry_failed: bool = False,
    overwrite: bool = False,
    progress: bool | None = None,
    figures: bool = True,
    dpi: int = 110,
    chunk: int = 1,
    task: Task | None = None,
) -> SweepResult:
    """Run a sweep of a scenario into a folder, resumably (module docstring).

    Parameters
    ----------
    scenario : Scenario
        The base scenario.
    design : SweepDesign
        The runs: overrides of the scenario by dotted key.
    out : path-like
        The sweep folder (created if missing).
    executor, workers, progress
        As for :func:`evaluate`.
    resume : bool
        Continue the sweep already in ``out`` (which must hold one); without it, an
        existing sweep is an error. Lost runs (status :data:`LOST`) always run again.
    retry_failed : bool
        With ``resume``, run the failed runs again.
    overwrite : bool
        Replace what ``out`` holds: an earlier sweep (start afresh) or another command's
        result. Without it both are refused.
    figures : bool
        Write the summary figures (not when every run failed).
    dpi : int
        Resolution of the figures.
    chunk : int
        Runs per task (see :func:`evaluate`).
    task : callable, optional
        ``task(spec) -> row`` in place of the scenario's
        :class:`~balsi.analysis.study.ScenarioTask` (tests; its rows must use the same
        columns).

    Returns
    -------
    SweepResult

    Raises
    ------
    InvalidArgumentError
        If ``out`` holds a sweep and neither ``resume`` nor ``overwrite`` is given, holds
        another scenario or design, or holds no sweep to resume.
    OutputError
        If ``out`` holds another command's result (without ``overwrite``) or files balsi
        did not write, or a file cannot be written (a full disk: which file, what happened).
    SizeLimitError
        If the design plans more than :data:`MAX_SWEEP_RUNS` runs.
    ScenarioError
        If a varied key or value is not valid for the scenario.
    CorruptTableError
        If ``out/runs.csv`` cannot be trusted.

    Examples
    --------
    >>> import tempfile
    >>> from balsi.scenario import load_scenario
    >>> d = SweepDesign(n=2, vary={"controller.alpha": "uniform(1, 2)"})
    >>> run_sweep(load_scenario("pendulum"), d, tempfile.mkdtemp(), executor="serial").n_executed  # doctest: +SKIP
    2
    """
    if not isinstance(design, SweepDesign):
        raise InvalidArgumentError(f"design must be a SweepDesign, got {type(design).__name__}")
    if not (hasattr(scenario, "to_toml") and hasattr(scenario, "digest")):
        raise InvalidArgumentError(f"scenario must be a Scenario, got {type(scenario).__name__}")
    if not isinstance(chunk, int) or isinstance(chunk, bool) or chunk < 1:
        raise InvalidArgumentError(f"chunk must be a positive int, got {chunk!r}")
    if not isinstance(dpi, int) or isinstance(dpi, bool) or dpi <= 0:
        raise InvalidArgumentError(f"dpi must be a positive int, got {dpi!r}")
    if retry_failed and not resume:
        raise InvalidArgumentError("retry_failed needs resume")
    if resume and overwrite:
        raise InvalidArgumentError("resume and overwrite exclude each other: continue the sweep, or replace it")
    if str(out).strip() == "":
        raise InvalidArgumentError("out: expected a folder, got an empty path")
    out = Path(out)
    if out.exists() and not out.is_dir():
        raise InvalidArgumentError(f"out: {out} exists and is not a folder")
    if resume and not (out / MANIFEST_NAME).is_file():
        found = "does not exist" if not out.exists() else f"holds no sweep ({MANIFEST_NAME} is missing)"
        raise InvalidArgumentError(f"resume: expected a folder holding a sweep to continue, got {out}, which {found}; "
                                   "leave out resume (--resume) to start a sweep there")
    check_sweep_size(design)
    _prepare_folder(out, resume, overwrite, apply=False)  # refused before a lock file is made
    case = check_design(scenario, design)  # before anything is written
    with using_executor(executor, workers=workers) as ex:  # a bad address fails before the folder is touched
        try:
            out.mkdir(parents=True, exist_ok=True)
        except OSError as exc:
            raise OutputError(f"out: {out} cannot be created: {exc.strerror or exc}") from exc
        with _folder_lock(out):
            _prepare_folder(out, resume, overwrite, apply=True)
            return _run_locked(scenario, case, design, out, ex, None, resume, retry_failed, progress, figures,
                               dpi, task, chunk)


def _run_locked(scenario: Any, case: Any, design: SweepDesign, out: Path, executor: Any, workers: int | None,
                resume: bool, retry_failed: bool, progress: bool | None, figures: bool, dpi: int,
                task: Task | None, chunk: int) -> SweepResult:
    digest = scenario.digest
    manifest = json.loads(dumps({"format": _FORMAT,
                                 "scenario": {"name": getattr(scenario, "name", ""), "digest": digest},
                                 "design": design.to_dict()}))  # as it reads back
    mpath, tpath = out / MANIFEST_NAME, out / TABLE_NAME
    if mpath.exists():
        if not resume:
            raise InvalidArgumentError(
                f"out: {out} already holds a sweep; pass resume=True (--resume) to continue it, "
                "or choose another folder"
            )
        try:
            old = json.loads(mpath.read_text(encoding="utf-8"))
        except (OSError, ValueError) as exc:
            raise InvalidArgumentError(f"resume: cannot read {mpath}: {exc}") from exc
        if not isinstance(old, dict):
            raise InvalidArgumentError(f"resume: {mpath} is not a sweep manifest")
        _check_manifest(old, manifest, out)

    keys = list(design.vary)
    table = RunTable(tpath, row_columns(keys, case.theta_names), statuses=STATUSES,
                     fixed={"scenario_digest": digest})
    table.open()  # checks an existing table before anything is written
    earlier = _sweep_entries(out) if mpath.exists() else []
    write_manifest(out, sorted({*earlier, TABLE_NAME, MANIFEST_NAME, SCENARIO_NAME} - {".lock"}), KIND)
    (out / ".lock").unlink(missing_ok=True)  # an older sweep's lock file: this one locks LOCK_NAME
    atomic_write_text(out / SCENARIO_NAME, scenario.to_toml())
    atomic_write_text(mpath, dumps(manifest))
    task = ScenarioTask.of(scenario, keys) if task is None else task
    try:
        done = table.done()
        specs = [s for s in design.runs()
                 if s.run_id not in done or done[s.run_id] == LOST or (retry_failed and done[s.run_id] != "ok")]
        n_skipped = design.size - len(specs)
        t0 = time.perf_counter()
        if specs:
            evaluate(task, specs, executor=executor, workers=workers, progress=progress, on_row=table.append,
                     desc="sweep", chunk=chunk, collect=False)  # the rows are on disk: none kept in memory
        elapsed = time.perf_counter() - t0
    finally:
        table.close()
    table.finalise()
    frame = load_table(tpath)
    summary = summarise(frame, design)
    summary["design"] = manifest["design"]
    summary["scenario"] = manifest["scenario"]
    written: list[str] = []
    if figures and (frame["status"] == "ok").any():
        import matplotlib.pyplot as plt

        from ..plotting.analysis import sweep_figures

        for stem, fig in sweep_figures(frame, summary).items():
            try:
                width, height = (float(v) for v in fig.get_size_inches())
                check_figure_size(width, height, dpi)
                with atomic_write(out / f"{stem}.png", "wb") as fh:
                    fig.savefig(fh, dpi=dpi, format="png")
            finally:
                plt.close(fig)
            written.append(f"{stem}.png")
    summary["figures"] = written
    atomic_write_text(out / SUMMARY_NAME, dumps(summary))
    stale = [f for f in earlier if f.endswith(".png") and f not in written]
    write_manifest(out, [TABLE_NAME, MANIFEST_NAME, SCENARIO_NAME, SUMMARY_NAME, *written], KIND)
    _remove_stale(out, stale)
    n_lost = int((frame["status"] == LOST).sum())
    return SweepResult(frame, summary, out, len(specs), n_skipped, elapsed, written, n_lost)


def _remove_stale(out: Path, names: Sequence[str]) -> None:
    for name in names:
        (out / name).unlink(missing_ok=True)
