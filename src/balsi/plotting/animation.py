"""A run's motion in 3-D as one self-contained HTML page (``balsi animate``, ``balsi.plotting.animate``).

The page holds everything it shows: the viewer's own WebGL code (no library, no CDN, no
request: a Content-Security-Policy forbids any), the robot's shapes, the bodies' poses at the
sampled times, the reference pose as a translucent ghost, the identifier's events on the
timeline, and the tracking errors and estimates beside the 3-D view.
"""

from __future__ import annotations

import base64
import html
import json
import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from string import Template
from typing import Any

import numpy as np

from ..core.errors import InvalidArgumentError
from ..scenario.case import Case
from .pages import asset, write_page
from .run_dir import load_run, strip_units
from .scene import RobotScene, robot_scene, urdf_path

__all__ = ["Animation", "RunView", "animate", "sample_rows", "FPS", "FILE"]

#: The page's file name in a run folder (``balsi animate`` writes it there).
FILE = "animation.html"
#: Frames per second of simulated time the page keeps (the rows nearest to them, plus every event row).
FPS = 30.0


@dataclass
class RunView:
    """What the page needs of a run, wherever it came from (a folder, a Case, a bare model).

    Parameters
    ----------
    model : EulerLagrangeModel
        The robot (drawn from its URDF or lengths).
    table : pandas.DataFrame
        Time first, then at least the joint coordinates, tracking errors and estimates, and
        optionally ``event_row`` (non-empty on the rows of an event instant).
    events : list of dict
        The identifier's events (``t``, ``kind``, ``rank``, ``changed``).
    q_names, e_names : list of str
        Columns of the joint coordinates and of the errors e = q − q_des.
    theta_names, unknown : sequence of str
        Parameter names and the estimated ones (columns ``NAME_hat``).
    theta_true : ndarray or None
    title, subtitle : str
    urdf : Path or None
        The robot's URDF, whose visual shapes are drawn if it has any.
    units : dict
        Unit of each column, for the legends.
    """

    model: Any
    table: Any
    events: list[dict[str, Any]]
    q_names: list[str]
    e_names: list[str]
    theta_names: Sequence[str]
    unknown: Sequence[str]
    theta_true: np.ndarray | None
    title: str
    subtitle: str
    urdf: Path | None = None
    units: dict[str, str] = field(default_factory=dict)


def _b64(a: np.ndarray, dtype: str) -> str:
    return base64.b64encode(np.ascontiguousarray(a, dtype=dtype).tobytes()).decode("ascii")


def sample_rows(t: np.ndarray, event_rows: np.ndarray, fps: float = FPS) -> np.ndarray:
    """Indices of the trajectory rows the page shows: nearest to each 1/fps, and every event row.

    Parameters
    ----------
    t : ndarray
        Times of the rows (non-decreasing).
    event_rows : ndarray of bool
        Rows of an event instant (both the state before and after the jump).
    fps : float

    Examples
    --------
    >>> sample_rows(np.linspace(0, 1, 101), np.zeros(101, bool), 10).tolist()
    [0, 10, 20, 30, 40, 50, 60, 70, 80, 90, 100]
    """
    if not (isinstance(fps, (int, float)) and math.isfinite(fps) and fps > 0):
        raise InvalidArgumentError(f"fps: expected a positive number of frames per second, got {fps!r}")
    t = np.asarray(t, dtype=float)
    targets = np.arange(t[0], t[-1] + 0.5 / fps, 1.0 / fps)
    right = np.clip(np.searchsorted(t, targets), 1, len(t) - 1)
    nearest = np.where(np.abs(t[right - 1] - targets) <= np.abs(t[right] - targets), right - 1, right)
    keep = np.concatenate((nearest, np.flatnonzero(event_rows), [0, len(t) - 1]))
    return np.unique(keep)


def _series(values: np.ndarray) -> list[float | None]:
    return [None if not math.isfinite(v) else float(f"{v:.6g}") for v in values]


