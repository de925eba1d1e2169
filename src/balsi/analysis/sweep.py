"""Parameter sweeps and Monte Carlo studies: run many cases, keep every row on disk.

:func:`evaluate` runs a list of :class:`~balsi.analysis.study.RunSpec` on any executor
(:mod:`balsi.analysis.executors`) and returns the rows. :func:`run_sweep` adds the
bookkeeping of a long study in a folder:

- ``sweep.json``: the design; a resumed sweep must have the same design (``n`` may grow);
- ``runs.csv``: one row per run, appended as each run finishes (flush + fsync, see
  :class:`~balsi.analysis.table.RunTable`), so an interrupted sweep loses only the
  runs in flight; ``resume=True`` skips the runs already in the file (failed ones too,
  unless ``retry_failed``); at the end the file is rewritten sorted by ``run_id``, so a
  resumed sweep's table equals an uninterrupted one's;
- ``summary.json`` and the summary figures;
- ``.lock``: held (``flock``) while a sweep runs in the folder, so a second sweep on the
  same folder is refused instead of interleaving rows; the system releases it when the
  process ends, however it ends, so a killed sweep can be resumed at once.

A failing run is a row with ``status = "failed"`` and its error; the sweep goes on.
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

from ..core.errors import InvalidArgumentError
from ..core.files import atomic_write_text
from .design import SweepDesign
from .executors import Executor, resolve_executor
from .jsonio import dumps
from .progress import Progress
from .study import RunSpec, input_row, row_columns, run_paper
from .table import RunTable

__all__ = ["evaluate", "run_sweep", "summarise", "load_table", "SweepResult", "TABLE_NAME", "MANIFEST_NAME"]

TABLE_NAME = "runs.csv"
MANIFEST_NAME = "sweep.json"
SUMMARY_NAME = "summary.json"
_FORMAT = 1


def _failed_row(spec: RunSpec, exc: BaseException) -> dict[str, Any]:
    row: dict[str, Any] = {"run_id": spec.run_id, "status": "failed", "error": f"{type(exc).__name__}: {exc}"}
    try:
        row.update(input_row(spec))
    except Exception:  # noqa: BLE001 - the error message is what matters here
        pass
    return row


def _run_chunk(task: Callable[[RunSpec], dict[str, Any]], specs: Sequence[RunSpec]) -> list[dict[str, Any]]:
    """Run several specs in one task (fewer round trips); a failure stays with its run."""
    rows = []
    for spec in specs:
        try:
            rows.append(task(spec))
        except Exception as exc:  # noqa: BLE001 - a failing run is data
            rows.append(_failed_row(spec, exc))
    return rows


def evaluate(
    specs: Sequence[RunSpec],
    *,
    executor: Any = None,
    workers: int | None = None,
    progress: bool | None = None,
    task: Callable[[RunSpec], dict[str, Any]] = run_paper,
    on_row: Callable[[dict[str, Any]], None] | None = None,
    desc: str = "runs",
    chunk: int = 1,
) -> list[dict[str, Any]]:
    """Run every spec; return the rows sorted by ``run_id``.

    Parameters
    ----------
    specs : sequence of RunSpec
        The runs (distinct ``run_id``).
    executor : see :func:`~balsi.analysis.executors.resolve_executor`
        Where to run (default: local processes). An executor made here is closed here.
    workers : int, optional
        Local processes when ``executor`` is None.
    progress : bool, optional
        Draw a progress bar (default: when stderr is a terminal).
    task : callable
        ``task(spec) -> row`` (default :func:`~balsi.analysis.study.run_paper`); must be
        picklable for process and Dask executors.
    on_row : callable, optional
        Called with each row as it arrives (in completion order).
    desc : str
        Label of the progress bar.
    chunk : int
        Runs per task. More than 1 saves the per-task cost of the executor (noticeable
        on Dask for runs of a few tens of milliseconds); the rows of a chunk arrive (and
        are written) together, so an interruption loses up to ``chunk`` runs per worker.

    Examples
    --------
    >>> rows = evaluate([RunSpec(run_id=0, horizon=2.0)], executor="serial", progress=False)
    >>> rows[0]["status"], rows[0]["n_updates"]
    ('ok', 1)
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
    groups = [specs[k : k + chunk] for k in range(0, len(specs), chunk)]
    own = not isinstance(executor, Executor) and not (hasattr(executor, "submit") and hasattr(executor, "scheduler_info"))
    ex = resolve_executor(executor, workers=workers)
    rows: list[dict[str, Any]] = []
    bar = Progress(len(specs), desc=desc, enabled=progress)
    try:
        for i, chunk_rows, exc in ex.map_unordered(functools.partial(_run_chunk, task), groups):
            if exc is not None:  # the executor lost the task (a crashed worker, ...)
                chunk_rows = [_failed_row(s, exc) for s in groups[i]]
            for row in chunk_rows:
                rows.append(row)
                if on_row is not None:
                    on_row(row)
            bar.update(len(chunk_rows), failed=sum(int(r.get("status") != "ok") for r in chunk_rows))
    finally:
        bar.close()
        if own:
            ex.close()
    return sorted(rows, key=lambda r: r["run_id"])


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
    elapsed : float
        Wall time of the runs executed now [s].
    figures : list of str
        Figure files written.

    Examples
    --------
    >>> import tempfile
    >>> res = run_sweep(SweepDesign(n=1, base=RunSpec(horizon=1.0)), tempfile.mkdtemp(), executor="serial",
    ...                 progress=False, figures=False)
    >>> res.n_executed, res.n_skipped, res.summary["overall"]["n_ok"]
    (1, 0, 1)
    """

    table: Any
    summary: dict[str, Any]
    out: Path
    n_executed: int
    n_skipped: int
    elapsed: float
    figures: list[str]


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
    return pd.read_csv(path, keep_default_na=False, na_values=["nan", ""],
                       dtype={"status": str, "error": str, "update": str})


def _stats(values: Any) -> dict[str, float]:
    v = np.asarray(values, dtype=float)
    v = v[np.isfinite(v)]
    if v.size == 0:
        return {"n": 0, "min": math.nan, "p05": math.nan, "median": math.nan, "p95": math.nan, "max": math.nan}
    p05, med, p95 = np.percentile(v, [5, 50, 95])
    return {"n": int(v.size), "min": float(v.min()), "p05": float(p05), "median": float(med),
            "p95": float(p95), "max": float(v.max())}


def summarise(table: Any, design: SweepDesign | None = None, *, tolerance: float = 1e-6) -> dict[str, Any]:
    """Distribution of the final errors and update counts, overall and per grid cell.

    For each group: the number of runs and failures; min, 5 %, median, 95 % and max of
    the final relative parameter error and of the final tracking error (the 5–95 %
    band is the error band of a noisy sweep); the histogram of update counts; and
    whether every run's parameter error is below ``tolerance``.

    Parameters
    ----------
    table : pandas.DataFrame
        Rows of a sweep.
    design : SweepDesign, optional
        Gives the grid axes to group by.
    tolerance : float
        Threshold of the "converged" flag.

    Examples
    --------
    >>> import pandas as pd
    >>> t = pd.DataFrame({"run_id": [0, 1], "status": ["ok", "failed"], "error": ["", "X: y"],
    ...                   "final_param_error": [1e-9, float("nan")], "final_error": [1e-7, float("nan")],
    ...                   "n_updates": [1, float("nan")], "first_trigger_time": [1.7, float("nan")]})
    >>> s = summarise(t)
    >>> s["overall"]["n_failed"], s["overall"]["all_below_tolerance"]
    (1, True)
    """
    axes = list(design.grid) if design is not None else []
    axes = [("scale_all" if a == "scale" else a) for a in axes]
    if "scale_all" in axes:
        unknown = [c for c in table.columns if c.startswith("scale_")]
        table = table.copy()
        table["scale_all"] = table[unknown[0]] if unknown else math.nan

    def group(frame: Any) -> dict[str, Any]:
        ok = frame[frame["status"] == "ok"]
        upd = ok["n_updates"].dropna().astype(int) if "n_updates" in ok else []
        counts = {str(k): int(v) for k, v in sorted(upd.value_counts().items())} if len(upd) else {}
        perr = ok["final_param_error"] if "final_param_error" in ok else []
        return {
            "n_runs": int(len(frame)),
            "n_ok": int(len(ok)),
            "n_failed": int(len(frame) - len(ok)),
            "final_param_error": _stats(perr),
            "final_error": _stats(ok["final_error"] if "final_error" in ok else []),
            "first_trigger_time": _stats(ok["first_trigger_time"] if "first_trigger_time" in ok else []),
            "n_updates": counts,
            "all_below_tolerance": bool(len(ok) > 0 and np.all(np.asarray(perr, dtype=float) < tolerance)),
        }

    failures = table[table["status"] != "ok"]
    out: dict[str, Any] = {
        "format": _FORMAT,
        "tolerance": tolerance,
        "overall": group(table),
        "failures": [{"run_id": int(r["run_id"]), "error": str(r["error"])} for _, r in failures.head(50).iterrows()],
        "axes": axes,
        "cells": [],
    }
    if axes:
        for key, frame in table.groupby(axes, sort=True):
            key = key if isinstance(key, tuple) else (key,)
            out["cells"].append({"settings": {a: float(v) for a, v in zip(axes, key)}, **group(frame)})
    return out


@contextlib.contextmanager
def _folder_lock(out: Path) -> Iterator[None]:
    """Hold an exclusive lock on ``out/.lock`` (refuse if another sweep holds it)."""
    fd = os.open(out / ".lock", os.O_RDWR | os.O_CREAT, 0o644)
    try:
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            raise InvalidArgumentError(f"out: another sweep is running in {out}; wait for it or stop it first") from None
        yield
    finally:
        os.close(fd)  # releases the lock


def _check_manifest(old: dict[str, Any], new: dict[str, Any], out: Path) -> None:
    a, b = dict(old.get("design", {})), dict(new["design"])
    a.pop("n", None)
    b.pop("n", None)
    if a != b or old.get("format") != new["format"]:
        diff = sorted(k for k in set(a) | set(b) if a.get(k) != b.get(k)) or ["format"]
        raise InvalidArgumentError(
            f"resume: the sweep in {out} was started with other settings (they differ in: {', '.join(diff)}); "
            "use the same options or another --out folder"
        )


def run_sweep(
    design: SweepDesign,
    out: str | Path,
    *,
    executor: Any = None,
    workers: int | None = None,
    resume: bool = False,
    retry_failed: bool = False,
    progress: bool | None = None,
    figures: bool = True,
    dpi: int = 110,
    task: Callable[[RunSpec], dict[str, Any]] = run_paper,
    chunk: int = 1,
) -> SweepResult:
    """Run a sweep into a folder, resumably (module docstring).

    Parameters
    ----------
    design : SweepDesign
        The runs.
    out : path-like
        The sweep folder (created if missing).
    executor, workers, progress
        As for :func:`evaluate`.
    resume : bool
        Continue the sweep already in ``out``; without it, an existing sweep is an error.
    retry_failed : bool
        With ``resume``, run the failed runs again.
    figures : bool
        Write the summary figures.
    dpi : int
        Resolution of the figures.
    task : callable
        ``task(spec) -> row`` (default :func:`~balsi.analysis.study.run_paper`); its rows
        must use the columns of :func:`~balsi.analysis.study.row_columns`.
    chunk : int
        Runs per task (see :func:`evaluate`).

    Returns
    -------
    SweepResult

    Raises
    ------
    InvalidArgumentError
        If ``out`` holds a sweep and ``resume`` is False, or holds another design.

    Examples
    --------
    >>> import tempfile
    >>> d = SweepDesign(n=2, base=RunSpec(horizon=2.0))
    >>> res = run_sweep(d, tempfile.mkdtemp(), executor="serial", progress=False, figures=False)
    >>> res.n_executed, list(res.table["status"])
    (2, ['ok', 'ok'])
    """
    if not isinstance(design, SweepDesign):
        raise InvalidArgumentError(f"design must be a SweepDesign, got {type(design).__name__}")
    out = Path(out)
    if out.exists() and not out.is_dir():
        raise InvalidArgumentError(f"out: {out} exists and is not a folder")
    out.mkdir(parents=True, exist_ok=True)
    with _folder_lock(out):
        return _run_locked(design, out, executor, workers, resume, retry_failed, progress, figures, dpi, task, chunk)


def _run_locked(design: SweepDesign, out: Path, executor: Any, workers: int | None, resume: bool,
                retry_failed: bool, progress: bool | None, figures: bool, dpi: int,
                task: Callable[[RunSpec], dict[str, Any]], chunk: int) -> SweepResult:
    manifest = json.loads(dumps({"format": _FORMAT, "design": design.to_dict()}))  # as it reads back
    mpath, tpath = out / MANIFEST_NAME, out / TABLE_NAME
    if mpath.exists():
        if not resume:
            raise InvalidArgumentError(
                f"out: {out} already holds a sweep; pass resume=True (--resume) to continue it, or choose another folder"
            )
        try:
            old = json.loads(mpath.read_text(encoding="utf-8"))
        except (OSError, ValueError) as exc:
            raise InvalidArgumentError(f"resume: cannot read {mpath}: {exc}") from exc
        _check_manifest(old, manifest, out)
    elif tpath.exists() and tpath.stat().st_size > 0:
        raise InvalidArgumentError(f"out: {tpath} exists without {MANIFEST_NAME}; choose another folder")
    atomic_write_text(mpath, dumps(manifest))

    table = RunTable(tpath, row_columns(design.base.unknown))
    table.open()
    try:
        done = table.done()
        specs = [s for s in design.runs()
                 if s.run_id not in done or (retry_failed and done[s.run_id] != "ok")]
        n_skipped = design.size - len(specs)
        t0 = time.perf_counter()
        if specs:
            evaluate(specs, executor=executor, workers=workers, progress=progress, task=task,
                     on_row=table.append, desc="sweep", chunk=chunk)
        elapsed = time.perf_counter() - t0
    finally:
        table.close()
    table.finalise()
    frame = load_table(tpath)
    summary = summarise(frame, design)
    summary["design"] = manifest["design"]
    written: list[str] = []
    if figures:
        import matplotlib.pyplot as plt

        from ..plotting.analysis import sweep_figures

        for stem, fig in sweep_figures(frame, summary).items():
            fig.savefig(out / f".{stem}.png.part", dpi=dpi, format="png")
            (out / f".{stem}.png.part").replace(out / f"{stem}.png")
            plt.close(fig)
            written.append(f"{stem}.png")
    summary["figures"] = written
    atomic_write_text(out / SUMMARY_NAME, dumps(summary))
    return SweepResult(frame, summary, out, len(specs), n_skipped, elapsed, written)
