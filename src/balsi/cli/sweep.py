"""``balsi sweep``: Monte Carlo and grid studies of the paper scenario, resumable.

Also home of the options shared by the study commands (``tune``, ``sweep``):
where the runs execute and whether a progress bar is drawn.
"""

from __future__ import annotations

import argparse
import math
import sys
from pathlib import Path
from typing import Any

from ..core.errors import InvalidArgumentError
from .options import floats

__all__ = [
    "register",
    "run",
    "design_from_args",
    "print_summary",
    "floats",
    "add_executor_options",
    "executor_from_args",
    "progress_from_args",
]


def _grid_item(text: str) -> tuple[str, list[float]]:
    from ..analysis.design import GRID_FIELDS

    name, sep, values = text.partition("=")
    name = name.strip().replace("-", "_")
    if not sep or name not in GRID_FIELDS:
        raise argparse.ArgumentTypeError(f"expected NAME=V1,V2,... with NAME one of {', '.join(GRID_FIELDS)}, got {text!r}")
    return name, floats(values)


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
                   help="draw a progress bar on stderr (default: when stderr is a terminal)")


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
        return args.workers
    return None


def progress_from_args(args: argparse.Namespace) -> bool | None:
    """True, False or None (auto: a bar when stderr is a terminal).

    Examples
    --------
    >>> progress_from_args(argparse.Namespace(progress=None)) is None
    True
    """
    return args.progress


def register(sub: Any) -> None:
    """Add the ``sweep`` sub-command.

    Examples
    --------
    >>> p = argparse.ArgumentParser()
    >>> register(p.add_subparsers())
    >>> p.parse_args(["sweep", "--n", "5", "--out", "d", "--grid", "noise=0,0.01"]).grid
    [('noise', [0.0, 0.01])]
    """
    p = sub.add_parser(
        "sweep",
        help="Monte Carlo / grid study of the paper scenario (resumable, local or Dask)",
        description=(
            "Run N replicates of the paper scenario with random initial guesses (each unknown scaled by a factor "
            "drawn from --scale-range), optionally random initial conditions and gains, crossed with a grid "
            "(--grid NAME=V1,V2,...; e.g. --grid noise=0,0.001,0.003). Every finished run is appended to "
            "DIR/runs.csv at once; after an interruption, the same command with --resume skips the finished "
            "runs. A failing run is recorded with its error. Writes DIR/summary.json (error bands) and "
            "summary figures. Measurement noise is a seeded, smooth band-limited signal (a sum of cosines up to "
            "--noise-bandwidth) added to the q and q̇ that the controller and the identifier read; errors are "
            "judged on the true plant state."
        ),
        formatter_class=argparse.ArgumentDefaultsHelpFormatter,
    )
    p.add_argument("--n", type=int, required=True, help="replicates (random draws) per grid cell")
    p.add_argument("--out", type=Path, required=True, help="sweep folder (created if missing)")
    p.add_argument("--seed", type=int, default=0, help="seed of the random draws")
    p.add_argument("--scale-range", type=float, nargs=2, metavar=("LOW", "HIGH"), default=(0.3, 1.0),
                   help="initial guess of each unknown = true value times a factor drawn uniformly from [LOW, HIGH]")
    p.add_argument("--paper-guess", action="store_true", help="use the paper's initial guess instead of --scale-range")
    p.add_argument("--q0-spread", type=float, default=0.0, help="half-width of uniform perturbations of q(0) [rad]")
    p.add_argument("--qd0-spread", type=float, default=0.0, help="half-width of uniform perturbations of q̇(0) [rad/s]")
    p.add_argument("--alpha", type=float, default=1.0, help="controller gain α (times the identity)")
    p.add_argument("--beta", type=float, default=1.0, help="controller gain β (times the identity)")
    p.add_argument("--alpha-range", type=float, nargs=2, metavar=("LOW", "HIGH"), default=None,
                   help="draw α log-uniformly from [LOW, HIGH] instead")
    p.add_argument("--beta-range", type=float, nargs=2, metavar=("LOW", "HIGH"), default=None,
                   help="draw β log-uniformly from [LOW, HIGH] instead")
    p.add_argument("--period", type=float, default=5.0, help="T, the longest time between updates [s]; 0 disables it")
    p.add_argument("--margin", type=float, default=0.8, help="trigger margin c in a(e) = c|e|²")
    p.add_argument("--noise", type=float, default=0.0, help="RMS of the band-limited angle measurement noise [rad]")
    p.add_argument("--noise-rate", type=float, default=None, help="RMS of the rate noise [rad/s] (default: --noise)")
    p.add_argument("--noise-bandwidth", type=float, default=2.0, help="noise bandwidth [Hz]")
    p.add_argument("--update", choices=["auto", "exact", "relaxed"], default="auto",
                   help="update law: exact (21), relaxed (23); auto = relaxed if any run has noise")
    p.add_argument("--gamma", type=float, default=1e4,
                   help="γ of the relaxed update (23): the weight of the data misfit against moving θ̂")
    p.add_argument("--grid", type=_grid_item, action="append", default=[], metavar="NAME=V1,V2,...",
                   help="grid axis (repeatable), crossed with the replicates; NAME is one of alpha, beta, "
                        "period, margin, noise, noise_rate, gamma, scale (one factor for every unknown)")
    p.add_argument("--unknown", default="a1,a2,a3,a4", help="estimated parameters, comma-separated")
    p.add_argument("--horizon", type=float, default=20.0, help="simulated time of each run [s]")
    p.add_argument("--rtol", type=float, default=1e-9, help="solver relative tolerance")
    p.add_argument("--atol", type=float, default=1e-11, help="solver absolute tolerance")
    p.add_argument("--output-step", type=float, default=0.01, help="spacing of the samples the metrics use [s]")
    p.add_argument("--resume", action="store_true", help="continue the sweep in --out, skipping finished runs")
    p.add_argument("--retry-failed", action="store_true", help="with --resume, run failed runs again")
    add_executor_options(p)
    p.add_argument("--chunk", type=int, default=1,
                   help="runs per task: >1 saves per-task overhead (Dask), but an interruption loses up to "
                        "CHUNK runs per worker")
    p.add_argument("--no-figures", action="store_true", help="skip the summary figures")
    p.add_argument("--dpi", type=int, default=110, help="resolution of the PNG figures")
    p.add_argument("--quiet", action="store_true", help="print nothing on success")
    p.set_defaults(func=run)


