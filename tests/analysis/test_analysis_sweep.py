"""Sweeps over dotted scenario keys: the grammar, designs, the durable run table, failures, resume."""

import json
import math

import numpy as np
import pandas as pd
import pytest

from balsi.analysis import (
    CorruptTableError,
    RunSpec,
    RunTable,
    ScenarioTask,
    SweepDesign,
    evaluate,
    load_table,
    parse_distribution,
    row_columns,
    run_sweep,
    summarise,
)
from balsi.analysis.sweep import LOCK_NAME
from balsi.core import InvalidArgumentError
from balsi.core.errors import ScenarioError
from balsi.scenario import load_scenario

#: A short, coarse pendulum: every run takes a fraction of a second.
FAST = load_scenario("pendulum").replace({"simulation.horizon": 3.0, "simulation.output_step": 0.05,
                                          "simulation.rtol": 1e-8, "simulation.atol": 1e-10})
VARY = {"identifier.period": "values(1.0, 3.0)", "controller.alpha": "uniform(0.5, 2.0)"}


class Flaky:
    """The scenario task, failing (raising) for every third run."""

    def __init__(self, task):
        self.task = task

    def __call__(self, spec):
        if spec.run_id % 3 == 0:
            raise RuntimeError(f"boom {spec.run_id}")
        return self.task(spec)

    def failed_row(self, spec, exc):
        return self.task.failed_row(spec, exc)


# -- the grammar ----------------------------------------------------------------------


@pytest.mark.parametrize("text,kind,is_grid", [
    ("uniform(0.5, 1.5)", "uniform", False), ("loguniform(0.1,10)", "loguniform", False),
    ("normal(1, 0.1)", "normal", False), ("choice(1, 2, 5)", "choice", False), ("grid(0, 1, 5)", "grid", True),
    ("loggrid(0.1, 10, 3)", "loggrid", True), ("values(none, 2.0)", "values", True),
    ("scale(uniform(0.3, 1))", "scale", False), ("scale(grid(0.5, 1, 2), common)", "scale", True),
])
def test_grammar_parses_every_distribution(text, kind, is_grid):
    d = parse_distribution(text, "a.b")
    assert d.kind == kind and d.is_grid == is_grid
    assert parse_distribution(d.text, "a.b") == d  # the canonical text reads back to the same distribution


def test_grammar_values_and_draws():
    assert parse_distribution("grid(0, 1, 5)").grid_values() == [0.0, 0.25, 0.5, 0.75, 1.0]
    np.testing.assert_allclose(parse_distribution("loggrid(0.1, 10, 3)").grid_values(), [0.1, 1.0, 10.0])
    assert parse_distribution('values(none, 2, "x y", [1, 2])').grid_values() == ["none", 2, "x y", [1, 2]]
    rng = np.random.default_rng(0)
    u = [parse_distribution("uniform(0.5, 1.5)").draw(rng) for _ in range(2000)]
    assert 0.5 <= min(u) and max(u) <= 1.5 and abs(np.mean(u) - 1.0) < 0.03
    lu = np.log([parse_distribution("loguniform(0.1, 10)").draw(rng) for _ in range(2000)])
    assert abs(np.mean(lu)) < 0.15 and lu.min() >= math.log(0.1) - 1e-12
    n = [parse_distribution("normal(2, 0.5)").draw(rng) for _ in range(4000)]
    assert abs(np.mean(n) - 2) < 0.03 and abs(np.std(n) - 0.5) < 0.03
    c = [parse_distribution("choice(1, 2, 5)").draw(rng) for _ in range(600)]
    assert set(c) == {1, 2, 5} and min(c.count(v) for v in (1, 2, 5)) > 150


