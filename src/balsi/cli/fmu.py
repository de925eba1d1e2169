"""``balsi fmu``: build the plant FMUs, export the adaptive controller, check and describe an FMU."""

from __future__ import annotations

import argparse
import math
import sys
import warnings
from pathlib import Path
from typing import Any

from ..core.errors import InvalidArgumentError
from .fmu_describe import register_describe
from .options import add_overwrite_argument, floats, gain, names, output_folder

__all__ = ["register", "run_build", "run_export", "run_export_loop", "run_check"]


def _positive(text: str) -> float:
    try:
        x = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a positive number, got {text!r}") from None
    if not (math.isfinite(x) and x > 0.0):
        raise argparse.ArgumentTypeError(f"expected a positive finite number, got {text!r}")
    return x


def _non_negative(text: str) -> float:
    try:
        x = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number >= 0, got {text!r}") from None
    if not (math.isfinite(x) and x >= 0.0):
        raise argparse.ArgumentTypeError(f"expected a finite number >= 0, got {text!r}")
    return x


def _period(text: str) -> float | None:
    """T in seconds, or 'none' for no periodic update (the one spelling; 0, negative, NaN refused)."""
    if text.strip().lower() == "none":
        return None
    try:
        x = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a period in seconds or 'none', got {text!r}") from None
    if not (math.isfinite(x) and x > 0.0):
        raise argparse.ArgumentTypeError(f"the period must be positive and finite, or 'none' (no periodic update); "
                                         f"got {text!r}")
    return x


class _Help(argparse.ArgumentDefaultsHelpFormatter):
    """Show a default only where there is one, in CLI spelling (lists comma-separated)."""

    def _get_help_string(self, action: argparse.Action) -> str:
        default = action.default
        if action.required or default is None or default is False or default is argparse.SUPPRESS \
                or isinstance(action, argparse._HelpAction):
            return action.help or ""
        if isinstance(default, (list, tuple)):
            default = ",".join(f"{x:.6g}" if isinstance(x, float) else str(x) for x in default)
        return f"{action.help} (default: {str(default).replace('%', '%%')})"


def _versions(text: str) -> list[str]:
    out = []
    for v in names(text):
        key = {"2": "2.0", "2.0": "2.0", "3": "3.0", "3.0": "3.0"}.get(v)
        if key is None:
            raise argparse.ArgumentTypeError(f"FMI versions are 2 and/or 3, got {v!r}")
        out.append(key)
    if not out:
        raise argparse.ArgumentTypeError("give at least one FMI version")
    return out


def _add_build_options(p: argparse.ArgumentParser) -> None:
    p.add_argument("--out", required=True, type=output_folder, help="output folder (created if missing)")
    add_overwrite_argument(p, "FMU files of the same names")
    p.add_argument("--fmi-version", type=_versions, default=["2.0", "3.0"], metavar="2,3",
                   help="FMI versions to build, comma-separated")
    p.add_argument("--sources", type=Path, default=None,
                   help="the fmus/ source folder (default: $BALSI_FMU_SOURCES or the repository's fmus/)")
    p.add_argument("--backend", choices=["gcc", "fmpy"], default="gcc",
                   help="compile with the C compiler directly, or with fmpy.build's CMake project")
    p.add_argument("--cc", default=None, help="C compiler of the gcc back end (default $CC or gcc)")
    p.add_argument("--quiet", action="store_true", help="print nothing on success")


