"""Benchmark of the hybrid simulator on the paper scenario; prints ratios measured in one run.

    python benchmarks/bench_paper.py [--repeat N]

1. balsi.simulate on the paper case over a hand-fused numpy right-hand side (plant,
   controller and moment filter in one function; the same events, update law, solver,
   per-state tolerances and output grid, with scipy's solve_ivp and terminal events, which
   reads the state at a trigger from the dense output where balsi steps to it).
2. python-control's input_output_response over balsi, on the same diagram with θ̂ held
   fixed and no events (the identifier's moments are still integrated).
3. Cost against the horizon (20 s against 200 s) and the peak memory beyond the stored output.

Ratios are of CPU times measured back to back in this process (best of --repeat runs);
absolute times are printed for context only: the machine is shared.
"""

from __future__ import annotations

import argparse
import math
import time
import tracemalloc

import control as ct
import numpy as np
from scipy.integrate import solve_ivp

import balsi
from balsi.cases import paper
from balsi.hybrid import SimulationOptions
from balsi.hybrid.routing import FlatDiagram
from balsi.hybrid.tolerances import state_tolerances
from balsi.identify import BaLSIIdentifier


def best_time(fn, repeat):
    """Best CPU time of ``repeat`` runs: CPU time, not wall time, because the machine is
    shared and waiting for a core is not the code's cost."""
    best = math.inf
    out = None
    for _ in range(repeat):
        t0 = time.process_time()
        out = fn()
        best = min(best, time.process_time() - t0)
    return best, out


# -- the hand-fused reference -------------------------------------------------------


