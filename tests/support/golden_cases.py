"""The golden cases: what each stored run in ``tests/golden/`` is, why its settings are what
they are, and how to run it on either backend (the data format and the comparison are in
:mod:`support.golden`)."""

from __future__ import annotations

import importlib.util
import shutil
import tempfile
from collections.abc import Callable, Iterator, Mapping
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import control as ct

import balsi
from balsi.core.errors import InvalidArgumentError
from balsi.scenario import load_scenario

from .golden import output_grid

__all__ = ["GoldenCase", "CASES", "fmu_folder", "run_case"]


@dataclass(frozen=True)
class GoldenCase:
    """One stored run.

    Parameters
    ----------
    name : str
        The case (and its file ``<name>.npz``).
    scenario : str or None
        A built-in scenario, or None for the bouncing-ball FMU on its own.
    overrides : dict
        Scenario keys set on top of it (``Scenario.replace``); for the ball, its settings
        (``interface``, ``fmi_version``, ``horizon``, ``rtol``, ``atol``, ``step``).
    why : str
        Why these settings (stored with the data).
    slow : bool
        Over ~10 s in the test (a cold compile, or a long Python run).
    needs : tuple of str
        ``"pinocchio"`` (URDF robots), ``"gcc"`` (FMUs built from ``fmus/``).
    x_thin : int
        Keep x⁻/x⁺ of one communication point in this many.
    """

    name: str
    scenario: str | None
    overrides: Mapping[str, Any]
    why: str
    slow: bool = False
    needs: tuple[str, ...] = ()
    x_thin: int = 1

    def available(self) -> str | None:
        """None when the case can run here, else why not."""
        if "pinocchio" in self.needs and importlib.util.find_spec("pinocchio") is None:
            return "needs pinocchio (balsi[robots])"
        if "gcc" in self.needs and shutil.which("gcc") is None:
            return "needs gcc to build the FMU"
        return None


_TIGHT: dict[str, Any] = {"simulation.rtol": 1e-11, "simulation.atol": 1e-13}

CASES: dict[str, GoldenCase] = {c.name: c for c in [
    GoldenCase(
        "paper", "paper", {**_TIGHT, "simulation.horizon": 8.0},
        "At the scenario's rtol 1e-9 the backends' first update differs by 2.2e-10 relative in one entry (over "
        "the 1e-10 bound); at rtol 1e-11, atol 1e-13 by 1.7e-12. 8 s holds the trigger (1.745 s) and one period.",
    ),
    GoldenCase(
        "pendulum", "pendulum", {},
        "The scenario as it is (rtol 1e-9, 10 s, five period updates): the backends agree to 5e-14 in "
        "theta and 4.7 tolerance units in the trajectory.",
    ),
    GoldenCase(
        "three-link", "three-link",
        {**_TIGHT, "simulation.horizon": 5.0, "identifier.period": 2.0, "identifier.margin": 30.0},
        "The scenario's first update (the trigger at 0.26 s) solves a rank-10 batch so ill-conditioned that the "
        "backends' estimates differ by 6e-5 at rtol 1e-9 and still 2e-8 at rtol 1e-12; so is any trigger before "
        "about 2 s (margin 10: 1.3e-9). A margin of 30 keeps the trigger armed but silent and T = 2 s gives two "
        "full-rank period updates (2 s, 4 s): at rtol 1e-11, atol 1e-13 the backends agree to 1.0e-11 in theta "
        "and 11 tolerance units in the trajectory. The loop keeps the suite's compiled shape (a trigger).",
        needs=("pinocchio",),
    ),
    GoldenCase(
        "ur5-payload", "ur5-payload",
        {"simulation.horizon": 4.5, "identifier.period": 2.0, "identifier.margin": 1000.0},
        "The scenario's trigger fires at 0.018 s on a batch so short that the backends' estimates of the payload "
        "differ by 2.7e-6 relative even at rtol 1e-11 (margin 30 only moves it to 0.106 s: 1.6e-10). A margin of "
        "1000 keeps the trigger armed but silent and T = 2 s gives two full-rank updates inside the consistent set "
        "(2 s, 4 s): at the scenario's rtol 1e-9 the backends agree to 3.4e-12 in theta and 5.1 tolerance units. "
        "The suite compiles no other ur5 loop, so the compiled leg costs a cold compile of several minutes: slow.",
        slow=True, needs=("pinocchio",),
    ),
    GoldenCase(
        "paper-fmu-me", "paper-fmu", {**_TIGHT, "simulation.horizon": 8.0},
        "The paper case with the arm's FMU (FMI 2.0) as a Model Exchange plant, at the paper case's settings "
        "(rtol 1e-11, 8 s) for the same reason. The compiled backend has no kernel for a Model Exchange FMU: "
        "its run here is the 'auto' fallback to the Python path, stored as such.",
        needs=("gcc",),
    ),
    GoldenCase(
        "paper-fmu-cs", "paper-fmu",
        {**_TIGHT, "plant.interface": "cs", "plant.step": 1e-3, "simulation.horizon": 2.0},
        "The arm's FMU as a Co-Simulation plant, h = 1 ms (as the scenario file advises). At the scenario's rtol "
        "1e-9 the backends' estimates differ by 4e-10 relative in one entry; at rtol 1e-11, atol 1e-13 by 1.1e-11 "
        "(the FMU steps the plant, the solver integrates the identifier's moments), 4.5 tolerance units in the "
        "trajectory. 2 s holds the trigger (1.749 s) and 2000 points (4000 events; x- and x+ stored for one "
        "point in 50).",
        needs=("gcc",), x_thin=50,
    ),
    GoldenCase(
        "ball-me", None,
        {"interface": "me", "fmi_version": "2.0", "horizon": 3.0, "method": "DOP853", "rtol": 1e-9, "atol": 1e-11},
        "The bouncing-ball FMU (fmus/testing/BouncingBall, FMI 2.0) as Model Exchange: 18 impacts (state events "
        "of the FMU's event indicator z[0]), the last at 2.554 s, after which it rests. No compiled kernel for a Model "
        "Exchange FMU: the compiled leg is the 'auto' fallback to the Python path.",
        needs=("gcc",),
    ),
    GoldenCase(
        "ball-cs", None,
        {"interface": "cs", "fmi_version": "2.0", "horizon": 2.0, "step": 1e-2, "method": "DOP853",
         "rtol": 1e-9, "atol": 1e-11},
        "The bouncing-ball FMU as Co-Simulation (h = 10 ms), watched by a first-order filter with a level event, "
        "as the suite's compiled co-simulation test runs it (the same compiled shape): 200 points and the "
        "filter's crossings, at simulate's rtol 1e-9.",
        needs=("gcc",), x_thin=10,
    ),
]}


