"""One self-contained HTML report per run folder or sweep folder (``balsi report DIR``).

A run's report holds the scenario (its TOML, digest and provenance), the final errors, the
identifier's event table and the run's figures; a sweep's holds the scenario and design, the
error bands, the distributions of the measures and the table of runs, sortable by any column.
Images are embedded as data URLs; a Content-Security-Policy forbids any request.
"""

from __future__ import annotations

import base64
import html
import json
import math
from collections.abc import Iterable, Sequence
from pathlib import Path
from string import Template
from typing import Any

import numpy as np

from ..core.errors import InvalidArgumentError
from .animation import FILE as ANIMATION
from .pages import asset, write_page

__all__ = ["report_html", "write_report", "folder_kind", "FILE", "HISTOGRAM_COLUMNS"]

#: What ``balsi report`` writes into the folder.
FILE = "report.html"
#: Measures of a sweep's runs.csv drawn as histograms (those present).
HISTOGRAM_COLUMNS = ("final_param_error", "final_error", "settling_time", "peak_torque", "rms_torque",
                     "first_trigger_time", "n_updates")


def _e(value: Any) -> str:
    return html.escape(str(value))


def _num(v: Any) -> str:
    if v is None or (isinstance(v, float) and not math.isfinite(v)):
        return "–"
    if isinstance(v, bool) or not isinstance(v, (int, float)):
        return _e(v)
    return f"{v:.6g}" if isinstance(v, float) else str(v)


def _table(head: Sequence[str], rows: Iterable[Sequence[Any]], sortable: bool = False,
           classes: Sequence[str] = ()) -> str:
    th = "".join(f'<th class="{"l" if i == 0 else ""}">{_e(h)}</th>' for i, h in enumerate(head))
    body = []
    for r, cls in zip(rows, list(classes) or iter(lambda: "", None)):
        cells = []
        for i, v in enumerate(r):
            key = f' data-v="{v:.17g}"' if isinstance(v, float) and math.isfinite(v) else ""
            cells.append(f'<td class="{"l" if i == 0 or isinstance(v, str) else ""}"{key}>{_num(v)}</td>')
        body.append(f'<tr class="{cls}">{"".join(cells)}</tr>')
    sort = ' class="sortable"' if sortable else ""
    return f'<div class="scroll"><table{sort}><thead><tr>{th}</tr></thead><tbody>{"".join(body)}</tbody></table></div>'


def _figure(path: Path, caption: str) -> str:
    data = base64.b64encode(path.read_bytes()).decode("ascii")
    return (f'<figure><img alt="{_e(caption)}" src="data:image/png;base64,{data}">'
            f'<figcaption>{_e(caption)}</figcaption></figure>')


def _facts(pairs: Iterable[tuple[str, Any]]) -> str:
    return "<dl>" + "".join(f"<dt>{_e(k)}</dt><dd>{_num(v)}</dd>" for k, v in pairs) + "</dl>"


def folder_kind(directory: str | Path) -> str:
    """``"run"`` for a ``balsi run`` folder, ``"sweep"`` for a ``balsi sweep`` one.

    Parameters
    ----------
    directory : path-like

    Raises
    ------
    InvalidArgumentError
        For a folder that is neither.
    """
    d = Path(directory)
    if (d / "runs.csv").is_file() and (d / "summary.json").is_file():
        return "sweep"
    if (d / "trajectory.csv").is_file() and (d / "summary.json").is_file():
        return "run"
    raise InvalidArgumentError(
        f"DIR: expected a folder written by 'balsi run --out' (summary.json, trajectory.csv) or 'balsi sweep "
        f"--out' (summary.json, runs.csv), got {str(d)!r}"
    )


