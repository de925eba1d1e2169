"""Sweeps: designs, the durable run table, failures, resume (in process) and summaries."""

import json

import numpy as np
import pytest

from balsi.analysis import (
    RunSpec,
    RunTable,
    SweepDesign,
    load_table,
    run_paper,
    run_sweep,
    summarise,
)
from balsi.analysis.study import row_columns
from balsi.core import InvalidArgumentError

FAST = RunSpec(horizon=2.0, rtol=1e-7, atol=1e-9, output_step=0.05)


def flaky(spec):
    """A task that fails for every third run (the failure escapes the task)."""
    if spec.run_id % 3 == 0:
        raise RuntimeError(f"boom {spec.run_id}")
    return run_paper(spec)


def test_design_draws_depend_only_on_seed_and_replicate():
    d = SweepDesign(n=4, seed=7, q0_spread=0.1, alpha_range=(0.5, 2.0), grid={"noise": [0.0, 1e-3]})
    runs = d.runs()
    assert [r.run_id for r in runs] == list(range(8))
    for r in range(4):
        a, b = runs[r], runs[4 + r]
        assert (a.scale, a.q0, a.alpha, a.noise_seed) == (b.scale, b.q0, b.alpha, b.noise_seed)
        assert (a.noise, b.noise, b.noise_rate) == (0.0, 1e-3, 1e-3)
    bigger = SweepDesign(n=6, seed=7, q0_spread=0.1, alpha_range=(0.5, 2.0)).runs()
    assert [r.scale for r in bigger[:4]] == [r.scale for r in runs[:4]]
    scales = np.array([r.scale for r in SweepDesign(n=300).runs()])
    assert scales.min() >= 0.3 and scales.max() <= 1.0 and scales.std() > 0.15
    assert all(0.5 <= r.alpha <= 2.0 for r in runs) and len({r.alpha for r in runs}) == 4


def test_design_errors():
    with pytest.raises(InvalidArgumentError, match="n must be a positive int"):
        SweepDesign(n=0)
    with pytest.raises(InvalidArgumentError, match="grid: unknown setting 'kp'"):
        SweepDesign(n=1, grid={"kp": [1.0]})
    with pytest.raises(InvalidArgumentError, match="scale_range must be positive"):
        SweepDesign(n=1, scale_range=(-1.0, 1.0))
    with pytest.raises(InvalidArgumentError, match="scale_range must be finite with low <= high"):
        SweepDesign(n=1, scale_range=(1.0, 0.5))
    with pytest.raises(InvalidArgumentError, match="grid alpha must be a positive"):
        SweepDesign(n=1, grid={"alpha": [0.0]})
    with pytest.raises(InvalidArgumentError, match="update must be 'exact' or 'relaxed'"):
        RunSpec(update="fast")
    with pytest.raises(InvalidArgumentError, match="scale must have one factor per unknown"):
        RunSpec(scale=(1.0,))
    with pytest.raises(InvalidArgumentError, match="noise must be finite and >= 0"):
        RunSpec(noise=-1.0)


def test_failing_run_is_a_row():
    row = run_paper(RunSpec(unknown=("a1", "zz"), horizon=1.0))
    assert row["status"] == "failed" and "zz" in row["error"]


def test_table_repairs_torn_line_and_checks_header(tmp_path):
    path = tmp_path / "runs.csv"
    cols = ["run_id", "status", "x"]
    with RunTable(path, cols).open() as tab:
        tab.append({"run_id": 2, "status": "ok", "x": 0.1})
        tab.append({"run_id": 0, "status": "failed", "x": float("nan")})
    with open(path, "ab") as fh:
        fh.write(b"1,ok,0.12")  # killed in the middle of a row
    tab = RunTable(path, cols)
    assert tab.done() == {2: "ok", 0: "failed"}
    with tab.open():
        tab.append({"run_id": 1, "status": "ok", "x": 1 / 3})
    tab.finalise()
    assert path.read_text() == f"run_id,status,x\n0,failed,nan\n1,ok,{1 / 3!r}\n2,ok,0.1\n"
    with pytest.raises(InvalidArgumentError, match="columns differ"):
        RunTable(path, ["run_id", "y"]).done()
    with pytest.raises(InvalidArgumentError, match="row has columns not in the table"):
        with RunTable(path, cols).open() as t:
            t.append({"run_id": 5, "zz": 1})


