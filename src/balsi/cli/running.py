"""What every simulating command does around ``balsi.simulate``: checks before, progress during,
and the partial result of a run that a guard stopped."""

from __future__ import annotations

import sys
from pathlib import Path
from typing import Any

from ..core.checks import check_figure_size, check_output_size
from ..core.errors import SimulationError
from ..core.files import check_output_dir

__all__ = ["check_run_outputs", "simulate_reporting", "check_saved_figure", "NOMINAL_FIGURE"]

#: The largest figure the run and paper commands draw (inches), for the up-front dpi check.
NOMINAL_FIGURE = (16.0, 12.0)


def check_run_outputs(out: Any, dpi: int | None, case: Any = None, *, kind: str | None = None,
                      overwrite: bool = False) -> Path:
    """Refuse, before any simulation, an unusable ``--out``, a ``--dpi`` and a grid that cannot fit.

    Parameters
    ----------
    out : path-like
        The output folder (created later, when the results are written).
    dpi : int or None
        Resolution of the figures (None: no figures).
    case : Case, optional
        The case to be simulated; its recorded grid is checked against the size limit.
    kind : str, optional
        The command writing the folder: a folder holding another command's result is
        refused unless ``overwrite`` (:func:`balsi.core.files.check_result_kind`).
    overwrite : bool
        The user passed ``--overwrite``.

    Returns
    -------
    pathlib.Path
        The output folder.

    Examples
    --------
    >>> import tempfile, pathlib
    >>> check_run_outputs(pathlib.Path(tempfile.mkdtemp()) / "run", 120).name  # checked, not yet created
    'run'
    """
    folder = check_output_dir(out, kind=kind, overwrite=overwrite)
    if dpi is not None:
        check_figure_size(*NOMINAL_FIGURE, dpi)
    if case is not None and case.t_eval is not None and len(case.t_eval) > 1:
        step = (case.t_eval[-1] - case.t_eval[0]) / (len(case.t_eval) - 1)
        n_signals = case.system.nstates + case.system.noutputs + case.system.ninputs
        check_output_size(case.horizon, step, n_signals, what="simulation.output_step")
    return folder


def check_saved_figure(fig: Any, dpi: int) -> None:
    """Refuse a figure whose pixels at ``dpi`` exceed the limit, before it is rendered.

    Parameters
    ----------
    fig : matplotlib.figure.Figure
        The figure about to be saved.
    dpi : int
        Its resolution.

    Examples
    --------
    >>> import matplotlib.pyplot as plt
    >>> fig = plt.figure(figsize=(4, 3)); check_saved_figure(fig, 100); plt.close(fig)
    """
    width, height = fig.get_size_inches()
    check_figure_size(float(width), float(height), dpi)


def simulate_reporting(case: Any, label: str, quiet: bool) -> tuple[Any, SimulationError | None]:
    """Simulate ``case``; a run a guard stopped gives its partial result and the reason.

    While it runs, standard error shows the simulated time unless ``quiet``: a line redrawn in
    place on a terminal, a plain line every few seconds elsewhere
    (:class:`~balsi.analysis.progress.SimulationProgress`); before a compiled run of a new loop
    shape, one line that says it compiles (``LABEL: compiling the loop for this shape once …``).

    Parameters
    ----------
    case : Case
        What to simulate.
    label : str
        Names the run on the progress line.
    quiet : bool
        No progress line, no compile notice.

    Returns
    -------
    response : HybridResponse
        The whole response, or, when a guard stopped the run, what it computed
        (``response.status == "stopped"``).
    stopped : SimulationError or None
        The guard's error, or None.

    Raises
    ------
    SimulationError
        When the run stopped before its first sample (there is nothing to write).

    Examples
    --------
    >>> callable(simulate_reporting)
    True
    """
    from ..analysis.progress import SimulationProgress
    from ..hybrid.backends import compile_notices
    from ..hybrid.simulator import simulate

    show = None if quiet else SimulationProgress(label)

    def say(text: str) -> None:
        if not quiet:
            sys.stderr.write(f"{label}: {text}\n")
            sys.stderr.flush()

    try:
        with compile_notices(say):
            return simulate(case, progress=show), None
    except SimulationError as exc:
        if exc.partial is None:
            raise
        return exc.partial, exc
    finally:
        if show is not None:
            show.close()
