"""Warm small sweeps: where the time of ``balsi sweep SCENARIO --n 8`` goes, and the default against Python.

    PYTHONPATH=src python benchmarks/bench_warm.py [--scenarios pendulum three-link] [--n 8] [--repeat 3]
                                                   [--cache DIR]

Everything runs in fresh processes on one cache (default: a new temporary folder, in which each
scenario's shape is compiled first, so "warm" means compiled on this machine, not loaded in memory).

1. The phases a process pays: starting a worker (a fresh interpreter importing what a worker
   imports); before its first compiled run of a compiled shape, importing numba and the kernel
   modules and loading the cached module (the first compiled run minus a later one); and one run on
   each path. These are what :mod:`balsi.analysis.ahead` weighs (``WORKER_START_SECONDS``,
   ``MODULE_LOAD_SECONDS``, ``EXPECTED_SPEEDUP``).
2. ``balsi sweep SCENARIO --n N`` with the default backend against ``--set simulation.backend=python``,
   interleaved ``--repeat`` times: wall-clock seconds and CPU seconds (the process and its workers),
   with the backend each run took (the table's ``backend`` column). Goal: the default faster than Python.

The machine is shared: the ratios are of medians of the interleaved pairs, and ``uptime``'s load is
printed with them.
"""

from __future__ import annotations

import argparse
import csv
import json
import os
import resource
import statistics
import subprocess
import sys
import tempfile
import time
from collections import Counter
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]

_IMPORT = "import balsi.analysis.study, balsi.hybrid.simulator, balsi.scenario"

_PHASES = """
import sys, time, json
from balsi.scenario import load_scenario
from balsi.hybrid.simulator import simulate
case = load_scenario(sys.argv[1]).build()
def timed(backend):
    c, w = time.process_time(), time.perf_counter()
    simulate(case, backend=backend)
    return [time.process_time() - c, time.perf_counter() - w]
py1, py2, first, later = timed("python"), timed("python"), timed("compiled"), timed("compiled")
print(json.dumps({"python": py2, "first_compiled": first, "compiled": later}))
"""


def _env(cache: str) -> dict[str, str]:
    env = dict(os.environ, BALSI_CACHE_DIR=cache, NUMBA_CACHE_DIR=os.path.join(cache, "numba"))
    env["PYTHONPATH"] = os.pathsep.join([str(ROOT / "src"), env.get("PYTHONPATH", "")])
    return env


def _timed(cmd: list[str], env: dict[str, str]) -> tuple[float, float, str]:
    """Wall and CPU seconds (the command and its children) of a command, and its stdout."""
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    t0 = time.perf_counter()
    out = subprocess.run(cmd, env=env, capture_output=True, text=True, check=True)
    wall = time.perf_counter() - t0
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    cpu = (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)
    return wall, cpu, out.stdout


def phases(name: str, cache: str) -> None:
    env = _env(cache)
    starts = [_timed([sys.executable, "-c", _IMPORT], env)[:2] for _ in range(3)]
    _, _, out = _timed([sys.executable, "-c", _PHASES, name], env)
    p = json.loads(out.strip().splitlines()[-1])
    load = [a - b for a, b in zip(p["first_compiled"], p["compiled"])]
    start_wall, start_cpu = (statistics.median(s[i] for s in starts) for i in (0, 1))
    print(f"   {name:12s} worker start {start_cpu:5.2f} s CPU ({start_wall:5.2f} wall); loading the compiled "
          f"shape {load[0]:5.2f} s CPU ({load[1]:5.2f} wall); a run: Python {p['python'][0]:6.3f} s, "
          f"compiled {p['compiled'][0]:6.3f} s CPU ({p['python'][0] / max(p['compiled'][0], 1e-9):.1f}x)")


def _sweep(name: str, n: int, env: dict[str, str], sets: list[str]) -> tuple[float, float, Counter[str]]:
    with tempfile.TemporaryDirectory(prefix="balsi-warm-out-") as out:
        cmd = [sys.executable, "-m", "balsi", "sweep", name, "--n", str(n), "--out", out, "--quiet"]
        for s in sets:
            cmd += ["--set", s]
        wall, cpu, _ = _timed(cmd, env)
        with open(Path(out) / "runs.csv", newline="", encoding="utf-8") as fh:
            backends = Counter(row["backend"] for row in csv.DictReader(fh))
    return wall, cpu, backends


def sweeps(name: str, n: int, repeat: int, cache: str) -> None:
    env = _env(cache)
    pairs = []
    for _ in range(repeat):
        default = _sweep(name, n, env, [])
        python = _sweep(name, n, env, ["simulation.backend=python"])
        pairs.append((default, python))
    wall = statistics.median(d[0] / p[0] for d, p in pairs)
    cpu = statistics.median(d[1] / p[1] for d, p in pairs)
    d_wall = statistics.median(d[0] for d, _ in pairs)
    p_wall = statistics.median(p[0] for _, p in pairs)
    ran = dict(pairs[-1][0][2])
    print(f"   {name:12s} default {d_wall:5.1f} s, Python {p_wall:5.1f} s wall; ratio wall {wall:.2f}, "
          f"CPU {cpu:.2f} (goal < 1); the default ran {ran}")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--scenarios", nargs="+", default=["pendulum", "three-link"])
    parser.add_argument("--n", type=int, default=8)
    parser.add_argument("--repeat", type=int, default=3)
    parser.add_argument("--cache", default=None, help="the cache to use (default: a new temporary folder)")
    args = parser.parse_args()
    with tempfile.TemporaryDirectory(prefix="balsi-warm-") as tmp:
        cache = args.cache or tmp
        for name in args.scenarios:  # compile each shape once: the rest is warm
            _timed([sys.executable, "-c", _PHASES, name], _env(cache))
        print(f"load: {os.getloadavg()[0]:.1f} on {os.cpu_count()} cores")
        print("1. what a process pays (fresh processes, warm cache)")
        for name in args.scenarios:
            phases(name, cache)
        print(f"2. balsi sweep SCENARIO --n {args.n}, warm, default against Python ({args.repeat} interleaved pairs)")
        for name in args.scenarios:
            sweeps(name, args.n, args.repeat, cache)
        print(f"load: {os.getloadavg()[0]:.1f}")


if __name__ == "__main__":
    main()
