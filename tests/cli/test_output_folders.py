"""An output folder belongs to one kind of result: nothing the user did not ask to replace is replaced."""

from __future__ import annotations

import json
import os

import pytest

from balsi.analysis import SweepDesign, run_sweep
from balsi.analysis.sweep import MAX_SWEEP_RUNS
from balsi.cli.main import main
from balsi.core.errors import InvalidArgumentError, OutputError, SizeLimitError
from balsi.core.files import MANIFEST_NAME, read_manifest, read_manifest_kind
from balsi.scenario import load_scenario
from balsi.scenario.toml_io import MAX_DEPTH

QUICK = ["--set", "simulation.horizon=0.5", "--quiet"]
RUN = ["run", "pendulum", "--no-figures", *QUICK]
SWEEP = ["sweep", "pendulum", "--n", "1", "--workers", "0", "--no-figures", *QUICK]


def _snapshot(folder):
    return {p.name: p.read_bytes() for p in folder.iterdir()}


def test_a_sweep_does_not_replace_a_run(tmp_path, capsys):
    out = tmp_path / "res"
    assert main([*RUN, "--out", str(out)]) == 0
    capsys.readouterr()  # the run's own messages
    assert read_manifest_kind(out) == "run"
    before = _snapshot(out)
    assert main([*SWEEP, "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert err.startswith("balsi sweep: error: out: expected a new folder or one holding a result of `balsi sweep`, "
                          f"got {out}, which holds the result of `balsi run` (")
    assert "pass --overwrite to replace it" in err
    assert _snapshot(out) == before  # summary.json and scenario.toml untouched
    assert main([*SWEEP, "--out", str(out), "--overwrite"]) == 0
    names = set(read_manifest(out))
    assert read_manifest_kind(out) == "sweep" and {"runs.csv", "sweep.json", "summary.json"} <= names
    assert "trajectory.csv" not in {p.name for p in out.iterdir()}  # the run's files went with --overwrite


def test_a_run_does_not_replace_a_sweep_and_the_same_kind_reruns(tmp_path, capsys):
    out = tmp_path / "res"
    assert main([*SWEEP, "--out", str(out)]) == 0
    before = _snapshot(out)
    for argv in ([*RUN, "--out", str(out)], ["paper", "--out", str(out), "--no-figures", *QUICK]):
        assert main(argv) == 2
        assert "which holds the result of `balsi sweep`" in capsys.readouterr().err
    assert _snapshot(out) == before
    # A sweep again: refused (resume or overwrite); --overwrite starts afresh.
    assert main([*SWEEP, "--out", str(out)]) == 2
    assert "already holds a sweep; pass resume=True (--resume)" in capsys.readouterr().err
    assert main([*SWEEP, "--out", str(out), "--resume", "--overwrite"]) == 2
    assert "--resume and --overwrite exclude each other" in capsys.readouterr().err
    assert main([*SWEEP, "--out", str(out), "--overwrite"]) == 0
    # The same command into its own folder replaces its previous result.
    run = tmp_path / "run"
    assert main([*RUN, "--out", str(run)]) == 0
    assert main([*RUN, "--out", str(run), "--set", "simulation.horizon=0.25"]) == 0
    assert json.loads((run / "summary.json").read_text())["final"]["t"] == pytest.approx(0.25)


def test_a_folder_from_an_older_balsi_is_not_replaced_by_another_command(tmp_path, capsys):
    out = tmp_path / "old"
    out.mkdir()
    (out / "summary.json").write_text("{}")
    (out / MANIFEST_NAME).write_text(json.dumps({"files": ["summary.json"], "writer": "balsi 0.0.9"}))
    assert main([*RUN, "--out", str(out)]) == 2
    assert "the result of an earlier balsi version (it records no kind)" in capsys.readouterr().err
    assert (out / "summary.json").read_text() == "{}"


def test_sweep_files_of_an_older_sweep_are_recognised(tmp_path):
    out = tmp_path / "old-sweep"
    sc = load_scenario("pendulum").replace("simulation.horizon", 0.5)
    design = SweepDesign(n=2, vary={"controller.alpha": "uniform(1, 2)"})
    run_sweep(sc, design, out, executor="serial", progress=False, figures=False)
    (out / MANIFEST_NAME).unlink()  # as an older balsi left it, with its lock file
    (out / ".lock").touch()
    res = run_sweep(sc, SweepDesign(n=3, vary=design.vary), out, executor="serial", progress=False, figures=False,
                    resume=True)
    assert res.n_executed == 1 and read_manifest_kind(out) == "sweep" and not (out / ".lock").exists()


def test_a_foreign_file_in_a_sweep_folder_is_refused(tmp_path):
    out = tmp_path / "mine"
    out.mkdir()
    (out / "thesis.tex").write_text("precious")
    sc = load_scenario("pendulum").replace("simulation.horizon", 0.5)
    with pytest.raises(OutputError, match=r"holds files that no balsi run wrote \(thesis.tex\)"):
        run_sweep(sc, SweepDesign(n=1), out, executor="serial", progress=False, figures=False, overwrite=True)
    assert sorted(p.name for p in out.iterdir() if not p.name.startswith(".")) == ["thesis.tex"]


@pytest.mark.parametrize("argv", [
    ["run", "pendulum"], ["paper"], ["sweep", "pendulum", "--n", "1"], ["tune", "pendulum"],
    ["compare", "pendulum"], ["fmu", "build"], ["fmu", "export-controller"], ["fmu", "export-loop"],
])
def test_an_empty_out_is_refused(tmp_path, monkeypatch, capsys, argv):
    monkeypatch.chdir(tmp_path)
    with pytest.raises(SystemExit) as info:
        code = main([*argv, "--out", ""])
        raise SystemExit(code)
    assert info.value.code == 2
    assert "expected a folder, got an empty path" in capsys.readouterr().err
    assert list(tmp_path.iterdir()) == []  # nothing written into the working folder


def test_resume_of_a_folder_without_a_sweep_is_refused(tmp_path, capsys):
    missing = tmp_path / "nowhere"
    assert main([*SWEEP, "--out", str(missing), "--resume"]) == 2
    assert ("balsi sweep: error: resume: expected a folder holding a sweep to continue, got "
            f"{missing}, which does not exist") in capsys.readouterr().err
    assert not missing.exists()
    empty = tmp_path / "empty"
    empty.mkdir()
    assert main([*SWEEP, "--out", str(empty), "--resume"]) == 2
    assert "which holds no sweep (sweep.json is missing)" in capsys.readouterr().err


def test_oversized_studies_are_refused_before_allocating(tmp_path, capsys):
    argv = ["sweep", "pendulum", "--n", "1000000000", "--vary", "controller.alpha=grid(1, 2, 1000)",
            "--out", str(tmp_path / "s")]
    assert main(argv) == 2
    assert (f"balsi sweep: error: --n × --vary: expected at most {MAX_SWEEP_RUNS:,} runs in one sweep, got "
            "1,000,000,000,000 (replicates times grid cells)") in capsys.readouterr().err
    with pytest.raises(SizeLimitError):
        run_sweep(load_scenario("pendulum"), SweepDesign(n=MAX_SWEEP_RUNS + 1), tmp_path / "p", executor="serial")
    assert main(["tune", "pendulum", "--out", str(tmp_path / "t"), "--stability-points", "1000000"]) == 2
    assert "--stability-points: expected at most 400 points per axis" in capsys.readouterr().err
    assert not any(tmp_path.iterdir())


def test_deep_toml_and_bad_dask_address_are_clear_errors(tmp_path, capsys):
    deep = "[" * 5000 + "]" * 5000
    path = tmp_path / "deep.toml"
    path.write_text(f'name = "deep"\n[plant]\nmodel = "pendulum"\n[initial]\nq = {deep}\n')
    assert main(["run", str(path), "--out", str(tmp_path / "a"), "--quiet"]) == 2
    err = capsys.readouterr().err
    assert err.startswith(f"balsi run: error: {path}: expected tables and arrays nested at most {MAX_DEPTH} deep")
    with pytest.raises(SystemExit):
        main([*RUN, "--out", str(tmp_path / "b"), "--set", f"initial.q={deep}"])
    assert f"argument --set: initial.q: expected tables and arrays nested at most {MAX_DEPTH} deep" in \
        capsys.readouterr().err
    assert main(["sweep", "pendulum", "--n", "1", "--out", str(tmp_path / "c"), "--dask", "not an address"]) == 2
    assert ("balsi sweep: error: dask: expected the address of a running scheduler (e.g. tcp://10.0.0.5:8786), "
            "got 'not an address'") in capsys.readouterr().err
    assert not (tmp_path / "c").exists()


def test_fmu_and_linearise_outputs_are_not_replaced_unasked(tmp_path, capsys):
    out = tmp_path / "fmus"
    out.mkdir()
    (out / "BaLSILoop.ssp").write_text("my loop")
    assert main(["fmu", "export-loop", "--out", str(out), "--quiet"]) == 2
    assert (f"balsi fmu export-loop: error: --out: {out} already holds BaLSILoop.ssp; choose another folder, or pass "
            "--overwrite to replace it") in capsys.readouterr().err
    (out / "TwoLinkArm-fmi2.fmu").write_text("mine")
    assert main(["fmu", "build", "--out", str(out), "--fmi-version", "2", "--quiet"]) == 2
    assert "already holds TwoLinkArm-fmi2.fmu" in capsys.readouterr().err
    assert (out / "TwoLinkArm-fmi2.fmu").read_text() == "mine" and (out / "BaLSILoop.ssp").read_text() == "my loop"
    run = tmp_path / "run"
    assert main([*RUN, "--out", str(run)]) == 0
    assert main(["fmu", "build", "--out", str(run), "--fmi-version", "2", "--quiet"]) == 2
    assert "holds the result of `balsi run`" in capsys.readouterr().err
    eig = tmp_path / "eig.csv"
    eig.write_text("mine")
    assert main(["linearise", "pendulum", "--out", str(eig), "--quiet"]) == 2
    assert f"--out: {eig} already exists; choose another file name, or pass --overwrite" in capsys.readouterr().err
    assert main(["linearise", "pendulum", "--out", str(eig), "--quiet", "--overwrite"]) == 0
    assert eig.read_text().startswith("real")


def test_python_api_refuses_too():
    with pytest.raises(InvalidArgumentError, match="resume and overwrite exclude each other"):
        run_sweep(load_scenario("pendulum"), SweepDesign(n=1), "x", resume=True, overwrite=True)


def test_tune_and_compare_do_not_replace_a_run(tmp_path, capsys):
    out = tmp_path / "res"
    assert main([*RUN, "--out", str(out)]) == 0
    capsys.readouterr()  # the run's own messages
    before = _snapshot(out)
    for argv in (["tune", "pendulum", "--out", str(out), "--alpha-values", "1", "--beta-values", "1",
                  "--period-values", "1", "--margin-values", "0.8", "--workers", "0", "--quiet"],
                 ["compare", "pendulum", "--out", str(out), "--quiet"]):
        assert main(argv) == 2
        err = capsys.readouterr().err
        assert err.startswith(f"balsi {argv[0]}: error: --out: expected a new folder or one holding a result of "
                              f"`balsi {argv[0]}`, got {out}, which holds the result of `balsi run`")
    assert _snapshot(out) == before


def test_figure_sizes_and_worker_counts_are_refused_before_the_runs(tmp_path, capsys):
    from balsi.analysis.executors import MAX_WORKERS_PER_CORE, LocalExecutor

    for argv in (["sweep", "pendulum", "--n", "1", "--out", str(tmp_path / "s"), "--dpi", "100000"],
                 ["tune", "pendulum", "--out", str(tmp_path / "t"), "--dpi", "100000"]):
        assert main(argv) == 2
        assert "at 100000 dpi is 1600000 x 1200000 pixels" in capsys.readouterr().err
    assert main(["sweep", "pendulum", "--n", "1", "--out", str(tmp_path / "w"), "--workers", "99999"]) == 2
    assert (f"--workers: expected at most {MAX_WORKERS_PER_CORE * (os.cpu_count() or 1)} local worker processes"
            in capsys.readouterr().err)
    with pytest.raises(SizeLimitError, match="^workers: expected at most"):
        LocalExecutor(10**6)
    assert not any(tmp_path.iterdir())