def _run_body(d: Path) -> tuple[str, str, str]:
    from .run_dir import load_run

    s = load_run(d, build=False).summary
    prov = s.get("provenance") or {}
    fin = s.get("final") or {}
    names, unknown = list(s.get("theta_names") or []), list(s.get("unknown") or [])
    parts = ["<h2>Result</h2>", _facts([
        ("status", s.get("status", "complete")),
        *([("stopped because", s["stop_reason"])] if s.get("stop_reason") else []),
        ("identifier", "BaLSI" if s.get("identify", True) else "none (θ̂ = θ̂0)"),
        ("final time [s]", fin.get("t")), ("|e| at the end", fin.get("error_norm")),
        ("|θ̂ − θ| at the end", fin.get("theta_error_norm")), ("|τ| at the end", fin.get("torque_norm")),
        ("events", len(s.get("events") or [])), ("solver backend", (s.get("stats") or {}).get("backend")),
    ])]
    if (d / ANIMATION).is_file():
        parts.append(f'<p>The motion in 3-D: <a href="{ANIMATION}">{ANIMATION}</a>.</p>')
    else:
        parts.append(f"<p>The motion in 3-D: <code>balsi animate {_e(d)}</code> writes {ANIMATION}.</p>")
    events = s.get("events") or []
    cols = [names.index(u) for u in unknown if u in names]
    parts.append("<h2>Identifier events</h2>")
    if events:
        head = ["t [s]", "kind", "rank", "θ̂ changed", "V", "threshold"] + [f"{names[i]} after" for i in cols]
        rows = [[float(e["t"]), e["kind"], e.get("rank"), "yes" if e.get("changed") else "no", e.get("V"),
                 e.get("threshold")] + [e["theta_after"][i] for i in cols] for e in events]
        if s.get("theta_true") is not None:
            rows.append(["true θ", "", "", "", None, None] + [s["theta_true"][i] for i in cols])
        parts.append(_table(head, rows))
    else:
        parts.append("<p>No event.</p>")
    parts.append("<h2>Figures</h2>")
    parts += [_figure(d / f, f) for f in s.get("figures") or [] if (d / f).is_file()] or ["<p>No figures.</p>"]
    options = sorted((prov.get("options") or {}).items())
    parts += _scenario_section(prov.get("scenario_toml", ""), prov.get("scenario_digest"),
                               [("balsi version", prov.get("balsi_version"))] + options)
    title = f"Run of {s.get('scenario', prov.get('scenario_name', '?'))}"
    return title, str(s.get("description") or ""), "\n".join(parts)


def _scenario_section(toml: str, digest: Any, provenance: list[tuple[str, Any]]) -> list[str]:
    return ["<h2>Scenario</h2>", _facts([("digest", digest)] + [(k, json.dumps(v) if isinstance(v, (list, dict)) else v)
                                                                 for k, v in provenance]),
            f"<pre>{_e(toml)}</pre>"]


def _histogram(values: np.ndarray, name: str, bins: int = 16) -> str:
    """An SVG histogram (log-scaled x when the values span more than three decades)."""
    v = values[np.isfinite(values)]
    if v.size == 0:
        return ""
    log = bool(v.min() > 0 and v.max() / v.min() > 1e3)
    x = np.log10(v) if log else v
    lo, hi = float(x.min()), float(x.max())
    if hi <= lo:
        lo, hi = lo - 0.5, hi + 0.5
    counts, edges = np.histogram(x, bins=bins, range=(lo, hi))
    w, h, pad = 300, 150, 28
    bw = (w - 2 * pad) / bins
    tall = (h - 2 * pad) * counts / counts.max()
    bars = "".join(f'<rect x="{pad + i * bw:.1f}" y="{h - pad - b:.1f}" width="{bw - 1:.1f}" height="{b:.1f}" '
                   f'fill="#2b6cb0"><title>{c}</title></rect>' for i, (c, b) in enumerate(zip(counts, tall)))
    lab = (lambda t: f"1e{t:.1f}") if log else (lambda t: f"{t:.3g}")
    axis = (f'<text x="{pad}" y="{h - 8}" font-size="10">{lab(lo)}</text>'
            f'<text x="{w - pad}" y="{h - 8}" font-size="10" text-anchor="end">{lab(hi)}</text>'
            f'<text x="{pad}" y="14" font-size="11">{_e(name)}{" (log10)" if log else ""}, {v.size} runs</text>')
    return (f'<figure><svg width="{w}" height="{h}" role="img" aria-label="histogram of {_e(name)}">'
            f'{bars}{axis}</svg></figure>')


