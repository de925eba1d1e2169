"""Benchmark of the compiled backend against the Python path; prints ratios measured in one run.

    python benchmarks/bench_compiled.py [--repeat 7] [--sweep-runs 200] [--cs-horizon 20] [--quick]
                                        [--legs paper,per-call,cs,sweep,ur5,compile]

1. The paper case: ``balsi.simulate`` on the compiled backend against the Python path and
   against the hand-fused numpy loop of ``bench_paper.py`` (goal: compiled ≥ 10× Python).
2. The fused right-hand side per call (what CVODE calls) against a pure compiled loop: the
   same right-hand side written by hand as one numba function (goal ≤ 2×).
3. The paper case with the plant a co-simulation FMU (h = 1 ms): the Python path, the
   compiled one, and a compiled C host (``c_host.py``) running the same plant FMU with the
   exported controller FMU (goal: compiled within 3× of the C host).
4. A sweep of ``--sweep-runs`` paper runs (initial guesses scaled by factors drawn from
   U[0.3, 1]), Python path against the compiled one, serially and interleaved run by run
   (goal ≥ 5×).
5. The ur5-payload case (six joints, an unknown payload, the consistent parameter set):
   ``balsi.simulate`` on the compiled backend against the Python path, warm (goal ≥ 10×).
6. The first-call compile time, in fresh processes: an empty cache (numba compiles) and
   then the same cache (numba loads), reported apart from everything else.

The last lines list every goal with its measured value.

Ratios are of CPU times measured back to back in this process: the best of --repeat runs
(of 12 × --repeat short loops for 2), the two sides of each ratio interleaved so that a
change of the machine's load hits both; absolute times are printed for context only: the
machine is shared, and a single run there can take 1.5 times the best.
"""

from __future__ import annotations

import argparse
import importlib.util
import math
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numba
import numpy as np

import balsi
from balsi.core.scratch_kernels import stack_matrix
from balsi.scenario import load_scenario

HERE = Path(__file__).resolve().parent


def _module(name: str):  # type: ignore[no-untyped-def]
    spec = importlib.util.spec_from_file_location(name, HERE / f"{name}.py")
    assert spec is not None and spec.loader is not None
    mod = importlib.util.module_from_spec(spec)
    sys.modules[name] = mod
    spec.loader.exec_module(mod)
    return mod


def best_cpu(fn, repeat):  # type: ignore[no-untyped-def]
    """Best CPU time of ``repeat`` calls, and the last result."""
    best, out = math.inf, None
    for _ in range(repeat):
        t0 = time.process_time()
        out = fn()
        best = min(best, time.process_time() - t0)
    return best, out


def interleaved(fns, repeat):  # type: ignore[no-untyped-def]
    """Best CPU time of each of ``fns`` over ``repeat`` rounds, one call of each a round, and
    their last results: a change of the machine's load hits every side alike."""
    best, out = [math.inf] * len(fns), [None] * len(fns)
    for _ in range(repeat):
        for i, fn in enumerate(fns):
            t, out[i] = best_cpu(fn, 1)
            best[i] = min(best[i], t)
    return best, out


# One line per goal of the benchmark: (what, measured, goal, met), printed at the end.
GOALS: list[tuple[str, str, str, bool]] = []


def goal(what: str, ratio: float, target: float, faster: bool = True) -> None:
    met = ratio >= target if faster else ratio <= target
    GOALS.append((what, f"{ratio:.1f}x", (">= " if faster else "<= ") + f"{target:g}x", met))


def agreement(r_c, r_py):  # type: ignore[no-untyped-def]
    """Largest difference of the event times [s] and of θ̂ after the events (relative to the
    norm of the first), between two runs with the same event sequence."""
    if [e.name for e in r_c.events] != [e.name for e in r_py.events]:
        return math.inf, math.inf
    d_event = max((abs(a.t - b.t) for a, b in zip(r_c.events, r_py.events)), default=0.0)
    th = lambda r: np.array([e.info["theta_after"] for e in r.events])  # noqa: E731
    if not r_py.events:
        return d_event, 0.0
    return d_event, float(np.max(np.abs(th(r_c) - th(r_py))) / np.linalg.norm(th(r_py)[0]))


# -- 2. a pure compiled loop: the paper's right-hand side by hand ------------------------------


