"""``balsi compare``: BaLSI against Slotine–Li and fixed certainty equivalence on a scenario."""

from __future__ import annotations

import argparse
import contextlib
import re
import tomllib
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numpy as np

from ..core.checks import check_figure_size
from ..core.errors import InvalidArgumentError
from ..core.files import atomic_write, atomic_write_text, check_output_dir, staged_output
from .options import add_overwrite_argument, add_scenario_arguments, scenario_from_args
from .paper import DEFAULT_SCENARIO
from .running import NOMINAL_FIGURE, check_saved_figure
from .sweep import check_out

__all__ = ["register", "run", "format_table", "gain_value"]

#: The options of ``balsi compare`` by the :class:`~balsi.analysis.baselines.SlotineLiGains` field they set.
_SLOTINE_OPTIONS = {"lam": "--sl-lambda", "kd": "--sl-kd", "gamma": "--sl-gamma"}

_GAIN_HELP = "a number, a per-joint list [a, b] or a matrix [[a, b], [c, d]], as controller.alpha in a scenario"


def gain_value(text: str) -> Any:
    """argparse type of a gain: a TOML number, per-joint list or matrix (the scenario's forms).

    Parameters
    ----------
    text : str
        The option's value.

    Examples
    --------
    >>> gain_value("2"), gain_value("[1, 2]"), gain_value("[[1, 0], [0, 2]]")
    (2.0, [1.0, 2.0], [[1.0, 0.0], [0.0, 2.0]])
    """
    try:
        value = tomllib.loads(f"v = {text.strip()}")["v"]
    except tomllib.TOMLDecodeError:
        value = None

    def numeric(v: Any, depth: int) -> Any:
        if isinstance(v, bool):
            raise ValueError
        if isinstance(v, (int, float)):
            return float(v)
        if isinstance(v, list) and v and depth < 2:
            return [numeric(x, depth + 1) for x in v]
        raise ValueError

    try:
        return numeric(value, 0)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected {_GAIN_HELP}, got {text!r}") from None


def register(sub: Any) -> None:
    """Add the ``compare`` sub-command.

    Examples
    --------
    >>> p = argparse.ArgumentParser()
    >>> register(p.add_subparsers())
    >>> p.parse_args(["compare", "pendulum", "--out", "d", "--alpha", "[1, 2]"]).alpha
    [1.0, 2.0]
    """
    p = sub.add_parser(
        "compare",
        help="compare BaLSI with Slotine–Li adaptation and fixed certainty equivalence on a scenario",
        description=(
            "Simulate SCENARIO with three controllers sharing the plant, the reference, the initial condition and "
            "the initial guess: CE backstepping + BaLSI, the Slotine–Li adaptive controller (gradient adaptation "
            "on the identification model) and CE with the initial guess held. Prints and writes one table "
            "(compare.csv, compare.json: tracking error, settling, parameter error and convergence, peak torque "
            "max over t and joints of |τ_i|, RMS torque, effort) and one figure (compare.png) whose torque panel "
            "shows max_i |τ_i(t)|, so its peak is the table's."
        ),
    )
    add_scenario_arguments(p, default=DEFAULT_SCENARIO)
    p.add_argument("--out", required=True, metavar="DIR", help="output folder (created if missing)")
    add_overwrite_argument(p, "a result of another command (balsi run, sweep, ...)")
    p.add_argument("--alpha", type=gain_value, default=None,
                   help=f"CE controller gain α (BaLSI and fixed CE): {_GAIN_HELP}; same as --set controller.alpha=…")
    p.add_argument("--beta", type=gain_value, default=None, help="CE controller gain β, in the same forms")
    p.add_argument("--sl-lambda", type=gain_value, default=None,
                   help="Slotine–Li Λ [1/s], in the same forms (default: the CE controller's α)")
    p.add_argument("--sl-kd", type=gain_value, default=10.0, help="Slotine–Li K_D [N·m·s/rad], in the same forms "
                   "(default 10)")
    p.add_argument("--sl-gamma", type=float, default=5.0, help="Slotine–Li adaptation gain Γ (default 5)")
    p.add_argument("--dpi", type=int, default=110, help="resolution of the PNG figure (default 110)")
    p.add_argument("--quiet", action="store_true", help="print nothing on success")
    p.set_defaults(func=run)


