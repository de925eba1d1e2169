"""``balsi sweep``: Monte Carlo and grid studies of any scenario, resumable.

Also home of the options shared by the study commands (``tune``, ``sweep``):
where the runs execute and whether a progress bar is drawn.
"""

from __future__ import annotations

import argparse
import math
import sys
from pathlib import Path
from typing import Any

from ..analysis.progress import PLAIN_INTERVAL
from ..core.checks import check_figure_size
from ..core.errors import InvalidArgumentError, SimulationError
from .options import add_overwrite_argument, add_scenario_arguments, scenario_from_args
from .running import NOMINAL_FIGURE

__all__ = [
    "register",
    "run",
    "design_from_args",
    "print_summary",
    "all_failed_message",
    "vary_item",
    "add_executor_options",
    "check_out",
    "executor_from_args",
    "progress_from_args",
]


def vary_item(text: str) -> tuple[str, str]:
    """argparse type of ``--vary``: ``KEY=DIST`` (the distribution is checked later, with the scenario).

    Parameters
    ----------
    text : str
        The option's value.

    Examples
    --------
    >>> vary_item("identifier.period = uniform(1, 5)")
    ('identifier.period', 'uniform(1, 5)')
    """
    key, sep, dist = text.partition("=")
    key, dist = key.strip(), dist.strip()
    if not sep or not key or not dist:
        raise argparse.ArgumentTypeError(f"expected KEY=DIST, e.g. identifier.period=uniform(1,5), got {text!r}")
    return key, dist


def check_out(path: Any, option: str = "--out") -> Path:
    """Check an output folder before any work: not empty, not a file, inside a writable folder.

    Parameters
    ----------
    path : path-like
        The folder (it need not exist yet).
    option : str
        The option's name, for the message.

    Raises
    ------
    InvalidArgumentError
        Naming the option and what is wrong.

    Examples
    --------
    >>> import tempfile
    >>> check_out(tempfile.mkdtemp() + "/new/folder").name
    'folder'
    """
    import os

    if path is None or str(path).strip() == "":
        raise InvalidArgumentError(f"{option}: expected a folder, got an empty path")
    out = Path(path)
    if out.exists() and not out.is_dir():
        raise InvalidArgumentError(f"{option} {out} exists and is not a folder")
    if out.is_symlink() and not out.exists():
        raise InvalidArgumentError(f"{option} {out} is a link to {os.readlink(out)!r}, which does not exist; "
                                   "remove the link or choose another folder")
    parent = out
    while not parent.exists():
        parent = parent.parent
    if not parent.is_dir():
        raise InvalidArgumentError(f"{option} {out}: {parent} is a file, not a folder")
    if not os.access(parent, os.W_OK | os.X_OK):
        raise InvalidArgumentError(f"{option} {out}: cannot write in {parent} (permission denied)")
    return out


def add_executor_options(p: argparse.ArgumentParser) -> None:
    """Add ``--workers``, ``--dask`` and ``--progress/--no-progress``.

    Examples
    --------
    >>> p = argparse.ArgumentParser()
    >>> add_executor_options(p)
    >>> vars(p.parse_args(["--workers", "2", "--no-progress"]))
    {'workers': 2, 'dask': None, 'progress': False}
    """
    where = p.add_mutually_exclusive_group()
    where.add_argument("--workers", type=int, default=None,
                       help="local worker processes (default: one per core; 0 runs in this process)")
    where.add_argument("--dask", metavar="ADDRESS", default=None,
                       help="run on the Dask distributed scheduler at ADDRESS (e.g. tcp://10.0.0.5:8786)")
    p.add_argument("--progress", action=argparse.BooleanOptionalAction, default=None,
                   help=f"show progress on stderr: a bar on a terminal, a plain line every {PLAIN_INTERVAL:g} s "
                   "elsewhere (default: on, unless --quiet)")


def _backend_counts(table: Any) -> str:
    """How many rows of the table each backend ran (``backend`` column), e.g. "7 compiled, 1 python".

    Examples
    --------
    >>> import pandas as pd
    >>> _backend_counts(pd.DataFrame({"backend": ["python", "compiled", "compiled", float("nan")]}))
    '2 compiled, 1 python, 1 none (failed)'
    """
    counts = table["backend"].fillna("none (failed)").replace("", "none (failed)").value_counts()
    return ", ".join(f"{int(n)} {name}" for name, n in counts.items())


def executor_from_args(args: argparse.Namespace) -> Any:
    """The executor specification for :func:`balsi.analysis.resolve_executor`.

    Examples
    --------
    >>> executor_from_args(argparse.Namespace(dask="tcp://h:8786", workers=None))
    'tcp://h:8786'
    """
    if args.dask:
        return args.dask
    if args.workers is not None:
        if args.workers < 0:
            raise InvalidArgumentError(f"--workers must be >= 0, got {args.workers}")
        if args.workers > 0:
            from ..analysis.executors import check_workers

            check_workers(args.workers, "--workers")
        return args.workers
    return None


