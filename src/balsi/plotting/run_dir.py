"""Read back what ``balsi run --out DIR`` wrote: the scenario, the summary and the trajectory."""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from ..core.errors import InvalidArgumentError
from ..scenario.case import Case

__all__ = ["RunRecord", "load_run", "strip_units"]


@dataclass
class RunRecord:
    """A finished run, from its folder.

    Parameters
    ----------
    directory : Path
    summary : dict
        ``summary.json``.
    table : pandas.DataFrame
        ``trajectory.csv`` with the units taken out of the headers (``q1``, not ``q1 [rad]``).
    case : Case or None
        The run's scenario built again (nothing is simulated); None with ``build=False``.
    """

    directory: Path
    summary: dict[str, Any]
    table: Any
    case: Case | None


def strip_units(name: str) -> str:
    """``"q1 [rad]"`` → ``"q1"``.

    Examples
    --------
    >>> strip_units("tau1 [N*m]"), strip_units("event_row")
    ('tau1', 'event_row')
    """
    return name.split(" [", 1)[0]


def load_run(directory: str | Path, *, build: bool = True) -> RunRecord:
    """Read a run folder.

    Parameters
    ----------
    directory : path-like
        A folder written by ``balsi run --out``.
    build : bool
        Rebuild the scenario's case (needed to draw the robot).

    Raises
    ------
    InvalidArgumentError
        If the folder lacks ``summary.json`` or ``trajectory.csv``, or they cannot be read.
    """
    import pandas as pd

    from ..scenario.scenario import Scenario

    d = Path(directory)
    missing = [n for n in ("summary.json", "trajectory.csv") if not (d / n).is_file()]
    if missing:
        raise InvalidArgumentError(
            f"RUN_DIR: expected a folder written by 'balsi run --out' (summary.json, trajectory.csv), "
            f"got {str(d)!r} without {', '.join(missing)}"
        )
    try:
        summary = json.loads((d / "summary.json").read_text(encoding="utf-8"))
        table = pd.read_csv(d / "trajectory.csv", keep_default_na=False, na_values=[""])
    except (OSError, ValueError) as exc:
        raise InvalidArgumentError(f"RUN_DIR: cannot read the run in {str(d)!r}: {exc}") from exc
    if not isinstance(summary, dict) or "provenance" not in summary:
        raise InvalidArgumentError(f"RUN_DIR: expected a run's summary.json with a provenance record in {str(d)!r}")
    table.columns = [strip_units(c) for c in table.columns]
    case = None
    if build:
        sc = Scenario.from_toml_text(summary["provenance"]["scenario_toml"], base_dir=d)
        case = sc.build(identify=bool(summary.get("identify", True)))
    return RunRecord(d, summary, table, case)
