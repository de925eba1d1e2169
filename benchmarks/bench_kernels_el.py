"""Benchmark of the model and control-block kernels against their Python callbacks, measured in one run.

    python benchmarks/bench_kernels_el.py [--repeat N] [--calls N]

For each block — the two-link and pendulum plants (derivative), the noisy two-link plant
(output), the certainty-equivalence controller (output), the sinusoidal and minimum-jerk
references (output), the Slotine–Li controller (output and derivative) — and for the
trigger's V and a, three costs per call are measured back to back:

1. the block's Python callback (what ``backend="python"`` runs);
2. the compiled kernel called from Python (dominated by numba's argument unboxing);
3. the compiled kernel called from a compiled loop (what the fused right-hand side of the
   compiled backend pays).

Printed: microseconds per call (CPU time, best of --repeat; the machine is shared, so the
absolute numbers are context) and the ratios Python / compiled-in-a-loop. The first run
compiles the kernels (numba caches them on disk); compile time is excluded.
"""

from __future__ import annotations

import argparse
import math
import time

import numba
import numpy as np

from balsi.control import (
    CertaintyEquivalenceController,
    MinimumJerkReference,
    QuadraticMargin,
    SinusoidalReference,
    SlotineLiController,
    TrackingLyapunov,
)
from balsi.core.kernels import resolve
from balsi.models import Pendulum, TwoLinkArm, noisy_plant


@numba.njit
def _loop_block(fn, x, u, p, out, calls):  # not cached: it takes a function argument
    for i in range(calls):
        fn(1e-6 * i, x, u, p, out)


@numba.njit
def _loop_lyapunov(fn, theta, e, p, calls):
    acc = 0.0
    for _ in range(calls):
        acc += fn(theta, e, p)
    return acc


@numba.njit
def _loop_margin(fn, e, p, calls):
    acc = 0.0
    for _ in range(calls):
        acc += fn(e, p)
    return acc


def best_time(fn, repeat, inner):
    """Best CPU time per call over ``repeat`` batches of ``inner`` calls."""
    best = math.inf
    for _ in range(repeat):
        t0 = time.process_time()
        fn(inner)
        best = min(best, (time.process_time() - t0) / inner)
    return best


def block_cases():
    arm, pend = TwoLinkArm(), Pendulum()
    rng = np.random.default_rng(0)
    th = arm.base_parameters()
    u_ctrl = np.concatenate((rng.normal(size=10), 0.8 * th))
    sl = SlotineLiController(arm, 0.8 * th)
    return [
        ("two-link plant (derivative)", arm.plant(), "derivative", rng.normal(size=4), rng.normal(size=2)),
        ("pendulum plant (derivative)", pend.plant(), "derivative", rng.normal(size=2), rng.normal(size=1)),
        ("noisy two-link plant (output)", noisy_plant(arm, 1e-3), "output", rng.normal(size=4), np.zeros(2)),
        ("CE controller (output)", CertaintyEquivalenceController(arm), "output", np.zeros(0), u_ctrl),
        ("sinusoidal reference (output)", SinusoidalReference([0.5, 0.2], 1.0), "output", np.zeros(0), np.zeros(0)),
        ("minimum-jerk reference (output)", MinimumJerkReference([0, 0], [1, 1], 2.0), "output", np.zeros(0),
         np.zeros(0)),
        ("Slotine-Li (output)", sl, "output", 0.8 * th, rng.normal(size=10)),
        ("Slotine-Li (derivative)", sl, "derivative", 0.8 * th, rng.normal(size=10)),
    ]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=5)
    parser.add_argument("--calls", type=int, default=20000)
    args = parser.parse_args()
    rows = []
    for label, blk, role, x, u in block_cases():
        k = blk.compiled_kernel({})
        fn = resolve(getattr(k, role))
        size = blk.nstates if role == "derivative" else blk.noutputs
        out = np.empty(size)
        py = blk.updfcn if role == "derivative" else blk.outfcn
        fn(0.0, x, u, k.params, out)  # compile
        _loop_block(fn, x, u, k.params, out, 1)

        def python(n, py=py, x=x, u=u):
            for i in range(n):
                py(1e-6 * i, x, u, {})

        def from_python(n, fn=fn, x=x, u=u, p=k.params, out=out):
            for i in range(n):
                fn(1e-6 * i, x, u, p, out)

        loop = lambda n, fn=fn, x=x, u=u, p=k.params, out=out: _loop_block(fn, x, u, p, out, n)  # noqa: E731
        rows.append((label, *(best_time(f, args.repeat, c) for f, c in
                              ((python, args.calls), (from_python, args.calls), (loop, 50 * args.calls)))))
    e, theta = np.array([0.1, -0.2, 0.3, 0.05]), np.zeros(7)
    V, a = TrackingLyapunov(), QuadraticMargin()
    (vname, vp), (aname, ap) = V.kernel(), a.kernel()
    vfn, afn = resolve(vname), resolve(aname)
    vfn(theta, e, vp), afn(e, ap), _loop_lyapunov(vfn, theta, e, vp, 1), _loop_margin(afn, e, ap, 1)
    rows.append(("TrackingLyapunov V", best_time(lambda n: [V(theta, e) for _ in range(n)], args.repeat, args.calls),
                 best_time(lambda n: [vfn(theta, e, vp) for _ in range(n)], args.repeat, args.calls),
                 best_time(lambda n: _loop_lyapunov(vfn, theta, e, vp, n), args.repeat, 50 * args.calls)))
    rows.append(("QuadraticMargin a", best_time(lambda n: [a(e) for _ in range(n)], args.repeat, args.calls),
                 best_time(lambda n: [afn(e, ap) for _ in range(n)], args.repeat, args.calls),
                 best_time(lambda n: _loop_margin(afn, e, ap, n), args.repeat, 50 * args.calls)))
    print(f"{'block':34s} {'python us':>10s} {'kernel<-py us':>14s} {'kernel<-jit us':>15s} {'py/jit':>8s}")
    for label, py, from_py, jit in rows:
        print(f"{label:34s} {1e6 * py:10.3f} {1e6 * from_py:14.3f} {1e6 * jit:15.4f} {py / jit:8.0f}")


if __name__ == "__main__":
    main()
