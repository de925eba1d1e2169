"""Benchmark of sweep throughput: the scenario path against the old one, and on executors; prints ratios.

    python benchmarks/bench_sweep.py [--n 48] [--horizon 8] [--repeat 2] [--old-ref main] [--no-executors]

Part 1, old against new. The same batch of paper-scenario runs (each unknown's initial
guess the true value times a factor drawn from U[0.3, 1], noise-free) is run by two
tasks in this process:

- *old*: the sweep task of the balsi at git ref --old-ref (before runs were scenarios:
  ``RunSpec`` of the paper case and ``run_paper``), extracted with ``git archive`` into
  a temporary folder as the package ``balsi_old`` (balsi imports itself only
  relatively) and imported from there;
- *new*: :class:`balsi.analysis.ScenarioTask` on the built-in ``paper`` scenario, the
  same runs given as overrides by dotted key (the task parses the scenario's TOML once
  per process and builds each run's case from it).

The two are interleaved run by run (old run k, new run k, ...), --repeat times, and
each run's best CPU time is kept, so a change of the machine's load hits both alike;
the ratio of runs per CPU second, new/old, is printed (≥ 1: as fast or faster). The
rows of the two paths are checked to agree.

Part 2 (skip with --no-executors): the new path's batch on

1. 1 local worker process,
2. 2 local worker processes,
3. a 2-worker ``distributed.LocalCluster`` (one thread per worker, processes),

after warming each executor up (workers started, balsi imported: excluded from the
timing), and prints runs per second and the parallel efficiency
throughput(k workers) / (k · throughput(1 local worker)). It also prints the CPU time a
run costs inside its worker and how busy the workers were (Σ worker CPU time /
(k · wall time)): on a shared machine a low efficiency with a higher CPU time per run
means the cores were contended, not that the executor has overhead. As a yardstick for
the machine itself, the same is measured for a pure-Python busy loop of about the same
length per task (no numpy, no balsi): its 2-worker efficiency is what the hardware and
the current load allow. Ratios are of times measured
back to back in this process (best of --repeat); absolute times are printed for context
only: the machine is shared, and nothing here is compared across runs. The rows of the
three executors are checked to be identical.
"""

from __future__ import annotations

import argparse
import importlib
import math
import os
import subprocess
import sys
import tarfile
import tempfile
import time
from pathlib import Path

from balsi.analysis import DaskExecutor, LocalExecutor, ScenarioTask, evaluate
from balsi.analysis.table import format_value
from balsi.scenario import load_scenario

WARM = ("balsi.analysis.study", "balsi.scenario", "balsi.hybrid")
ROOT = Path(__file__).resolve().parents[1]
UNKNOWN = ("a1", "a2", "a3", "a4")

def new_batch(n, horizon):
    """The scenario task and the specs of the benchmark's batch (new path).

    The same runs as the old path's: replicate r's factors are the old design's draws
    ``default_rng([1, r]).random(4)`` mapped to [0.3, 1], applied to the true values.
    """
    import numpy as np

    from balsi.analysis import RunSpec

    base = load_scenario("paper").replace("simulation.horizon", horizon)
    case = base.build()
    truth = dict(zip(case.theta_names, case.theta_true))
    specs = []
    for r in range(n):
        factors = 0.3 + 0.7 * np.random.default_rng([1, r]).random(len(UNKNOWN))
        guess = {p: float(f * truth[p]) for p, f in zip(UNKNOWN, factors)}
        specs.append(RunSpec(r, (("identifier.theta_hat0", guess),)))
    return ScenarioTask.of(base, ["identifier.theta_hat0"]), specs


def old_package(ref):
    """``src/balsi`` of the git ref as the importable package ``balsi_old``."""
    tmp = Path(tempfile.mkdtemp(prefix="balsi-old-"))
    archive = tmp / "old.tar"
    with open(archive, "wb") as fh:
        subprocess.run(["git", "-C", str(ROOT), "archive", ref, "src/balsi"], check=True, stdout=fh)
    with tarfile.open(archive) as tar:
        tar.extractall(tmp, filter="data")
    (tmp / "src" / "balsi").rename(tmp / "balsi_old")
    sys.path.insert(0, str(tmp))
    return importlib.import_module("balsi_old.analysis")


def old_against_new(n, horizon, repeat, ref):
    """Runs per CPU second of the old and the new path, interleaved run by run (best of ``repeat`` per run)."""
    old = old_package(ref)
    old_specs = old.SweepDesign(n=n, seed=1, scale_range=(0.3, 1.0), base=old.RunSpec(horizon=horizon)).runs()
    task, new_specs = new_batch(n, horizon)
    old.run_paper(old_specs[0]), task(new_specs[0])  # warm-up: imports, caches
    best = {"old": [math.inf] * n, "new": [math.inf] * n}
    rows = {"old": [None] * n, "new": [None] * n}
    for _ in range(repeat):
        for k in range(n):
            for label, run, spec in (("old", old.run_paper, old_specs[k]), ("new", task, new_specs[k])):
                c0 = time.process_time()
                row = run(spec)
                cpu = time.process_time() - c0
                best[label][k] = min(best[label][k], cpu)
                rows[label][k] = row
    cpu = {label: sum(v) for label, v in best.items()}
    print(f"old path (git {ref}) against the scenario path: {n} runs of the paper scenario, {horizon:g} s each, "
          f"interleaved run by run, CPU time, best of {repeat} per run")
    for label in ("old", "new"):
        ok = sum(r["status"] == "ok" for r in rows[label])
        print(f"  {label:<4} {cpu[label]:8.2f} s CPU  {n / cpu[label]:7.2f} runs/CPU-s  ({ok}/{n} ok)")
    same = max(abs(a["iae"] - b["iae"]) / max(abs(b["iae"]), 1e-12) for a, b in zip(rows["new"], rows["old"]))
    print(f"  the same runs: largest relative difference of the integral error between the paths {same:.1e}")
    ratio = cpu["old"] / cpu["new"]
    print(f"  throughput ratio new/old = {ratio:.3f}")
    return ratio


