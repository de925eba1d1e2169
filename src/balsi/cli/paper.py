"""``balsi paper``: reproduce the paper's two-link case study (figures, event table, summary)."""

from __future__ import annotations

import argparse
import json
from pathlib import Path
from typing import Any

from ..core.errors import InvalidArgumentError
from ..core.files import atomic_write, atomic_write_text, staged_output
from .options import floats, gain, names

__all__ = ["register", "run", "reproduce"]


def register(sub: Any) -> None:
    """Add the ``paper`` sub-command."""
    p = sub.add_parser(
        "paper",
        help="reproduce the paper's two-link case study",
        description=(
            "Simulate the paper's two-link arm with the BaLSI identifier and without it "
            "(θ̂ = θ̂0 throughout), print the event table and the final errors, and write "
            "the paper's Figs. 2–8 (PNG), trajectory CSVs and summary.json into --out."
        ),
        formatter_class=argparse.ArgumentDefaultsHelpFormatter,
    )
    p.add_argument("--out", required=True, type=Path, help="output folder (created if missing)")
    p.add_argument("--horizon", type=float, default=20.0, help="simulated time [s]")
    p.add_argument("--period", type=float, default=5.0, help="T, the longest time between updates [s]; 0 disables it")
    p.add_argument("--alpha", type=floats, default=None, help="controller gain α: a scalar, a diagonal 'a1,a2' or a matrix 'a11,a12,a21,a22'; None is the identity")
    p.add_argument("--beta", type=floats, default=None, help="controller gain β: a scalar, a diagonal 'b1,b2' or a matrix 'b11,b12,b21,b22'; None is the identity")
    p.add_argument("--unknown", type=names, default="a1,a2,a3,a4", help="estimated parameters, comma-separated, from a1,a2,a3,a4,b1,b2c,b2s")
    p.add_argument(
        "--plant",
        default="python",
        help="the plant: 'python' (balsi.models.TwoLinkArm) or 'fmu:PATH' (a two-link arm FMU, e.g. from 'balsi fmu build')",
    )
    p.add_argument("--fmu-interface", choices=["me", "cs"], default="me", help="FMU interface: model exchange or co-simulation")
    p.add_argument("--fmu-step", type=float, default=1e-3, help="co-simulation communication step [s]")
    p.add_argument("--method", default="DOP853", help="scipy ODE method (DOP853, RK45, Radau, ...)")
    p.add_argument("--rtol", type=float, default=1e-9, help="solver relative tolerance")
    p.add_argument("--atol", type=float, default=1e-11, help="solver absolute tolerance")
    p.add_argument("--output-step", type=float, default=0.01, help="spacing of the recorded samples [s]")
    p.add_argument("--dpi", type=int, default=120, help="resolution of the PNG figures")
    p.add_argument("--no-figures", action="store_true", help="skip the figures (faster)")
    p.add_argument("--quiet", action="store_true", help="print nothing on success")
    p.set_defaults(func=run)


def _plant(args: argparse.Namespace) -> Any:
    """A fresh plant block for one run (None: the Python model)."""
    spec = args.plant
    if spec == "python":
        return None
    if not spec.startswith("fmu:") or len(spec) <= 4:
        raise InvalidArgumentError(f"--plant must be 'python' or 'fmu:PATH', got {spec!r}")
    from ..fmi import load

    kwargs = {"step": args.fmu_step} if args.fmu_interface == "cs" else {}
    return load(spec[4:], interface=args.fmu_interface, name="arm", **kwargs)


def reproduce(args: argparse.Namespace) -> tuple[dict[str, Any], dict[str, Any]]:
    """Run both cases; return (summary without figures, artefacts for writing)."""
    from ..cases.paper import paper
    from ..cases.report import paper_summary
    from ..hybrid.simulator import simulate

    common = dict(
        horizon=args.horizon,
        alpha=gain(args.alpha, "alpha"),
        beta=gain(args.beta, "beta"),
        unknown=args.unknown,
        method=args.method,
        rtol=args.rtol,
        atol=args.atol,
        output_step=args.output_step,
    )
    case = paper(identify=True, period=args.period if args.period > 0 else None, plant=_plant(args), **common)
    case_fixed = paper(identify=False, plant=_plant(args), **common)
    res = simulate(case)
    res_fixed = simulate(case_fixed)
    summary = paper_summary(case, res, case_fixed, res_fixed, [])
    return summary, {"case": case, "res": res, "case_fixed": case_fixed, "res_fixed": res_fixed}


def run(args: argparse.Namespace) -> int:
    """Execute ``balsi paper``."""
    from ..cases.report import event_table, trajectory_table

    if args.dpi <= 0:
        raise InvalidArgumentError(f"--dpi must be positive, got {args.dpi}")
    if args.out.exists() and not args.out.is_dir():
        raise InvalidArgumentError(f"--out {args.out} exists and is not a folder")
    summary, art = reproduce(args)
    # Staged: an error or Ctrl-C leaves --out as it was, never with a half-written file.
    with staged_output(args.out) as staging:
        figures: list[str] = []
        if not args.no_figures:
            import matplotlib.pyplot as plt

            from ..plotting.paper import paper_figures

            for stem, fig in paper_figures(art["case"], art["res"], art["case_fixed"], art["res_fixed"]).items():
                fig.savefig(staging / f"{stem}.png", dpi=args.dpi)
                plt.close(fig)
                figures.append(f"{stem}.png")
        summary["figures"] = figures
        for stem, key in (("trajectory", "res"), ("trajectory_no_identifier", "res_fixed")):
            case_key = "case" if key == "res" else "case_fixed"
            with atomic_write(staging / f"{stem}.csv", newline="") as fh:
                trajectory_table(art[case_key], art[key]).to_csv(fh, index=False, float_format="%.12g")
        atomic_write_text(staging / "summary.json", json.dumps(summary, indent=2) + "\n")
    if not args.quiet:
        print("BaLSI on the paper's two-link arm: identifier events")
        print(event_table(summary))
        fin, fixed = summary["final"], summary["no_identifier"]
        print(
            f"\nat t = {fin['t']:g} s  with identifier: |e| = {fin['error_norm']:.3e}, "
            f"|θ̂ − θ| = {fin['theta_error_norm']:.3e}, |τ| = {fin['torque_norm']:.3e}"
        )
        print(
            f"               without identifier: |e| = {fixed['final_error_norm']:.3e}, "
            f"|τ| = {fixed['final_torque_norm']:.3e}"
        )
        print(f"wrote {len(summary['figures'])} figures, trajectory CSVs and summary.json to {args.out}")
    return 0