@numba.njit
def paper_rhs_by_hand(x, theta, K1, K2, q_des, sg, i_int, i_sum, i_gram, th0, dx):  # type: ignore[no-untyped-def]
    """The paper loop's right-hand side (plant, controller, moments) in one function."""
    q1, q2, w1, w2 = x[0], x[1], x[2], x[3]
    off = 4
    a1, a2, a3, a4 = x[off + th0], x[off + th0 + 1], x[off + th0 + 2], x[off + th0 + 3]
    b1, b2c, b2s = x[off + th0 + 4], x[off + th0 + 5], x[off + th0 + 6]
    c1, c2, s2 = math.cos(q1), math.cos(q2), math.sin(q2)
    c12, s12 = math.cos(q1 + q2), math.sin(q1 + q2)
    e0, e1 = q1 - q_des[0], q2 - q_des[1]
    v0 = -(K1[0, 0] * e0 + K1[0, 1] * e1 + K2[0, 0] * w1 + K2[0, 1] * w2)
    v1 = -(K1[1, 0] * e0 + K1[1, 1] * e1 + K2[1, 0] * w1 + K2[1, 1] * w2)
    k, h = a3 * c2 + a4 * s2, a3 * s2 - a4 * c2
    g2 = b2c * c12 + b2s * s12
    t0 = (a1 + 2 * k) * v0 + (a2 + k) * v1 - h * w2 * (2 * w1 + w2) + sg * (b1 * c1 + g2)
    t1 = (a2 + k) * v0 + a2 * v1 + h * w1 * w1 + sg * g2
    A1, A2, A3, A4, B1, B2C, B2S = theta[0], theta[1], theta[2], theta[3], theta[4], theta[5], theta[6]
    K_, H = A3 * c2 + A4 * s2, A3 * s2 - A4 * c2
    G2 = B2C * c12 + B2S * s12
    m11, m12, m22 = A1 + 2 * K_, A2 + K_, A2
    r0 = t0 - (-H * w2 * (2 * w1 + w2) + sg * (B1 * c1 + G2))
    r1 = t1 - (H * w1 * w1 + sg * G2)
    det = m11 * m22 - m12 * m12
    dx[0], dx[1] = w1, w2
    dx[2] = (m22 * r0 - m12 * r1) / det
    dx[3] = (m11 * r1 - m12 * r0) / det
    w = w1 * (w1 + w2)
    alg = stack_matrix(2, 5)  # no heap allocation: a careful hand-written kernel avoids np.empty
    alg[0, 0], alg[0, 1], alg[0, 2], alg[0, 3], alg[0, 4] = w1, w2, c2 * (2 * w1 + w2), s2 * (2 * w1 + w2), 0.0
    alg[1, 0], alg[1, 1], alg[1, 2], alg[1, 3], alg[1, 4] = 0.0, w1 + w2, c2 * w1, s2 * w1, 0.0
    integ = stack_matrix(2, 5)
    for i in range(2):
        for j in range(5):
            integ[i, j] = 0.0
    integ[0, 4] = t0 - sg * (b1 * c1 + g2)
    integ[1, 2], integ[1, 3], integ[1, 4] = s2 * w, -c2 * w, t1 - sg * g2
    for i in range(2):
        for j in range(5):
            dev = alg[i, j] + x[off + i_int + 5 * i + j]
            dx[off + i_sum + 5 * i + j] = dev
            dx[off + i_int + 5 * i + j] = integ[i, j]
            alg[i, j] = dev
    kk = 0
    for a in range(5):
        for b in range(a, 5):
            dx[off + i_gram + kk] = alg[0, a] * alg[0, b] + alg[1, a] * alg[1, b]
            kk += 1
    for i in range(off + i_gram + 15, x.size):
        dx[i] = 0.0


@numba.njit
def loop_by_hand(n, x, theta, K1, K2, q_des, sg, i_int, i_sum, i_gram, th0, dx):  # type: ignore[no-untyped-def]
    for _ in range(n):
        x[0] += 1e-12  # defeat hoisting
        paper_rhs_by_hand(x, theta, K1, K2, q_des, sg, i_int, i_sum, i_gram, th0, dx)


