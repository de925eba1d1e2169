"""The cold start of the compiled backend: a new shape's compile time, and small sweeps on an empty cache.

    python benchmarks/bench_cold.py [--scenarios paper pendulum three-link] [--sweep-n 8] [--no-sweeps]
                                    [--profile]

A scenario may carry overrides, ``NAME:KEY=VALUE,KEY=VALUE`` (the co-simulation paper case:
``paper-fmu:plant.interface=cs,plant.step=0.001``).

1. For each scenario, in a fresh process with an empty cache (``BALSI_CACHE_DIR`` and
   ``NUMBA_CACHE_DIR`` in a new temporary folder, so numba compiles everything, library kernels
   included): the CPU and wall-clock seconds of the first compiled simulation (the compilation),
   and of a second one in the same process (the run itself). Goal: under 5 s of CPU. Then, in
   another fresh process on that cache with only the fused diagram module removed, the same for
   a new diagram of blocks whose kernels are compiled already (what a new wiring of known blocks
   costs). With ``--profile``, the first process also prints where its compile time went: CPU
   seconds per numba dispatcher and per compiler pass (numba's event API, ``numba.core.event``),
   each exclusive of the compilations nested in it.
2. The acceptance measurement: ``balsi sweep SCENARIO --n N`` in fresh processes on an empty
   cache with the default backend, against ``--set simulation.backend=python``, interleaved;
   then the default again on the cache it left (warm: the shape is compiled only if the first
   sweep decided to compile it, so warm is measured after a ``--set simulation.backend=compiled``
   sweep has compiled it). Goal: cold default ≤ 1.25× Python; warm default faster than Python.

Wall-clock times on a shared machine vary from run to run; the sides of each ratio are measured
back to back.
"""

from __future__ import annotations

import argparse
import collections
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parents[1]

_FIRST_RUN = """
import sys, time, json
if sys.argv[2] == "profile":
    sys.path.insert(0, sys.argv[3])
    import bench_cold
    bench_cold.install_profiler()
from balsi.scenario import load_scenario
from balsi.hybrid.simulator import simulate
name, _, sets = sys.argv[1].partition(":")
scenario = load_scenario(name)
for item in filter(None, sets.split(",")):
    key, _, value = item.partition("=")
    scenario = scenario.replace(key, json.loads(value) if value[:1].isdigit() else value)
case = scenario.build()
c0, w0 = time.process_time(), time.perf_counter()
simulate(case, backend="compiled")
c1, w1 = time.process_time(), time.perf_counter()
simulate(case, backend="compiled")
c2, w2 = time.process_time(), time.perf_counter()
if sys.argv[2] == "profile":
    bench_cold.print_profile()
print(json.dumps([c1 - c0, w1 - w0, c2 - c1, w2 - w1]))
"""

_PROFILE: dict[str, Any] = {}


def install_profiler() -> None:
    """Record the CPU seconds of every numba compilation and compiler pass in this process."""
    from numba.core import event

    stacks: dict[str, list[list[Any]]] = {"numba:compile": [], "numba:run_pass": []}
    own: dict[str, dict[str, float]] = {kind: collections.defaultdict(float) for kind in stacks}
    _PROFILE.update(own=own)

    class Timer(event.Listener):
        def __init__(self, kind: str) -> None:
            self.kind = kind

        def on_start(self, ev: Any) -> None:
            data = ev.data
            if self.kind == "numba:compile":
                fn = data["dispatcher"].py_func
                key = f"{fn.__module__}:{fn.__qualname__}"
            else:
                key = data["name"]
            stacks[self.kind].append([key, time.process_time(), 0.0])

        def on_end(self, ev: Any) -> None:
            stack = stacks[self.kind]
            key, start, nested = stack.pop()
            spent = time.process_time() - start
            if stack:
                stack[-1][2] += spent  # the enclosing compilation's own time excludes this one
            own[self.kind][key] += spent - nested

    for kind in stacks:
        event.register(kind, Timer(kind))


def print_profile(top: int = 15) -> None:
    """Print the largest entries :func:`install_profiler` recorded."""
    for kind, label in (("numba:compile", "dispatcher"), ("numba:run_pass", "compiler pass [function]")):
        table = _PROFILE["own"][kind]
        print(f"   CPU s by {label} (own time; {len(table)} entries, {sum(table.values()):.1f} s in all)")
        for key, seconds in sorted(table.items(), key=lambda kv: -kv[1])[:top]:
            print(f"   {seconds:7.2f}  {key}")


def _env(cache: str) -> dict[str, str]:
    env = dict(os.environ, BALSI_CACHE_DIR=cache, NUMBA_CACHE_DIR=os.path.join(cache, "numba"))
    env["PYTHONPATH"] = os.pathsep.join([str(ROOT / "src"), env.get("PYTHONPATH", "")])
    return env


