"""``balsi animate``: a run's motion in 3-D as one self-contained HTML page."""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Any

from ..core.errors import InvalidArgumentError

__all__ = ["register", "run"]


def register(sub: Any) -> None:
    """Add the ``animate`` sub-command.

    Examples
    --------
    >>> p = argparse.ArgumentParser()
    >>> register(p.add_subparsers())
    >>> p.parse_args(["animate", "results/ur5"]).run_dir
    PosixPath('results/ur5')
    """
    from ..plotting.animation import FILE, FPS

    p = sub.add_parser(
        "animate",
        help="3-D animation of a run folder: animation.html, self-contained, plays offline",
        description=(
            "Read a folder written by 'balsi run --out' (trajectory.csv, summary.json, the scenario) and write "
            f"RUN_DIR/{FILE}: the robot (its URDF meshes, or simple link geometry; the built-in two-link arm and "
            "pendulum from their lengths) posed along the recorded trajectory, the reference pose as a ghost, "
            "a timeline with play/pause/scrub and the identifier's events, and the tracking errors and "
            "estimates beside it. One file, no network: open it in any browser or mail it."
        ),
    )
    p.add_argument("run_dir", type=Path, metavar="RUN_DIR", help="a folder written by 'balsi run --out'")
    p.add_argument("--out", type=Path, default=None, metavar="FILE",
                   help=f"where to write the page (default: RUN_DIR/{FILE})")
    p.add_argument("--fps", type=float, default=FPS,
                   help=f"frames kept per second of simulated time (default: {FPS:g}; every event row is kept too)")
    p.add_argument("--quiet", action="store_true", help="print nothing on success")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    """Execute ``balsi animate``.

    Parameters
    ----------
    args : argparse.Namespace
        Parsed arguments.
    """
    from ..plotting.animation import FILE, animate

    if not args.fps > 0:
        raise InvalidArgumentError(f"--fps: expected a positive number of frames per second, got {args.fps:g}")
    if not args.run_dir.is_dir():
        raise InvalidArgumentError(
            f"RUN_DIR: expected a folder written by 'balsi run --out', got {str(args.run_dir)!r}"
        )
    out = args.out if args.out is not None else args.run_dir / FILE
    anim = animate(args.run_dir, fps=args.fps)
    anim.save(out)
    if not args.quiet:
        print(f"wrote {out} ({len(anim.data['t'])} frames, {out.stat().st_size / 1e6:.2f} MB); open it in a browser")
    return 0