def test_failures_recorded_resume_and_retry(tmp_path):
    design = SweepDesign(n=6, base=FAST)
    out = tmp_path / "sw"
    first = run_sweep(design, out, executor="serial", progress=False, figures=False, task=flaky)
    table = first.table
    assert first.n_executed == 6 and len(table) == 6
    failed = table[table.status == "failed"]
    assert list(failed.run_id) == [0, 3] and failed.error.str.contains("RuntimeError: boom").all()
    assert failed["scale_a1"].notna().all()  # the failed row still says what the run was
    assert first.summary["overall"]["n_failed"] == 2
    with pytest.raises(InvalidArgumentError, match="already holds a sweep"):
        run_sweep(design, out, executor="serial", progress=False, figures=False)
    again = run_sweep(design, out, executor="serial", progress=False, figures=False, resume=True)
    assert again.n_executed == 0 and again.n_skipped == 6
    retried = run_sweep(design, out, executor="serial", progress=False, figures=False, resume=True, retry_failed=True)
    assert retried.n_executed == 2 and (retried.table.status == "ok").all()
    assert list(retried.table.run_id) == list(range(6))
    grown = run_sweep(SweepDesign(n=8, base=FAST), out, executor="serial", progress=False, figures=False, resume=True)
    assert grown.n_executed == 2 and len(grown.table) == 8
    with pytest.raises(InvalidArgumentError, match="other settings .*seed"):
        run_sweep(SweepDesign(n=8, seed=1, base=FAST), out, executor="serial", progress=False, figures=False,
                  resume=True)
    manifest = json.loads((out / "sweep.json").read_text())
    assert manifest["design"]["n"] == 8


def test_second_sweep_on_a_busy_folder_is_refused(tmp_path):
    import fcntl
    import os

    out = tmp_path / "busy"
    out.mkdir()
    fd = os.open(out / ".lock", os.O_RDWR | os.O_CREAT)
    fcntl.flock(fd, fcntl.LOCK_EX)  # as a running sweep holds it
    try:
        with pytest.raises(InvalidArgumentError, match="another sweep is running"):
            run_sweep(SweepDesign(n=1, base=FAST), out, executor="serial", progress=False, figures=False)
    finally:
        os.close(fd)
    assert run_sweep(SweepDesign(n=1, base=FAST), out, executor="serial", progress=False,
                     figures=False).n_executed == 1


def test_chunked_evaluation_gives_the_same_rows():
    from balsi.analysis import evaluate

    specs = SweepDesign(n=5, base=FAST).runs()
    one = evaluate(specs, executor="serial", progress=False, task=flaky)
    three = evaluate(specs, executor="serial", progress=False, task=flaky, chunk=3)
    assert [r["status"] for r in one] == [r["status"] for r in three] == ["failed", "ok", "ok", "failed", "ok"]
    assert [r.get("iae") for r in one if r["status"] == "ok"] == [r.get("iae") for r in three if r["status"] == "ok"]
    with pytest.raises(InvalidArgumentError, match="chunk must be a positive int"):
        evaluate(specs, executor="serial", chunk=0)


def test_noisy_sweep_reports_error_band(tmp_path):
    base = RunSpec(horizon=10.0, update="relaxed", output_step=0.05)
    design = SweepDesign(n=4, grid={"noise": [0.0, 2e-3]}, base=base)
    res = run_sweep(design, tmp_path / "noisy", executor="serial", progress=False, figures=True)
    cells = {c["settings"]["noise"]: c for c in res.summary["cells"]}
    assert set(cells) == {0.0, 2e-3}
    for c in cells.values():
        band = c["final_param_error"]
        assert band["n"] == 4 and band["min"] <= band["p05"] <= band["median"] <= band["p95"] <= band["max"]
    noisy, clean = cells[2e-3]["final_param_error"], cells[0.0]["final_param_error"]
    assert noisy["median"] > 10 * clean["median"] and noisy["max"] < 0.5
    assert sorted(res.figures) == ["sweep_band.png", "sweep_summary.png"]
    doc = json.loads((tmp_path / "noisy" / "summary.json").read_text())
    assert doc["cells"][1]["final_error"]["p95"] > 0
    assert (load_table(tmp_path / "noisy")["update"] == "relaxed").all()


def test_summarise_columns_match_rows():
    cols = row_columns()
    row = run_paper(FAST)
    assert set(row) <= set(cols)
    import pandas as pd

    s = summarise(pd.DataFrame([row]))
    assert s["overall"]["n_ok"] == 1 and s["overall"]["n_updates"] == {"1": 1}


def test_local_workers_from_a_stdin_script_is_a_clear_error():
    import subprocess
    import sys

    script = ("from balsi.analysis import RunSpec, evaluate\n"
              "evaluate([RunSpec(horizon=1.0)], executor=2, progress=False)\n")
    proc = subprocess.run([sys.executable, "-"], input=script, capture_output=True, text=True, timeout=300)
    assert proc.returncode != 0
    assert "InvalidArgumentError: local worker processes cannot start from a main script" in proc.stderr
