"""``balsi run``: simulate any scenario and write its summary, trajectory and figures."""

from __future__ import annotations

import argparse
from typing import Any

from ..core.errors import InvalidArgumentError, SimulationError
from ..core.files import atomic_write, atomic_write_text, staged_output
from .options import add_overwrite_argument, add_scenario_arguments, output_folder, scenario_from_args
from .paper import command_options, warn
from .running import check_run_outputs, check_saved_figure, simulate_reporting

__all__ = ["register", "run", "FILES"]

#: What ``balsi run`` writes besides the figures.
FILES = ("summary.json", "trajectory.csv", "scenario.toml")


def register(sub: Any) -> None:
    """Add the ``run`` sub-command.

    Parameters
    ----------
    sub : argparse._SubParsersAction
        The sub-command registry of ``balsi``.

    Examples
    --------
    >>> p = argparse.ArgumentParser()
    >>> register(p.add_subparsers())
    >>> p.parse_args(["run", "pendulum", "--out", "x"]).scenario
    'pendulum'
    """
    p = sub.add_parser(
        "run",
        help="simulate a scenario: summary.json, trajectory.csv, figures",
        description=(
            "Build the scenario's closed loop (plant, certainty-equivalence controller, BaLSI identifier), "
            "simulate it and write into --out: summary.json (events, final errors, the scenario's TOML and "
            "digest, every option), trajectory.csv (units in the headers; the two rows of an event instant "
            "marked in event_row), scenario.toml (the resolved scenario: 'balsi run OUT/scenario.toml' "
            "reruns it) and the figures errors, torques, estimates and lyapunov (PNG)."
        ),
    )
    add_scenario_arguments(p)
    p.add_argument("--out", required=True, type=output_folder, help="output folder (created if missing)")
    add_overwrite_argument(p, "a result of another command (balsi paper, sweep, ...)")
    p.add_argument("--no-identifier", action="store_true",
                   help="run the companion loop instead: θ̂ fixed at the initial estimate throughout")
    p.add_argument("--dpi", type=int, default=120, help="resolution of the PNG figures (default: 120)")
    p.add_argument("--no-figures", action="store_true", help="skip the figures (faster)")
    p.add_argument("--quiet", action="store_true", help="print nothing on success")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    """Execute ``balsi run``.

    Parameters
    ----------
    args : argparse.Namespace
        Parsed arguments.
    """
    from ..analysis.jsonio import dumps
    from ..cases import report
    from ..cases.notes import describe_scenario, identifier_warnings, scenario_changes

    if args.dpi <= 0:
        raise InvalidArgumentError(f"--dpi must be positive, got {args.dpi}")
    sc = scenario_from_args(args)
    case = sc.build(identify=not args.no_identifier)
    check_run_outputs(args.out, None if args.no_figures else args.dpi, case, kind="run",
                      overwrite=args.overwrite)  # before the simulation
    res, stopped = simulate_reporting(case, f"balsi run {sc.name}", args.quiet)
    # Staged: an error or Ctrl-C leaves --out as it was, never with a half-written file.
    with staged_output(args.out, kind="run", overwrite=args.overwrite) as staging:
        figures: list[str] = []
        if not args.no_figures:
            import matplotlib.pyplot as plt

            from ..plotting.run import run_figures

            for stem, fig in run_figures(case, res).items():
                check_saved_figure(fig, args.dpi)
                fig.savefig(staging / f"{stem}.png", dpi=args.dpi)
                plt.close(fig)
                figures.append(f"{stem}.png")
        summary = report.run_summary(case, res, figures, command_options(args))
        summary["status"] = res.status
        summary["stop_reason"] = None if stopped is None else str(stopped)
        summary["scenario_changes"] = changes = scenario_changes(sc, [s.key for s in args.set])
        summary["warnings"] = identifier_warnings(case, summary["events"]) if stopped is None else []
        with atomic_write(staging / "trajectory.csv", newline="") as fh:
            report.trajectory_table(case, res).to_csv(fh, index=False, float_format="%.12g")
        atomic_write_text(staging / "scenario.toml", sc.to_toml())
        atomic_write_text(staging / "summary.json", dumps(summary))
    if stopped is not None:
        raise SimulationError(
            f"{stopped}\nwhat was computed up to t = {res.t[-1]:g} s is in {args.out}, marked "
            '"status": "stopped" in summary.json'
        ) from stopped
    warn(summary["warnings"], "balsi run")
    if not args.quiet:
        loop = "without identifier (θ̂ = θ̂0)" if args.no_identifier else "with the BaLSI identifier"
        described = describe_scenario(sc, changes)
        print(f"scenario {sc.name!r} {loop}" + (f": {described}" if described else ""))
        if not args.no_identifier:
            print(report.event_table(summary))
        fin = summary["final"]
        theta = "" if fin["theta_error_norm"] is None else f", |θ̂ − θ| = {fin['theta_error_norm']:.3e}"
        print(f"at t = {fin['t']:g} s: |e| = {fin['error_norm']:.3e}{theta}, |τ| = {fin['torque_norm']:.3e}")
        print(f"wrote {len(figures)} figures, {', '.join(FILES)} to {args.out}")
        print(f"see it: balsi report {args.out} (one HTML page), balsi animate {args.out} (the robot in 3-D)")
    return 0
