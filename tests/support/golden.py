"""Golden runs: the cases whose Python-path results are stored in ``tests/golden/``, how
each is run, how a run is stored, and how a new run is compared with the stored one.

The stored data were produced by the Python backend before the simulator's refactor
(``tests/golden/make_golden.py``); ``tests/test_golden.py`` reruns every case on both
backends and holds it to them. Each case's settings were chosen so that the Python and the
compiled backend of the generating commit already agreed to the tolerances below; the
reason is stored with the data (``why``).

Tolerances (what "reproduced" means):

- events: the same names, blocks and kinds in the same order; times within ``T_TOL`` s;
- identifier updates: θ̂ before and after, within ``THETA_RTOL`` · max(1, ‖θ̂‖∞) in the max
  norm, and the same rank and "changed" flag;
- trajectories (states, outputs, and x⁻/x⁺ at the events): each signal i within
  ``TRAJ_FACTOR`` · (rtol · max_t |ref_i(t)| + atol), with the run's own rtol and atol.
  The solvers hold the *local* error per step to rtol·|x| + atol; the global error over a
  horizon grows past that, so the bound allows a factor. The generating commit's
  compiled runs stayed within about 7 such units of the Python runs on every case (printed by
  the generator), so ``TRAJ_FACTOR`` = 50 leaves a margin and still fails a change
  of an integrator's order, a gain or a model term (which move the signals by far more).
"""

from __future__ import annotations

import importlib.util
import io
import json
import math
import shutil
import tempfile
from collections.abc import Callable, Iterator, Mapping
from contextlib import contextmanager
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import control as ct
import numpy as np

import balsi
from balsi.core.errors import InvalidArgumentError
from balsi.core.files import atomic_write_bytes
from balsi.scenario import load_scenario

__all__ = [
    "GOLDEN_DIR",
    "T_TOL",
    "THETA_RTOL",
    "TRAJ_FACTOR",
    "GRID_STEP",
    "GoldenCase",
    "CASES",
    "fmu_folder",
    "run_case",
    "samples",
    "record",
    "save",
    "load",
    "compare",
    "GoldenMismatch",
]

#: Where the stored runs live, one ``<case>.npz`` each.
GOLDEN_DIR = Path(__file__).resolve().parent.parent / "golden"
#: Event times [s].
T_TOL = 1e-9
#: θ̂ relative to max(1, ‖θ̂‖∞).
THETA_RTOL = 1e-10
#: Trajectories: this many units of rtol·max|x_i| + atol (see the module docstring).
TRAJ_FACTOR = 50.0
#: The stored trajectory's grid [s] (a subset of each run's own output times).
GRID_STEP = 0.05
#: Two output times closer than this are the same sample [s].
_SAME_TIME = 1e-9
#: Event names of a co-simulation block's communication points: thousands per run, so only
#: one in `x_thin` of them keeps its x⁻ and x⁺ in the stored data.
_COMM_POINTS = ("step", "publish")