@pytest.mark.parametrize("text,message", [
    ("3.0", "expected a distribution such as uniform"),
    ("gauss(1, 2)", "unknown distribution 'gauss'"),
    ("uniform(1)", r"uniform\(\) takes 2 arguments \(LO, HI\), got 1"),
    ("uniform(2, 1)", "expected LO <= HI"),
    ("uniform(a, 1)", "expected a finite number"),
    ("loguniform(0, 1)", "expected 0 < LO"),
    ("normal(0, -1)", "expected STD >= 0"),
    ("grid(0, 1, 0)", "positive whole number of points"),
    ("grid(0, 1, 2.5)", "positive whole number of points"),
    ("choice()", "empty argument|at least one value"),
    ("uniform(1, 2", "expected a distribution"),
    ("scale(scale(uniform(1, 2)))", "cannot be nested"),
    ("scale(choice(a, b))", "factors must be numbers"),
    ("scale(uniform(1, 2), all)", "optionally the word common"),
])
def test_grammar_errors_name_the_key(text, message):
    with pytest.raises(InvalidArgumentError, match=message) as exc:
        parse_distribution(text, "identifier.period")
    assert str(exc.value).startswith("identifier.period: ")


def test_design_draws_depend_only_on_seed_replicate_and_key():
    d = SweepDesign(n=4, seed=7, vary=VARY)
    runs = d.runs()
    assert [r.run_id for r in runs] == list(range(8)) and d.size == 8
    for r in range(4):  # common random numbers across the grid's cells
        a, b = runs[r].as_dict(), runs[4 + r].as_dict()
        assert a["controller.alpha"] == b["controller.alpha"]
        assert (a["identifier.period"], b["identifier.period"]) == (1.0, 3.0)
    bigger = SweepDesign(n=6, seed=7, vary={**VARY, "controller.beta": "uniform(1, 2)"}).runs()
    assert [r.as_dict()["controller.alpha"] for r in bigger[:4]] == [r.as_dict()["controller.alpha"] for r in runs[:4]]
    assert len({r.as_dict()["controller.alpha"] for r in runs}) == 4
    assert SweepDesign(n=4, seed=8, vary=VARY).runs()[0] != runs[0]


def test_scale_multiplies_the_scenario_value():
    base = FAST.get("identifier.theta_hat0")
    d = SweepDesign.for_scenario(FAST, 50, {"identifier.theta_hat0": "scale(uniform(0.3, 1.0))"})
    ratios = np.array([[r.as_dict()["identifier.theta_hat0"][k] / base[k] for k in base] for r in d.runs()])
    assert ratios.min() >= 0.3 and ratios.max() <= 1.0 and np.ptp(ratios) > 0.5
    assert not np.allclose(ratios[:, 0], ratios[:, 1])  # one factor per element
    common = SweepDesign.for_scenario(FAST, 5, {"identifier.theta_hat0": "scale(uniform(0.3, 1.0), common)"})
    for r in common.runs():
        v = r.as_dict()["identifier.theta_hat0"]
        assert v["J"] / base["J"] == pytest.approx(v["mgl"] / base["mgl"], rel=1e-12)
    grid = SweepDesign.for_scenario(FAST, 1, {"controller.alpha": "scale(grid(1, 3, 3))"})
    assert [r.as_dict()["controller.alpha"] for r in grid.runs()] == [1.0, 2.0, 3.0]
    with pytest.raises(InvalidArgumentError, match="needs the base scenario's value"):
        SweepDesign(n=1, vary={"controller.alpha": "scale(uniform(1, 2))"})
    with pytest.raises(InvalidArgumentError, match="identifier.update: scale\\(\\) needs a number"):
        SweepDesign.for_scenario(FAST, 1, {"identifier.update": "scale(uniform(1, 2))"}).runs()


def test_design_errors():
    with pytest.raises(InvalidArgumentError, match="n must be a positive int"):
        SweepDesign(n=0)
    with pytest.raises(InvalidArgumentError, match="seed must be a non-negative int"):
        SweepDesign(n=1, seed=-1)
    with pytest.raises(InvalidArgumentError, match="expected a dotted key"):
        SweepDesign(n=1, vary={"period": "uniform(1, 2)"})
    with pytest.raises(InvalidArgumentError, match="run_id must be a non-negative int"):
        RunSpec(-1)


