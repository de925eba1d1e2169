"""Benchmark of sweep throughput on local processes and a Dask LocalCluster; prints ratios.

    python benchmarks/bench_sweep.py [--n 48] [--horizon 8] [--repeat 2]

Runs the same batch of paper-scenario runs (random under-estimation, noise-free) on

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
import math
import os
import time

from balsi.analysis import (
    DaskExecutor,
    LocalExecutor,
    RunSpec,
    SweepDesign,
    evaluate,
    run_paper,
)
from balsi.analysis.table import format_value

WARM = ("balsi.analysis.study", "balsi.cases", "balsi.hybrid")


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


def cpu_timed_run(spec):
    """run_paper, plus the CPU time it took in the worker (column ``cpu``)."""
    c0 = time.process_time()
    row = run_paper(spec)
    row["cpu"] = time.process_time() - c0
    return row


def timed(executor, specs, repeat, chunk=1):
    """Best wall time of evaluating ``specs`` on ``executor``, its rows and their CPU times."""
    best, rows, cpu = math.inf, None, math.nan
    for _ in range(repeat):
        t0 = time.perf_counter()
        out = evaluate(specs, executor=executor, progress=False, task=cpu_timed_run, chunk=chunk)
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
    args = parser.parse_args()
    specs = SweepDesign(n=args.n, seed=1, base=RunSpec(horizon=args.horizon)).runs()
    print(f"{args.n} runs of the paper scenario, {args.horizon:g} s each; {os.cpu_count()} cores; "
          f"best of {args.repeat}")

    results = {}
    for label, workers in (("local, 1 worker", 1), ("local, 2 workers", 2)):
        with LocalExecutor(workers) as ex:
            ex.warm_up(WARM)
            results[label] = (workers, *timed(ex, specs, args.repeat))
    try:
        from distributed import Client, LocalCluster
    except ImportError:
        print("distributed is not installed: skipping the Dask LocalCluster")
    else:
        with LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None) as cluster, \
                Client(cluster) as client:
            ex = DaskExecutor(client)
            ex.warm_up(WARM)
            results["Dask LocalCluster, 2 workers"] = (2, *timed(ex, specs, args.repeat))
            results["Dask, 2 workers, chunk 8"] = (2, *timed(ex, specs, args.repeat, chunk=8))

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
