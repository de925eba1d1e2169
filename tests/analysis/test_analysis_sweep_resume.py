"""Acceptance: a sweep killed midway and resumed gives the table of an uninterrupted run."""

import csv
import math
import os
import signal
import subprocess
import sys
import time

import pytest

from balsi.cli.main import main

ARGS = ["paper", "--n", "40", "--set", "simulation.horizon=6", "--seed", "11",
        "--vary", "identifier.theta_hat0=scale(uniform(0.5, 1.2))", "--vary", "controller.alpha=uniform(0.5, 2)",
        "--no-figures", "--quiet", "--no-progress"]


def _sweep(out, *extra):
    """The sweep as a separate process with 2 local workers."""
    return [sys.executable, "-m", "balsi", "sweep", "--out", str(out), *ARGS, "--workers", "2", *extra]


def _in_process(out):
    """The uninterrupted reference: same options, run serially in this process."""
    assert main(["sweep", "--out", str(out), *ARGS, "--workers", "0"]) == 0


def _rows(path):
    return path.read_bytes().count(b"\n") - 1 if path.exists() else 0


def _same_table(resumed, reference):
    """Row for row the same, but that a row may have run on the other backend (each study plans
    its backend by the work it measures): such a row's numbers agree to the backends' agreement,
    every other row's bytes are the same."""
    with open(resumed, newline="") as f1, open(reference, newline="") as f2:
        got, want = list(csv.DictReader(f1)), list(csv.DictReader(f2))
    assert [r.keys() for r in got] == [r.keys() for r in want] and len(got) == len(want) == 40
    for a, b in zip(got, want):
        if a["backend"] == b["backend"]:
            assert a == b
            continue
        for key in a.keys() - {"backend"}:
            try:
                x, y = float(a[key]), float(b[key])
            except ValueError:
                assert a[key] == b[key], key
            else:
                assert math.isclose(x, y, rel_tol=1e-6, abs_tol=1e-9) or (math.isnan(x) and math.isnan(y)), key


@pytest.mark.slow
def test_killed_sweep_resumes_to_the_same_table(tmp_path):
    full, part = tmp_path / "full", tmp_path / "part"
    _in_process(full)  # serial, in this process: the table must not depend on the executor either

    proc = subprocess.Popen(_sweep(part), start_new_session=True)
    table = part / "runs.csv"
    try:
        deadline = time.monotonic() + 300
        while _rows(table) < 8 and proc.poll() is None and time.monotonic() < deadline:
            time.sleep(0.02)
    finally:
        os.killpg(proc.pid, signal.SIGKILL)  # the sweep and its workers, mid-run
        proc.wait(timeout=60)
    done = _rows(table)
    if proc.returncode == 0 or done >= 40:
        pytest.fail(f"the sweep finished before it could be killed ({done} rows)")
    assert done >= 8 and not (part / "summary.json").exists()

    subprocess.run(_sweep(part, "--resume"), check=True, timeout=600)
    _same_table(table, full / "runs.csv")
    assert (part / "sweep.json").read_bytes() == (full / "sweep.json").read_bytes()
    assert (part / "scenario.toml").read_bytes() == (full / "scenario.toml").read_bytes()
