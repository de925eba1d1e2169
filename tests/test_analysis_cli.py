"""The ``balsi tune``, ``balsi compare`` and ``balsi sweep`` commands."""

import json

import matplotlib.image as mpimg
import pandas as pd
import pytest

from balsi.cli.main import build_parser, main


@pytest.mark.parametrize("command,options", [
    ("tune", ["--out", "--alpha-values", "--beta-values", "--period-values", "--margin-values", "--horizon",
              "--min-damping", "--stability-points", "--workers", "--dask", "--progress", "--dpi", "--quiet"]),
    ("compare", ["--out", "--horizon", "--alpha", "--beta", "--sl-lambda", "--sl-kd", "--sl-gamma", "--dpi"]),
    ("sweep", ["--n", "--out", "--seed", "--scale-range", "--paper-guess", "--q0-spread", "--qd0-spread",
               "--alpha-range", "--beta-range", "--period", "--margin", "--noise", "--noise-rate",
               "--noise-bandwidth", "--update", "--gamma", "--grid", "--unknown", "--horizon", "--resume",
               "--retry-failed", "--workers", "--dask", "--progress", "--chunk", "--no-figures"]),
])
def test_help_documents_every_option(command, options, capsys):
    with pytest.raises(SystemExit) as exc:
        build_parser().parse_args([command, "--help"])
    assert exc.value.code == 0
    text = capsys.readouterr().out
    for opt in options:
        assert opt in text


def _png_ok(path):
    img = mpimg.imread(path)
    assert img.shape[0] > 300 and img.shape[1] > 300 and img.std() > 0.05


@pytest.mark.slow
def test_compare_writes_table_and_figure(tmp_path, capsys):
    assert main(["compare", "--out", str(tmp_path), "--horizon", "6"]) == 0
    out = capsys.readouterr().out
    assert "BaLSI" in out and "Slotine–Li" in out and "fixed CE" in out
    table = pd.read_csv(tmp_path / "compare.csv")
    assert list(table["controller"]) == ["BaLSI", "Slotine–Li", "fixed CE"]
    doc = json.loads((tmp_path / "compare.json").read_text())
    assert doc["settings"]["slotine_kd"] == 10.0 and len(doc["table"]) == 3
    _png_ok(tmp_path / "compare.png")


@pytest.mark.slow
def test_tune_writes_maps_and_recommendation(tmp_path, capsys):
    args = ["tune", "--out", str(tmp_path), "--alpha-values", "1,2", "--beta-values", "1,2", "--period-values",
            "2,5", "--margin-values", "0.4,0.8", "--horizon", "10", "--stability-points", "5", "--workers", "0",
            "--no-progress"]
    assert main(args) == 0
    assert "recommended: α =" in capsys.readouterr().out
    doc = json.loads((tmp_path / "tune.json").read_text())
    rec = doc["recommendation"]
    assert rec["alpha"] in (1.0, 2.0) and rec["period"] in (2.0, 5.0) and len(rec["reasons"]) >= 5
    assert len(doc["gains"]) == 4 and len(doc["trigger"]) == 4 and len(doc["stability"][0]["points"]) == 25
    assert all(r["lin_abscissa"] < 0 for r in doc["gains"])
    for stem in doc["figures"]:
        _png_ok(tmp_path / stem)
    assert sorted(doc["figures"]) == ["tune_gains.png", "tune_pareto.png", "tune_stability.png", "tune_trigger.png"]


@pytest.mark.slow
def test_sweep_runs_resumes_and_reports(tmp_path, capsys):
    args = ["sweep", "--n", "3", "--out", str(tmp_path), "--horizon", "3", "--workers", "0", "--no-progress"]
    assert main(args) == 0
    out = capsys.readouterr().out
    assert "3 runs executed" in out and "every successful run" in out
    _png_ok(tmp_path / "sweep_summary.png")
    assert main(args) == 2
    assert "already holds a sweep" in capsys.readouterr().err
    assert main(args + ["--resume"]) == 0
    assert "0 runs executed" in capsys.readouterr().out
    assert main(args + ["--resume", "--seed", "3"]) == 2
    assert "other settings" in capsys.readouterr().err


def test_bad_options(tmp_path, capsys):
    with pytest.raises(SystemExit) as exc:
        main(["sweep", "--n", "2", "--out", str(tmp_path), "--grid", "kp=1,2"])
    assert exc.value.code == 2 and "NAME=V1,V2" in capsys.readouterr().err
    assert main(["sweep", "--n", "0", "--out", str(tmp_path)]) == 2
    assert "--n must be a positive int" in capsys.readouterr().err
    assert main(["sweep", "--n", "2", "--out", str(tmp_path), "--retry-failed"]) == 2
    assert "--retry-failed needs --resume" in capsys.readouterr().err
    assert main(["sweep", "--n", "1", "--out", str(tmp_path / "x"), "--workers", "-1"]) == 2
    assert "--workers must be >= 0" in capsys.readouterr().err
    (tmp_path / "file").write_text("")
    assert main(["compare", "--out", str(tmp_path / "file")]) == 2
    assert "exists and is not a folder" in capsys.readouterr().err