def hand_fused(case):
    """The paper loop written as one numpy function, with the same events and update law."""
    arm = case.meta["model"]
    ident: BaLSIIdentifier = case.blocks["identifier"]
    true = arm.base_parameters()
    ctrl = case.blocks["controller"]
    K1, K2 = ctrl.position_gain, ctrl.velocity_gain
    qdes = case.meta["q_des"]
    T = case.meta["period"]
    sg = arm.gravity_sign
    mom = ident.moments
    nc = mom.size
    TH = slice(nc, nc + 7)
    iu = np.triu_indices(5)
    pw, vw = 1.0, 2.5
    off = 4  # plant states first
    # The tolerances balsi's Python path integrates each state to (the moments tighter).
    rtol, atol = state_tolerances(FlatDiagram(case.system), SimulationOptions.from_dict(dict(case.solver)))

    def rhs(t, x):
        q1, q2, w1, w2 = x[0], x[1], x[2], x[3]
        z = x[off:]
        a1, a2, a3, a4, b1, b2c, b2s = z[TH]
        c1, c2, s2 = math.cos(q1), math.cos(q2), math.sin(q2)
        c12, s12 = math.cos(q1 + q2), math.sin(q1 + q2)
        e1 = np.array([q1 - qdes[0], q2 - qdes[1]])
        e2 = np.array([w1, w2])
        v = -K1 @ e1 - K2 @ e2
        k, h = a3 * c2 + a4 * s2, a3 * s2 - a4 * c2
        g2 = b2c * c12 + b2s * s12
        tau = np.array([[a1 + 2 * k, a2 + k], [a2 + k, a2]]) @ v + np.array(
            [-h * w2 * (2 * w1 + w2) + sg * (b1 * c1 + g2), h * w1 * w1 + sg * g2])
        A1, A2, A3, A4, B1, B2C, B2S = true
        K, H = A3 * c2 + A4 * s2, A3 * s2 - A4 * c2
        G2 = B2C * c12 + B2S * s12
        M = np.array([[A1 + 2 * K, A2 + K], [A2 + K, A2]])
        r = tau - np.array([-H * w2 * (2 * w1 + w2) + sg * (B1 * c1 + G2), H * w1 * w1 + sg * G2])
        qdd = np.linalg.solve(M, r)
        # momentum form, unknowns a1..a4; gravity known: P' = ∫(τ − G(q)).
        # Ψ = [Φ | P]: algebraic part [Y_M | 0], integrand [−Y_CG | τ − G].
        w = w1 * (w1 + w2)
        alg = np.array([[w1, w2, c2 * (2 * w1 + w2), s2 * (2 * w1 + w2), 0.0],
                        [0.0, w1 + w2, c2 * w1, s2 * w1, 0.0]])
        integrand = np.array([[0.0, 0.0, 0.0, 0.0, tau[0] - sg * (b1 * c1 + g2)],
                              [0.0, 0.0, s2 * w, -c2 * w, tau[1] - sg * g2]])
        dev = alg + z[mom.i_int].reshape(2, 5)
        dz = np.zeros(z.size)
        dz[mom.i_int] = integrand.ravel()
        dz[mom.i_sum] = dev.ravel()
        dz[mom.i_gram] = (dev.T @ dev)[iu]
        return np.concatenate([[w1, w2], qdd, dz])

    def lyap(x):
        e = np.array([x[0] - qdes[0], x[1] - qdes[1], x[2], x[3]])
        return 0.5 * (pw * (e[:2] @ e[:2]) + vw * (e[2:] @ e[2:])), e

    def run():
        x = case.x0.copy()
        t0 = 0.0
        z = x[off:]
        V0, e0 = lyap(x)
        z[nc + 7] = V0 + 0.8 * (e0 @ e0)
        t, tau_i = 0.0, 0.0
        ts, ys = [np.array([0.0])], [x[:, None].copy()]
        t_eval = case.t_eval
        while t < case.horizon:
            t_end = min(case.horizon, tau_i + T)
            thr = x[off + nc + 7]

            def trig(tt, xx, thr=thr):
                return lyap(xx)[0] - thr

            trig.terminal, trig.direction = True, 1
            grid = np.unique(np.r_[t_eval[(t_eval > t) & (t_eval < t_end)], t_end])
            sol = solve_ivp(rhs, (t, t_end), x, method="DOP853", rtol=rtol, atol=atol, t_eval=grid, events=trig)
            ts.append(sol.t)
            ys.append(sol.y)
            if sol.status == 1:
                t, x = sol.t_events[0][0], sol.y_events[0][0].copy()
            else:
                t, x = t_end, sol.y[:, -1].copy()
            if t >= case.horizon:
                break
            # the update at the event: closed form (Θ = R⁴), recentring, new threshold
            z = x[off:]
            L = t - t0
            G, Z = mom.gram(z, L)
            res = ident.solver.solve(G, Z, z[TH])
            z[TH] = res.theta
            V, e = lyap(x)
            z[nc + 7] = V + 0.8 * (e @ e)
            mom.recentre(z, L)
            tau_i = t
        return np.concatenate(ts), np.hstack(ys)

    return run


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--repeat", type=int, default=5, help="runs of each variant; the best is used")
    args = parser.parse_args()
    rep = args.repeat

    case = paper()
    fused = hand_fused(case)
    t_balsi, res = best_time(lambda: balsi.simulate(case), rep)
    t_fused, (tf, yf) = best_time(fused, rep)
    # both see the same trajectory (a sanity check, not a benchmark)
    q_balsi = np.interp(case.t_eval, res.t, res.output("q1"))
    q_fused = np.interp(case.t_eval, tf, yf[0])
    assert np.max(np.abs(q_balsi - q_fused)) < 1e-6, "the hand-fused loop does not reproduce balsi's"

    # python-control on the same diagram, θ̂ fixed: the identifier without events.
    frozen = paper(period=None)
    frozen_ident = frozen.blocks["identifier"]
    frozen_sys = ct.interconnect(
        [frozen.blocks["plant"], frozen.blocks["reference"], frozen.blocks["controller"],
         BaLSIIdentifier(frozen_ident.regression, frozen_ident.theta0, unknown=frozen_ident.unknown,
                         trigger=False, period=None, name="identifier")],
        inputs=[], outputs=list(frozen.system.output_labels), check_unused=False,
    )
    x0 = balsi.initial_state(frozen_sys, {frozen.blocks["plant"].name: case.x0[:4]})
    T = case.t_eval
    # python-control integrates the same state vector, at the tolerances balsi gives each state.
    rtol, atol = state_tolerances(FlatDiagram(frozen_sys), SimulationOptions())
    t_pc, _ = best_time(
        lambda: ct.input_output_response(
            frozen_sys, T, 0, x0, solve_ivp_method="DOP853", solve_ivp_kwargs={"rtol": rtol, "atol": atol}
        ),
        max(1, rep // 2),
    )
    t_ours_frozen, _ = best_time(lambda: balsi.simulate(frozen_sys, x0, case.horizon, t_eval=T), rep)

    # horizon scaling and memory
    long_case = paper(horizon=200.0)
    t_long, res_long = best_time(lambda: balsi.simulate(long_case), max(1, rep // 2))

    def peak(c):
        tracemalloc.start()
        r = balsi.simulate(c)
        _, top = tracemalloc.get_traced_memory()
        tracemalloc.stop()
        return top, r.x.nbytes + r.y.nbytes + r.t.nbytes

    peak20, out20 = peak(case)
    peak200, out200 = peak(long_case)

    print("balsi paper-scenario benchmark (ratios measured in this run)")
    print(f"  balsi.simulate, paper case (20 s, 4 events):        {t_balsi * 1e3:8.1f} ms")
    print(f"  hand-fused numpy RHS, same solver/events/grid:      {t_fused * 1e3:8.1f} ms")
    print(f"  -> balsi / hand-fused                                = {t_balsi / t_fused:5.2f}   (target <= 1.5)")
    print(f"  python-control input_output_response, θ̂ fixed:     {t_pc * 1e3:8.1f} ms")
    print(f"  balsi.simulate, same diagram, θ̂ fixed:             {t_ours_frozen * 1e3:8.1f} ms")
    print(f"  -> input_output_response / balsi                     = {t_pc / t_ours_frozen:5.1f}   (target >= 5)")
    print(f"  200 s horizon: {t_long * 1e3:8.1f} ms -> time(200 s) / time(20 s) = {t_long / t_balsi:5.1f}"
          "   (linear: about 10)")
    print(f"  steps 20 s / 200 s: {res.stats['n_steps']} / {res_long.stats['n_steps']}")
    print(f"  peak memory beyond the stored output: 20 s {(peak20 - out20) / 1e6:6.2f} MB, "
          f"200 s {(peak200 - out200) / 1e6:6.2f} MB (stored output {out20 / 1e6:.2f} / {out200 / 1e6:.2f} MB)")


if __name__ == "__main__":
    main()
