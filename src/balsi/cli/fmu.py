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
from .options import (
    add_overwrite_argument,
    add_scenario_arguments,
    input_file,
    names,
    output_folder,
    program,
    scenario_from_args,
    some_names,
)

__all__ = ["register", "run_build", "run_export", "run_export_plant", "run_export_loop", "run_check"]


def _positive(text: str) -> float:
    try:
        x = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a positive number, got {text!r}") from None
    if not (math.isfinite(x) and x > 0.0):
        raise argparse.ArgumentTypeError(f"expected a positive finite number, got {text!r}")
    return x


class _Help(argparse.ArgumentDefaultsHelpFormatter):
    """Show a default only where there is one, in CLI spelling (lists comma-separated)."""

    def _get_help_string(self, action: argparse.Action) -> str:
        default = action.default
        if action.required or default is None or default is False or default is argparse.SUPPRESS \
                or isinstance(action, argparse._HelpAction) or default == [] or "(default" in (action.help or ""):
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
    p.add_argument("--cc", type=program, default=None, help="C compiler of the gcc back end (default $CC or gcc)")
    p.add_argument("--quiet", action="store_true", help="print nothing on success")


def _add_controller_options(p: argparse.ArgumentParser) -> None:
    """The scenario and the FMU's own options (the rest of the configuration is the scenario's)."""
    add_scenario_arguments(p, default="paper")
    p.add_argument("--step", type=_positive, default=1e-3, help="communication step h of the default experiment [s]")
    p.add_argument("--host-delay", choices=["auto", "0", "1"], default="auto",
                   help="the host's loop delay in steps: 0 for Gauss-Seidel, 1 for Jacobi hosts (libcosim, the FMU "
                   "Container's default); auto finds it from tau_applied or the samples")
    p.add_argument("--reference", choices=["auto", "inputs", "generator"], default="auto",
                   help="where the law reads the reference: the FMU's own generator of the scenario's reference, or "
                   "the inputs q{i}_des, qd{i}_des, qdd{i}_des; auto: the generator for a moving reference, the inputs "
                   "for a set-point (the FMU parameter reference_source)")
    p.add_argument("--no-hold-compensation", action="store_true",
                   help="evaluate the law at the sampled state, not at the state predicted to the middle of the held "
                   "step")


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
    b.add_argument("--model", type=some_names, default=["TwoLinkArm"],
                   help="models to build, comma-separated (from fmus/models and fmus/testing, e.g. "
                   "TwoLinkArm,BouncingBall,LinearSystem)")
    b.set_defaults(func=run_build)

    e = actions.add_parser(
        "export-controller",
        help="write the adaptive controller (CE controller + BaLSI identifier + triggers) as a co-simulation FMU",
        description="Write DIR/BaLSIController-fmi2.fmu (and -fmi3.fmu) for a scenario: compiled C, self-contained, "
        "co-simulation, for any model balsi writes in C (the built-in models, any URDF robot). Inputs q{i}, qd{i} "
        "and the reference q{i}_des, qd{i}_des, qdd{i}_des (start: the reference at t = 0; a moving reference is "
        "generated by the FMU itself, see --reference), optionally tau{i}_applied; outputs tau{i}, the estimates "
        "{p}_hat, V, threshold, n_updates, last_update_time, last_rank, last_deferred, last_kind, "
        "torque_source_used, loop_delay_steps, q{i}_ref, qd{i}_ref, qdd{i}_ref. The scenario's gains, trigger, "
        "identifier settings and initial estimate become the FMU's start values; change them with --set.",
        formatter_class=_Help,
    )
    _add_build_options(e)
    _add_controller_options(e)
    e.set_defaults(func=run_export)

    _register_export_plant(actions)

    lp = actions.add_parser(
        "export-loop",
        help="write a scenario's closed loop (plant and controller FMUs, connections, parameters) as an SSP",
        description="Write DIR/BaLSILoop.ssp, an SSP 1.0 archive: SystemStructure.ssd with the scenario's plant and "
        "its controller as co-simulation FMUs (resources/), their connections (q, qd and, unless "
        "--no-tau-applied, tau_applied from the plant to the controller, tau from the controller to the plant), "
        "both FMUs' parameter values, and a default experiment with the communication step. The plant starts from "
        "the scenario's [initial] state. Load it with balsi.fmi.load_ssp, libcosim or any SSP tool.",
        formatter_class=_Help,
    )
    lp.add_argument("--out", required=True, type=output_folder, help="output folder (created if missing)")
    add_overwrite_argument(lp, "an SSP file of the same name")
    lp.add_argument("--fmi-version", choices=["2", "3"], default="2",
                    help="FMI version of both FMUs (libcosim reads FMI 2.0 only)")
    lp.add_argument("--stop-time", type=_positive, default=None,
                    help="end of the default experiment [s] (a multiple of --step; default the scenario's horizon)")
    lp.add_argument("--no-tau-applied", action="store_true",
                    help="leave the plant's tau_applied outputs unconnected (the controller is exact without them)")
    lp.add_argument("--sources", type=Path, default=None,
                    help="the fmus/ source folder (default: $BALSI_FMU_SOURCES or the repository's fmus/)")
    lp.add_argument("--cc", type=program, default=None, help="C compiler (default $CC or gcc)")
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
    c.add_argument("path", type=input_file, help="the .fmu file")
    c.add_argument("--interface", choices=["me", "cs"], default=None,
                   help="interface to check (default: every interface the FMU has)")
    c.add_argument("--load", action="store_true",
                   help="also load the FMU and instantiate it (runs its shared library's code)")
    c.set_defaults(func=run_check)
    register_describe(actions)


