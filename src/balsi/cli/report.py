"""``balsi report``: one self-contained HTML page of a run folder or a sweep folder."""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Any

__all__ = ["register", "run"]


def register(sub: Any) -> None:
    """Add the ``report`` sub-command.

    Examples
    --------
    >>> p = argparse.ArgumentParser()
    >>> register(p.add_subparsers())
    >>> p.parse_args(["report", "results/ur5"]).dir
    PosixPath('results/ur5')
    """
    from ..plotting.html_report import FILE

    p = sub.add_parser(
        "report",
        help=f"one self-contained {FILE} of a run or sweep folder",
        description=(
            f"Write DIR/{FILE}, one page that needs nothing else: for a 'balsi run' folder the scenario (TOML, "
            "digest, provenance), the final errors, the identifier's event table and the figures; for a "
            "'balsi sweep' folder the scenario and design, the error bands, the distributions of the measures "
            "and the table of runs, sortable by any column."
        ),
    )
    p.add_argument("dir", type=Path, metavar="DIR", help="a folder written by 'balsi run --out' or 'balsi sweep --out'")
    p.add_argument("--out", type=Path, default=None, metavar="FILE",
                   help=f"where to write the page (default: DIR/{FILE})")
    p.add_argument("--quiet", action="store_true", help="print nothing on success")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    """Execute ``balsi report``.

    Parameters
    ----------
    args : argparse.Namespace
        Parsed arguments.
    """
    from ..plotting.html_report import write_report

    path = write_report(args.dir, args.out)
    if not args.quiet:
        print(f"wrote {path} ({path.stat().st_size / 1e6:.2f} MB); open it in a browser")
    return 0