def _sweep_body(d: Path) -> tuple[str, str, str]:
    import pandas as pd

    try:
        s = json.loads((d / "summary.json").read_text(encoding="utf-8"))
        runs = pd.read_csv(d / "runs.csv", keep_default_na=False, na_values=["", "nan"])
        design = json.loads((d / "sweep.json").read_text(encoding="utf-8")) if (d / "sweep.json").is_file() else {}
    except (OSError, ValueError) as exc:
        raise InvalidArgumentError(f"DIR: cannot read the sweep in {str(d)!r}: {exc}") from exc
    overall = s.get("overall") or {}
    parts = ["<h2>Result</h2>", _facts([
        ("runs", overall.get("n_runs")), ("ok", overall.get("n_ok")), ("failed", overall.get("n_failed")),
        ("every parameter error below the tolerance", overall.get("all_below_tolerance")),
        ("tolerance", s.get("tolerance"))])]
    bands = []
    for cell in [{"settings": {"all runs": ""}, **overall}] + list(s.get("cells") or []):
        label = ", ".join(f"{k}={v}" for k, v in (cell.get("settings") or {}).items()).rstrip("=")
        for key in ("final_param_error", "final_error"):
            b = cell.get(key) or {}
            bands.append([label, key] + [b.get(k) for k in ("n", "min", "p05", "median", "p95", "max")])
    parts += ["<h2>Error bands</h2>", _table(["cell", "measure", "n", "min", "5 %", "median", "95 %", "max"], bands)]
    parts.append("<h2>Distributions</h2>")
    hists = [_histogram(runs[c].to_numpy(dtype=float), c) for c in HISTOGRAM_COLUMNS if c in runs
             and pd.api.types.is_numeric_dtype(runs[c])]
    parts.append(f'<div class="hists">{"".join(hists)}</div>')
    parts += [_figure(p, p.name) for p in sorted(d.glob("*.png"))]
    parts.append("<h2>Runs</h2><p>Click a column to sort.</p>")
    shown = [c for c in runs.columns if c not in ("scenario_digest", "run_digest")]
    rows = [[r[c] if not isinstance(r[c], (np.floating, np.integer)) else r[c].item() for c in shown]
            for _, r in runs.iterrows()]
    parts.append(_table(shown, rows, sortable=True,
                        classes=["failed" if r.get("status") == "failed" else "" for _, r in runs.iterrows()]))
    toml = (d / "scenario.toml").read_text(encoding="utf-8") if (d / "scenario.toml").is_file() else ""
    sc = design.get("scenario") or {}
    parts += _scenario_section(toml, sc.get("digest"), sorted((design.get("design") or {}).items()))
    return f"Sweep of {sc.get('name', d.name)}", f"{overall.get('n_runs', len(runs))} runs", "\n".join(parts)


def report_html(directory: str | Path) -> str:
    """The report page of a run or sweep folder.

    Parameters
    ----------
    directory : path-like
        A folder written by ``balsi run --out`` or ``balsi sweep --out``.

    Raises
    ------
    InvalidArgumentError
        For any other folder, or files that cannot be read.

    Examples
    --------
    >>> import tempfile
    >>> report_html(tempfile.mkdtemp())  # doctest: +ELLIPSIS
    Traceback (most recent call last):
    ...
    balsi.core.errors.InvalidArgumentError: DIR: expected a folder written by 'balsi run --out' ...
    """
    d = Path(directory)
    title, subtitle, body = (_run_body if folder_kind(d) == "run" else _sweep_body)(d)
    return Template(asset("report.html")).substitute(
        title=_e(title), subtitle=_e(subtitle), body=body, css=asset("report.css"), guard=asset("guard.js"),
        js=asset("report.js"))


def write_report(directory: str | Path, out: str | Path | None = None) -> Path:
    """Write ``report.html`` (atomically) into the folder, or to ``out``; returns its path.

    Parameters
    ----------
    directory : path-like
        A folder written by ``balsi run --out`` or ``balsi sweep --out``.
    out : path-like, optional
        Where to write the page (default: ``directory/report.html``).

    Examples
    --------
    >>> from balsi.cli.main import main
    >>> import tempfile, pathlib
    >>> d = pathlib.Path(tempfile.mkdtemp()) / "run"
    >>> main(["run", "pendulum", "--out", str(d), "--no-figures", "--quiet", "--set", "simulation.horizon=0.5"])
    0
    >>> write_report(d).name
    'report.html'
    """
    return write_page(Path(out) if out is not None else Path(directory) / FILE, report_html(directory))