def progress_from_args(args: argparse.Namespace) -> bool | None:
    """True, False or None (auto: shown, in the form stderr calls for); False with ``--quiet``.

    Examples
    --------
    >>> progress_from_args(argparse.Namespace(progress=None)) is None
    True
    """
    if args.progress is None and getattr(args, "quiet", False):
        return False  # --quiet silences the progress too, unless --progress asks for it
    return args.progress


def register(sub: Any) -> None:
    """Add the ``sweep`` sub-command.

    Examples
    --------
    >>> p = argparse.ArgumentParser()
    >>> register(p.add_subparsers())
    >>> p.parse_args(["sweep", "pendulum", "--n", "5", "--out", "d", "--vary", "controller.alpha=grid(1,2,3)"]).vary
    [('controller.alpha', 'grid(1,2,3)')]
    """
    p = sub.add_parser(
        "sweep",
        help="Monte Carlo / grid study of a scenario (resumable, local or Dask)",
        description=(
            "Run N replicates of SCENARIO with settings varied by dotted key: --vary KEY=DIST, repeatable. "
            "Random distributions are drawn for each replicate: uniform(LO,HI), loguniform(LO,HI), normal(MEAN,STD), "
            "choice(V1,V2,...); grid distributions are crossed with each other and with the replicates: "
            "grid(LO,HI,K), loggrid(LO,HI,K), values(V1,V2,...); scale(D) multiplies the scenario's value at KEY "
            "(a number, vector, matrix or table; one random factor per element, or scale(D, common) for one "
            "factor). Example: --vary identifier.theta_hat0='scale(uniform(0.3,1))' --vary "
            "identifier.period='values(2,5)'. Every finished run is appended to DIR/runs.csv at once, with one "
            "column per varied key and the scenario's digest; after an interruption, the same command with "
            "--resume skips the finished runs. A failing run is recorded with its error; if every run fails the "
            "command exits with status 2 and the first error. Writes DIR/scenario.toml, DIR/sweep.json, "
            "DIR/summary.json (error bands per grid cell) and summary figures."
        ),
    )
    add_scenario_arguments(p)
    p.add_argument("--n", type=int, required=True, help="replicates (random draws) per grid cell")
    p.add_argument("--vary", type=vary_item, action="append", default=[], metavar="KEY=DIST",
                   help="a varied setting (repeatable), e.g. controller.alpha=uniform(0.5,2)")
    p.add_argument("--out", required=True, metavar="DIR", help="sweep folder (created if missing)")
    p.add_argument("--seed", type=int, default=0, help="seed of the random draws (default 0)")
    p.add_argument("--resume", action="store_true", help="continue the sweep in --out, skipping finished runs")
    p.add_argument("--retry-failed", action="store_true", help="with --resume, run failed runs again")
    add_overwrite_argument(p, "an earlier sweep (start afresh) or a result of another command")
    add_executor_options(p)
    p.add_argument("--chunk", type=int, default=1,
                   help="runs per task (default 1): more saves per-task overhead (Dask), but an interruption loses "
                        "up to CHUNK runs per worker")
    p.add_argument("--no-figures", action="store_true", help="skip the summary figures")
    p.add_argument("--dpi", type=int, default=110, help="resolution of the PNG figures (default 110)")
    p.add_argument("--quiet", action="store_true", help="print nothing on success")
    p.set_defaults(func=run)


def design_from_args(args: argparse.Namespace, scenario: Any) -> Any:
    """The :class:`~balsi.analysis.SweepDesign` the options describe, checked against the scenario.

    Examples
    --------
    >>> from balsi.scenario import load_scenario
    >>> ns = argparse.Namespace(n=5, seed=0, vary=[("controller.alpha", "grid(1, 2, 2)")], resume=False,
    ...                         retry_failed=False, dpi=110, chunk=1)
    >>> design_from_args(ns, load_scenario("pendulum")).size
    10
    """
    from ..analysis.design import SweepDesign
    from ..analysis.sweep import check_sweep_size

    if args.n < 1:
        raise InvalidArgumentError(f"--n must be a positive int, got {args.n}")
    if args.seed < 0:
        raise InvalidArgumentError(f"--seed must be >= 0, got {args.seed}")
    if args.retry_failed and not args.resume:
        raise InvalidArgumentError("--retry-failed needs --resume")
    if args.dpi <= 0:
        raise InvalidArgumentError(f"--dpi must be positive, got {args.dpi}")
    if not getattr(args, "no_figures", False):
        check_figure_size(*NOMINAL_FIGURE, args.dpi)  # before the runs, not after them
    if getattr(args, "chunk", 1) < 1:
        raise InvalidArgumentError(f"--chunk must be a positive int, got {args.chunk}")
    vary = dict(args.vary)
    if len(vary) != len(args.vary):
        raise InvalidArgumentError("--vary: each KEY may appear once")
    if getattr(args, "resume", False) and getattr(args, "overwrite", False):
        raise InvalidArgumentError("--resume and --overwrite exclude each other: continue the sweep, or replace it")
    for key in vary:
        scenario.get(key)  # an unknown key is an error naming it
    design = SweepDesign.for_scenario(scenario, args.n, vary, seed=args.seed)
    check_sweep_size(design, "--n × --vary")  # before any run is made
    return design


