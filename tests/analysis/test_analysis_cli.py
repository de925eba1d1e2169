"""The ``balsi tune``, ``compare``, ``sweep`` and ``linearise`` commands, on any scenario."""

import json
import math
import re
import warnings

import matplotlib.image as mpimg
import numpy as np
import pandas as pd
import pytest

from balsi.analysis import backstepping_error_matrix, eigenvalue_distance
from balsi.cli.main import build_parser, main

SHORT = ["--set", "simulation.horizon=1", "--set", "simulation.output_step=0.05"]


def fmu_of_unknown_parameters(folder):
    """paper-fmu without its declaration of the true parameters, as a scenario file."""
    from balsi.scenario import load_scenario

    text = load_scenario("paper-fmu").to_toml()
    lines = [ln for ln in text.splitlines() if not ln.startswith("theta_true")]
    assert len(lines) == len(text.splitlines()) - 1
    path = folder / "fmu-unknown.toml"
    path.write_text("\n".join(lines) + "\n")
    return str(path)


@pytest.mark.parametrize("command,options", [
    ("tune", ["SCENARIO", "--set", "--out", "--alpha-values", "--beta-values", "--period-values", "--margin-values",
              "--min-damping", "--stability-points", "--workers", "--dask", "--progress", "--dpi", "--quiet"]),
    ("compare", ["SCENARIO", "--set", "--out", "--alpha", "--beta", "--sl-lambda", "--sl-kd", "--sl-gamma", "--dpi"]),
    ("sweep", ["SCENARIO", "--set", "--n", "--vary", "--out", "--seed", "--resume", "--retry-failed", "--workers",
               "--dask", "--progress", "--chunk", "--no-figures", "uniform(LO,HI)", "grid(LO,HI,K)", "scale(D)"]),
    ("linearise", ["SCENARIO", "--set", "--at", "--out", "theta_hat0"]),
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
@pytest.mark.parametrize("scenario", ["paper", "pendulum", "paper-fmu"])
def test_compare_writes_table_and_figure(scenario, tmp_path, capsys):
    horizon = "6" if scenario == "paper" else "2"
    assert main(["compare", scenario, "--out", str(tmp_path), "--set", f"simulation.horizon={horizon}"]) == 0
    out = capsys.readouterr().out
    assert "BaLSI" in out and "Slotine–Li" in out and "fixed CE" in out
    table = pd.read_csv(tmp_path / "compare.csv")
    assert list(table["controller"]) == ["BaLSI", "Slotine–Li", "fixed CE"]
    doc = json.loads((tmp_path / "compare.json").read_text())
    assert doc["settings"]["slotine_kd"] == np.diag([10.0] * len(doc["settings"]["slotine_lambda"])).tolist()
    assert len(doc["table"]) == 3 and doc["settings"]["scenario"] == scenario
    _png_ok(tmp_path / "compare.png")


@pytest.mark.slow
def test_compare_gain_forms(tmp_path, capsys):
    """--alpha takes what controller.alpha takes: a scalar, a per-joint list, a matrix."""
    for i, alpha in enumerate(["2", "[1.5, 2]", "[[2, 0], [0, 1.5]]"]):
        assert main(["compare", "paper", "--out", str(tmp_path / str(i)), "--alpha", alpha, "--sl-lambda", alpha,
                     "--set", "simulation.horizon=1", "--quiet"]) == 0
    lam = json.loads((tmp_path / "1" / "compare.json").read_text())["settings"]["slotine_lambda"]
    assert lam == [[1.5, 0.0], [0.0, 2.0]]
    with pytest.raises(SystemExit) as exc:
        main(["compare", "paper", "--out", str(tmp_path), "--alpha", "fast"])
    assert exc.value.code == 2 and "a per-joint list" in capsys.readouterr().err
    assert main(["compare", "paper", "--out", str(tmp_path / "x"), "--alpha", "[1, 2, 3]", *SHORT]) == 2
    assert "controller.alpha" in capsys.readouterr().err


@pytest.mark.slow
@pytest.mark.parametrize("scenario,extra", [
    ("paper", ["--set", "simulation.horizon=10"]),
    ("pendulum", ["--set", "simulation.horizon=6"]),
    ("paper-fmu", ["--set", "simulation.horizon=10"]),
])
def test_tune_writes_maps_and_recommendation(scenario, extra, tmp_path, capsys):
    if scenario == "paper-fmu":
        scenario = fmu_of_unknown_parameters(tmp_path)
    out = tmp_path / "tune"
    args = ["tune", scenario, "--out", str(out), "--alpha-values", "1,2", "--beta-values", "1",
            "--period-values", "2,5", "--margin-values", "0.8", "--stability-points", "3", "--workers", "0",
            "--no-progress", *extra]
    assert main(args) == 0
    assert "recommended: α =" in capsys.readouterr().out
    doc = json.loads((out / "tune.json").read_text())
    rec = doc["recommendation"]
    assert rec["alpha"] in (1.0, 2.0) and rec["period"] in (2.0, 5.0) and len(rec["reasons"]) >= 5
    assert len(doc["gains"]) == 2 and len(doc["trigger"]) == 2
    for stem in doc["figures"]:
        _png_ok(out / stem)
    if scenario.endswith(".toml"):  # the FMU's parameters are unknown: no θ̂ = θ linearisation, no stability map
        assert doc["stability"] == [] and all(r["lin_abscissa"] is None for r in doc["gains"])
        assert all(r["lin_abscissa_theta0"] is not None for r in doc["gains"])
    else:
        assert len(doc["stability"][0]["points"]) == 9 and "tune_stability.png" in doc["figures"]
        for r in doc["gains"]:
            A = backstepping_error_matrix(r["alpha"] * np.eye(1), r["beta"] * np.eye(1))
            assert r["lin_abscissa"] == pytest.approx(np.linalg.eigvals(A).real.max(), abs=1e-6)


@pytest.mark.parametrize("option,value,message", [
    ("--margin-values", "0.8,-1", "--margin-values: expected positive numbers"),
    ("--min-damping", "3", "--min-damping must be a damping ratio"),
    ("--stability-points", "1", "--stability-points must be at least 2"),
    ("--dpi", "0", "--dpi must be positive"),
    ("--workers", "-2", "--workers must be >= 0"),
    ("--set", "identifier.period=-1", "identifier.period: expected a positive number"),
    ("--period-values", "1e-300,inf", "--period-values: expected positive numbers, got inf"),
])
def test_tune_options_are_checked_before_any_run(option, value, message, tmp_path, capsys):
    out = tmp_path / "t"
    assert main(["tune", "pendulum", "--out", str(out), option, value]) == 2
    err = capsys.readouterr().err
    assert message in err and "Warning" not in err and "Traceback" not in err
    assert not out.exists()


@pytest.mark.slow
@pytest.mark.parametrize("scenario", ["pendulum", "paper-fmu"])
def test_sweep_runs_resumes_and_reports(scenario, tmp_path, capsys):
    args = ["sweep", scenario, "--n", "2", "--out", str(tmp_path), *SHORT, "--workers", "0", "--no-progress",
            "--vary", "controller.alpha=uniform(0.5, 2)", "--vary", "identifier.period=values(0.5, none)"]
    assert main(args) == 0
    out = capsys.readouterr().out
    assert "4 runs executed" in out and "identifier.period=none" in out
    said = re.search(r"^backends: (.*)$", out, re.M)   # which backend ran how many, as the table says
    assert said and sum(int(part.split()[0]) for part in said.group(1).split(", ")) == 4, out
    _png_ok(tmp_path / "sweep_summary.png")
    table = pd.read_csv(tmp_path / "runs.csv")
    assert list(table.columns[:8]) == ["run_id", "status", "error", "scenario_digest", "run_digest", "backend",
                                       "controller.alpha", "identifier.period"]
    assert (table["status"] == "ok").all() and table["scenario_digest"].nunique() == 1
    assert table["run_digest"].nunique() == 4
    assert main(args) == 2
    assert "already holds a sweep" in capsys.readouterr().err
    assert main(args + ["--resume"]) == 0
    assert "0 runs executed" in capsys.readouterr().out
    assert main(args + ["--resume", "--seed", "3"]) == 2
    assert "other settings" in capsys.readouterr().err
    assert main(args + ["--resume", "--set", "controller.beta=2"]) == 2
    assert "another scenario" in capsys.readouterr().err


def test_sweep_whose_every_run_fails_exits_nonzero_and_says_why(tmp_path, capsys):
    """Every run fails: Θ is a box that excludes the true J, so the first full-rank update is infeasible
    (and the exact update is told to stop there rather than fall back to the relaxed one)."""
    with warnings.catch_warnings():
        warnings.simplefilter("error", RuntimeWarning)
        code = main(["sweep", "pendulum", "--n", "3", "--out", str(tmp_path), "--set", "simulation.horizon=3",
                     "--workers", "0", "--no-progress", "--vary", "controller.alpha=uniform(1, 2)",
                     "--set", "identifier.parameter_set=box", "--set", "identifier.bounds={J = [0.1, 0.4]}",
                     "--set", "identifier.fallback=error"])
    captured = capsys.readouterr()
    assert code == 2
    assert "error: all 3 runs failed; the first (run 0): " in captured.err
    assert "(the same error in 3 of 3 runs)" in captured.err
    assert "Warning" not in captured.err and "Traceback" not in captured.err
    table = pd.read_csv(tmp_path / "runs.csv")
    assert (table["status"] == "failed").all() and table["error"].notna().all()
    summary = json.loads((tmp_path / "summary.json").read_text())
    assert summary["overall"]["n_ok"] == 0 and summary["figures"] == []


@pytest.mark.parametrize("args,message", [
    (["--vary", "identifier.period=uniform(1)"], r"identifier.period: uniform\(\) takes 2 arguments"),
    (["--vary", "identifier.period=gauss(1, 2)"], "identifier.period: unknown distribution 'gauss'"),
    (["--vary", "controller.gain=uniform(1, 2)"], "controller.gain"),
    (["--vary", "identifier.period=uniform(-1, 2)"], "identifier.period: expected a positive number"),
    (["--vary", "identifier.period=values(1, 2)", "--vary", "identifier.period=values(3)"], "each KEY may appear once"),
    (["--n", "0"], "--n must be a positive int"),
    (["--retry-failed"], "--retry-failed needs --resume"),
    (["--workers", "-1"], "--workers must be >= 0"),
])
def test_bad_sweep_options(args, message, tmp_path, capsys):
    base = ["sweep", "pendulum", "--out", str(tmp_path / "s"), *SHORT]
    if "--n" not in args:
        base += ["--n", "2"]
    assert main(base + args) == 2
    err = capsys.readouterr().err
    assert message in err or __import__("re").search(message, err), err
    assert not (tmp_path / "s" / "runs.csv").exists()


def test_unusable_out_paths(tmp_path, capsys):
    (tmp_path / "file").write_text("")
    for command in (["compare", "pendulum"], ["sweep", "pendulum", "--n", "1"], ["tune", "pendulum"]):
        assert main([*command, "--out", str(tmp_path / "file")]) == 2
        assert "exists and is not a folder" in capsys.readouterr().err
        assert main([*command, "--out", str(tmp_path / "file" / "sub")]) == 2
        assert "is a file, not a folder" in capsys.readouterr().err
        assert main([*command, "--out", ""]) == 2
        assert "empty path" in capsys.readouterr().err


def test_linearise_prints_and_writes_eigenvalues(tmp_path, capsys):
    assert main(["linearise", "pendulum", "--set", "controller.alpha=2", "--set", "controller.beta=3"]) == 0
    out = capsys.readouterr().out
    assert "spectral abscissa max Re λ = -2.5 1/s (stable)" in out
    assert main(["linearise", "paper", "--out", str(tmp_path / "ev.csv"), "--quiet"]) == 0
    ev = pd.read_csv(tmp_path / "ev.csv")
    analytic = np.linalg.eigvals(backstepping_error_matrix(np.eye(2), np.eye(2)))
    assert eigenvalue_distance(ev["real"] + 1j * ev["imag"], analytic) < 1e-6
    assert main(["linearise", "paper", "--at", "theta_hat0", "--out", str(tmp_path / "ev.json")]) == 0
    doc = json.loads((tmp_path / "ev.json").read_text())
    assert doc["at"] == "theta_hat0" and not doc["stable"] and doc["spectral_abscissa"] > 0.5
    assert len(doc["eigenvalues"]) == 4 and np.asarray(doc["A"]).shape == (4, 4)
    assert doc["scenario"]["name"] == "paper" and math.isclose(doc["theta_hat"]["a1"], 2.338)
    assert "NOT stable" in capsys.readouterr().out


def test_linearise_on_the_fmu_plant(tmp_path, capsys):
    assert main(["linearise", "paper-fmu", "--at", "theta_hat0", "--out", str(tmp_path / "fmu.json"), "--quiet"]) == 0
    assert main(["linearise", "paper", "--at", "theta_hat0", "--out", str(tmp_path / "py.json"), "--quiet"]) == 0
    fmu, py = (json.loads((tmp_path / f).read_text()) for f in ("fmu.json", "py.json"))
    ev = [[complex(e["real"], e["imag"]) for e in d["eigenvalues"]] for d in (fmu, py)]
    assert eigenvalue_distance(*ev) < 1e-5
    assert main(["linearise", "paper-fmu", "--quiet"]) == 0  # the scenario declares the FMU's θ
    assert main(["linearise", fmu_of_unknown_parameters(tmp_path)]) == 2
    assert "true parameters of this case are unknown" in capsys.readouterr().err


def test_linearise_bad_out(tmp_path, capsys):
    assert main(["linearise", "pendulum", "--out", str(tmp_path / "ev.txt")]) == 2
    assert "ending in .csv or .json" in capsys.readouterr().err
    assert main(["linearise", "pendulum", "--out", str(tmp_path / "missing" / "ev.csv")]) == 2
    assert "does not exist" in capsys.readouterr().err
    with pytest.raises(SystemExit):
        main(["linearise", "pendulum", "--at", "somewhere"])


def test_resume_on_a_corrupt_table_is_a_clear_error(tmp_path, capsys):
    args = ["sweep", "pendulum", "--n", "2", "--out", str(tmp_path), *SHORT, "--workers", "0", "--no-progress",
            "--no-figures", "--quiet", "--vary", "controller.alpha=uniform(0.5, 2)"]
    assert main(args) == 0
    table = tmp_path / "runs.csv"
    good = table.read_bytes()
    table.write_bytes(good + b"\x00\x01\x02binary\xff\n")
    assert main(args + ["--resume"]) == 2
    err = capsys.readouterr().err
    assert "balsi sweep: error:" in err and "binary data" in err and "Traceback" not in err
    assert table.read_bytes() == good + b"\x00\x01\x02binary\xff\n"  # left for the user to inspect