class GoldenMismatch(AssertionError):
    """A rerun differs from the stored golden run (the message says where and by how much)."""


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
    extra: Mapping[str, Any] = field(default_factory=dict)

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
        "At the scenario's rtol 1e-9 the backends' first update differs by 2.2e-10 relative (over the "
        "1e-10 bound); at rtol 1e-11, atol 1e-13 by 2e-12. 8 s holds the trigger (1.745 s) and one period.",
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
        "paper-fmu-me", "paper-fmu", {**_TIGHT, "simulation.horizon": 8.0},
        "The paper case with the arm's FMU (FMI 2.0) as a Model Exchange plant, at the paper case's settings "
        "(rtol 1e-11, 8 s) for the same reason. The compiled backend has no kernel for a Model Exchange FMU: "
        "its run here is the 'auto' fallback to the Python path, stored as such.",
        needs=("gcc",),
    ),
    GoldenCase(
        "paper-fmu-cs", "paper-fmu",
        {"plant.interface": "cs", "plant.step": 1e-3, "simulation.horizon": 2.0},
        "The arm's FMU as a Co-Simulation plant, h = 1 ms (as the scenario file advises), at the scenario's rtol "
        "1e-9: the backends agree to 1.6e-11 in theta (the plant is stepped by the FMU, the solver integrates "
        "the identifier's moments) and 1.3 tolerance units. 2 s holds the trigger (1.749 s) and 2000 points "
        "(4000 events; x- and x+ stored for one point in 50).",
        needs=("gcc",), x_thin=50,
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
        build_fmus(tmp, models=["BouncingBall"], fmi_versions=["2.0", "3.0"], windows=False)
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
        What it ran with: scenario, overrides, horizon, method, rtol, atol, max_step, backend.
    """
    if case.scenario is None:
        return _run_ball(case, backend, fmus)
    built = load_scenario(case.scenario).replace(dict(case.overrides)).build() if case.overrides \
        else load_scenario(case.scenario).build()
    res = _simulate(lambda b: balsi.simulate(built, backend=b), backend)
    settings = {"scenario": case.scenario, "overrides": dict(case.overrides), "horizon": built.horizon,
                **{k: v for k, v in built.solver.items() if k != "backend"}}
    return res, _settled(settings, res, backend)


def _run_ball(case: GoldenCase, backend: str, fmus: Path | None) -> tuple[Any, dict[str, Any]]:
    from balsi.fmi import load as load_fmu

    from .kernel_blocks import watched_filter

    o = dict(case.overrides)
    if fmus is None:
        raise GoldenMismatch(f"{case.name}: the ball case needs the folder of built FMUs")
    path = fmus / f"BouncingBall-fmi{o['fmi_version'][0]}.fmu"
    grid = np.round(np.arange(0.0, o["horizon"] + GRID_STEP / 2, GRID_STEP), 12)
    kwargs = {"t_eval": grid, "rtol": o["rtol"], "atol": o["atol"]}
    if o["interface"] == "me":
        with load_fmu(path, "me", name="ball") as ball:
            res = _simulate(lambda b: balsi.simulate(ball, None, o["horizon"], **kwargs, backend=b), backend)
    else:  # the ball stepped as a co-simulation FMU, watched by a filter with a level event
        ball = load_fmu(path, "cs", step=o["step"], name="ball")
        filt = watched_filter("h", tau=0.05, level=0.5)
        loop = ct.interconnect([ball, filt], inputs=[], outputs=["h", "x_filtered"], name="watch")
        with ball:
            res = _simulate(lambda b: balsi.simulate(loop, None, o["horizon"], **kwargs, backend=b), backend)
    settings = {"scenario": None, "overrides": o, "horizon": o["horizon"], "method": "default",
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


# -- storing ---------------------------------------------------------------------------------


def _jsonable(value: Any) -> Any:
    if isinstance(value, np.ndarray):
        return [_jsonable(v) for v in value.tolist()]
    if isinstance(value, (np.bool_, bool)):
        return bool(value)
    if isinstance(value, (np.integer,)):
        return int(value)
    if isinstance(value, (float, np.floating)):
        return float(value) if math.isfinite(value) else repr(float(value))
    if isinstance(value, Mapping):
        return {str(k): _jsonable(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_jsonable(v) for v in value]
    return value


def samples(res: Any, times: np.ndarray) -> np.ndarray:
    """Column index of each time in ``res.t``: the last sample there (after any event)."""
    idx = []
    for tg in times:
        hits = np.flatnonzero(np.abs(res.t - tg) <= _SAME_TIME)
        if hits.size == 0:
            raise GoldenMismatch(f"the run has no output sample at t = {tg!r}")
        idx.append(hits[-1])
    return np.asarray(idx)


def record(case: GoldenCase, res: Any, settings: Mapping[str, Any]) -> dict[str, np.ndarray]:
    """The stored form of one run: a JSON header and arrays (see :func:`save`)."""
    horizon = float(settings["horizon"])
    grid = np.round(np.arange(0.0, horizon + GRID_STEP / 2, GRID_STEP), 12)
    cols = samples(res, grid)
    seen: dict[str, int] = {}
    kept = []
    for i, e in enumerate(res.events):
        seen[e.name] = seen.get(e.name, -1) + 1
        if e.name not in _COMM_POINTS or seen[e.name] % case.x_thin == 0:
            kept.append(i)
    events = [{"t": e.t, "name": e.name, "block": e.block, "kind": e.kind, "info": _jsonable(dict(e.info))}
              for e in res.events]
    header = {"case": case.name, "why": case.why, "settings": _jsonable(dict(settings)),
              "state_labels": list(res.state_labels), "output_labels": list(res.output_labels),
              "events": events, "balsi": balsi.__version__}
    n = len(res.state_labels)
    return {
        "header": np.frombuffer(json.dumps(header).encode(), dtype=np.uint8),
        "t": res.t[cols], "x": res.x[:, cols], "y": res.outputs[:, cols],
        "x_event_index": np.asarray(kept, dtype=np.int64),
        "x_before": np.array([res.events[i].x_before for i in kept]).reshape(len(kept), n),
        "x_after": np.array([res.events[i].x_after for i in kept]).reshape(len(kept), n),
    }


def save(path: Path, data: Mapping[str, np.ndarray]) -> int:
    """Write the arrays as one compressed .npz, atomically; returns its size in bytes."""
    buf = io.BytesIO()
    np.savez_compressed(buf, **data)
    atomic_write_bytes(path, buf.getvalue())
    return len(buf.getvalue())


def load(path: Path) -> dict[str, Any]:
    """A stored run: the header's fields plus the arrays."""
    with np.load(path) as npz:
        data: dict[str, Any] = {k: npz[k] for k in npz.files if k != "header"}
        data.update(json.loads(npz["header"].tobytes().decode()))
    return data


# -- comparing -------------------------------------------------------------------------------


class _Report:
    """Collects the differences of one comparison; raises them all at once."""

    def __init__(self, label: str) -> None:
        self.label = label
        self.lines: list[str] = []
        self.worst: dict[str, float] = {}

    def note(self, what: str, ratio: float) -> None:
        self.worst[what] = max(self.worst.get(what, 0.0), ratio)

    def fail(self, line: str) -> None:
        if len(self.lines) < 12:
            self.lines.append(line)
        elif len(self.lines) == 12:
            self.lines.append("... (more differences left out)")

    def done(self) -> dict[str, float]:
        if self.lines:
            raise GoldenMismatch(f"{self.label} differs from the golden run:\n  " + "\n  ".join(self.lines))
        return self.worst


def compare(golden: Mapping[str, Any], res: Any, label: str) -> dict[str, float]:
    """Hold a rerun to the stored run.

    Parameters
    ----------
    golden : mapping
        :func:`load`'s answer.
    res : HybridResponse
        The rerun.
    label : str
        Names the case and backend in the failure message.

    Returns
    -------
    dict
        The worst ratio of difference to tolerance of each kind (events' times, θ̂,
        trajectory), all ≤ 1 when the run passes.

    Raises
    ------
    GoldenMismatch
        Listing each difference beyond its tolerance: which event or signal, how far.
    """
    rep = _Report(label)
    _compare_events(golden, res, rep)
    if not rep.lines:  # states at events, only once the events line up
        _compare_trajectory(golden, res, rep)
    return rep.done()


def _compare_events(golden: Mapping[str, Any], res: Any, rep: _Report) -> None:
    want = golden["events"]
    got = list(res.events)
    keys = [(e["name"], e["block"], e["kind"]) for e in want]
    have = [(e.name, e.block, e.kind) for e in got]
    if keys != have:
        first = next((i for i, (a, b) in enumerate(zip(keys, have)) if a != b), min(len(keys), len(have)))
        rep.fail(f"event list: {len(have)} events where {len(keys)} were stored; first difference at event "
                 f"#{first}: got {have[first] if first < len(have) else 'nothing'}, "
                 f"stored {keys[first] if first < len(keys) else 'nothing'}")
        return
    for i, (w, g) in enumerate(zip(want, got)):
        dt = abs(g.t - w["t"])
        rep.note("event_t", dt / T_TOL)
        if dt > T_TOL:
            rep.fail(f"event #{i} ({w['name']}): t = {g.t!r}, stored {w['t']!r}, off by {dt:.3g} s > {T_TOL:g}")
        _compare_update(i, w, g, rep)


def _compare_update(i: int, w: Mapping[str, Any], g: Any, rep: _Report) -> None:
    for key in ("rank", "changed"):
        if key in w["info"] and g.info.get(key) != w["info"][key]:
            rep.fail(f"event #{i} ({w['name']} at t = {w['t']:.12g}): {key} = {g.info.get(key)!r}, "
                     f"stored {w['info'][key]!r}")
    for key in ("theta_before", "theta_after"):
        if key not in w["info"]:
            continue
        ref = np.asarray(w["info"][key], dtype=float)
        new = np.asarray(g.info.get(key, np.full_like(ref, np.nan)), dtype=float)
        tol = THETA_RTOL * max(1.0, float(np.max(np.abs(ref))))
        err = float(np.max(np.abs(new - ref))) if new.shape == ref.shape else math.inf
        rep.note("theta", err / tol)
        if not err <= tol:
            rep.fail(f"event #{i} ({w['name']} at t = {w['t']:.12g}): {key} off by {err:.3g} "
                     f"> {tol:.3g} (= {THETA_RTOL:g}·max(1, |θ|)); got {new.tolist()}, stored {ref.tolist()}")


def _rows(labels: list[str], stored: list[str], what: str, rep: _Report) -> list[int] | None:
    missing = [s for s in stored if s not in labels]
    if missing:
        rep.fail(f"{what}: the run has no {missing[:5]} ({len(missing)} stored labels missing)")
        return None
    pos = {s: k for k, s in enumerate(labels)}
    return [pos[s] for s in stored]


def _within(name: str, ref: np.ndarray, new: np.ndarray, labels: list[str], scale: np.ndarray,
            where: np.ndarray, rep: _Report) -> None:
    """ref/new: (signals, samples); scale: tolerance per signal; where: time of each sample."""
    err = np.abs(new - ref)
    ratio = np.where(np.isfinite(err), err / scale[:, None], math.inf)
    if ratio.size:
        rep.note(name, float(np.max(ratio)))
    for r in np.flatnonzero(np.max(ratio, axis=1, initial=0.0) > 1.0):
        k = int(np.argmax(ratio[r]))
        rep.fail(f"{name} {labels[r]} at t = {where[k]:.12g}: {new[r, k]!r}, stored {ref[r, k]!r}, off by "
                 f"{err[r, k]:.3g} > {scale[r]:.3g} (= {TRAJ_FACTOR:g}·(rtol·max|ref| + atol))")


def _compare_trajectory(golden: Mapping[str, Any], res: Any, rep: _Report) -> None:
    rtol, atol = float(golden["settings"]["rtol"]), float(golden["settings"]["atol"])
    sx = _rows(list(res.state_labels), golden["state_labels"], "states", rep)
    sy = _rows(list(res.output_labels), golden["output_labels"], "outputs", rep)
    if sx is None or sy is None:
        return
    try:
        cols = samples(res, golden["t"])
    except GoldenMismatch as exc:
        rep.fail(f"trajectory: {exc}")
        return
    x_scale = TRAJ_FACTOR * (rtol * np.max(np.abs(golden["x"]), axis=1, initial=0.0) + atol)
    y_scale = TRAJ_FACTOR * (rtol * np.max(np.abs(golden["y"]), axis=1, initial=0.0) + atol)
    t = golden["t"]
    _within("state", golden["x"], res.x[sx][:, cols], golden["state_labels"], x_scale, t, rep)
    _within("output", golden["y"], res.outputs[sy][:, cols], golden["output_labels"], y_scale, t, rep)
    idx = golden["x_event_index"]
    if idx.size:
        times = np.array([golden["events"][i]["t"] for i in idx])
        for key in ("x_before", "x_after"):
            new = np.array([getattr(res.events[int(i)], key)[sx] for i in idx]).T
            _within(f"event {key}", golden[key].T, new, golden["state_labels"], x_scale, times, rep)