def _first_run(name: str, cache: str, profile: bool) -> list[float]:
    args = [name, "profile", str(Path(__file__).resolve().parent)] if profile else [name, "plain"]
    out = subprocess.run([sys.executable, "-c", _FIRST_RUN, *args], env=_env(cache), capture_output=True,
                         text=True, check=True)
    lines = out.stdout.rstrip().splitlines()
    for line in lines[:-1]:
        print(line)
    return [float(v) for v in json.loads(lines[-1])]


def _drop_fused(cache: str) -> None:
    """Remove the fused diagram modules (source, compile record, numba's cache of them) from cache."""
    for path in Path(cache).rglob("*balsi_kernel_diagram_*"):
        path.unlink()


def compile_times(scenarios: list[str], profile: bool) -> None:
    print("1. a new shape's compilation, on an empty cache (first compiled run; then the run alone)")
    for name in scenarios:
        with tempfile.TemporaryDirectory(prefix="balsi-cold-") as cache:
            cpu, wall, run_cpu, _ = _first_run(name, cache, profile)
            print(f"   {name:12s} compile {cpu:6.1f} s CPU {wall:6.1f} s wall (goal < 5 s CPU); "
                  f"the run alone {run_cpu:.2f} s CPU")
            _drop_fused(cache)
            cpu, wall, _, _ = _first_run(name, cache, profile)
            print(f"   {'':12s} a new diagram of compiled blocks: {cpu:6.1f} s CPU {wall:6.1f} s wall")


def _sweep(name: str, n: int, cache: str, sets: list[str], cpu: list[float] | None = None) -> float:
    """Wall-clock seconds of one sweep; appends its CPU seconds (with its workers') to ``cpu``."""
    import resource

    with tempfile.TemporaryDirectory(prefix="balsi-cold-out-") as out:
        cmd = [sys.executable, "-m", "balsi", "sweep", name, "--n", str(n), "--out", out, "--quiet"]
        for s in sets:
            cmd += ["--set", s]
        before = resource.getrusage(resource.RUSAGE_CHILDREN)
        t0 = time.perf_counter()
        subprocess.run(cmd, env=_env(cache), capture_output=True, text=True, check=True)
        wall = time.perf_counter() - t0
        after = resource.getrusage(resource.RUSAGE_CHILDREN)
        if cpu is not None:
            cpu.append(after.ru_utime - before.ru_utime + after.ru_stime - before.ru_stime)
        return wall


def sweeps(scenarios: list[str], n: int) -> None:
    print(f"2. balsi sweep SCENARIO --n {n} in fresh processes (wall-clock seconds, interleaved)")
    for name in scenarios:
        cpu: list[float] = []  # the CPU seconds of the four measured sweeps, in order
        with tempfile.TemporaryDirectory(prefix="balsi-cold-") as a, \
                tempfile.TemporaryDirectory(prefix="balsi-cold-") as b:
            cold_default = _sweep(name, n, a, [], cpu)
            cold_python = _sweep(name, n, b, ["simulation.backend=python"], cpu)
            _sweep(name, n, a, ["simulation.backend=compiled"])  # compiles the shape (if not done) in a
            warm_default = _sweep(name, n, a, [], cpu)
            warm_python = _sweep(name, n, a, ["simulation.backend=python"], cpu)
        print(f"   {name:12s} cold: default {cold_default:6.1f} s, Python {cold_python:6.1f} s, "
              f"ratio {cold_default / cold_python:.2f} (goal <= 1.25); warm: default {warm_default:6.1f} s, "
              f"Python {warm_python:6.1f} s, ratio {warm_default / warm_python:.2f} (goal < 1)")
        print(f"   {'':12s} CPU seconds (the sweep and its workers): cold {cpu[0]:.1f} / {cpu[1]:.1f} = "
              f"{cpu[0] / cpu[1]:.2f}, warm {cpu[2]:.1f} / {cpu[3]:.1f} = {cpu[2] / cpu[3]:.2f}")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--scenarios", nargs="+", default=["paper", "pendulum", "three-link"])
    parser.add_argument("--sweep-scenarios", nargs="+", default=["pendulum", "three-link"])
    parser.add_argument("--sweep-n", type=int, default=8)
    parser.add_argument("--no-sweeps", action="store_true")
    parser.add_argument("--profile", action="store_true", help="where the first compile's time goes")
    args = parser.parse_args()
    compile_times(args.scenarios, args.profile)
    if not args.no_sweeps:
        sweeps(args.sweep_scenarios, args.sweep_n)


if __name__ == "__main__":
    main()