# -- runs and the table ----------------------------------------------------------------


def test_rows_carry_overrides_and_digests():
    design = SweepDesign(n=2, vary=VARY)
    task = ScenarioTask.of(FAST, list(design.vary))
    rows = evaluate(task, design.runs(), executor="serial", progress=False)
    cols = row_columns(list(design.vary), FAST.build().theta_names)
    for spec, row in zip(design.runs(), rows):
        assert set(row) <= set(cols) and row["status"] == "ok", row["error"]
        assert row["scenario_digest"] == FAST.digest
        assert row["run_digest"] == FAST.replace(spec.as_dict()).digest != FAST.digest
        assert row["controller.alpha"] == spec.as_dict()["controller.alpha"]
        assert row["final_param_error"] < 1e-8  # the pendulum's J and mgl are identified
    # the same run built by hand gives the same metrics (the task rebuilds exactly this scenario)
    import balsi
    from balsi.analysis import response_metrics

    spec = design.runs()[3]
    case = FAST.replace(spec.as_dict()).build()
    m = response_metrics(case, balsi.simulate(case, backend=rows[3]["backend"]))  # the backend that ran it
    assert rows[3]["iae"] == m.iae and rows[3]["n_updates"] == m.n_updates


def test_failing_run_is_a_row_with_its_error():
    task = ScenarioTask.of(FAST, ["identifier.period"])
    row = task(RunSpec(0, (("identifier.period", -1.0),)))
    assert row["status"] == "failed" and row["error"].startswith("ScenarioError: identifier.period:")
    assert row["identifier.period"] == -1.0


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
    with pytest.raises(CorruptTableError, match="columns differ"):
        RunTable(path, ["run_id", "y"]).done()
    with pytest.raises(InvalidArgumentError, match="row has columns not in the table"):
        with RunTable(path, cols).open() as t:
            t.append({"run_id": 5, "zz": 1})


@pytest.mark.parametrize("content,message", [
    (b"\x89PNG\r\n\x1a\n\x00\x00\x00\rIHDR", "binary data"),
    (b"run_id,status,x\n0,ok,1\n\xff\xfe\xfa,ok,2\n", "line 3 is not UTF-8"),
    (b"garbage without a newline", "no complete header line"),
    (b"run_id,status,x\n0,ok,1\n1,running,2\n", "line 3: status must be one of"),
    (b"run_id,status,x\n0,ok,1\nabc,ok,2\n", "line 3: run_id must be a non-negative integer"),
    (b"run_id,status,x\n0,ok,1\n1,ok\n", "line 3 has 2 cells, expected 3"),
    (b"run_id,status,y\n0,ok,1\n", "columns differ"),
])
def test_corrupt_table_is_a_typed_error_and_left_alone(tmp_path, content, message):
    path = tmp_path / "runs.csv"
    path.write_bytes(content)
    tab = RunTable(path, ["run_id", "status", "x"], statuses=("ok", "failed"))
    with pytest.raises(CorruptTableError, match=message):
        tab.done()
    with pytest.raises(CorruptTableError, match=message):
        tab.open()
    assert path.read_bytes() == content  # nothing cut off, nothing counted
    assert issubclass(CorruptTableError, ValueError)


def test_sweep_refuses_a_table_of_another_scenario(tmp_path):
    design = SweepDesign(n=2, vary={"controller.alpha": "uniform(0.5, 2)"})
    out = tmp_path / "sw"
    run_sweep(FAST, design, out, executor="serial", progress=False, figures=False)
    table = out / "runs.csv"
    text = table.read_text()
    table.write_text(text.replace(FAST.digest, "0" * 64, 1))  # one row from another scenario
    with pytest.raises(CorruptTableError, match="scenario_digest is '0000.*a row of another scenario"):
        run_sweep(FAST, design, out, executor="serial", progress=False, figures=False, resume=True)
    table.write_text(text.replace(",ok,", ",okay,", 1))
    with pytest.raises(CorruptTableError, match="status must be one of"):
        run_sweep(FAST, design, out, executor="serial", progress=False, figures=False, resume=True)


