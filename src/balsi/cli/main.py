"""The ``balsi`` command line: one sub-command per module of this package."""

from __future__ import annotations

import argparse
import importlib
import sys
from collections.abc import Sequence

from ..core.errors import BalsiError

__all__ = ["main", "build_parser", "command_name"]

#: Modules of ``balsi.cli`` that each register one sub-command with ``register(subparsers)``.
COMMAND_MODULES = ("run", "scenarios", "paper", "tune", "compare", "sweep", "linearise", "fmu", "robot", "animate",
                   "report")


def build_parser() -> argparse.ArgumentParser:
    """The argument parser with every sub-command.

    Examples
    --------
    >>> build_parser().prog
    'balsi'
    """
    parser = argparse.ArgumentParser(
        prog="balsi",
        description="Regulation-triggered adaptive control with a Batch Least-Squares Identifier.",
    )
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    sub.required = True
    for name in COMMAND_MODULES:
        importlib.import_module(f"{__package__}.{name}").register(sub)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Run the command line; returns the exit status.

    Errors balsi raises on purpose are printed as one line (exit status 2); Ctrl-C
    exits with status 130 and leaves no half-written output.

    Parameters
    ----------
    argv : sequence of str, optional
        Arguments (default: ``sys.argv[1:]``).

    Examples
    --------
    >>> import tempfile
    >>> main(["paper", "--out", tempfile.mkdtemp(), "--horizon", "2", "--no-figures", "--quiet"])
    0
    """
    parser = build_parser()
    args = parser.parse_args(argv)
    import matplotlib

    matplotlib.use("Agg")  # the commands write figure files; none needs a display
    name = command_name(args)
    try:
        return int(args.func(args) or 0)
    except BalsiError as exc:
        print(f"balsi {name}: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print(f"balsi {name}: interrupted", file=sys.stderr)
        return 130


def command_name(args: argparse.Namespace) -> str:
    """The command as typed, with its action for a command that has actions (``fmu build``), as
    argparse names it in its own errors.

    Examples
    --------
    >>> command_name(argparse.Namespace(command="fmu", fmu_command="build"))
    'fmu build'
    >>> command_name(argparse.Namespace(command="run"))
    'run'
    """
    action = getattr(args, f"{args.command}_command", None)  # the dest of a command's actions
    return args.command if action is None else f"{args.command} {action}"


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
