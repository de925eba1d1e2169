"""Faults of the processes of a study: signals to a sweep, a parent killed, workers that die."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import psutil
import pytest

from balsi.analysis import LocalExecutor, RunSpec, SweepDesign, evaluate, load_table, run_sweep
from balsi.analysis.sweep import INFRA_RETRIES, LOST
from balsi.cli.main import main
from balsi.scenario import load_scenario

#: Long enough that a sweep is still running when it is signalled.
SLOW_SWEEP = ["sweep", "pendulum", "--n", "200", "--workers", "2", "--vary", "controller.alpha=uniform(0.5,2)",
              "--set", "simulation.horizon=20", "--set", "simulation.backend=python", "--no-figures", "--no-progress"]


class KillWorker:
    """A task that kills its worker process (as a crash would) at the runs in ``victims``.

    With ``once``, a run kills its worker only the first time (a marker file remembers).
    """

    def __init__(self, victims: set[int], folder: Path, once: bool, digest: str = "") -> None:
        self.victims, self.folder, self.once, self.digest = victims, folder, once, digest

    def failed_row(self, spec: RunSpec, exc: BaseException) -> dict:
        return {"run_id": spec.run_id, "status": "failed", "error": f"{type(exc).__name__}: {exc}",
                "scenario_digest": self.digest}

    def __call__(self, spec: RunSpec) -> dict:
        mark = self.folder / f"killed-{spec.run_id}"
        if spec.run_id in self.victims and not (self.once and mark.exists()):
            mark.touch()
            os._exit(1)
        return {"run_id": spec.run_id, "status": "ok", "error": "", "scenario_digest": self.digest}


def _started(cmd: list[str], table: Path) -> subprocess.Popen:
    """The command in a subprocess, once its workers exist and a row is written."""
    proc = subprocess.Popen([sys.executable, "-m", "balsi", *cmd], stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    deadline = time.monotonic() + 240
    while time.monotonic() < deadline and proc.poll() is None:
        if table.exists() and table.read_bytes().count(b"\n") >= 2 and len(psutil.Process(proc.pid).children()) >= 2:
            return proc
        time.sleep(0.05)
    proc.kill()
    pytest.fail("the sweep did not start its workers in time")


def _alive(procs: list[psutil.Process]) -> list[int]:
    out = []
    for p in procs:
        try:
            if p.status() != psutil.STATUS_ZOMBIE:
                out.append(p.pid)
        except psutil.NoSuchProcess:
            pass
    return out


@pytest.mark.slow
@pytest.mark.parametrize("sig", [signal.SIGTERM, signal.SIGINT])
def test_a_signalled_sweep_leaves_no_child_and_closes_its_pipes(tmp_path, sig):
    out = tmp_path / "sweep"
    proc = _started([*SLOW_SWEEP, "--out", str(out)], out / "runs.csv")
    children = psutil.Process(proc.pid).children(recursive=True)  # workers and the resource tracker
    assert len(children) >= 2
    proc.send_signal(sig)
    t0 = time.monotonic()
    proc.communicate(timeout=60)  # returns once every holder of stdout and stderr has exited
    assert time.monotonic() - t0 < 30
    assert proc.returncode == (143 if sig == signal.SIGTERM else 130)
    time.sleep(0.5)
    assert _alive(children) == []
    rows = load_table(out)
    assert len(rows) >= 1 and set(rows["status"]) == {"ok"}  # what finished is kept, to resume


@pytest.mark.slow
def test_workers_end_when_their_parent_is_killed(tmp_path):
    out = tmp_path / "sweep"
    proc = _started([*SLOW_SWEEP, "--out", str(out)], out / "runs.csv")
    workers = psutil.Process(proc.pid).children(recursive=True)
    proc.kill()  # SIGKILL: no handler runs in the parent
    proc.communicate(timeout=60)
    deadline = time.monotonic() + 30
    while _alive(workers) and time.monotonic() < deadline:
        time.sleep(0.1)
    assert _alive(workers) == []


@pytest.mark.slow
def test_workers_still_starting_end_when_their_parent_is_killed(tmp_path):
    # Killed while its workers are still starting (before they import balsi): each finds itself
    # re-parented when its guard runs. The sweep's stdout and stderr close once every worker and the
    # resource tracker have exited.
    out = tmp_path / "sweep"
    proc = subprocess.Popen([sys.executable, "-m", "balsi", *SLOW_SWEEP, "--out", str(out)],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    parent, deadline = psutil.Process(proc.pid), time.monotonic() + 240
    workers: list[psutil.Process] = []
    while len(workers) < 2 and time.monotonic() < deadline and proc.poll() is None:
        workers = [c for c in parent.children() if "spawn_main" in " ".join(c.cmdline())]
        time.sleep(0.01)
    assert len(workers) == 2, "the sweep did not start its workers in time"
    proc.kill()
    t0 = time.monotonic()
    proc.communicate(timeout=60)
    assert time.monotonic() - t0 < 45
    assert _alive(workers) == []


@pytest.mark.slow
def test_runs_of_a_crashed_worker_are_run_again(tmp_path):
    task = KillWorker({3}, tmp_path, once=True)
    specs = [RunSpec(k, ()) for k in range(8)]
    with LocalExecutor(2) as ex:
        rows = evaluate(task, specs, executor=ex, progress=False)
    assert [r["run_id"] for r in rows] == list(range(8)) and {r["status"] for r in rows} == {"ok"}
    assert (tmp_path / "killed-3").exists()  # it did crash a worker


@pytest.mark.slow
def test_a_run_that_always_crashes_its_worker_is_lost_not_failed(tmp_path):
    design = SweepDesign(n=6, vary={"controller.alpha": "values(1.0)"})
    sc = load_scenario("pendulum")
    task = KillWorker({2}, tmp_path, once=False, digest=sc.digest)
    with LocalExecutor(2) as ex:
        res = run_sweep(sc, design, tmp_path / "sweep", executor=ex, progress=False, figures=False, task=task)
    by_id = dict(zip(res.table["run_id"], res.table["status"]))
    assert by_id[2] == LOST and res.n_lost == 1 and all(s == "ok" for k, s in by_id.items() if k != 2)
    error = res.table.loc[res.table["run_id"] == 2, "error"].iloc[0]
    assert f"after {INFRA_RETRIES + 1} attempts (not the run's own failure): BrokenProcessPool" in error
    # A resumed sweep runs the lost run again without --retry-failed.
    healed = KillWorker(set(), tmp_path, once=False, digest=sc.digest)
    res = run_sweep(sc, design, tmp_path / "sweep", executor="serial", progress=False, figures=False,
                    resume=True, task=healed)
    assert res.n_executed == 1 and res.n_lost == 0 and set(res.table["status"]) == {"ok"}


@pytest.mark.slow
def test_cli_sweep_fails_when_runs_stay_lost(tmp_path, capsys):
    (tmp_path / "crashing_plant.py").write_text(textwrap.dedent("""
        import os
        from balsi.models import Pendulum

        def make(m=1.0):
            if m > 1.5:
                os._exit(1)  # as a segfault in native code would
            return Pendulum(m=m)
    """))
    path = tmp_path / "crash.toml"
    path.write_text(f'name = "crash"\n[plant]\nfactory = "{tmp_path / "crashing_plant.py"}:make"\nm = 1.0\n'
                    '[identifier]\ntheta_hat0 = { J = 0.3, mgl = 5.0 }\n'
                    '[simulation]\nhorizon = 0.5\noutput_step = 0.05\nbackend = "python"\n')
    argv = ["sweep", str(path), "--n", "1", "--vary", "plant.m=values(1.0, 2.0)", "--out", str(tmp_path / "s"),
            "--workers", "2", "--no-figures", "--quiet", "--allow-code", "--no-progress"]
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert err.startswith("balsi sweep: error: 1 of 2 runs were lost by the executor") and "--resume" in err
    rows = load_table(tmp_path / "s")
    assert list(rows["status"]) == ["ok", LOST]