def _panels(view: RunView, rows: np.ndarray) -> list[dict[str, Any]]:
    table, units, e_names = view.table, view.units, view.e_names
    err = {"title": "tracking error e = q − q_des", "ref": 0.0,
           "series": [{"name": f"{n} [{units.get(n, '')}]".replace(" []", ""), "y": _series(table[n].to_numpy()[rows])}
                      for n in e_names]}
    names = list(view.theta_names)
    unknown = [n for n in names if n in set(view.unknown)]
    hats = {n: table[f"{n}_hat"].to_numpy(dtype=float)[rows] for n in unknown}
    if view.theta_true is None:
        return [err, {"title": "estimates θ̂ of the unknowns", "ref": None,
                      "series": [{"name": n, "y": _series(y)} for n, y in hats.items()]}]
    truth = dict(zip(names, np.asarray(view.theta_true, dtype=float)))
    # one common scale, so that a parameter whose true value is tiny does not dwarf the others
    scale = float(np.linalg.norm([truth[n] for n in unknown])) or 1.0
    series = [{"name": n, "y": _series((y - truth[n]) / scale)} for n, y in hats.items()]
    return [err, {"title": "estimate errors |θ̂ − θ| / ‖θ‖ of the unknowns (log scale)", "ref": None, "log": True,
                  "series": series}]


def _bounds(poses: np.ndarray, ghost: np.ndarray, scene: RobotScene) -> dict[str, Any]:
    """Centre and radius of what the page shows, and the floor's height (below every shape)."""
    corners = []
    for v, _ in scene.meshes:  # each mesh's bounding box
        lo, hi = v.min(axis=0), v.max(axis=0)
        corners.append(np.array([[x, y, z] for x in (lo[0], hi[0]) for y in (lo[1], hi[1]) for z in (lo[2], hi[2])]))
    pts = [np.zeros((1, 3))]
    for frames in (poses, ghost):
        for k in np.unique(np.linspace(0, len(frames) - 1, min(len(frames), 40)).astype(int)):
            for p in scene.parts:
                ends = corners[p.mesh] @ p.placement[:, :3].T + p.placement[:, 3]
                pts.append(ends if p.body < 0 else ends @ frames[k, p.body, :, :3].T + frames[k, p.body, :, 3])
    allp = np.vstack(pts)
    allp = allp[np.isfinite(allp).all(axis=1)]  # a run stopped on divergence may end in non-finite states
    centre = (allp.min(axis=0) + allp.max(axis=0)) / 2
    radius = max(float(np.linalg.norm(allp - centre, axis=1).max()), 0.1)
    low = float(allp[:, 2].min())
    return {"center": centre.tolist(), "radius": radius, "floor": min(0.0, low - 0.02 * radius)}


def _payload(view: RunView, fps: float) -> dict[str, Any]:
    scene = robot_scene(view.model, view.urdf)
    table, events = view.table, view.events
    missing = [c for c in view.q_names + view.e_names + [f"{n}_hat" for n in view.unknown] if c not in table]
    if missing:
        raise InvalidArgumentError(f"source: expected the outputs q, e_q and the estimates, missing {missing}")
    t = table.iloc[:, 0].to_numpy(dtype=float)
    # event rows hold "before"/"after"; a run without events reads the column back as all-NaN
    marks = np.array([isinstance(v, str) and v != "" for v in table["event_row"]]) if "event_row" in table \
        else np.zeros(len(t), bool)
    rows = sample_rows(t, marks, fps)
    q_names, e_names = view.q_names, view.e_names
    q = table[q_names].to_numpy(dtype=float)[rows]
    q_des = q - table[e_names].to_numpy(dtype=float)[rows]
    poses = scene.pose(q)
    constant = bool(np.all(np.ptp(q_des, axis=0) < 1e-9))  # the CSV keeps 12 digits
    ghost = scene.pose(q_des[:1] if constant else q_des)
    planar = scene.source == "model lengths"
    return {
        "t": t[rows].tolist(),
        "rows": rows.tolist(),
        "n_bodies": len(scene.body_names),
        "body_names": scene.body_names,
        "shapes": scene.source,
        "meshes": [{"v": _b64(v, "<f4"), "i": _b64(f, "<u4")} for v, f in scene.meshes],
        "parts": [{"body": p.body, "mesh": p.mesh, "M": p.placement.ravel().tolist(), "color": list(p.colour)}
                  for p in scene.parts],
        "poses": _b64(poses.reshape(len(rows), -1), "<f8"),
        "ghost": _b64(ghost.reshape(len(ghost), -1), "<f8"),
        "ghost_constant": constant,
        "events": [{"t": float(e["t"]), "kind": str(e["kind"]), "rank": e.get("rank"),
                    "changed": bool(e.get("changed"))} for e in events],
        "joints": [{"name": n, "unit": view.units.get(n, ""), "y": _series(q[:, k])} for k, n in enumerate(q_names)],
        "panels": _panels(view, rows),
        "bounds": _bounds(poses, ghost, scene),
        "camera": {"azimuth": -math.pi / 2 if planar else 0.9, "elevation": 0.12 if planar else 0.42},
    }


