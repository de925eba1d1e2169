"""Bad input to linearise and compare: one line naming the option, no traceback, nothing half-written."""

from __future__ import annotations

import pytest

from balsi.cli.main import main


def test_linearise_into_a_place_that_cannot_be_written(tmp_path, capsys):
    assert main(["linearise", "pendulum", "--out", "/proc/eigen.csv", "--quiet"]) == 2
    err = capsys.readouterr().err
    assert err.startswith("balsi linearise: error: --out /proc/eigen.csv cannot be written") and "Traceback" not in err


def test_linearise_into_a_read_only_folder_leaves_nothing(tmp_path, capsys):
    import os

    if os.geteuid() == 0:
        pytest.skip("root writes into read-only folders")
    ro = tmp_path / "ro"
    ro.mkdir()
    ro.chmod(0o500)
    try:
        assert main(["linearise", "pendulum", "--out", str(ro / "e.csv"), "--quiet"]) == 2
        assert list(ro.iterdir()) == []
    finally:
        ro.chmod(0o700)


def test_linearise_writes_a_csv_whose_eigenvalues_are_the_analytic_ones(tmp_path):
    import csv

    import numpy as np

    from balsi.scenario import load_scenario

    out = tmp_path / "e.csv"
    assert main(["linearise", "pendulum", "--out", str(out), "--quiet"]) == 0
    rows = list(csv.DictReader(out.open()))
    # With θ̂ = θ the backstepping loop's errors obey ë1 + (α+β) ė1 + (1+αβ) e1 = 0 (per joint).
    sc = load_scenario("pendulum")
    alpha, beta = float(sc.get("controller.alpha")), float(sc.get("controller.beta"))
    expected = np.roots([1.0, alpha + beta, 1.0 + alpha * beta])
    got = np.array([complex(float(r["real"]), float(r["imag"])) for r in rows])
    key = np.lexsort
    np.testing.assert_allclose(got[key((got.imag, got.real))], expected[key((expected.imag, expected.real))],
                               atol=1e-8)
    assert not [p for p in tmp_path.iterdir() if p.name.startswith(".balsi-probe")]


@pytest.mark.parametrize("option, value", [("--sl-gamma", "-1"), ("--sl-kd", "0"), ("--sl-lambda", "nan")])
def test_compare_names_the_slotine_li_option(tmp_path, capsys, option, value):
    assert main(["compare", "pendulum", "--out", str(tmp_path / "c"), option, value, "--quiet"]) == 2
    err = capsys.readouterr().err
    assert err.startswith(f"balsi compare: error: {option}: ") and ("positive" in err or "finite" in err)
    assert not (tmp_path / "c" / "compare.png").exists()


@pytest.mark.parametrize("args, shown", [
    (["--horizon", "-3"], "--horizon (simulation.horizon): expected a positive number, got -3"),
    (["--period", "0"], '--period (identifier.period): expected a positive number or "none", got 0'),
    (["--plant", "fmu:/nonexistent.fmu"], "--plant (plant.fmu): no such file '/nonexistent.fmu'"),
])
def test_paper_names_its_shorthand_option_with_the_key(tmp_path, capsys, args, shown):
    assert main(["paper", "--out", str(tmp_path / "p"), "--no-figures", *args]) == 2
    assert capsys.readouterr().err.strip() == f"balsi paper: error: {shown}"


def test_paper_set_errors_keep_naming_the_key(tmp_path, capsys):
    assert main(["paper", "--out", str(tmp_path / "p"), "--set", "simulation.horizon=-2"]) == 2
    expected = "balsi paper: error: simulation.horizon: expected a positive number, got -2"
    assert capsys.readouterr().err.strip() == expected