def format_table(table: Any) -> str:
    """The comparison table as fixed-width text.

    Examples
    --------
    >>> import pandas as pd
    >>> t = pd.DataFrame([{"controller": "BaLSI", "final_error": 1e-5, "settling_time": 4.0, "iae": 1.2,
    ...                    "initial_param_error": 0.3, "final_param_error": 1e-9, "param_converged": True,
    ...                    "peak_torque": 40.0, "rms_torque": 8.0, "effort": 900.0}])
    >>> print(format_table(t).splitlines()[2][:12])
    BaLSI
    """
    head = (f"{'controller':<12} {'final |e|':>10} {'settle [s]':>10} {'IAE':>8} {'|θ̃|/|θ| 0':>10} "
            f"{'|θ̃|/|θ| end':>12} {'θ conv.':>7} {'peak τ':>8} {'RMS τ':>7} {'∫|τ|²':>9}")
    lines = [head, "-" * len(head)]
    for _, r in table.iterrows():
        settle = "never" if r["settling_time"] != r["settling_time"] else f"{r['settling_time']:.2f}"
        lines.append(
            f"{r['controller']:<12} {r['final_error']:>10.2e} {settle:>10} {r['iae']:>8.3f} "
            f"{r['initial_param_error']:>10.3f} {r['final_param_error']:>12.2e} "
            f"{'yes' if r['param_converged'] else 'no':>7} "
            f"{r['peak_torque']:>8.1f} {r['rms_torque']:>7.2f} {r['effort']:>9.0f}"
        )
    return "\n".join(lines)


@contextlib.contextmanager
def _slotine_option_named() -> Iterator[None]:
    """Name the option the user typed (``--sl-kd``) in an error about a Slotine–Li gain (``kd``)."""
    try:
        yield
    except InvalidArgumentError as exc:
        option = _SLOTINE_OPTIONS.get(str(exc).split(" ")[0].rstrip(":"), "")
        if not option:
            raise
        raise InvalidArgumentError(f"{option}: {exc}") from exc


def run(args: argparse.Namespace) -> int:
    """Execute ``balsi compare``.

    Examples
    --------
    >>> import tempfile
    >>> p = argparse.ArgumentParser()
    >>> register(p.add_subparsers())
    >>> run(p.parse_args(["compare", "pendulum", "--out", tempfile.mkdtemp(), "--set", "simulation.horizon=1",
    ...                   "--quiet"]))  # doctest: +SKIP
    0
    """
    import matplotlib.pyplot as plt

    from ..analysis.baselines import SlotineLiGains, compare
    from ..analysis.jsonio import dumps
    from ..plotting.analysis import comparison_figure

    if args.dpi <= 0:
        raise InvalidArgumentError(f"--dpi must be positive, got {args.dpi}")
    check_figure_size(*NOMINAL_FIGURE, args.dpi)  # before the runs, not after them
    out: Path = check_out(args.out)
    scenario = scenario_from_args(args)
    gains = {k: v for k, v in (("controller.alpha", args.alpha), ("controller.beta", args.beta)) if v is not None}
    if gains:
        scenario = scenario.replace(gains)
    with _slotine_option_named():
        slotine = SlotineLiGains(args.sl_lambda, args.sl_kd, args.sl_gamma)
    check_output_dir(out, kind="compare", overwrite=args.overwrite)  # after every input is checked
    shown: list[Any] = []

    def show(label: str) -> Any:  # one progress line per controller's run, closed when the next starts
        from ..analysis.progress import SimulationProgress

        for line in shown:
            line.close()
        shown.append(SimulationProgress(f"balsi compare: {label}"))
        return shown[-1]

    try:
        with _slotine_option_named():  # the gains' sizes are checked against the model there
            comp = compare(scenario, slotine=slotine, progress=None if args.quiet else show)
    finally:
        for line in shown:
            line.close()
    s = comp.settings
    ce = comp.cases["BaLSI"].controller_block

    def txt(m: Any) -> str:
        a = np.asarray(m, dtype=float)
        if a.ndim == 2 and np.allclose(a, np.diag(np.diag(a))):  # a diagonal gain: its diagonal
            d = np.diag(a)
            return f"{d[0]:g}" if np.allclose(d, d[0]) else "diag(" + ", ".join(f"{v:g}" for v in d) + ")"
        return re.sub(r"\s+", " ", str(a.tolist()))

    title = (f"{scenario.name}, same plant, reference and θ̂0: BaLSI and fixed CE with α = {txt(ce.alpha)}, "
             f"β = {txt(ce.beta)}; Slotine–Li with Λ = {txt(s['slotine_lambda'])}, $K_D$ = {txt(s['slotine_kd'])}, "
             f"Γ = {s['slotine_gamma']:g}")
    fig = comparison_figure(comp.traces, title)
    check_saved_figure(fig, args.dpi)
    with staged_output(out, kind="compare", overwrite=args.overwrite) as staging:
        fig.savefig(staging / "compare.png", dpi=args.dpi)
        plt.close(fig)
        with atomic_write(staging / "compare.csv", newline="") as fh:
            comp.table.to_csv(fh, index=False, float_format="%.10g")
        atomic_write_text(staging / "compare.json", dumps({"settings": s, "scenario_toml": scenario.to_toml(),
                                                           "table": comp.table.to_dict(orient="records"),
                                                           "figures": ["compare.png"]}))
    if not args.quiet:
        print(format_table(comp.table))
        print(f"wrote compare.png, compare.csv and compare.json to {out}")
    return 0