class Animation:
    """A run's animation page: ``save(path)`` writes it, a notebook shows it inline.

    Parameters
    ----------
    html : str
        The whole page.
    data : dict
        What the page draws (times, poses, shapes, events, plots), for inspection.

    Examples
    --------
    >>> a = Animation("<!DOCTYPE html><html></html>", {"t": [0.0, 0.5]})
    >>> a
    Animation(2 frames, 0.00 MB)
    >>> a._repr_html_()[:15]
    '<iframe srcdoc='
    """

    def __init__(self, html: str, data: dict[str, Any]) -> None:
        self.html = html
        self.data = data

    def save(self, path: str | Path) -> Path:
        """Write the page (atomically) and return its path.

        Raises
        ------
        OutputError
            If it cannot be written there.
        """
        return write_page(path, self.html)

    def _repr_html_(self) -> str:
        # an iframe keeps the page's script and styles apart from the notebook's
        return (f'<iframe srcdoc="{html.escape(self.html, quote=True)}" style="width:100%;height:680px;'
                'border:1px solid #ddd;border-radius:6px" sandbox="allow-scripts"></iframe>')

    def __repr__(self) -> str:
        return f"Animation({len(self.data['t'])} frames, {len(self.html) / 1e6:.2f} MB)"


def _page(data: dict[str, Any], title: str, subtitle: str) -> str:
    blob = json.dumps(data, separators=(",", ":"), allow_nan=False).replace("</", "<\\/")
    panels = data["panels"]
    return Template(asset("viewer.html")).substitute(
        title=html.escape(title), subtitle=html.escape(subtitle), css=asset("viewer.css"), guard=asset("guard.js"),
        js=asset("viewer.js"), data=blob,
        panel0=html.escape(panels[0]["title"]), panel1=html.escape(panels[1]["title"]),
        ghost_note="(fixed)" if data["ghost_constant"] else "(moving)",
    )


