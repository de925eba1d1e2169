"""``balsi compare``: BaLSI against Slotine–Li and fixed certainty equivalence."""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Any

from ..core.errors import InvalidArgumentError
from ..core.files import atomic_write, atomic_write_text, staged_output

__all__ = ["register", "run", "format_table"]


def register(sub: Any) -> None:
    """Add the ``compare`` sub-command.

    Examples
    --------
    >>> p = argparse.ArgumentParser()
    >>> register(p.add_subparsers())
    >>> p.parse_args(["compare", "--out", "d"]).sl_kd
    10.0
    """
    p = sub.add_parser(
        "compare",
        help="compare BaLSI with Slotine–Li adaptation and fixed certainty equivalence",
        description=(
            "Simulate the paper scenario with three controllers sharing the plant, the reference, the initial "
            "condition and the initial guess: CE backstepping + BaLSI, the Slotine–Li adaptive controller "
            "(gradient adaptation) and CE with the initial guess held. Prints and writes one table "
            "(compare.csv, compare.json: tracking error, settling, parameter error and convergence, torque "
            "effort) and one figure (compare.png)."
        ),
        formatter_class=argparse.ArgumentDefaultsHelpFormatter,
    )
    p.add_argument("--out", required=True, type=Path, help="output folder (created if missing)")
    p.add_argument("--horizon", type=float, default=20.0, help="simulated time [s]")
    p.add_argument("--alpha", type=float, default=1.0, help="CE controller gain α (BaLSI and fixed CE)")
    p.add_argument("--beta", type=float, default=1.0, help="CE controller gain β (BaLSI and fixed CE)")
    p.add_argument("--sl-lambda", type=float, default=None, help="Slotine–Li Λ [1/s] (default: α)")
    p.add_argument("--sl-kd", type=float, default=10.0, help="Slotine–Li K_D [N·m·s/rad]")
    p.add_argument("--sl-gamma", type=float, default=5.0, help="Slotine–Li adaptation gain Γ")
    p.add_argument("--rtol", type=float, default=1e-9, help="solver relative tolerance")
    p.add_argument("--atol", type=float, default=1e-11, help="solver absolute tolerance")
    p.add_argument("--dpi", type=int, default=110, help="resolution of the PNG figure")
    p.add_argument("--quiet", action="store_true", help="print nothing on success")
    p.set_defaults(func=run)


def format_table(table: Any) -> str:
    """The comparison table as fixed-width text.

    Examples
    --------
    >>> from balsi.analysis import compare
    >>> print(format_table(compare(horizon=1.0).table).splitlines()[2][:12])
    BaLSI
    """
    head = (f"{'controller':<12} {'final |e|':>10} {'settle [s]':>10} {'IAE':>8} {'|θ̃|/|θ| 0':>10} "
            f"{'|θ̃|/|θ| end':>12} {'θ conv.':>7} {'peak τ':>8} {'RMS τ':>7} {'∫|τ|²':>9}")
    lines = [head, "-" * len(head)]
    for _, r in table.iterrows():
        settle = "never" if r["settling_time"] != r["settling_time"] else f"{r['settling_time']:.2f}"
        lines.append(
            f"{r['controller']:<12} {r['final_error']:>10.2e} {settle:>10} {r['iae']:>8.3f} "
            f"{r['initial_param_error']:>10.3f} {r['final_param_error']:>12.2e} {'yes' if r['param_converged'] else 'no':>7} "
            f"{r['peak_torque']:>8.1f} {r['rms_torque']:>7.2f} {r['effort']:>9.0f}"
        )
    return "\n".join(lines)


def run(args: argparse.Namespace) -> int:
    """Execute ``balsi compare``.

    Examples
    --------
    >>> import tempfile
    >>> p = argparse.ArgumentParser()
    >>> register(p.add_subparsers())
    >>> run(p.parse_args(["compare", "--out", tempfile.mkdtemp(), "--horizon", "1", "--quiet"]))
    0
    """
    import matplotlib.pyplot as plt

    from ..analysis.baselines import SlotineLiGains, compare
    from ..analysis.jsonio import dumps
    from ..plotting.analysis import comparison_figure

    if args.dpi <= 0:
        raise InvalidArgumentError(f"--dpi must be positive, got {args.dpi}")
    out: Path = args.out
    if out.exists() and not out.is_dir():
        raise InvalidArgumentError(f"--out {out} exists and is not a folder")
    comp = compare(horizon=args.horizon, alpha=args.alpha, beta=args.beta,
                   slotine=SlotineLiGains(args.sl_lambda, args.sl_kd, args.sl_gamma), rtol=args.rtol, atol=args.atol)
    s = comp.settings
    title = (f"Paper scenario, same plant, reference and θ̂0: BaLSI and fixed CE with α = {s['alpha']:g}, "
             f"β = {s['beta']:g}; Slotine–Li with Λ = {s['slotine_lambda']:g}, K_D = {s['slotine_kd']:g}, "
             f"Γ = {s['slotine_gamma']:g}")
    fig = comparison_figure(comp.traces, title)
    with staged_output(out) as staging:
        fig.savefig(staging / "compare.png", dpi=args.dpi)
        plt.close(fig)
        with atomic_write(staging / "compare.csv", newline="") as fh:
            comp.table.to_csv(fh, index=False, float_format="%.10g")
        atomic_write_text(staging / "compare.json", dumps({"settings": s, "table": comp.table.to_dict(orient="records"),
                                                           "figures": ["compare.png"]}))
    if not args.quiet:
        print(format_table(comp.table))
        print(f"wrote compare.png, compare.csv and compare.json to {out}")
    return 0
