"""``balsi paper``: reproduce the paper's two-link case study (figures, event table, summary)."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import Any

from ..core.errors import InvalidArgumentError, ScenarioError, SimulationError
from ..core.files import atomic_write, atomic_write_text, staged_output
from .options import add_overwrite_argument, add_scenario_arguments, output_folder, scenario_from_args
from .running import check_run_outputs, check_saved_figure, simulate_reporting

__all__ = ["register", "run", "reproduce", "SHORTHANDS", "command_options", "DEFAULT_SCENARIO", "warn"]

#: The scenario of the commands that take SCENARIO optionally (paper, tune, compare, linearise).
DEFAULT_SCENARIO = "paper"

#: Options of ``balsi paper`` that are shorthands of scenario keys: (option, key, help).
SHORTHANDS = (
    ("--horizon", "simulation.horizon", "simulated time [s]"),
    ("--period", "identifier.period", 'T, the longest time between updates [s], or "none" for no periodic update'),
    ("--alpha", "controller.alpha", "controller gain α: a scalar, a per-joint list '1,2' or a matrix '[[1,0],[0,2]]'"),
    ("--beta", "controller.beta", "controller gain β, in the same forms as --alpha"),
    ("--unknown", "identifier.unknown", "estimated parameters, comma-separated (the others are known exactly)"),
    ("--method", "simulation.method", "scipy ODE method (DOP853, RK45, Radau, ...)"),
    ("--rtol", "simulation.rtol", "solver relative tolerance"),
    ("--atol", "simulation.atol", "solver absolute tolerance"),
    ("--output-step", "simulation.output_step", "spacing of the recorded samples [s]"),
)


def _value(text: str) -> Any:
    from ..scenario.toml_io import parse_value

    return parse_value(text)


def register(sub: Any) -> None:
    """Add the ``paper`` sub-command.

    Parameters
    ----------
    sub : argparse._SubParsersAction
        The sub-command registry of ``balsi``.

    Examples
    --------
    >>> p = argparse.ArgumentParser()
    >>> register(p.add_subparsers())
    >>> p.parse_args(["paper", "--out", "x"]).scenario
    'paper'
    """
    p = sub.add_parser(
        "paper",
        help="reproduce the paper's two-link case study",
        description=(
            "Simulate a two-link scenario (default: the built-in 'paper') with the BaLSI identifier and "
            "without it (θ̂ = θ̂0 throughout), print the event table and the final errors, and write "
            "the paper's Figs. 2–8 (PNG), trajectory CSVs, the resolved scenario.toml and summary.json "
            "into --out. Options without a default shown take the scenario's value."
        ),
    )
    add_scenario_arguments(p, default=DEFAULT_SCENARIO)
    p.add_argument("--out", required=True, type=output_folder, help="output folder (created if missing)")
    add_overwrite_argument(p, "a result of another command (balsi run, sweep, ...)")
    for option, key, text in SHORTHANDS:
        p.add_argument(option, type=_value, default=None, metavar="VALUE", help=f"{text}; sets {key}")
    p.add_argument(
        "--plant",
        default="scenario",
        help="'fmu:PATH' runs the scenario on a two-link arm FMU (e.g. from 'balsi fmu build') with the "
        "scenario's model for identification; 'python' or 'scenario' (default) keeps the scenario's plant",
    )
    p.add_argument("--fmu-interface", choices=["me", "cs"], default="me",
                   help="with --plant fmu:PATH: Model Exchange or Co-Simulation (default: me)")
    p.add_argument("--fmu-step", type=float, default=None,
                   help="with --fmu-interface cs: communication step [s] (default: the FMU's own)")
    p.add_argument("--dpi", type=int, default=120, help="resolution of the PNG figures (default: 120)")
    p.add_argument("--no-figures", action="store_true", help="skip the figures (faster)")
    p.add_argument("--quiet", action="store_true", help="print nothing on success")
    p.set_defaults(func=run)


def _settings(args: argparse.Namespace, sc: Any) -> list[tuple[str, Any]]:
    """The shorthand options and ``--plant`` as scenario settings."""
    out: list[tuple[str, Any]] = []
    for option, key, _ in SHORTHANDS:
        value = getattr(args, option[2:].replace("-", "_"))
        if value is not None:
            out.append((key, value))
            if key == "identifier.unknown":  # known parameters are exact: drop their guesses
                names = [value] if isinstance(value, str) else list(value)
                guess = sc.identifier.theta_hat0  # a table, or "model" (kept as it is)
                out.append(("identifier.theta_hat0", guess if isinstance(guess, str) else
                            {k: v for k, v in guess.items() if k in names}))
    spec = args.plant
    if spec in ("scenario", "python"):
        if args.fmu_step is not None or args.fmu_interface != "me":
            raise InvalidArgumentError("--fmu-interface and --fmu-step apply to --plant fmu:PATH only")
        return out
    if not spec.startswith("fmu:") or len(spec) <= 4:
        raise InvalidArgumentError(f"--plant must be 'python' or 'fmu:PATH', got {spec!r}")
    # An arm FMU of the scenario's own parameters (as 'balsi fmu build' makes): its truth is the model's.
    plant: dict[str, Any] = {"fmu": str(Path(spec[4:]).resolve()), "interface": args.fmu_interface,
                             "theta_true": "model"}
    if args.fmu_step is not None:
        plant["step"] = args.fmu_step
    if sc.model is None:  # identify with the model the scenario simulated so far
        out.append(("model", sc.to_doc()["plant"]))
    out.append(("plant", plant))
    return out


#: The scenario keys that --plant, --fmu-interface and --fmu-step set, by option.
_PLANT_OPTIONS = (("--fmu-step", "plant.step"), ("--fmu-interface", "plant.interface"), ("--plant", "plant.fmu"))


def _with_option(message: str, keys: list[str]) -> str:
    """``KEY: …`` → ``--option (KEY): …`` when a shorthand option set KEY.

    Examples
    --------
    >>> _with_option("simulation.horizon: expected a positive number, got -3", ["simulation.horizon"])
    '--horizon (simulation.horizon): expected a positive number, got -3'
    """
    options = [(opt, key) for opt, key, _ in SHORTHANDS] + list(_PLANT_OPTIONS)
    for opt, key in options:
        if message.startswith(f"{key}:") and (key in keys or (key.startswith("plant.") and "plant" in keys)):
            return f"{opt} ({key}):{message[len(key) + 1:]}"
    return message


def command_options(args: argparse.Namespace) -> dict[str, Any]:
    """The command's options as plain values, for the summary's provenance.

    Parameters
    ----------
    args : argparse.Namespace
        Parsed arguments.

    Examples
    --------
    >>> command_options(argparse.Namespace(out=Path("r"), dpi=50, func=print))
    {'out': 'r', 'dpi': 50}
    """
    out: dict[str, Any] = {}
    for k, v in vars(args).items():
        if k in ("func", "command"):
            continue
        if isinstance(v, Path):
            v = str(v)
        elif k == "set":
            v = [f"{s.key}={s.value!r}" for s in v]
        out[k] = v
    return out


def warn(warnings: list[str], command: str) -> None:
    """Print each warning on stderr as ``COMMAND: warning: TEXT`` (also with ``--quiet``).

    Examples
    --------
    >>> import contextlib, io, sys
    >>> with contextlib.redirect_stderr(sys.stdout):
    ...     warn(["θ̂ stayed θ̂0"], "balsi run")
    balsi run: warning: θ̂ stayed θ̂0
    """
    for text in warnings:
        print(f"{command}: warning: {text}", file=sys.stderr)


def reproduce(args: argparse.Namespace) -> tuple[dict[str, Any], dict[str, Any]]:
    """Run both cases; return (summary without figures, artefacts for writing).

    Parameters
    ----------
    args : argparse.Namespace
        Parsed arguments of ``balsi paper``.
    """
    from ..cases.notes import identifier_warnings, scenario_changes
    from ..cases.report import paper_summary
    from ..models.two_link import TwoLinkArm

    sc = scenario_from_args(args)
    extra = _settings(args, sc)
    try:
        sc = sc.replace(dict(extra)) if extra else sc
        if str(getattr(args, "plant", "")).startswith("fmu:"):
            sc = sc.trust()  # the user named this FMU on the command line: that is the consent to load it
        case = sc.build(identify=True)
    except ScenarioError as exc:  # name the option the user typed next to the key it sets
        raise ScenarioError(_with_option(str(exc), [key for key, _ in extra])) from exc
    if not isinstance(case.model, TwoLinkArm) and not getattr(args, "no_figures", False):
        raise InvalidArgumentError(
            f"balsi paper draws the paper's two-link figures; scenario {sc.name!r} identifies a "
            f"{type(case.model).__name__} (use 'balsi run', or --no-figures)"
        )
    if case.theta_true is None and not getattr(args, "no_figures", False):
        raise InvalidArgumentError(
            "balsi paper's figures compare the estimates with the true parameters, which this plant does not "
            "give (an FMU plant declares them with plant.theta_true); use --no-figures or 'balsi run'"
        )
    case_fixed = sc.build(identify=False)
    if getattr(args, "out", None) is not None:
        check_run_outputs(args.out, None if getattr(args, "no_figures", False) else args.dpi, case, kind="paper",
                          overwrite=getattr(args, "overwrite", False))
    quiet = getattr(args, "quiet", True)
    res, stopped = simulate_reporting(case, "balsi paper: with identifier", quiet)
    # The companion loop may well diverge (that is what it shows): a guard ends it, and the
    # summary says when and why.
    res_fixed, stopped_fixed = simulate_reporting(case_fixed, "balsi paper: without identifier", quiet)
    summary = paper_summary(case, res, case_fixed, res_fixed, [], command_options(args))
    summary["status"] = res.status
    summary["stop_reason"] = None if stopped is None else str(stopped)
    summary["no_identifier"]["status"] = res_fixed.status
    summary["no_identifier"]["stop_reason"] = None if stopped_fixed is None else str(stopped_fixed)
    keys = [s.key for s in getattr(args, "set", [])] + [key for key, _ in extra]
    summary["scenario_changes"] = scenario_changes(sc, keys)
    summary["warnings"] = identifier_warnings(case, summary["events"]) if stopped is None else []
    art = {"case": case, "res": res, "case_fixed": case_fixed, "res_fixed": res_fixed, "scenario": sc,
           "stopped": stopped}
    return summary, art


def run(args: argparse.Namespace) -> int:
    """Execute ``balsi paper``.

    Parameters
    ----------
    args : argparse.Namespace
        Parsed arguments.
    """
    from ..analysis.jsonio import dumps
    from ..cases import report
    from ..cases.notes import describe_scenario

    if args.dpi <= 0:
        raise InvalidArgumentError(f"--dpi must be positive, got {args.dpi}")
    summary, art = reproduce(args)
    # Staged: an error or Ctrl-C leaves --out as it was, never with a half-written file.
    with staged_output(args.out, kind="paper", overwrite=args.overwrite) as staging:
        figures: list[str] = []
        if not args.no_figures:
            import matplotlib.pyplot as plt

            from ..plotting.paper import paper_figures

            for stem, fig in paper_figures(art["case"], art["res"], art["case_fixed"], art["res_fixed"]).items():
                check_saved_figure(fig, args.dpi)
                fig.savefig(staging / f"{stem}.png", dpi=args.dpi)
                plt.close(fig)
                figures.append(f"{stem}.png")
        summary["figures"] = figures
        for stem, key in (("trajectory", "res"), ("trajectory_no_identifier", "res_fixed")):
            case_key = "case" if key == "res" else "case_fixed"
            with atomic_write(staging / f"{stem}.csv", newline="") as fh:
                report.trajectory_table(art[case_key], art[key]).to_csv(fh, index=False, float_format="%.12g")
        atomic_write_text(staging / "scenario.toml", art["scenario"].to_toml())
        atomic_write_text(staging / "summary.json", dumps(summary))
    if art["stopped"] is not None:
        raise SimulationError(
            f"{art['stopped']}\nwhat was computed up to t = {art['res'].t[-1]:g} s is in {args.out}, marked "
            '"status": "stopped" in summary.json'
        ) from art["stopped"]
    warn(summary["warnings"], "balsi paper")
    if not args.quiet:
        described = describe_scenario(art["scenario"], summary["scenario_changes"])
        print(f"BaLSI on scenario {summary['scenario']!r}" + (f" ({described})" if described else "")
              + ": identifier events")
        print(report.event_table(summary))
        fin, fixed = summary["final"], summary["no_identifier"]
        theta_err = "unknown θ" if fin["theta_error_norm"] is None else f"|θ̂ − θ| = {fin['theta_error_norm']:.3e}"
        print(
            f"\nat t = {fin['t']:g} s  with identifier: |e| = {fin['error_norm']:.3e}, "
            f"{theta_err}, |τ| = {fin['torque_norm']:.3e}"
        )
        print(
            f"               without identifier: |e| = {fixed['final_error_norm']:.3e}, "
            f"|τ| = {fixed['final_torque_norm']:.3e}"
        )
        if fixed["stop_reason"] is not None:
            print(f"               (stopped at t = {art['res_fixed'].t[-1]:g} s: {fixed['stop_reason']})")
        print(f"wrote {len(summary['figures'])} figures, trajectory CSVs, scenario.toml and summary.json to {args.out}")
    return 0
