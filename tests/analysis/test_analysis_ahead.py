"""How a study plans its runs: the backend by expected work, in this process or on workers, and a new
shape compiled in the background while the runs go on on the Python path."""

from __future__ import annotations

import os
import re
import sys

import pytest

import balsi
from balsi.analysis import ahead
from balsi.analysis.background import BackgroundCompile
from balsi.analysis.executors import LocalExecutor
from balsi.analysis.study import RunSpec, ScenarioTask
from balsi.analysis.sweep import evaluate
from balsi.hybrid.backends import Readiness
from balsi.hybrid.compiled import ledger
from balsi.hybrid.simulator import readiness_of
from balsi.scenario import load_scenario

from support.cache_probe import CacheProbeTask

FAST = load_scenario("pendulum").replace({"simulation.horizon": 0.5})
KEYS = ["controller.alpha"]


def _specs(n: int) -> list[RunSpec]:
    return [RunSpec(k, (("controller.alpha", 1.0 + 0.1 * k),)) for k in range(n)]


@pytest.fixture(scope="module")
def compiled_shape() -> str:
    """The pendulum's shape, compiled in this machine's cache (loaded from it when it is there)."""
    case = FAST.build()
    balsi.simulate(case, backend="compiled")
    ready = readiness_of(case)
    assert ready.compiled
    return str(ready.module)


def _cache_state(module: str) -> str:
    """What the planner sees of ``module`` in this process's cache (for a failure's message: this
    test once failed in a parallel run whose cache was cold for new module names, and passed alone)."""
    from balsi.core.kernels import kernel_cache_dir

    folder = kernel_cache_dir()
    sizes = sorted({(ledger.record_of(p.name[: -len(ledger.RECORD_SUFFIX)]) or {}).get("nx")
                    for p in folder.glob(f"*{ledger.RECORD_SUFFIX}")}, key=str) if folder.is_dir() else []
    return (f"cache {folder}: record {ledger.record_of(module)}, compiled {ledger.is_compiled(module)}, "
            f"module imported from {getattr(sys.modules.get(module), '__file__', None)}, record sizes {sizes}")


def _backends(rows: list[dict]) -> list[str]:
    assert [r["status"] for r in rows] == ["ok"] * len(rows), [r["error"] for r in rows]
    return [r["backend"] for r in rows]


def test_runs_too_short_to_repay_loading_compiled_code_stay_on_the_python_path(monkeypatch, capsys,
                                                                                compiled_shape):
    monkeypatch.setattr(ahead, "MODULE_LOAD_SECONDS", 1e9)
    monkeypatch.setattr(ahead, "_readiness", lambda *a: pytest.fail("looked the compiled backend up"))
    rows = evaluate(ScenarioTask.of(FAST, KEYS), _specs(4), executor="serial", progress=True)
    assert _backends(rows) == ["python"] * 4   # although the shape is compiled here
    err = capsys.readouterr().err
    assert "running on the Python path: the 3 runs left of ~" in err and "compiling" not in err


def test_a_compiled_shape_runs_compiled_after_the_measured_first_run(monkeypatch, capsys, compiled_shape):
    monkeypatch.setattr(ahead, "MODULE_LOAD_SECONDS", 0.0)
    rows = evaluate(ScenarioTask.of(FAST, KEYS), _specs(4), executor="serial", progress=True)
    assert _backends(rows) == ["python", "compiled", "compiled", "compiled"], _cache_state(compiled_shape)
    assert f"running compiled: this loop shape is compiled on this machine ({compiled_shape})" in \
        capsys.readouterr().err


def test_a_study_too_small_to_repay_compiling_a_new_shape_stays_on_the_python_path(tmp_path, monkeypatch, capsys):
    monkeypatch.setenv("BALSI_CACHE_DIR", str(tmp_path))
    monkeypatch.setattr(ahead, "MODULE_LOAD_SECONDS", 0.0)
    monkeypatch.setattr(ledger, "DEFAULT_COMPILE_SECONDS_PER_STATE", 1e6)  # compiling never pays
    monkeypatch.setattr(ahead, "BackgroundCompile", lambda *a: pytest.fail("compiled"))
    # no shape of its size is compiled in the empty cache: that is clear without generating its code
    monkeypatch.setattr(ahead, "_readiness", lambda *a: pytest.fail("generated the fused code"))
    rows = evaluate(ScenarioTask.of(FAST, KEYS), _specs(3), executor="serial", progress=True)
    assert _backends(rows) == ["python"] * 3
    err = capsys.readouterr().err
    assert "running on the Python path: this loop shape is not compiled on this machine yet" in err
    assert "compiling the loop" not in err
    assert not readiness_of(FAST.build()).compiled


class _FakeCompile:
    """Stands for BackgroundCompile: done at the third look."""

    made: list[tuple[int, str]] = []

    def __init__(self, task, spec, module):  # type: ignore[no-untyped-def]
        self.looks, self.stopped = 0, False
        _FakeCompile.made.append((spec.run_id, module))

    def poll(self) -> bool:
        self.looks += 1
        return self.looks >= 3

    @property
    def finished(self) -> bool:
        return self.poll()

    def outcome(self) -> str:
        return "compiled in the background (fake)"

    def stop(self) -> None:
        self.stopped = True