def _add_controller_options(p: argparse.ArgumentParser) -> None:
    p.add_argument("--period", type=_period, default=5.0,
                   help="T, the longest time between updates [s], or 'none' for no periodic update")
    p.add_argument("--no-trigger", action="store_true", help="disable the regulation trigger (updates only every T)")
    p.add_argument("--alpha", type=floats, default=None,
                   help="gain α: a scalar, a diagonal 'a1,a2' or a matrix 'a11,a12,a21,a22'; default the identity")
    p.add_argument("--beta", type=floats, default=None,
                   help="gain β: a scalar, a diagonal 'b1,b2' or a matrix 'b11,b12,b21,b22'; default the identity")
    p.add_argument("--theta-hat0", type=floats, default=None,
                   help="initial estimate θ̂0 of a1,a2,a3,a4,b1,b2c,b2s (7 values, --theta-hat0=... if the first "
                   "is negative); default the paper's guess; the parameters not in --unknown take the true values")
    p.add_argument("--unknown", type=names, default=["a1", "a2", "a3", "a4"],
                   help="estimated parameters, comma-separated, from a1,a2,a3,a4,b1,b2c,b2s")
    p.add_argument("--q-des", type=floats, default=[-math.pi / 2, 0.0],
                   help="the set-point q1_des,q2_des [rad] (start values of the reference inputs); write "
                   "negative values as --q-des=-1.57,0")
    p.add_argument("--position-weight", type=_positive, default=1.0,
                   help="w_p of the trigger's V = (w_p|e1|² + w_v|e2|²)/2")
    p.add_argument("--velocity-weight", type=_positive, default=2.5, help="w_v of the trigger's V")
    p.add_argument("--margin", type=_positive, default=0.8, help="c of the trigger margin a(e) = c|e|²")
    p.add_argument("--rank-tol", type=_positive, default=1e-10, help="relative eigenvalue threshold for the rank of G")
    p.add_argument("--data-tol", type=_non_negative, default=1e-8,
                   help="keep θ̂ when |Z − Gθ̂| ≤ data_tol (|G||θ̂| + |Z|)")
    p.add_argument("--gravity-sign", type=int, choices=[-1, 1], default=-1,
                   help="σ of the arm model (-1: eq. (45) as printed)")


def register(sub: Any) -> None:
    """Add the ``fmu`` sub-command with ``build``, ``export-controller`` and ``check``.

    Examples
    --------
    >>> import argparse
    >>> parser = argparse.ArgumentParser(prog="balsi")
    >>> register(parser.add_subparsers(dest="command"))
    >>> parser.parse_args(["fmu", "build", "--out", "fmus-out"]).fmi_version
    ['2.0', '3.0']
    """
    fmu = sub.add_parser(
        "fmu",
        help="build plant FMUs, export the adaptive controller as an FMU, check an FMU",
        description="FMI 2.0/3.0 exchange: plant FMUs of the two-link arm, the BaLSI controller as a "
        "co-simulation FMU, and a safety/validation check of any FMU.",
    )
    actions = fmu.add_subparsers(dest="fmu_command", metavar="ACTION")
    actions.required = True

    b = actions.add_parser(
        "build",
        help="build the two-link arm FMUs (FMI 2.0 and 3.0, Model Exchange + Co-Simulation)",
        description="Compile the plant FMUs from the C sources in fmus/ on this machine and write "
        "DIR/TwoLinkArm-fmi2.fmu and DIR/TwoLinkArm-fmi3.fmu (each with Model Exchange and Co-Simulation, "
        "and its sources). Uses gcc (or fmpy.build) with fmpy's FMI headers; nothing is downloaded.",
        formatter_class=_Help,
    )
    _add_build_options(b)
    b.add_argument("--model", type=names, default=["TwoLinkArm"],
                   help="models to build, comma-separated (from fmus/models and fmus/testing, e.g. "
                   "TwoLinkArm,BouncingBall,LinearSystem)")
    b.set_defaults(func=run_build)

    e = actions.add_parser(
        "export-controller",
        help="write the adaptive controller (CE controller + BaLSI identifier + triggers) as a co-simulation FMU",
        description="Write DIR/BaLSIController-fmi2.fmu (and -fmi3.fmu): compiled C, self-contained, "
        "co-simulation. Inputs q1,q2,qd1,qd2 and the reference q{i}_des,qd{i}_des,qdd{i}_des (start: the "
        "set-point); outputs tau1,tau2, the estimates {p}_hat, V, threshold, n_updates, last_update_time, "
        "last_rank, last_kind. The options below become the FMU's start values; the defaults are the paper's scenario.",
        formatter_class=_Help,
    )
    _add_build_options(e)
    _add_controller_options(e)
    e.set_defaults(func=run_export)

    lp = actions.add_parser(
        "export-loop",
        help="write the closed loop (arm FMU + controller FMU, connections, parameters) as DIR/BaLSILoop.ssp",
        description="Write DIR/BaLSILoop.ssp, an SSP 1.0 archive: SystemStructure.ssd with the two co-simulation "
        "FMUs (resources/), their connections (q, qd and tau_applied from the arm to the controller, tau from the "
        "controller to the arm), the controller's and the arm's parameter values, and a default experiment with "
        "the communication step. Load it with balsi.fmi.load_ssp, libcosim or any SSP tool.",
        formatter_class=_Help,
    )
    lp.add_argument("--out", required=True, type=output_folder, help="output folder (created if missing)")
    add_overwrite_argument(lp, "an SSP file of the same name")
    lp.add_argument("--fmi-version", choices=["2", "3"], default="2",
                    help="FMI version of both FMUs (libcosim reads FMI 2.0 only)")
    lp.add_argument("--step", type=_positive, default=1e-3, help="communication step h [s]")
    lp.add_argument("--stop-time", type=_positive, default=20.0,
                    help="end of the default experiment [s] (a multiple of --step)")
    lp.add_argument("--q0", type=floats, default=[0.0, math.pi / 6],
                    help="initial arm angles q1,q2 [rad] (--q0=-0.1,0.2 if the first is negative)")
    lp.add_argument("--qd0", type=floats, default=[-0.4, -0.1],
                    help="initial arm rates qd1,qd2 [rad/s] (--qd0=-0.4,-0.1)")
    lp.add_argument("--sources", type=Path, default=None,
                    help="the fmus/ source folder (default: $BALSI_FMU_SOURCES or the repository's fmus/)")
    lp.add_argument("--cc", default=None, help="C compiler (default $CC or gcc)")
    lp.add_argument("--quiet", action="store_true", help="print nothing on success")
    _add_controller_options(lp)
    lp.set_defaults(func=run_export_loop)

    c = actions.add_parser(
        "check",
        help="check an FMU: archive safety, FMI version, model description, binary (--load: load it too)",
        description="Run balsi's import checks on an FMU (paths, FMI version, fmpy validation, binary for "
        "this platform) and print its declared signals, without loading any native code. With --load it is "
        "also loaded as a block (its shared library runs: only for FMUs you trust). Exit status 2 on a problem.",
        formatter_class=_Help,
    )
    c.add_argument("path", type=Path, help="the .fmu file")
    c.add_argument("--interface", choices=["me", "cs"], default=None,
                   help="interface to check (default: every interface the FMU has)")
    c.add_argument("--load", action="store_true",
                   help="also load the FMU and instantiate it (runs its shared library's code)")
    c.set_defaults(func=run_check)
    register_describe(actions)