def test_failures_recorded_resume_and_retry(tmp_path):
    design = SweepDesign(n=6, vary={"controller.alpha": "uniform(0.5, 2)"})
    out = tmp_path / "sw"
    flaky = Flaky(ScenarioTask.of(FAST, list(design.vary)))
    first = run_sweep(FAST, design, out, executor="serial", progress=False, figures=False, task=flaky)
    table = first.table
    assert first.n_executed == 6 and len(table) == 6 and not first.all_failed
    failed = table[table.status == "failed"]
    assert list(failed.run_id) == [0, 3] and failed.error.str.contains("RuntimeError: boom").all()
    assert failed["controller.alpha"].notna().all()  # the failed row still says what the run was
    assert first.summary["overall"]["n_failed"] == 2
    assert first.summary["first_failure"] == {"n_failed": 2, "n_runs": 6, "first_run_id": 0,
                                              "first_error": "RuntimeError: boom 0", "same_error": 1}
    with pytest.raises(InvalidArgumentError, match="already holds a sweep"):
        run_sweep(FAST, design, out, executor="serial", progress=False, figures=False)
    again = run_sweep(FAST, design, out, executor="serial", progress=False, figures=False, resume=True)
    assert again.n_executed == 0 and again.n_skipped == 6
    retried = run_sweep(FAST, design, out, executor="serial", progress=False, figures=False, resume=True,
                        retry_failed=True)
    assert retried.n_executed == 2 and (retried.table.status == "ok").all()
    assert list(retried.table.run_id) == list(range(6))
    grown = run_sweep(FAST, SweepDesign(n=8, vary=design.vary), out, executor="serial", progress=False,
                      figures=False, resume=True)
    assert grown.n_executed == 2 and len(grown.table) == 8
    with pytest.raises(InvalidArgumentError, match="other settings .*seed"):
        run_sweep(FAST, SweepDesign(n=8, seed=1, vary=design.vary), out, executor="serial", progress=False,
                  figures=False, resume=True)
    with pytest.raises(InvalidArgumentError, match="another scenario"):
        run_sweep(FAST.replace("controller.beta", 2.0), SweepDesign(n=8, vary=design.vary), out, executor="serial",
                  progress=False, figures=False, resume=True)
    manifest = json.loads((out / "sweep.json").read_text())
    assert manifest["design"]["n"] == 8 and manifest["scenario"]["digest"] == FAST.digest
    from balsi.scenario import Scenario

    assert Scenario.from_toml(out / "scenario.toml") == FAST  # the sweep can be rerun from its folder


def test_bad_keys_and_values_are_refused_before_any_run(tmp_path):
    with pytest.raises(ScenarioError, match="^identifier.period: "):
        run_sweep(FAST, SweepDesign(n=2, vary={"identifier.period": "uniform(-1, 2)"}), tmp_path / "a",
                  executor="serial", progress=False)
    with pytest.raises(ScenarioError, match="controller.gain"):
        run_sweep(FAST, SweepDesign(n=2, vary={"controller.gain": "uniform(1, 2)"}), tmp_path / "b",
                  executor="serial", progress=False)
    assert not (tmp_path / "a").exists() and not (tmp_path / "b").exists()


def test_second_sweep_on_a_busy_folder_is_refused(tmp_path):
    import fcntl
    import os

    out = tmp_path / "busy"
    out.mkdir()
    design = SweepDesign(n=1, vary={"controller.alpha": "uniform(0.5, 2)"})
    fd = os.open(out / LOCK_NAME, os.O_RDWR | os.O_CREAT)
    fcntl.flock(fd, fcntl.LOCK_EX)  # as a running sweep holds it
    try:
        with pytest.raises(InvalidArgumentError, match="another sweep is running"):
            run_sweep(FAST, design, out, executor="serial", progress=False, figures=False)
    finally:
        os.close(fd)
    assert run_sweep(FAST, design, out, executor="serial", progress=False, figures=False).n_executed == 1