def test_a_study_that_repays_compiling_runs_on_python_until_the_background_compile_is_done(monkeypatch, capsys,
                                                                                          compiled_shape):
    new = Readiness(True, False, "", compiled_shape, 0.0, "test", "/cache/kernels")  # "new", though it is on disk
    monkeypatch.setattr(ahead, "_readiness", lambda task, spec: new)
    monkeypatch.setattr(ahead, "MODULE_LOAD_SECONDS", 0.0)
    monkeypatch.setattr(ahead, "BackgroundCompile", _FakeCompile)
    _FakeCompile.made.clear()
    rows = evaluate(ScenarioTask.of(FAST, KEYS), _specs(6), executor="serial", progress=True)
    # run 0 measured here; runs 1 and 2 start while it compiles, the rest after it is done
    assert _backends(rows) == ["python", "python", "python", "compiled", "compiled", "compiled"], \
        _cache_state(compiled_shape)
    assert _FakeCompile.made == [(0, compiled_shape)]   # one compile, of the shape of the run it measured
    err = capsys.readouterr().err
    assert err.count("compiling the loop for this shape once (~0 s, cached in /cache/kernels) in a background") == 1
    assert err.count("compiled in the background (fake)") == 1


def test_short_runs_on_default_workers_run_in_this_process(monkeypatch, compiled_shape):
    monkeypatch.setattr(ahead, "WORKER_START_SECONDS", 1e9)
    tests_dir = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
    monkeypatch.setenv("PYTHONPATH", os.pathsep.join([tests_dir, os.environ.get("PYTHONPATH", "")]))
    with LocalExecutor() as ex:   # the number of workers left to balsi
        assert ex.flexible
        rows = evaluate(CacheProbeTask.of(FAST, KEYS), _specs(3), executor=ex, progress=False)
        assert ex._pool is None   # no worker was started
    assert {r["pid"] for r in rows} == {os.getpid()}


@pytest.mark.slow
def test_runs_that_repay_workers_go_to_workers_and_asked_for_workers_are_used(monkeypatch, compiled_shape):
    monkeypatch.setattr(ahead, "WORKER_START_SECONDS", 0.0)
    tests_dir = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
    monkeypatch.setenv("PYTHONPATH", os.pathsep.join([tests_dir, os.environ.get("PYTHONPATH", "")]))
    with LocalExecutor(2) as ex:
        rows = evaluate(CacheProbeTask.of(FAST, KEYS), _specs(4), executor=ex, progress=False)
    assert not ex.flexible
    assert rows[0]["pid"] == os.getpid() and os.getpid() not in {r["pid"] for r in rows[1:]}  # the measured one here
    if (os.cpu_count() or 1) > 1:   # default workers, when starting them costs nothing: they take the runs
        with LocalExecutor() as ex:
            rows = evaluate(CacheProbeTask.of(FAST, KEYS), _specs(4), executor=ex, progress=False)
        assert os.getpid() not in {r["pid"] for r in rows[1:]}


def test_the_progress_shows_an_eta_from_the_first_run(capsys, compiled_shape):
    evaluate(ScenarioTask.of(FAST, KEYS), _specs(5), executor="serial", progress=True)
    lines = capsys.readouterr().err.splitlines()
    first = [ln for ln in lines if ln.startswith("runs: 1/5 done")]
    assert first and re.search(r"ETA \dm\d\ds", first[0]), lines


@pytest.mark.slow
def test_the_background_compile_compiles_the_shape_in_another_process(tmp_path, monkeypatch):
    monkeypatch.setenv("BALSI_CACHE_DIR", str(tmp_path))
    for name in [n for n in sys.modules if n.startswith("balsi_kernel_diagram")]:  # held from another cache
        monkeypatch.delitem(sys.modules, name)
    ready = readiness_of(FAST.build())
    assert ready.compilable and not ready.compiled
    job = BackgroundCompile(ScenarioTask.of(FAST, KEYS), _specs(2)[1], ready.module)
    assert not job.poll()   # it takes a while
    assert job.wait(600) and job.finished and job.outcome().startswith("compiled in the background in ")
    job.stop()
    assert ledger.is_compiled(ready.module) and ledger.record_of(ready.module) is not None
    assert ready.module not in sys.modules   # this process compiled and loaded nothing
    assert readiness_of(FAST.build()).compiled
    row = CacheProbeTask.of(FAST, KEYS)(_specs(3)[2])   # a later run (auto) loads what it left on disk
    assert row["backend"] == "compiled" and row["hits"] >= 1 and row["misses"] == 0, row


def test_a_background_compile_that_cannot_start_leaves_the_runs_on_the_python_path(monkeypatch, capsys,
                                                                                   compiled_shape):
    def cannot(*args):  # type: ignore[no-untyped-def]
        raise OSError("no processes left")

    new = Readiness(True, False, "", compiled_shape, 0.0, "test", "/cache/kernels")
    monkeypatch.setattr(ahead, "_readiness", lambda task, spec: new)
    monkeypatch.setattr(ahead, "MODULE_LOAD_SECONDS", 0.0)
    monkeypatch.setattr(ahead, "BackgroundCompile", cannot)
    rows = evaluate(ScenarioTask.of(FAST, KEYS), _specs(3), executor="serial", progress=True)
    assert _backends(rows) == ["python"] * 3
    assert "it could not start (OSError: no processes left), so the runs stay on the Python path" in \
        capsys.readouterr().err
