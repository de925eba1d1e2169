"""Golden runs: how a run is stored in ``tests/golden/`` and how a rerun is compared with it
(the cases themselves are in :mod:`support.golden_cases`).

The stored data were produced by the Python backend before the simulator's refactor
(``tests/golden/make_golden.py``); ``tests/test_golden.py`` reruns every case on both
backends and holds it to them. Each case's settings were chosen so that the Python and the
compiled backend of the generating commit already agreed to the tolerances below; the
reason is stored with the data (``why``).

Tolerances (what "reproduced" means):

- events: the same names, blocks and kinds in the same order; times within ``T_TOL`` s;
- identifier updates: every entry θ̂_j before and after within ``THETA_RTOL`` · max(1, |θ̂_j|),
  and the same rank and "changed" flag;
- trajectories (states, outputs, and x⁻/x⁺ at the events): each signal i within
  ``TRAJ_FACTOR`` · (rtol · max_t |ref_i(t)| + atol), with the run's own rtol and atol.
  The solvers hold the *local* error per step to rtol·|x| + atol; the global error over a
  horizon grows past that, so the bound allows a factor. The generating commit's
  compiled runs stayed within 11 such units of the Python runs on every case (three-link; the
  generator prints each case's worst), so ``TRAJ_FACTOR`` = 50 leaves a margin and still fails
  a change of 1e-7 in a controller gain.
"""

from __future__ import annotations

import io
import json
import math
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np

import balsi
from balsi.core.files import atomic_write_bytes

__all__ = [
    "GOLDEN_DIR",
    "T_TOL",
    "THETA_RTOL",
    "TRAJ_FACTOR",
    "GRID_STEP",
    "GoldenMismatch",
    "output_grid",
    "samples",
    "record",
    "encode",
    "save",
    "load",
    "compare",
]

#: Where the stored runs live, one ``<case>.npz`` each.
GOLDEN_DIR = Path(__file__).resolve().parent.parent / "golden"
#: Event times [s].
T_TOL = 1e-9
#: Each θ̂_j relative to max(1, |θ̂_j|).
THETA_RTOL = 1e-10
#: Trajectories: this many units of rtol·max|x_i| + atol (see the module docstring).
TRAJ_FACTOR = 50.0
#: The stored trajectory's grid [s] (a subset of each run's own output times).
GRID_STEP = 0.05
#: Two output times closer than this are the same sample [s].
_SAME_TIME = 1e-9
#: Event names of a co-simulation block's communication points: thousands per run, so only
#: one in ``x_thin`` of them keeps its x⁻ and x⁺ in the stored data.
_COMM_POINTS = ("step", "publish")


class GoldenMismatch(AssertionError):
    """A rerun differs from the stored golden run (the message says where and by how much)."""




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


def output_grid(horizon: float) -> np.ndarray:
    """The stored trajectory's times: every ``GRID_STEP`` from 0 to the horizon."""
    return np.round(np.arange(0.0, horizon + GRID_STEP / 2, GRID_STEP), 12)


def samples(res: Any, times: np.ndarray) -> np.ndarray:
    """Column index of each time in ``res.t``: the last sample there (after any event)."""
    idx = []
    for tg in times:
        hits = np.flatnonzero(np.abs(res.t - tg) <= _SAME_TIME)
        if hits.size == 0:
            raise GoldenMismatch(f"the run has no output sample at t = {float(tg)!r}")
        idx.append(hits[-1])
    return np.asarray(idx)


def record(name: str, why: str, res: Any, settings: Mapping[str, Any], x_thin: int = 1,
           source: Mapping[str, Any] | None = None) -> dict[str, np.ndarray]:
    """The stored form of one run: a JSON header and arrays (see :func:`save`).

    Parameters
    ----------
    name, why : str
        The case and why its settings were chosen.
    res : HybridResponse
        The run.
    settings : mapping
        What it ran with (``horizon``, ``rtol``, ``atol`` at least; all of it is stored).
    x_thin : int
        Keep x⁻/x⁺ of one communication point in this many (every other event keeps its own).
    source : mapping, optional
        Where the code that ran came from (stored as given: the generator's git commit).

    Returns
    -------
    dict of ndarray
        ``header`` (JSON bytes), ``t``, ``x``, ``y``, ``x_event_index``, ``x_before``, ``x_after``.
    """
    cols = samples(res, output_grid(float(settings["horizon"])))
    seen: dict[str, int] = {}
    kept = []
    for i, e in enumerate(res.events):
        seen[e.name] = seen.get(e.name, -1) + 1
        if e.name not in _COMM_POINTS or seen[e.name] % x_thin == 0:
            kept.append(i)
    events = [{"t": e.t, "name": e.name, "block": e.block, "kind": e.kind, "info": _jsonable(dict(e.info))}
              for e in res.events]
    header = {"case": name, "why": why, "settings": _jsonable(dict(settings)),
              "state_labels": list(res.state_labels), "output_labels": list(res.output_labels),
              "events": events, "balsi": balsi.__version__, "source": dict(source or {})}
    n = len(res.state_labels)
    return {
        "header": np.frombuffer(json.dumps(header).encode(), dtype=np.uint8),
        "t": res.t[cols], "x": res.x[:, cols], "y": res.outputs[:, cols],
        "x_event_index": np.asarray(kept, dtype=np.int64),
        "x_before": np.array([res.events[i].x_before for i in kept]).reshape(len(kept), n),
        "x_after": np.array([res.events[i].x_after for i in kept]).reshape(len(kept), n),
    }


def encode(data: Mapping[str, np.ndarray]) -> bytes:
    """The arrays as the bytes of one compressed .npz."""
    buf = io.BytesIO()
    np.savez_compressed(buf, **data)
    return buf.getvalue()


def save(path: Path, data: Mapping[str, np.ndarray]) -> int:
    """Write the arrays as one compressed .npz, atomically; returns its size in bytes."""
    raw = encode(data)
    atomic_write_bytes(path, raw)
    return len(raw)


def load(source: Path | bytes) -> dict[str, Any]:
    """A stored run (a file, or :func:`encode`'s bytes): the header's fields plus the arrays."""
    with np.load(io.BytesIO(source) if isinstance(source, bytes) else source) as npz:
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
            rep.fail(f"event #{i} ({w['name']}): t = {float(g.t)!r}, stored {w['t']!r}, off by {dt:.3g} s > {T_TOL:g}")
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
        if new.shape != ref.shape:
            rep.fail(f"event #{i} ({w['name']} at t = {w['t']:.12g}): {key} has shape {new.shape}, stored {ref.shape}")
            continue
        tol = THETA_RTOL * np.maximum(1.0, np.abs(ref))  # per entry
        ratio = np.abs(new - ref) / tol
        j = int(np.argmax(np.where(np.isnan(ratio), np.inf, ratio)))
        rep.note("theta", float(ratio[j]))
        if not ratio[j] <= 1.0:
            rep.fail(f"event #{i} ({w['name']} at t = {w['t']:.12g}): {key}[{j}] = {float(new[j])!r}, stored "
                     f"{float(ref[j])!r}, off by {abs(float(new[j] - ref[j])):.3g} > {float(tol[j]):.3g} "
                     f"(= {THETA_RTOL:g}·max(1, |θ_j|))")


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
        got, want = float(new[r, k]), float(ref[r, k])
        rep.fail(f"{name} {labels[r]} at t = {where[k]:.12g}: {got!r}, stored {want!r}, off by "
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