def design_from_args(args: argparse.Namespace) -> Any:
    """The :class:`~balsi.analysis.SweepDesign` the options describe.

    Examples
    --------
    >>> p = argparse.ArgumentParser()
    >>> register(p.add_subparsers())
    >>> d = design_from_args(p.parse_args(["sweep", "--n", "5", "--out", "d", "--noise", "0.001"]))
    >>> d.size, d.base.update, d.base.noise_rate
    (5, 'relaxed', 0.001)
    """
    from ..analysis.design import SweepDesign
    from ..analysis.study import RunSpec

    if args.n < 1:
        raise InvalidArgumentError(f"--n must be a positive int, got {args.n}")
    if args.retry_failed and not args.resume:
        raise InvalidArgumentError("--retry-failed needs --resume")
    if args.dpi <= 0:
        raise InvalidArgumentError(f"--dpi must be positive, got {args.dpi}")
    if getattr(args, "chunk", 1) < 1:
        raise InvalidArgumentError(f"--chunk must be a positive int, got {args.chunk}")
    grid = dict(args.grid)
    if len(grid) != len(args.grid):
        raise InvalidArgumentError("--grid: each NAME may appear once")
    noise_rate = args.noise if args.noise_rate is None else args.noise_rate
    noisy = args.noise > 0 or noise_rate > 0 or any(v > 0 for k in ("noise", "noise_rate") for v in grid.get(k, []))
    update = ("relaxed" if noisy else "exact") if args.update == "auto" else args.update
    unknown = tuple(v.strip() for v in args.unknown.split(",") if v.strip())
    base = RunSpec(alpha=args.alpha, beta=args.beta, period=args.period if args.period > 0 else None,
                   margin=args.margin, noise=args.noise, noise_rate=noise_rate, noise_bandwidth=args.noise_bandwidth,
                   update=update, gamma=args.gamma, unknown=unknown, horizon=args.horizon, rtol=args.rtol,
                   atol=args.atol, output_step=args.output_step)
    return SweepDesign(n=args.n, seed=args.seed, scale_range=None if args.paper_guess else tuple(args.scale_range),
                       q0_spread=args.q0_spread, qd0_spread=args.qd0_spread,
                       alpha_range=None if args.alpha_range is None else tuple(args.alpha_range),
                       beta_range=None if args.beta_range is None else tuple(args.beta_range),
                       grid=grid, base=base)


def _band(stats: dict[str, float]) -> str:
    if not stats.get("n"):
        return "n/a"
    return f"{stats['median']:.2e} [{stats['p05']:.2e}, {stats['p95']:.2e}] max {stats['max']:.2e}"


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
        (", ".join(f"{k}={v:g}" for k, v in c["settings"].items()), c) for c in summary.get("cells", [])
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


def run(args: argparse.Namespace) -> int:
    """Execute ``balsi sweep``.

    Examples
    --------
    >>> import tempfile
    >>> p = argparse.ArgumentParser()
    >>> register(p.add_subparsers())
    >>> run(p.parse_args(["sweep", "--n", "1", "--out", tempfile.mkdtemp(), "--horizon", "1", "--workers", "0",
    ...                   "--no-figures", "--quiet"]))
    0
    """
    from ..analysis.sweep import run_sweep

    design = design_from_args(args)
    res = run_sweep(design, args.out, executor=executor_from_args(args), resume=args.resume,
                    retry_failed=args.retry_failed, progress=progress_from_args(args),
                    figures=not args.no_figures, dpi=args.dpi, chunk=args.chunk)
    if not args.quiet:
        rate = res.n_executed / res.elapsed if res.elapsed > 0 else math.nan
        print(f"sweep: {res.n_executed} runs executed ({rate:.2f} runs/s), {res.n_skipped} already finished; "
              f"table {res.out / 'runs.csv'}")
        print_summary(res.summary)
        if res.figures:
            print(f"figures: {', '.join(res.figures)}")
    return 0