def _band(stats: dict[str, float]) -> str:
    if not stats.get("n"):
        return "n/a"
    return f"{stats['median']:.2e} [{stats['p05']:.2e}, {stats['p95']:.2e}] max {stats['max']:.2e}"


def _fmt(value: Any) -> str:
    return f"{value:g}" if isinstance(value, float) else str(value)


def print_summary(summary: dict[str, Any], stream: Any = None) -> None:
    """Print the error bands of a sweep summary, one line per grid cell.

    Examples
    --------
    >>> import pandas as pd
    >>> from balsi.analysis import summarise
    >>> t = pd.DataFrame({"run_id": [0], "status": ["ok"], "error": [""], "final_param_error": [1e-9],
    ...                   "final_error": [1e-6], "n_updates": [1], "first_trigger_time": [1.7]})
    >>> print_summary(summarise(t))  # doctest: +ELLIPSIS
    final relative parameter error ...
      all runs: 1/1 ok; |θ̂−θ|/|θ| 1.00e-09 [1.00e-09, 1.00e-09] max 1.00e-09; ...
      every successful run has a final parameter error below 1e-06
    """
    stream = sys.stdout if stream is None else stream
    groups = [("all runs", summary["overall"])] + [
        (", ".join(f"{k}={_fmt(v)}" for k, v in c["settings"].items()), c) for c in summary.get("cells", [])
    ]
    print("final relative parameter error and final tracking error: median [5 %, 95 %] max", file=stream)
    for label, g in groups:
        upd = ", ".join(f"{k}: {v}" for k, v in g["n_updates"].items()) or "n/a"
        print(f"  {label}: {g['n_ok']}/{g['n_runs']} ok; |θ̂−θ|/|θ| {_band(g['final_param_error'])}; "
              f"|e| {_band(g['final_error'])}; updates {{{upd}}}", file=stream)
    tol = summary.get("tolerance", 1e-6)
    verdict = "every" if summary["overall"]["all_below_tolerance"] else "NOT every"
    print(f"  {verdict} successful run has a final parameter error below {tol:g}", file=stream)
    for f in summary.get("failures", [])[:5]:
        print(f"  failed run {f['run_id']}: {f['error']}", file=stream)


def all_failed_message(report: dict[str, Any]) -> str:
    """The error of a study whose every run failed: the count and the first error.

    Examples
    --------
    >>> all_failed_message({"n_failed": 3, "n_runs": 3, "first_run_id": 0, "first_error": "E: x", "same_error": 3})
    'all 3 runs failed; the first (run 0): E: x (the same error in 3 of 3 runs)'
    """
    return (f"all {report['n_runs']} runs failed; the first (run {report['first_run_id']}): {report['first_error']} "
            f"(the same error in {report['same_error']} of {report['n_runs']} runs)")


def run(args: argparse.Namespace) -> int:
    """Execute ``balsi sweep``.

    Raises
    ------
    SimulationError
        When every run of the sweep failed (after the table and summary are written).

    Examples
    --------
    >>> import tempfile
    >>> p = argparse.ArgumentParser()
    >>> register(p.add_subparsers())
    >>> run(p.parse_args(["sweep", "pendulum", "--n", "1", "--out", tempfile.mkdtemp(), "--set",
    ...                   "simulation.horizon=0.5", "--workers", "0", "--no-figures", "--quiet"]))  # doctest: +SKIP
    0
    """
    from ..analysis.sweep import INFRA_RETRIES, LOST, TABLE_NAME, run_sweep

    out = check_out(args.out)
    scenario = scenario_from_args(args)
    design = design_from_args(args, scenario)
    res = run_sweep(scenario, design, out, executor=executor_from_args(args), resume=args.resume,
                    retry_failed=args.retry_failed, overwrite=args.overwrite, progress=progress_from_args(args),
                    figures=not args.no_figures, dpi=args.dpi, chunk=args.chunk)
    if res.n_lost:
        first = res.table[res.table["status"] == LOST].iloc[0]
        raise SimulationError(
            f"{res.n_lost} of {len(res.table)} runs were lost by the executor (workers that died, not the runs' "
            f"own failures), even after {INFRA_RETRIES} retries; the first (run {first['run_id']}): {first['error']}; "
            f"they are marked \"{LOST}\" in {res.out / TABLE_NAME}, and the same command with --resume runs them again"
        )
    if res.all_failed:
        raise SimulationError(f"{all_failed_message(res.summary['first_failure'])}; table {res.out / TABLE_NAME}")
    if not args.quiet:
        rate = res.n_executed / res.elapsed if res.elapsed > 0 else math.nan
        print(f"sweep of {scenario.name}: {res.n_executed} runs executed ({rate:.2f} runs/s), {res.n_skipped} "
              f"already finished; table {res.out / TABLE_NAME}")
        print(f"backends: {_backend_counts(res.table)}")
        print_summary(res.summary)
        if res.figures:
            print(f"figures: {', '.join(res.figures)}")
        print(f"see it: balsi report {res.out} (one HTML page with the distributions and the sortable table)")
    return 0
