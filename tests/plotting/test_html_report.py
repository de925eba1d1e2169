"""balsi report: the run and sweep pages hold what their folders hold, and open cleanly offline."""

from __future__ import annotations

import csv
import html
import json
import re
from pathlib import Path

import pytest

from balsi.cli.main import main
from balsi.core.errors import InvalidArgumentError
from balsi.plotting.html_report import report_html

from support import browser


@pytest.fixture(scope="module")
def run_folder(tmp_path_factory: pytest.TempPathFactory) -> Path:
    d = tmp_path_factory.mktemp("report") / "run"
    assert main(["run", "pendulum", "--out", str(d), "--quiet", "--dpi", "40", "--set", "simulation.horizon=4"]) == 0
    assert main(["report", str(d), "--quiet"]) == 0
    return d


def test_run_report_holds_the_folder(run_folder: Path) -> None:
    page = (run_folder / "report.html").read_text(encoding="utf-8")
    summary = json.loads((run_folder / "summary.json").read_text(encoding="utf-8"))
    prov = summary["provenance"]
    assert html.escape(prov["scenario_toml"]) in page
    assert prov["scenario_digest"] in page
    # one embedded image per figure the run wrote, byte for byte
    images = re.findall(r'src="data:image/png;base64,([^"]+)"', page)
    assert len(images) == len(summary["figures"]) == 4
    import base64

    assert base64.b64decode(images[0]) == (run_folder / summary["figures"][0]).read_bytes()
    # the event table: one row per event of summary.json, plus the true θ
    table = page.split("<h2>Identifier events</h2>", 1)[1].split("</table>", 1)[0]
    rows = re.findall(r"<tr class=\"\">(.*?)</tr>", table)
    assert len(rows) == len(summary["events"]) + 1
    for row, ev in zip(rows, summary["events"]):
        assert re.findall(r"<td[^>]*>([^<]*)</td>", row)[1] == ev["kind"]
    assert f"{summary['final']['error_norm']:.6g}" in page


@pytest.fixture(scope="module")
def sweep_folder(tmp_path_factory: pytest.TempPathFactory) -> Path:
    d = tmp_path_factory.mktemp("report") / "sweep"
    assert main(["sweep", "pendulum", "--n", "3", "--out", str(d), "--quiet", "--set", "simulation.horizon=2",
                 "--vary", "controller.alpha=uniform(0.5, 2)", "--vary", "identifier.period=values(1, 2)"]) == 0
    assert main(["report", str(d), "--quiet"]) == 0
    return d


@pytest.mark.slow
def test_sweep_report_holds_the_table(sweep_folder: Path) -> None:
    page = (sweep_folder / "report.html").read_text(encoding="utf-8")
    with (sweep_folder / "runs.csv").open(newline="") as fh:
        runs = list(csv.DictReader(fh))
    assert len(runs) == 6
    table = page.split('<table class="sortable">', 1)[1].split("</table>", 1)[0]
    body = table.split("<tbody>", 1)[1]
    assert body.count("<tr") == len(runs)
    head = re.findall(r"<th[^>]*>([^<]*)</th>", table)
    assert "controller.alpha" in head and "final_param_error" in head
    # each run's varied value is in its row, to the digits the page keeps
    col = head.index("controller.alpha")
    cells = [re.findall(r"<td[^>]*>([^<]*)</td>", r)[col] for r in body.split("</tr>")[:-1]]
    assert cells == [f"{float(r['controller.alpha']):.6g}" for r in runs]
    assert page.count("<svg") >= 3  # distributions of the measures
    summary = json.loads((sweep_folder / "summary.json").read_text(encoding="utf-8"))
    assert f"{summary['overall']['final_error']['median']:.6g}" in page


def test_bad_input(run_folder: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    with pytest.raises(InvalidArgumentError, match="DIR: expected a folder written by 'balsi run --out'"):
        report_html(tmp_path)
    assert main(["report", str(tmp_path)]) == 2
    assert "balsi report: error: DIR: expected a folder written by" in capsys.readouterr().err
    assert not (tmp_path / "report.html").exists()
    assert main(["report", str(run_folder), "--out", str(tmp_path / "missing" / "r.html")]) == 2
    assert "balsi report: error: --out: expected a file in a writable folder, got" in capsys.readouterr().err
    (tmp_path / "summary.json").write_text("{not json", encoding="utf-8")
    (tmp_path / "trajectory.csv").write_text("t [s]\n0\n", encoding="utf-8")
    with pytest.raises(InvalidArgumentError, match="RUN_DIR: cannot read the run"):
        report_html(tmp_path)


def test_run_report_in_headless_chromium(run_folder: Path, tmp_path: Path) -> None:
    browser.chromium()
    alone = browser.isolated_copy(run_folder / "report.html", tmp_path / "alone")
    assert browser.external_references(alone.read_text(encoding="utf-8")) == []
    attrs, log, requests = browser.open_page(alone)
    assert requests == []
    assert attrs.get("balsi-errors") == "0" and attrs.get("balsi-blocked") == "0", log
    assert browser.requests_in_log(log) == []
    shot = browser.screenshot(alone, tmp_path / "shot.png", (1100, 2400))
    assert (shot.mean(axis=2) < 0.5).sum() > 5000  # text and figures, not an empty page


@pytest.mark.slow
def test_sweep_report_in_headless_chromium(sweep_folder: Path, tmp_path: Path) -> None:
    browser.chromium()
    alone = browser.isolated_copy(sweep_folder / "report.html", tmp_path / "alone")
    attrs, log, requests = browser.open_page(alone)
    assert requests == []
    assert attrs.get("balsi-errors") == "0" and attrs.get("balsi-blocked") == "0", log
    assert browser.requests_in_log(log) == []
    # the table sorts in the browser: its order equals Python's sort of runs.csv
    with (sweep_folder / "runs.csv").open(newline="") as fh:
        runs = list(csv.DictReader(fh))
    for fragment, reverse in (("sort=final_error", False), ("sort=-final_error", True)):
        text, _ = browser.dom(alone, fragment)
        body = text.split('<table class="sortable">', 1)[1].split("<tbody>", 1)[1].split("</tbody>", 1)[0]
        ids = [re.findall(r"<td[^>]*>([^<]*)</td>", r)[0] for r in body.split("</tr>")[:-1]]
        expected = sorted(runs, key=lambda r: float(r["final_error"]), reverse=reverse)
        assert ids == [r["run_id"] for r in expected]
