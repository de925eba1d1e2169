"""The cold start of the compiled backend: a new shape's compile time, and small sweeps on an empty cache.

    python benchmarks/bench_cold.py [--scenarios paper pendulum three-link] [--sweep-n 8] [--no-sweeps]

1. For each scenario, in a fresh process with an empty cache (``BALSI_CACHE_DIR`` and
   ``NUMBA_CACHE_DIR`` in a new temporary folder, so numba compiles everything, library kernels
   included): the CPU and wall-clock seconds of the first compiled simulation (the compilation),
   and of a second one in the same process (the run itself). Goal: under 5 s of CPU.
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
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]

_FIRST_RUN = """
import sys, time, json
from balsi.scenario import load_scenario
from balsi.hybrid.simulator import simulate
case = load_scenario(sys.argv[1]).build()
c0, w0 = time.process_time(), time.perf_counter()
simulate(case, backend="compiled")
c1, w1 = time.process_time(), time.perf_counter()
simulate(case, backend="compiled")
c2, w2 = time.process_time(), time.perf_counter()
print(json.dumps([c1 - c0, w1 - w0, c2 - c1, w2 - w1]))
"""


def _env(cache: str) -> dict[str, str]:
    env = dict(os.environ, BALSI_CACHE_DIR=cache, NUMBA_CACHE_DIR=os.path.join(cache, "numba"))
    env["PYTHONPATH"] = os.pathsep.join([str(ROOT / "src"), env.get("PYTHONPATH", "")])
    return env


def compile_times(scenarios: list[str]) -> None:
    import json

    print("1. a new shape's compilation, on an empty cache (first compiled run; then the run alone)")
    for name in scenarios:
        with tempfile.TemporaryDirectory(prefix="balsi-cold-") as cache:
            out = subprocess.run([sys.executable, "-c", _FIRST_RUN, name], env=_env(cache), capture_output=True,
                                 text=True, check=True)
            cpu, wall, run_cpu, run_wall = json.loads(out.stdout.strip().splitlines()[-1])
        print(f"   {name:12s} compile {cpu:6.1f} s CPU {wall:6.1f} s wall (goal < 5 s CPU); "
              f"the run alone {run_cpu:.2f} s CPU")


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
    args = parser.parse_args()
    compile_times(args.scenarios)
    if not args.no_sweeps:
        sweeps(args.sweep_scenarios, args.sweep_n)


if __name__ == "__main__":
    main()
