"""``balsi fmu describe PATH``: an FMU's variables, interfaces and default experiment (no binary loaded)."""

from __future__ import annotations

import argparse
import json
from typing import Any

from .options import input_file

__all__ = ["register_describe", "run_describe"]


def register_describe(actions: Any) -> None:
    """Add ``describe`` to the ``balsi fmu`` actions.

    Examples
    --------
    >>> p = argparse.ArgumentParser()
    >>> register_describe(p.add_subparsers())
    >>> p.parse_args(["describe", "x.fmu", "--json"]).json
    True
    """
    d = actions.add_parser(
        "describe",
        help="print an FMU's variables (causality, variability, type, unit, start), interfaces and default "
        "experiment, without loading its binary",
        description="Read an FMU's model description after the same archive checks as a load, and print the FMI "
        "version, the model and its tool, the interfaces, the default experiment, the continuous states and every "
        "variable with causality, variability, type, unit, start value and description (inputs and outputs first). "
        "Nothing native runs. A model description that does not conform is described anyway, its problems listed. "
        "Use it to write a scenario's [plant] signals and start_values (docs/howto/modelica-plant.md).",
    )
    d.add_argument("path", type=input_file, help="the .fmu file")
    d.add_argument("--json", action="store_true", help="print the description as JSON (for scripts)")
    d.set_defaults(func=run_describe)


def run_describe(args: argparse.Namespace) -> int:
    """Execute ``balsi fmu describe``.

    Examples
    --------
    >>> from balsi.cli import main
    >>> main(["fmu", "describe", "Drive-fmi2.fmu"])  # doctest: +SKIP
    Drive-fmi2.fmu: FMI 2.0, model Drive (made by balsi 0.1.0)
    ...
    0
    """
    from ..fmi.overview import describe_fmu, format_description

    description = describe_fmu(args.path)
    print(json.dumps(description, indent=2) if args.json else format_description(description))
    return 0