def animate(source: Any, case: Case | None = None, *, model: Any = None, urdf: str | Path | None = None,
            fps: float = FPS, title: str | None = None) -> Animation:
    """The 3-D animation of a run.

    Parameters
    ----------
    source : path-like or HybridResponse
        A folder written by ``balsi run --out`` (its trajectory, events and scenario), or a
        result of :func:`balsi.simulate` with ``case`` (the Case that produced it) or ``model``.
    case : Case, optional
        The case that produced ``source`` when it is a result.
    model : EulerLagrangeModel, optional
        Instead of ``case``, for a loop wired by hand: the identification model, whose
        ``signals`` name the result's outputs (q, e_q and the estimates ``NAME_hat`` of its
        ``unknown_parameters``) and whose ``base_parameters()`` are the truth.
    urdf : path-like, optional
        With ``model``: the URDF file it came from, to draw its visual meshes.
    fps : float
        Frames kept per second of simulated time (default :data:`FPS`); every event row is kept too.
    title : str, optional
        The page's title (default: the scenario's name and description, or the model's class).

    Returns
    -------
    Animation
        ``.save("animation.html")``; displayed inline in a notebook.

    Raises
    ------
    InvalidArgumentError
        For a folder that is not a run, a result without its case or model, a result without
        the outputs the page draws, or a robot balsi cannot draw.

    Examples
    --------
    >>> import balsi
    >>> case = balsi.load_scenario("pendulum").replace("simulation.horizon", 1.0).build()
    >>> anim = animate(balsi.simulate(case), case)  # doctest: +SKIP
    >>> anim.save("animation.html")  # doctest: +SKIP
    """
    if isinstance(source, (str, Path)):
        view = _view_of_folder(Path(source))
    elif hasattr(source, "events") and case is not None:
        view = _view_of_case(source, case)
    elif hasattr(source, "events") and model is not None:
        view = _view_of_model(source, model, None if urdf is None else Path(urdf))
    else:
        raise InvalidArgumentError(
            "source: expected a run folder, or a balsi.simulate result with case= (the Case that produced it) "
            f"or model=, got {type(source).__name__}" + ("" if case is not None or model is not None else " alone")
        )
    data = _payload(view, fps)
    facts = [view.subtitle, f"{len(view.events)} identifier events", f"shapes: {data['shapes']}"]
    return Animation(_page(data, view.title if title is None else title, " · ".join(f for f in facts if f)), data)


def _case_title(case: Case) -> str:
    desc = case.scenario.description
    return f"{case.name}" + (f": {desc}" if desc else "")


def _final_fact(case: Case, fin: dict[str, Any]) -> str:
    loop = "with the BaLSI identifier" if case.identify else "without identifier (θ̂ = θ̂0)"
    if fin.get("error_norm") is None:
        return loop
    return f"{loop} · final |e| = {fin['error_norm']:.2e} at t = {fin['t']:g} s"


def _view_of_folder(d: Path) -> RunView:
    run = load_run(d)
    if run.case is None:  # load_run builds it; this keeps the type checker informed
        raise InvalidArgumentError(f"source: the scenario of {str(d)!r} could not be built")
    case = run.case
    return RunView(case.model, run.table, list(run.summary.get("events") or []), list(case.signals["q"]),
                   list(case.signals["e_q"]), case.theta_names, case.unknown, case.theta_true, _case_title(case),
                   _final_fact(case, run.summary.get("final") or {}), urdf_path(case),
                   _units_from_csv(d / "trajectory.csv"))


def _view_of_case(res: Any, case: Case) -> RunView:
    from ..cases import report

    return RunView(case.model, report.trajectory_table(case, res, units=False),
                   report.event_records(case, res) if case.identify else [], list(case.signals["q"]),
                   list(case.signals["e_q"]), case.theta_names, case.unknown, case.theta_true, _case_title(case),
                   _final_fact(case, report.final_values(case, res)), urdf_path(case), report.signal_units(case))


def _view_of_model(res: Any, model: Any, urdf: Path | None) -> RunView:
    import pandas as pd

    t = np.asarray(res.t, dtype=float)
    table = pd.DataFrame({"time": t, **{name: res.output(name) for name in res.output_labels}})
    events = [{"t": float(e.t), "kind": e.info.get("kind", e.kind), "rank": e.info.get("rank"),
               "changed": bool(e.info.get("changed"))} for e in res.events if "rank" in e.info]
    table["event_row"] = np.where(np.isin(t, [e["t"] for e in events]), "event", "")
    sig = model.signals
    # the estimates the loop put out (a hand-wired loop may list only some)
    unknown = [n for n in getattr(model, "unknown_parameters", model.parameter_names) if f"{n}_hat" in table]
    return RunView(model, table, events, list(sig["q"]), list(sig["e_q"]), model.parameter_names, unknown,
                   model.base_parameters(), type(model).__name__, "", urdf)


def _units_from_csv(path: Path) -> dict[str, str]:
    header = path.read_text(encoding="utf-8").split("\n", 1)[0].split(",")
    return {strip_units(h): h.split(" [", 1)[1].rstrip("]") for h in header if " [" in h}
