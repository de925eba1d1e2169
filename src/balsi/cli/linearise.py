"""``balsi linearise``: the closed loop's eigenvalues at the set-point of a scenario."""

from __future__ import annotations

import argparse
import csv
import io
import tempfile
from pathlib import Path
from typing import Any

import numpy as np

from ..core.errors import InvalidArgumentError, OutputError
from ..core.files import atomic_write_text
from .options import add_overwrite_argument, add_scenario_arguments, scenario_from_args
from .paper import DEFAULT_SCENARIO

__all__ = ["register", "run", "eigen_records", "OUT_FORMATS"]

#: File suffixes ``--out`` writes, and their formats.
OUT_FORMATS = {".csv": "csv", ".json": "json"}


def register(sub: Any) -> None:
    """Add the ``linearise`` sub-command.

    Examples
    --------
    >>> p = argparse.ArgumentParser()
    >>> register(p.add_subparsers())
    >>> p.parse_args(["linearise", "pendulum", "--at", "theta_hat0"]).at
    'theta_hat0'
    """
    from ..analysis.linearise import OPERATING_POINTS

    p = sub.add_parser(
        "linearise",
        help="eigenvalues of a scenario's closed loop linearised at its set-point",
        description=(
            "Hold θ̂ (the identifier's estimate) at the true parameters (--at theta, the loop after identification) "
            "or at the initial estimate (--at theta_hat0, the loop before the first update), find the equilibrium "
            "at the set-point and linearise the flow between events there (central differences of the diagram's "
            "right-hand side; an FMU plant needs model exchange). Prints the eigenvalues, the spectral abscissa "
            "max Re λ and the smallest damping ratio; --out FILE.csv or FILE.json writes them."
        ),
    )
    add_scenario_arguments(p, default=DEFAULT_SCENARIO)
    p.add_argument("--at", choices=OPERATING_POINTS, default="theta",
                   help="hold θ̂ = θ (theta, the default) or θ̂ = θ̂0 (theta_hat0)")
    p.add_argument("--out", type=Path, default=None, metavar="FILE",
                   help="write the eigenvalues to FILE.csv or FILE.json")
    add_overwrite_argument(p, "an existing FILE")
    p.add_argument("--quiet", action="store_true", help="print nothing on success")
    p.set_defaults(func=run)


def eigen_records(eigenvalues: Any) -> list[dict[str, float]]:
    """One record per eigenvalue: real and imaginary part, modulus and damping ratio −Re λ/|λ|.

    Parameters
    ----------
    eigenvalues : array_like
        A spectrum (sorted here by real part, then imaginary part).

    Examples
    --------
    >>> eigen_records([-1 + 1j, -2])[0]
    {'real': -2.0, 'imag': 0.0, 'modulus': 2.0, 'damping': 1.0}
    """
    ev = np.asarray(eigenvalues, dtype=complex).reshape(-1)
    ev = ev[np.lexsort((ev.imag, ev.real))]
    out = []
    for lam in ev:
        mod = abs(lam)
        out.append({"real": float(lam.real), "imag": float(lam.imag), "modulus": float(mod),
                    "damping": float(-lam.real / mod) if mod > 0 else 1.0})
    return out


def _csv(records: list[dict[str, float]]) -> str:
    buf = io.StringIO()
    w = csv.DictWriter(buf, fieldnames=["real", "imag", "modulus", "damping"], lineterminator="\n")
    w.writeheader()
    for r in records:
        w.writerow({k: repr(v) for k, v in r.items()})
    return buf.getvalue()


def _check_out_file(out: Path, overwrite: bool) -> str:
    """The format of ``--out FILE``, after refusing a name, folder or place that cannot take it."""
    fmt = OUT_FORMATS.get(out.suffix.lower())
    if fmt is None or str(out).strip() == "":
        raise InvalidArgumentError(f"--out: expected a file name ending in .csv or .json, got {str(out)!r}")
    parent = out.parent
    if not parent.is_dir():
        raise InvalidArgumentError(f"--out {out}: the folder {parent} does not exist")
    if out.is_dir():
        raise InvalidArgumentError(f"--out {out} is a folder; give a file name ending in .csv or .json")
    if out.exists() and not overwrite:
        raise OutputError(f"--out: {out} already exists; choose another file name, or pass --overwrite to replace it")
    try:  # can a file be created there? (permissions, a read-only mount, /proc): asked before computing
        with tempfile.NamedTemporaryFile(dir=parent, prefix=".balsi-probe-"):
            pass
    except OSError as exc:
        raise OutputError(f"--out {out} cannot be written: {exc.strerror or exc}") from exc
    return fmt


def run(args: argparse.Namespace) -> int:
    """Execute ``balsi linearise``.

    Examples
    --------
    >>> p = argparse.ArgumentParser()
    >>> register(p.add_subparsers())
    >>> run(p.parse_args(["linearise", "pendulum", "--quiet"]))  # doctest: +SKIP
    0
    """
    from ..analysis.jsonio import dumps
    from ..analysis.linearise import linearise_at_set_point

    fmt = None if args.out is None else _check_out_file(Path(args.out), getattr(args, "overwrite", False))
    scenario = scenario_from_args(args)
    case = scenario.build()
    lin = linearise_at_set_point(case, args.at)
    records = eigen_records(lin.eigenvalues)
    theta = case.theta_true if args.at == "theta" else case.theta_hat0
    if fmt is not None:
        text = _csv(records) if fmt == "csv" else None
        if text is None:
            doc = {
                "scenario": {"name": scenario.name, "digest": scenario.digest, "toml": scenario.to_toml()},
                "at": args.at,
                "theta_hat": dict(zip(case.theta_names, np.asarray(theta, dtype=float).tolist())),
                "states": list(lin.loop.kept),
                "operating_point": dict(zip(lin.loop.kept, lin.x.tolist())),
                "residual": lin.residual,
                "spectral_abscissa": lin.spectral_abscissa,
                "damping": lin.damping,
                "stable": lin.stable,
                "eigenvalues": records,
                "A": lin.linsys.A.tolist(),
            }
            text = dumps(doc)
        try:
            atomic_write_text(args.out, text)
        except OSError as exc:  # a full disk, a place that turned read-only: the old file stays
            raise OutputError(f"--out {args.out} cannot be written: {exc.strerror or exc}") from exc
    if not args.quiet:
        where = "θ̂ = θ (true parameters)" if args.at == "theta" else "θ̂ = θ̂0 (initial estimate)"
        print(f"{scenario.name}: closed loop linearised at the set-point with {where}")
        print(f"  states: {', '.join(lin.loop.kept)}; equilibrium residual max|dx/dt| = {lin.residual:.1e}")
        print(f"  {'Re λ':>14} {'Im λ':>14} {'|λ|':>12} {'ζ':>8}")
        for r in records:
            print(f"  {r['real']:>14.6g} {r['imag']:>14.6g} {r['modulus']:>12.6g} {r['damping']:>8.4f}")
        verdict = "stable" if lin.stable else "NOT stable"
        print(f"  spectral abscissa max Re λ = {lin.spectral_abscissa:.6g} 1/s ({verdict}); "
              f"smallest damping ratio ζ = {lin.damping:.4f}")
        if args.out is not None:
            print(f"wrote {args.out}")
    return 0