def per_call(repeat: int) -> None:
    from balsi.hybrid.compiled.fuse import fuse
    from balsi.hybrid.routing import FlatDiagram

    case = load_scenario("paper").build()
    res = balsi.simulate(case, backend="compiled")
    diagram = FlatDiagram(case.system, {}, 0.0)
    fused = fuse(diagram, {}, ())
    mod = fused.module
    order = [lf.path for lf in diagram.leaves]
    if order[0] != "plant" or order[-1] != "identifier":
        print(f"  (per-call benchmark skipped: block order {order})")
        return
    ident = case.estimator_block
    mom = ident.moments
    ctrl = case.controller_block
    model = case.model
    x = res.x[:, res.t.size // 3].copy()
    nc = mom.size
    args = (case.theta_true, ctrl.position_gain, ctrl.velocity_gain, np.asarray(case.q_des, dtype=float),
            float(model.gravity_sign), mom.i_int.start, mom.i_sum.start, mom.i_gram.start, nc)
    ud = fused.user_data.copy()
    dx_fused, dx_hand = np.zeros(x.size), np.zeros(x.size)
    mod.derivative(0.0, x, ud, dx_fused)
    paper_rhs_by_hand(x, *args, dx_hand)
    agree = float(np.max(np.abs(dx_fused - dx_hand)) / max(1.0, np.max(np.abs(dx_hand))))

    @numba.njit
    def loop_fused(n, x, ud, dx):  # type: ignore[no-untyped-def]
        for _ in range(n):
            x[0] += 1e-12
            mod.derivative(0.0, x, ud, dx)

    n = 20_000
    loop_fused(10, x.copy(), ud, dx_fused)
    loop_by_hand(10, x.copy(), *args, dx_hand)
    t_fused = t_hand = math.inf
    for _ in range(repeat):  # interleaved: a change of the machine's load hits both alike
        t_fused = min(t_fused, best_cpu(lambda: loop_fused(n, x.copy(), ud, dx_fused), 1)[0])
        t_hand = min(t_hand, best_cpu(lambda: loop_by_hand(n, x.copy(), *args, dx_hand), 1)[0])
    print("2. right-hand side per call, in a compiled loop (the fused kernels against one hand-written function)")
    print(f"   fused {t_fused / n * 1e6:.2f} us, by hand {t_hand / n * 1e6:.2f} us: ratio {t_fused / t_hand:.2f} "
          f"(goal <= 2); they agree to {agree:.1e}")
    goal("fused right-hand side against one hand-written numba function", t_fused / t_hand, 2, faster=False)


def paper(repeat: int) -> None:
    bench_paper = _module("bench_paper")
    case = balsi.cases.paper()
    balsi.simulate(case, backend="compiled")  # compile or load once, outside the timing
    fused_run = bench_paper.hand_fused(case)
    (t_py, t_c, t_np), (r_py, r_c, _) = interleaved(
        [lambda: balsi.simulate(case, backend="python"), lambda: balsi.simulate(case, backend="compiled"),
         fused_run], repeat)
    d_event, d_theta = agreement(r_c, r_py)
    print("1. paper case, 20 s (best CPU time of", repeat, "runs)")
    print(f"   Python path {t_py * 1e3:8.1f} ms  ({r_py.stats['n_rhs']} right-hand sides)")
    print(f"   compiled    {t_c * 1e3:8.1f} ms  ({r_c.stats['n_rhs']} right-hand sides, {r_c.stats['n_steps']} steps)")
    print(f"   hand-fused numpy loop {t_np * 1e3:8.1f} ms")
    print(f"   compiled / Python: {t_py / t_c:.1f}x faster (goal >= 10); compiled / hand-fused numpy: "
          f"{t_np / t_c:.1f}x faster")
    print(f"   paths agree: event times {d_event:.1e} s, estimates {d_theta:.1e} relative")
    goal("paper, compiled against Python", t_py / t_c, 10)


class SegmentClock:
    """CPU time spent integrating between events (``EventLoop.segment``, both paths), the rest
    of a run being its events (the identifier's update problems) and its set-up."""

    def __init__(self) -> None:
        from balsi.hybrid.loop import EventLoop

        self.seconds = 0.0
        inner = EventLoop.segment

        def timed(loop, *args):  # type: ignore[no-untyped-def]
            t0 = time.process_time()
            try:
                return inner(loop, *args)
            finally:
                self.seconds += time.process_time() - t0

        self.patch = (EventLoop, inner, timed)

    def run(self, fn):  # type: ignore[no-untyped-def]
        """``fn()`` and the CPU seconds it spent in segments."""
        cls, inner, timed = self.patch
        self.seconds = 0.0
        cls.segment = timed
        try:
            out = fn()
        finally:
            cls.segment = inner
        return out, self.seconds


def ur5(repeat: int) -> None:
    case = load_scenario("ur5-payload").build()
    balsi.simulate(case, backend="compiled")  # compile or load once, outside the timing
    (t_py, t_c), (r_py, r_c) = interleaved(
        [lambda: balsi.simulate(case, backend="python"), lambda: balsi.simulate(case, backend="compiled")], repeat)
    d_event, d_theta = agreement(r_c, r_py)
    clock = SegmentClock()  # apart from the timing above: the split, from one more run of each
    s_py = min(clock.run(lambda: balsi.simulate(case, backend="python"))[1] for _ in range(2))
    s_c = min(clock.run(lambda: balsi.simulate(case, backend="compiled"))[1] for _ in range(2))
    print(f"5. ur5-payload case, {case.horizon:g} s, six joints (best CPU time of", repeat, "runs)")
    print(f"   Python path {t_py * 1e3:8.1f} ms  ({r_py.stats['n_rhs']} right-hand sides; integrating between "
          f"events {s_py * 1e3:.1f} ms)")
    print(f"   compiled    {t_c * 1e3:8.1f} ms  ({r_c.stats['n_rhs']} right-hand sides, {r_c.stats['n_steps']} steps; "
          f"integrating between events {s_c * 1e3:.1f} ms)")
    print(f"   compiled / Python: {t_py / t_c:.1f}x faster (goal >= 10); between events alone {s_py / s_c:.1f}x; "
          f"the rest of a run (events, their update problems, set-up) Python {(t_py - s_py) * 1e3:.1f} ms, "
          f"compiled {(t_c - s_c) * 1e3:.1f} ms")
    print(f"   {len(r_c.events)} events; paths agree: event times {d_event:.1e} s, estimates {d_theta:.1e} relative")
    goal("ur5-payload, compiled against Python", t_py / t_c, 10)


def cs_fmu(horizon: float, repeat: int) -> None:
    c_host = _module("c_host")
    step = 1e-3
    scenario = load_scenario("paper-fmu").replace(
        {"plant.interface": "cs", "plant.step": step, "simulation.horizon": horizon})
    case = scenario.build()
    short = scenario.replace("simulation.horizon", 10 * step).build()  # ten points: a run's fixed cost
    balsi.simulate(short, backend="compiled")  # compile or load
    host = c_host.build_host()
    t_c, t_host, t_fixed = math.inf, math.inf, math.inf
    with tempfile.TemporaryDirectory(prefix="balsi-bench-") as tmp:
        plant, controller = c_host.paper_fmus(tmp)
        for _ in range(repeat):  # interleaved, so a change of the machine's load hits both alike
            t, r_c = best_cpu(lambda: balsi.simulate(case, backend="compiled"), 1)
            t_c = min(t_c, t)
            run = c_host.run_c_host(plant, controller, step, horizon, {"arm": c_host.PAPER_START}, host=host)
            t_host = min(t_host, run["loop_cpu_seconds"])
            t_fixed = min(t_fixed, best_cpu(lambda: balsi.simulate(short, backend="compiled"), 1)[0])
    t_py, r_py = best_cpu(lambda: balsi.simulate(case, backend="python"), 1)
    same = [e.name for e in r_c.events] == [e.name for e in r_py.events]
    print(f"3. paper case with a co-simulation plant FMU, h = {step:g}, {horizon:g} s")
    print(f"   Python path {t_py:8.3f} s   compiled {t_c:8.3f} s   C host (plant + controller FMU) {t_host:8.4f} s")
    print(f"   compiled / Python: {t_py / t_c:.1f}x faster; compiled / C host: {t_c / t_host:.1f}x slower "
          f"(goal <= 3); same event sequence on both paths: {same}")
    goal("co-simulation paper case, compiled against the C host", t_c / t_host, 3, faster=False)
    points = horizon / step
    print(f"   per communication point: compiled {t_c / points * 1e6:.1f} us "
          f"({r_c.stats['n_steps'] / points:.1f} integrator steps), C host {t_host / points * 1e6:.1f} us; "
          f"a compiled run's fixed cost (set-up, a run of ten points) {t_fixed * 1e3:.1f} ms, the points "
          f"beyond it {(t_c - t_fixed) / (points - 10) * 1e6:.1f} us each")


def sweep(n_runs: int) -> None:
    from balsi.analysis import RunSpec
    from balsi.analysis.study import ScenarioTask

    base = load_scenario("paper")
    case = base.build()
    truth = dict(zip(case.theta_names, case.theta_true))
    specs = []
    for r in range(n_runs):  # the batch of bench_sweep.py: guesses at U[0.3, 1] times the truth
        factors = 0.3 + 0.7 * np.random.default_rng([1, r]).random(4)
        guess = {p: float(f * truth[p]) for p, f in zip(("a1", "a2", "a3", "a4"), factors)}
        specs.append(RunSpec(r, (("identifier.theta_hat0", guess),)))
    backends = ("python", "compiled")
    tasks = {b: ScenarioTask.of(base.replace("simulation.backend", b), ["identifier.theta_hat0"]) for b in backends}
    for task in tasks.values():
        task(specs[0])  # parse, compile or load: outside the timing
    times = dict.fromkeys(backends, 0.0)
    rows: dict[str, list] = {b: [] for b in backends}
    for spec in specs:  # interleaved run by run, so a change of the machine's load hits both alike
        for b in backends:
            t0 = time.process_time()
            rows[b].append(tasks[b](spec))
            times[b] += time.process_time() - t0
    finals = {b: np.array([[r.get(f"theta_{p}", np.nan) for p in ("a1", "a2", "a3", "a4")] for r in rows[b]])
              for b in backends}
    for b in backends:
        failed = sum(r["status"] != "ok" for r in rows[b])
        print(f"   {b:9s} {n_runs} runs in {times[b]:7.2f} s CPU ({failed} failed)")
    diff = float(np.nanmax(np.abs(finals["python"] - finals["compiled"])))
    print(f"4. sweep of {n_runs} paper runs: compiled {times['python'] / times['compiled']:.1f}x faster (goal >= 5); "
          f"final estimates agree to {diff:.1e}")
    goal(f"sweep of {n_runs} paper runs, compiled against Python", times["python"] / times["compiled"], 5)


def compile_time() -> None:
    script = ("import time, balsi; from balsi.scenario import load_scenario\n"
              "case = load_scenario('paper').build(); t = time.perf_counter()\n"
              "balsi.simulate(case, backend='compiled'); print(time.perf_counter() - t)\n")
    with tempfile.TemporaryDirectory(prefix="balsi-cache-") as cache:
        env = {**os.environ, "BALSI_CACHE_DIR": cache}
        first, second = (float(subprocess.run([sys.executable, "-c", script], env=env, capture_output=True,
                                              text=True, check=True).stdout.split()[-1]) for _ in range(2))
    print("6. first compiled paper run in a fresh process (includes the run itself)")
    print(f"   empty cache (numba compiles the fused diagram): {first:6.2f} s")
    print(f"   second process, same cache (numba loads it):    {second:6.2f} s")


#: The legs, in the order they run.
LEGS = ("paper", "per-call", "cs", "sweep", "ur5", "compile")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=7)
    parser.add_argument("--sweep-runs", type=int, default=200)
    parser.add_argument("--cs-horizon", type=float, default=20.0)
    parser.add_argument("--quick", action="store_true", help="short sweep and co-simulation horizon")
    parser.add_argument("--legs", default=",".join(LEGS), help="the legs to run, comma-separated (default all)")
    args = parser.parse_args()
    if args.quick:
        args.sweep_runs, args.cs_horizon, args.repeat = 20, 2.0, 3
    legs = args.legs.split(",")
    unknown = sorted(set(legs) - set(LEGS))
    if unknown:
        parser.error(f"--legs: expected names among {', '.join(LEGS)}, got {', '.join(unknown)}")
    runs = {"paper": lambda: paper(args.repeat), "per-call": lambda: per_call(12 * args.repeat),
            "cs": lambda: cs_fmu(args.cs_horizon, args.repeat), "sweep": lambda: sweep(args.sweep_runs),
            "ur5": lambda: ur5(args.repeat), "compile": compile_time}
    for leg in LEGS:
        if leg in legs:
            runs[leg]()
    print("Goals (measured in this run):")
    for what, value, target, met in GOALS:
        print(f"   {'met    ' if met else 'NOT MET'} {what}: {value} (goal {target})")


if __name__ == "__main__":
    main()