def _register_export_plant(actions: Any) -> None:
    ep = actions.add_parser(
        "export-plant",
        help="write a scenario's plant (a built-in model or any URDF robot) as FMUs (FMI 2.0 and 3.0, ME + CS)",
        description="Write the scenario's plant as DIR/<NAME>-fmi2.fmu and -fmi3.fmu, each with Model Exchange and "
        "Co-Simulation: inputs tau{i}, outputs q{i}, qd{i} (start values: the scenario's [initial]) and "
        "tau{i}_applied (the torque held over the last step), the true base parameters as parameters. "
        "Compiled C, self-contained, with its sources.",
        formatter_class=_Help,
    )
    add_scenario_arguments(ep)
    _add_build_options(ep)
    ep.add_argument("--name", default=None,
                    help="the FMU's model name, a C identifier (default: the scenario's name in CamelCase + Plant)")
    ep.add_argument("--cs-step", type=_positive, default=None,
                    help="largest step of the co-simulation interface's internal RK4 integrator [s] (default: that "
                    "of every balsi FMU)")
    ep.set_defaults(func=run_export_plant)


def _scenario_plant(sc: Any) -> tuple[Any, Any, Any]:
    """The scenario's plant model and its initial q, q̇."""
    from ..core.errors import ScenarioError
    from ..scenario.build import make_model

    if sc.plant.kind == "fmu":
        raise ScenarioError("plant: expected a model or a URDF robot to export, got an FMU (it is one already)")
    model = make_model(sc.plant, "plant", trust=sc.trusted)
    n = getattr(model, "n_dof", None)
    if n is None:
        raise ScenarioError(f"plant.factory: expected an EulerLagrangeModel to export, got {type(model).__name__}")
    start = []
    for key, values in (("initial.q", list(sc.initial.q)), ("initial.qd", list(sc.initial.qd))):
        if values and len(values) != n:  # named by its key (the exporter would name its q0 argument)
            raise ScenarioError(f"{key}: expected {n} value{'s' if n > 1 else ''} (one per joint), got {len(values)}")
        start.append(values or [0.0] * n)
    return model, start[0], start[1]