def _report(results: list[Any], quiet: bool) -> None:
    if quiet:
        return
    for r in results:
        note = " (compiler warnings, see above)" if r.compiler_output else ""
        print(f"wrote {r.path}{note}")


def _build_kwargs(args: argparse.Namespace) -> dict[str, Any]:
    return {"sources": args.sources, "compiler": args.cc, "backend": args.backend}


def _show_warnings(caught: list[Any]) -> None:
    for w in caught:
        print(f"warning: {w.message}", file=sys.stderr)


def run_build(args: argparse.Namespace) -> int:
    """Execute ``balsi fmu build``.

    Examples
    --------
    >>> from balsi.cli import main
    >>> main(["fmu", "build", "--out", "build/fmus"])  # doctest: +SKIP
    wrote build/fmus/TwoLinkArm-fmi2.fmu
    wrote build/fmus/TwoLinkArm-fmi3.fmu
    0
    """
    from ..core.files import check_new_files
    from ..fmi.build import build_fmus, fmu_filename

    check_new_files(args.out, [fmu_filename(m, v) for m in args.model for v in args.fmi_version],
                    overwrite=args.overwrite)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        results = build_fmus(args.out, models=args.model, fmi_versions=args.fmi_version, **_build_kwargs(args))
    _show_warnings(caught)
    _report(results, args.quiet)
    return 0


def run_export(args: argparse.Namespace) -> int:
    """Execute ``balsi fmu export-controller``.

    Examples
    --------
    >>> from balsi.cli import main
    >>> main(["fmu", "export-controller", "--out", "out", "--period", "2"])  # doctest: +SKIP
    wrote out/BaLSIController-fmi2.fmu
    wrote out/BaLSIController-fmi3.fmu
    0
    """
    from ..core.files import check_new_files
    from ..fmi.build import fmu_filename
    from ..fmi.export import CONTROLLER_MODEL, controller_start_values, export_controller

    options = _controller_options(args)
    controller_start_values(**options)  # every option checked before anything is compiled
    check_new_files(args.out, [fmu_filename(CONTROLLER_MODEL, v) for v in args.fmi_version], overwrite=args.overwrite)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        results = export_controller(args.out, fmi_versions=args.fmi_version, **options, **_build_kwargs(args))
    _show_warnings(caught)
    _report(results, args.quiet)
    return 0


