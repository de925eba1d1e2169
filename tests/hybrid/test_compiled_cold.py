"""A new diagram shape: auto stays on the Python path, a compiled study compiles it once in the parent
(the study's planning itself is tested in tests/analysis/test_analysis_ahead.py)."""

from __future__ import annotations

import os
import sys

import pytest

import balsi
from balsi.analysis.executors import LocalExecutor
from balsi.analysis.study import RunSpec
from balsi.analysis.sweep import evaluate
from balsi.hybrid.compiled import ledger
from balsi.hybrid.simulator import readiness_of
from balsi.scenario import load_scenario

from support.cache_probe import CacheProbeTask


def _pendulum(horizon: float = 0.5):  # type: ignore[no-untyped-def]
    return load_scenario("pendulum").replace({"simulation.horizon": horizon})


def test_auto_runs_a_new_shape_on_the_python_path_and_says_why(tmp_path, monkeypatch):
    monkeypatch.setenv("BALSI_CACHE_DIR", str(tmp_path))
    case = _pendulum().build()
    ready = readiness_of(case)
    assert ready.compilable and not ready.compiled and ready.estimate > 0
    assert ready.cache == str(tmp_path / "kernels")
    res = balsi.simulate(case, backend="auto")
    assert res.stats["backend"] == "python"
    assert "not on this machine yet" in res.stats["backend_reason"]
    assert not ledger.is_compiled(ready.module)  # nothing was compiled for it
    assert not list((tmp_path / "kernels").glob(f"{ready.module}*"))


def test_auto_runs_a_compiled_shape_compiled_and_its_record_says_what_it_cost():
    case = _pendulum().build()
    balsi.simulate(case, backend="compiled")
    ready = readiness_of(case)
    assert ready.compiled
    record = ledger.record_of(ready.module)
    assert record is not None and record["nx"] == case.x0.size and record["cpu"] >= 0.0
    res = balsi.simulate(case, backend="auto")
    assert res.stats["backend"] == "compiled"
    assert "every block has a compiled kernel" in res.stats["backend_reason"]


def test_the_compile_estimate_follows_this_machines_records(tmp_path, monkeypatch):
    monkeypatch.setenv("BALSI_CACHE_DIR", str(tmp_path))
    seconds, basis = ledger.compile_estimate(10)
    assert seconds == pytest.approx(10 * ledger.DEFAULT_COMPILE_SECONDS_PER_STATE) and "default" in basis
    ledger.record_compile("balsi_kernel_diagram_b", 10, 6.0, 7.0)   # 0.6 s a state
    ledger.record_compile("balsi_kernel_diagram_c", 10, 3.0, 3.0)   # 0.3 s a state
    seconds, basis = ledger.compile_estimate(10)
    assert seconds == pytest.approx(4.5) and "(2)" in basis   # one size: the median per state, times 10
    # Two sizes: the least-squares line through the mean cost of each, 4.5 s at 10 states and
    # 5.5 s at 110 (a fixed 4.4 s and 0.01 s a state), not 0.45 s a state times 1000.
    ledger.record_compile("balsi_kernel_diagram_a", 110, 5.5, 6.0)
    seconds, basis = ledger.compile_estimate(1000)
    assert seconds == pytest.approx(4.4 + 0.01 * 1000) and "(3)" in basis
    # costs that fall with size are not extrapolated below the mean: the line is flat (b ≥ 0)
    ledger.record_compile("balsi_kernel_diagram_d", 110, 1.5, 2.0)
    seconds, _ = ledger.compile_estimate(1000)
    assert seconds == pytest.approx((6.0 + 3.0 + 5.5 + 1.5) / 4)
    assert not ledger.is_compiled("balsi_kernel_diagram_a")   # a record without numba's cache is not compiled


@pytest.mark.slow
def test_sweep_workers_load_the_shape_the_parent_compiled(tmp_path, monkeypatch, capfd):
    monkeypatch.setenv("BALSI_CACHE_DIR", str(tmp_path))
    # An earlier test in this process may hold the shape's module, imported from another cache
    # folder; the parent would then "find" it compiled while the workers look in tmp_path.
    for name in [n for n in sys.modules if n.startswith("balsi_kernel")]:
        monkeypatch.delitem(sys.modules, name)
    tests_dir = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
    monkeypatch.setenv("PYTHONPATH", os.pathsep.join([tests_dir, os.environ.get("PYTHONPATH", "")]))
    sc = _pendulum(1.0).replace("simulation.backend", "compiled")
    task = CacheProbeTask.of(sc, ["controller.alpha"])
    specs = [RunSpec(k, (("controller.alpha", 1.0 + 0.1 * k),)) for k in range(4)]
    with LocalExecutor(2) as ex:
        rows = evaluate(task, specs, executor=ex, progress=True)
    assert [r["status"] for r in rows] == ["ok"] * 4, [r.get("error") for r in rows]
    err = capfd.readouterr().err
    assert "compiling the loop for this shape once (~" in err and "compiling stopped" not in err, err
    # the parent runs the first two (the first compiles, the second measures a run), the workers the rest
    assert [r["pid"] for r in rows[:2]] == [os.getpid()] * 2 and os.getpid() not in {r["pid"] for r in rows[2:]}
    counts = [(r["pid"], r["hits"], r["misses"]) for r in rows[2:]]
    assert all(hits >= 1 and misses == 0 for _, hits, misses in counts), counts  # every worker loaded it from the cache


@pytest.mark.parametrize("numba_dir", [False, True])
def test_a_module_is_compiled_once_numba_cached_it_wherever_numba_caches(tmp_path, monkeypatch, numba_dir):
    import sys

    from numba.core import config

    from balsi.core.kernels import kernel_module

    monkeypatch.setenv("BALSI_CACHE_DIR", str(tmp_path / "balsi"))
    monkeypatch.setattr(config, "CACHE_DIR", str(tmp_path / "numba") if numba_dir else "")
    source = f"from numba import njit\n\n\n@njit(cache=True)\ndef f(x):\n    return x + {int(numba_dir) + 7}\n"
    name = kernel_module(source, "diagram_probe")
    ledger.record_compile(name, 1, 0.1, 0.1)
    assert not ledger.is_compiled(name)   # recorded, but numba has cached nothing yet
    assert sys.modules[name].f(1) == 8 + int(numba_dir)
    assert ledger.is_compiled(name)       # numba's own cache index is now where is_compiled looks
    assert (tmp_path / "numba").exists() == numba_dir



def test_a_process_moving_to_another_cache_folder_writes_the_equations_module_there(tmp_path, monkeypatch):
    import importlib

    from balsi.models.kernels import equations_kernel

    modules = []
    for folder in ("first", "second"):
        monkeypatch.setenv("BALSI_CACHE_DIR", str(tmp_path / folder))
        for name in [n for n in sys.modules if n.startswith("balsi_kernel")]:
            monkeypatch.delitem(sys.modules, name)
        name = equations_kernel("balsi.models.pendulum_equations").regressor.partition(":")[0]
        modules.append(importlib.import_module(name).__file__)
    assert [os.path.dirname(os.path.dirname(m)) for m in modules] == [str(tmp_path / "first"), str(tmp_path / "second")]