@contextmanager
def fmu_folder(folder: Path | None = None) -> Iterator[Path]:
    """A folder holding the bouncing-ball FMUs (built from ``fmus/`` unless given)."""
    if folder is not None:
        yield folder
        return
    from balsi.fmi import build_fmus

    with tempfile.TemporaryDirectory(prefix="balsi-golden-") as tmp:
        versions = sorted({c.overrides["fmi_version"] for c in CASES.values() if c.scenario is None})
        build_fmus(tmp, models=["BouncingBall"], fmi_versions=versions, windows=False)
        yield Path(tmp)


def run_case(case: GoldenCase, backend: str, fmus: Path | None = None) -> tuple[Any, dict[str, Any]]:
    """Run one case on one backend.

    Parameters
    ----------
    case : GoldenCase
        The case.
    backend : {"python", "compiled"}
        The backend asked for.
    fmus : Path, optional
        Folder with ``BouncingBall-fmi2.fmu`` / ``-fmi3.fmu`` (the ball cases).

    Returns
    -------
    result : HybridResponse
        The run.
    settings : dict
        What it ran with: scenario, overrides, horizon, method, rtol, atol, the backend asked for and
        the one that ran.
    """
    if case.scenario is None:
        return _run_ball(case, backend, fmus)
    built = load_scenario(case.scenario).replace(dict(case.overrides)).build() if case.overrides \
        else load_scenario(case.scenario).build()
    res = _simulate(lambda b: balsi.simulate(built, backend=b), backend)
    settings = {"scenario": case.scenario, "overrides": dict(case.overrides), "horizon": built.horizon,
                **{k: _solver_setting(built.solver, k) for k in ("method", "rtol", "atol")}}
    return res, _settled(settings, res, backend)


def _solver_setting(solver: Any, key: str) -> Any:
    """One of a case's solver settings (today a mapping; an options object answers by attribute)."""
    return solver[key] if isinstance(solver, Mapping) else getattr(solver, key)


def _run_ball(case: GoldenCase, backend: str, fmus: Path | None) -> tuple[Any, dict[str, Any]]:
    from balsi.fmi import load as load_fmu

    from .kernel_blocks import watched_filter

    o = dict(case.overrides)
    if fmus is None:
        raise ValueError(f"fmus: expected the folder of built FMUs for the case {case.name!r}, got None")
    path = fmus / f"BouncingBall-fmi{o['fmi_version'][0]}.fmu"
    kwargs = {"t_eval": output_grid(o["horizon"]), "method": o["method"], "rtol": o["rtol"], "atol": o["atol"]}
    if o["interface"] == "me":
        with load_fmu(path, "me", name="ball") as ball:
            res = _simulate(lambda b: balsi.simulate(ball, None, o["horizon"], **kwargs, backend=b), backend)
    else:  # the ball stepped as a co-simulation FMU, watched by a filter with a level event
        ball = load_fmu(path, "cs", step=o["step"], name="ball")
        filt = watched_filter("h", tau=0.05, level=0.5)
        loop = ct.interconnect([ball, filt], inputs=[], outputs=["h", "x_filtered"], name="watch",
                               check_unused=False)
        with ball:
            res = _simulate(lambda b: balsi.simulate(loop, None, o["horizon"], **kwargs, backend=b), backend)
    settings = {"scenario": None, "overrides": o, "horizon": o["horizon"], "method": o["method"],
                "rtol": o["rtol"], "atol": o["atol"]}
    return res, _settled(settings, res, backend)


def _simulate(run: Callable[[str], Any], backend: str) -> Any:
    """Run on `backend`; where the compiled backend cannot run the diagram (today: a Model
    Exchange FMU, which has no kernel), on "auto", which falls back to the Python path and says so
    in ``stats["backend"]`` (the test requires compiled runs to stay compiled, not the reverse)."""
    try:
        return run(backend)
    except InvalidArgumentError as exc:
        if backend != "compiled" or "cannot run this diagram" not in str(exc):
            raise
        return run("auto")


def _settled(settings: dict[str, Any], res: Any, backend: str) -> dict[str, Any]:
    settings["backend_asked"] = backend
    settings["backend_ran"] = res.stats["backend"]
    return settings