def _controller_options(args: argparse.Namespace) -> dict[str, Any]:
    from ..cases.paper import paper_theta_hat0
    from ..models.two_link import TwoLinkArm

    model = TwoLinkArm(gravity_sign=args.gravity_sign)
    return dict(
        period=args.period,
        trigger=not args.no_trigger,
        alpha=gain(args.alpha, "alpha"),
        beta=gain(args.beta, "beta"),
        theta_hat0=paper_theta_hat0(model) if args.theta_hat0 is None else args.theta_hat0,
        unknown=args.unknown,
        q_des=args.q_des,
        position_weight=args.position_weight,
        velocity_weight=args.velocity_weight,
        margin=args.margin,
        rank_tol=args.rank_tol,
        data_tol=args.data_tol,
        model=model,
    )


def run_export_loop(args: argparse.Namespace) -> int:
    """Execute ``balsi fmu export-loop``.

    Examples
    --------
    >>> from balsi.cli import main
    >>> main(["fmu", "export-loop", "--out", "out", "--step", "0.01"])  # doctest: +SKIP
    wrote out/BaLSILoop.ssp
    0
    """
    from ..core.files import check_new_files
    from ..fmi.export import controller_start_values
    from ..fmi.ssp import SSP_FILENAME, check_step_fits, export_loop

    if len(args.q0) != 2 or len(args.qd0) != 2:
        raise InvalidArgumentError(f"--q0 and --qd0 take 2 values each, got {len(args.q0)} and {len(args.qd0)}")
    options = _controller_options(args)
    controller_start_values(**options)  # checked before anything is compiled
    check_step_fits(args.step, 0.0, args.stop_time)
    check_new_files(args.out, [SSP_FILENAME], overwrite=args.overwrite)
    start = {"q1": args.q0[0], "q2": args.q0[1], "qd1": args.qd0[0], "qd2": args.qd0[1]}
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        path = export_loop(args.out, step=args.step, stop_time=args.stop_time, fmi_version=f"{args.fmi_version}.0",
                           plant_start=start, sources=args.sources, compiler=args.cc, **options)
    _show_warnings(caught)
    if not args.quiet:
        print(f"wrote {path}")
    return 0


def run_check(args: argparse.Namespace) -> int:
    """Execute ``balsi fmu check``.

    Without ``--load`` nothing native runs: the archive, FMI version, model description
    and the presence of this platform's binary are checked and the declared signals
    printed. With ``--load`` the FMU is also loaded (its shared library runs) and set up
    as a block.

    Examples
    --------
    >>> from balsi.cli import main
    >>> main(["fmu", "check", "TwoLinkArm-fmi2.fmu"])  # doctest: +SKIP
    TwoLinkArm-fmi2.fmu: FMI 2.0 ME ok (not loaded): inputs ['tau1', 'tau2'], outputs ['q1', 'q2', 'qd1', 'qd2'], ...
    0
    """
    from ..fmi.safety import extract_fmu, interface_summary

    with extract_fmu(args.path, None) as probe:
        md = probe.model_description
    has = [k for k, v in (("me", md.modelExchange), ("cs", md.coSimulation)) if v is not None]
    interfaces = [args.interface] if args.interface else has
    if not interfaces:
        raise InvalidArgumentError(f"{args.path} has neither a Model Exchange nor a Co-Simulation interface")
    for interface in interfaces:
        if args.load:
            _check_loaded(args.path, interface, md)
            continue
        with extract_fmu(args.path, interface) as fmu:
            info = interface_summary(fmu)
        print(f"{args.path}: FMI {fmu.fmi_version} {interface.upper()} ok (not loaded): inputs {info['inputs']}, "
              f"outputs {info['outputs']}, {info['states']} states, {info['event_indicators']} event indicators, "
              f"binary {fmu.library.name if fmu.library else '?'}; --load also runs it")
    return 0


def _check_loaded(path: Path, interface: str, md: Any) -> None:
    from ..fmi.blocks import load

    exp = md.defaultExperiment
    # A co-simulation FMU without a default step is checked at 1 ms.
    step = 1e-3 if interface == "cs" and (exp is None or exp.stepSize is None) else None
    with load(path, interface, step=step) as block:
        print(f"{path}: FMI {block.fmi_version} {interface.upper()} ok (loaded): inputs {block.input_labels}, "
              f"outputs {block.output_labels}, {block.nstates} states, {len(block.events)} events")
