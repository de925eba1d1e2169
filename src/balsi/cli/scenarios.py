"""``balsi scenarios``: list the built-in scenarios, or print one as TOML to start from."""

from __future__ import annotations

import argparse
from typing import Any

from ..core.errors import InvalidArgumentError

__all__ = ["register", "run"]


def register(sub: Any) -> None:
    """Add the ``scenarios`` sub-command.

    Parameters
    ----------
    sub : argparse._SubParsersAction
        The sub-command registry of ``balsi``.

    Examples
    --------
    >>> p = argparse.ArgumentParser()
    >>> register(p.add_subparsers())
    >>> p.parse_args(["scenarios", "show", "paper"]).name
    'paper'
    """
    p = sub.add_parser(
        "scenarios",
        help="list the built-in scenarios, or print one (show NAME)",
        description=(
            "Without arguments: the built-in scenarios, one line each. 'show NAME' prints a built-in "
            "scenario's TOML file (with its comments) to copy and edit; with --resolved, or for a .toml "
            "path, it prints the scenario with every setting written out, as 'balsi run' records it."
        ),
    )
    p.add_argument("action", nargs="?", choices=["list", "show"], default="list",
                   help="list (default) or show")
    p.add_argument("name", nargs="?", metavar="NAME", help="with show: a built-in scenario or a .toml path")
    p.add_argument("--resolved", action="store_true", help="with show: every setting written out")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    """Execute ``balsi scenarios``.

    Parameters
    ----------
    args : argparse.Namespace
        Parsed arguments.
    """
    from ..scenario import builtin_scenarios, builtin_text, load_scenario

    if args.action == "list":
        if args.name is not None or args.resolved:
            raise InvalidArgumentError("'balsi scenarios' takes no NAME; use 'balsi scenarios show NAME'")
        table = builtin_scenarios()
        width = max(len(n) for n in table)
        for name, text in table.items():
            print(f"{name:<{width}}  {text}")
        return 0
    if args.name is None:
        raise InvalidArgumentError("'balsi scenarios show' needs NAME (one of: " + ", ".join(builtin_scenarios()) + ")")
    sc = load_scenario(args.name)  # validates, and names the choices when NAME is unknown
    if args.resolved or args.name not in builtin_scenarios():
        print(sc.to_toml(), end="")
    else:
        print(builtin_text(args.name), end="")
    return 0