def run_export_plant(args: argparse.Namespace) -> int:
    """Execute ``balsi fmu export-plant``.

    Examples
    --------
    >>> from balsi.cli import main
    >>> main(["fmu", "export-plant", "three-link", "--out", "out"])  # doctest: +SKIP
    wrote out/ThreeLinkPlant-fmi2.fmu
    wrote out/ThreeLinkPlant-fmi3.fmu
    0
    """
    from ..core.files import check_new_files
    from ..fmi.build import fmu_filename
    from ..fmi.export_plant import export_plant, plant_name

    sc = scenario_from_args(args)
    model, q0, qd0 = _scenario_plant(sc)
    name = args.name or plant_name(sc.name)
    check_new_files(args.out, [fmu_filename(name, v) for v in args.fmi_version], overwrite=args.overwrite)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        results = export_plant(model, args.out, q0=q0, qd0=qd0, name=name, fmi_versions=args.fmi_version,
                               cs_step=args.cs_step, **_build_kwargs(args))
    _show_warnings(caught)
    _report(results, args.quiet)
    return 0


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


def _fmu_options(args: argparse.Namespace) -> dict[str, Any]:
    reference = {"auto": None, "inputs": 0, "generator": 1}[args.reference]
    return {"step": args.step, "host_delay": -1 if args.host_delay == "auto" else int(args.host_delay),
            "hold_compensation": not args.no_hold_compensation, "reference_source": reference}


def run_export(args: argparse.Namespace) -> int:
    """Execute ``balsi fmu export-controller``.

    Examples
    --------
    >>> from balsi.cli import main
    >>> main(["fmu", "export-controller", "ur5-payload", "--out", "out"])  # doctest: +SKIP
    wrote out/BaLSIController-fmi2.fmu
    wrote out/BaLSIController-fmi3.fmu
    0
    """
    from ..core.files import check_new_files
    from ..fmi.build import fmu_filename
    from ..fmi.export import CONTROLLER_MODEL, controller_config, export_controller

    case = scenario_from_args(args).build()
    if args.step > case.horizon:  # a communication step longer than the experiment the FMU declares
        raise InvalidArgumentError(f"--step: expected at most simulation.horizon = {case.horizon:g} s, got "
                                   f"{args.step:g}")
    controller_config(case, **_fmu_options(args))  # every option checked before anything is compiled
    check_new_files(args.out, [fmu_filename(CONTROLLER_MODEL, v) for v in args.fmi_version], overwrite=args.overwrite)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        results = export_controller(args.out, case, fmi_versions=args.fmi_version, **_fmu_options(args),
                                    **_build_kwargs(args))
    _show_warnings(caught)
    _report(results, args.quiet)
    return 0


def run_export_loop(args: argparse.Namespace) -> int:
    """Execute ``balsi fmu export-loop``.

    Examples
    --------
    >>> from balsi.cli import main
    >>> main(["fmu", "export-loop", "three-link", "--out", "out", "--step", "0.01"])  # doctest: +SKIP
    wrote out/BaLSILoop.ssp
    0
    """
    from ..core.files import check_new_files
    from ..fmi.export import controller_config
    from ..fmi.ssp import SSP_FILENAME, check_step_fits, export_loop

    scenario = scenario_from_args(args)
    case = scenario.build()
    if scenario.model is not None or case.theta_true is None or scenario.plant.kind == "fmu":
        what = {"fmu": "an FMU", "factory": "made by a factory"}.get(scenario.plant.kind, "not its [model]")
        raise InvalidArgumentError(
            f"SCENARIO: expected a plant that is the identification model (a built-in model or a URDF robot), got "
            f"{scenario.name!r} whose plant is {what}"
        )
    controller_config(case, **_fmu_options(args))  # checked before anything is compiled
    stop = case.horizon if args.stop_time is None else args.stop_time
    if args.step > stop:
        raise InvalidArgumentError(f"--step: expected at most the stop time {stop:g} s (--stop-time, default "
                                   f"simulation.horizon), got {args.step:g}")
    check_step_fits(args.step, 0.0, stop)
    check_new_files(args.out, [SSP_FILENAME], overwrite=args.overwrite)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        path = export_loop(args.out, case, q0=scenario.initial.q or None, qd0=scenario.initial.qd or None,
                           stop_time=stop, fmi_version=f"{args.fmi_version}.0", applied=not args.no_tau_applied,
                           sources=args.sources, compiler=args.cc, **_fmu_options(args))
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