def test_chunked_evaluation_gives_the_same_rows():
    design = SweepDesign(n=5, vary={"controller.alpha": "uniform(0.5, 2)"})
    flaky = Flaky(ScenarioTask.of(FAST, list(design.vary)))
    one = evaluate(flaky, design.runs(), executor="serial", progress=False)
    three = evaluate(flaky, design.runs(), executor="serial", progress=False, chunk=3)
    assert [r["status"] for r in one] == [r["status"] for r in three] == ["failed", "ok", "ok", "failed", "ok"]
    assert [r.get("iae") for r in one] == [r.get("iae") for r in three]
    with pytest.raises(InvalidArgumentError, match="chunk must be a positive int"):
        evaluate(flaky, design.runs(), executor="serial", chunk=0)


@pytest.mark.slow
def test_noisy_sweep_reports_error_band(tmp_path):
    base = FAST.replace({"simulation.horizon": 8.0, "identifier.update": "relaxed"})
    design = SweepDesign(n=4, vary={"noise.angle": "values(0.0, 0.002)", "noise.seed": "choice(1, 2, 3, 4, 5)"})
    res = run_sweep(base, design, tmp_path / "noisy", executor="serial", progress=False, figures=True)
    cells = {c["settings"]["noise.angle"]: c for c in res.summary["cells"]}
    assert set(cells) == {0.0, 0.002}
    for c in cells.values():
        band = c["final_param_error"]
        assert band["n"] == 4 and band["min"] <= band["p05"] <= band["median"] <= band["p95"] <= band["max"]
    noisy, clean = cells[0.002]["final_param_error"], cells[0.0]["final_param_error"]
    assert noisy["median"] > 10 * clean["median"] and noisy["max"] < 0.5
    assert sorted(res.figures) == ["sweep_band.png", "sweep_summary.png"]
    doc = json.loads((tmp_path / "noisy" / "summary.json").read_text())
    assert doc["cells"][1]["final_error"]["p95"] > 0 and doc["scenario"]["digest"] == base.digest
    assert (load_table(tmp_path / "noisy")["scenario_digest"] == base.digest).all()


def test_summarise_without_design_and_with_text_cells():
    t = pd.DataFrame({"run_id": [0, 1, 2, 3], "status": ["ok"] * 4, "error": [""] * 4,
                      "identifier.period": ["none", "none", 2.0, 2.0], "final_param_error": [1e-9, 2e-9, 1e-3, 2e-3],
                      "final_error": [1.0] * 4, "n_updates": [1, 1, 2, 2], "first_trigger_time": [1.0] * 4})
    s = summarise(t, SweepDesign(n=2, vary={"identifier.period": "values(none, 2.0)"}))
    assert [c["settings"]["identifier.period"] for c in s["cells"]] == ["none", 2.0]
    assert s["cells"][0]["n_updates"] == {"1": 2} and not s["overall"]["all_below_tolerance"]
    assert s["first_failure"] is None


@pytest.mark.slow
def test_local_workers_from_a_stdin_script_is_a_clear_error():
    import subprocess
    import sys

    script = ("from balsi.analysis import ScenarioTask, RunSpec, evaluate\n"
              "from balsi.scenario import load_scenario\n"
              "evaluate(ScenarioTask.of(load_scenario('pendulum')), [RunSpec(0)], executor=2, progress=False)\n")
    proc = subprocess.run([sys.executable, "-"], input=script, capture_output=True, text=True, timeout=300)
    assert proc.returncode != 0
    assert "InvalidArgumentError: local worker processes cannot start from a main script" in proc.stderr