def spin(n):
    """A pure-Python busy loop (the machine's yardstick); returns its CPU time."""
    c0 = time.process_time()
    acc = 0
    for i in range(n):
        acc += i * i % 7
    return time.process_time() - c0


def yardstick(workers, n_tasks, loops, repeat):
    """Best wall time and total CPU time of ``n_tasks`` busy loops on ``workers`` processes."""
    best, cpu = math.inf, math.nan
    with LocalExecutor(workers) as ex:
        ex.warm_up()
        for _ in range(repeat):
            t0 = time.perf_counter()
            out = [r for _, r, _ in ex.map_unordered(spin, [loops] * n_tasks)]
            elapsed = time.perf_counter() - t0
            if elapsed < best:
                best, cpu = elapsed, sum(out)
    return best, cpu


class CpuTimed:
    """A task plus the CPU time each run took in the worker (column ``cpu``); picklable."""

    def __init__(self, task):
        self.task = task

    def __call__(self, spec):
        c0 = time.process_time()
        row = self.task(spec)
        row["cpu"] = time.process_time() - c0
        return row


def timed(executor, task, specs, repeat, chunk=1):
    """Best wall time of evaluating ``specs`` on ``executor``, its rows and their CPU times."""
    best, rows, cpu = math.inf, None, math.nan
    for _ in range(repeat):
        t0 = time.perf_counter()
        out = evaluate(CpuTimed(task), specs, executor=executor, progress=False, chunk=chunk)
        elapsed = time.perf_counter() - t0
        if elapsed < best:
            best, cpu = elapsed, sum(r.pop("cpu") for r in out)
            rows = out
        else:
            for r in out:
                r.pop("cpu")
    return best, rows, cpu


def as_text(rows):
    """Rows as the table would write them (NaN-safe comparison)."""
    return [{k: format_value(v) for k, v in r.items()} for r in rows]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--n", type=int, default=48, help="runs per batch")
    parser.add_argument("--horizon", type=float, default=8.0, help="simulated time per run [s]")
    parser.add_argument("--repeat", type=int, default=2, help="batches per executor (best is kept)")
    parser.add_argument("--old-ref", default="main", help="git ref of the old path (default main)")
    parser.add_argument("--no-executors", action="store_true", help="only part 1 (old against new)")
    args = parser.parse_args()
    old_against_new(args.n, args.horizon, args.repeat, args.old_ref)
    if args.no_executors:
        return
    task, specs = new_batch(args.n, args.horizon)
    print(f"\nexecutors, scenario path: {args.n} runs of the paper scenario, {args.horizon:g} s each; "
          f"{os.cpu_count()} cores; best of {args.repeat}")

    results = {}
    for label, workers in (("local, 1 worker", 1), ("local, 2 workers", 2)):
        with LocalExecutor(workers) as ex:
            ex.warm_up(WARM)
            results[label] = (workers, *timed(ex, task, specs, args.repeat))
    try:
        from distributed import Client, LocalCluster
    except ImportError:
        print("distributed is not installed: skipping the Dask LocalCluster")
    else:
        with LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None) as cluster, \
                Client(cluster) as client:
            ex = DaskExecutor(client)
            ex.warm_up(WARM)
            results["Dask LocalCluster, 2 workers"] = (2, *timed(ex, task, specs, args.repeat))
            results["Dask, 2 workers, chunk 8"] = (2, *timed(ex, task, specs, args.repeat, chunk=8))

    # The yardstick: busy loops as long as a run, on 1 and 2 local processes.
    _, t1, _, cpu1 = results["local, 1 worker"]
    loops = int(2e6 * (cpu1 / args.n) / max(spin(2_000_000), 1e-9))
    y1, ycpu1 = yardstick(1, args.n, loops, args.repeat)
    y2, ycpu2 = yardstick(2, args.n, loops, args.repeat)

    _, base_time, base_rows, _ = results["local, 1 worker"]
    base_rate = args.n / base_time
    print(f"{'executor':<30} {'time [s]':>9} {'runs/s':>8} {'speed-up':>9} {'efficiency':>11} "
          f"{'CPU/run [ms]':>13} {'workers busy':>13}")
    for label, (workers, elapsed, rows, cpu) in results.items():
        rate = args.n / elapsed
        same = "" if as_text(rows) == as_text(base_rows) else "   (ROWS DIFFER from 1 local worker!)"
        print(f"{label:<30} {elapsed:>9.2f} {rate:>8.2f} {rate / base_rate:>9.2f} "
              f"{rate / (workers * base_rate):>11.2f} {1e3 * cpu / args.n:>13.1f} "
              f"{cpu / (workers * elapsed):>13.2f}{same}")
    print(f"{'yardstick: busy loop, 1 proc':<30} {y1:>9.2f} {args.n / y1:>8.2f} {1.0:>9.2f} {1.0:>11.2f} "
          f"{1e3 * ycpu1 / args.n:>13.1f} {ycpu1 / y1:>13.2f}")
    print(f"{'yardstick: busy loop, 2 procs':<30} {y2:>9.2f} {args.n / y2:>8.2f} {y1 / y2:>9.2f} "
          f"{y1 / (2 * y2):>11.2f} {1e3 * ycpu2 / args.n:>13.1f} {ycpu2 / (2 * y2):>13.2f}")
    print("(efficiency of the yardstick = what this machine gives two processes right now)")


if __name__ == "__main__":
    main()
