"""Benchmark of URDF robots in the loop; prints ratios to the native two-link model, measured in one run.

    python benchmarks/bench_robots.py [--repeat N] [--horizon T]

For each robot — the native :class:`~balsi.models.TwoLinkArm` (hand-written kernels), the
paper's arm loaded from its URDF, the three-joint spatial arm and the six-joint UR5-like
arm — the same closed loop is built: plant, constant set-point, certainty-equivalence
controller, BaLSI identifier with every base parameter unknown (exact update, closed form),
links 30 % lighter in the initial guess. Measured:

1. one right-hand side of the whole loop through the simulator's compiled diagram, and its
   three parts (plant forward dynamics, computed torque, the identifier's regressors);
2. a full ``balsi.simulate`` run over the horizon (DOP853, rtol 1e-9, atol 1e-11), with the
   number of right-hand-side evaluations (it differs between robots: a fair cost compares
   the per-evaluation times too).

Ratios are of CPU times measured back to back in this process (best of --repeat runs);
absolute times are printed for context only: the machine is shared.
"""

from __future__ import annotations

import argparse
import math
import time

import control as ct
import numpy as np

import balsi
from balsi.control import CertaintyEquivalenceController, ConstantReference
from balsi.hybrid.routing import FlatDiagram, initial_state
from balsi.identify import BaLSIIdentifier, MomentumRegression
from balsi.models import TwoLinkArm, robots


def best_time(fn, repeat, inner=1):
    """Best CPU time per call of ``repeat`` batches of ``inner`` calls (CPU time: the machine is shared)."""
    best = math.inf
    out = None
    for _ in range(repeat):
        t0 = time.process_time()
        for _ in range(inner):
            out = fn()
        best = min(best, (time.process_time() - t0) / inner)
    return best, out


def loop_for(model, q0, q_des):
    """The closed loop of the module docstring for ``model`` (true θ in the plant)."""
    if isinstance(model, TwoLinkArm):
        theta0 = model.base_parameters() * np.array([0.7, 0.7, 0.7, 0.7, 0.7, 0.7, 0.7])
    else:
        theta0 = model.standard_to_base(0.7 * model.standard_parameters())
    blocks = [
        model.plant(name="arm"),
        ConstantReference(q_des),
        CertaintyEquivalenceController(model),
        BaLSIIdentifier(MomentumRegression(model), theta0, period=5.0),
    ]
    sys = ct.interconnect(blocks, inputs=[], outputs=model.signals["e_q"], check_unused=False)
    x0 = initial_state(sys, {"arm": np.r_[q0, np.zeros(model.n_dof)]})
    return sys, x0, theta0


def robots_to_measure():
    g_paper = (0.0, 9.81, 0.0)  # the paper's eq. (45): gravity along +y
    return [
        ("two-link native", TwoLinkArm(), [0.0, math.pi / 6], [-math.pi / 2, 0.0]),
        ("two-link URDF", robots.load_robot("two_link_planar", gravity=g_paper),
         [0.0, math.pi / 6], [-math.pi / 2, 0.0]),
        ("3-joint URDF", robots.load_robot("three_link_spatial"), [0.2, -0.4, 0.05], [-0.5, 0.3, 0.15]),
        ("6-joint URDF", robots.load_robot("ur5_like"),
         [0.0, -1.2, 1.0, -0.5, 0.8, 0.3], [0.5, -0.8, 0.6, -1.0, 1.2, -0.4]),
    ]


def measure(label, model, q0, q_des, args):
    """One table row: the loop's right-hand side, its parts and the whole simulation, timed."""
    sys, x0, theta0 = loop_for(model, q0, q_des)
    diagram = FlatDiagram(sys)
    U = np.zeros(0)
    X = x0.copy()
    X[: 2 * model.n_dof] += 0.1  # away from the set-point
    n = model.n_dof
    q, qd, tau = X[:n], X[n : 2 * n] + 0.2, np.ones(n)
    th = np.asarray(theta0, dtype=float)
    t_rhs, _ = best_time(lambda: diagram.derivative(0.5, X, U), args.repeat, inner=300)
    t_plant, _ = best_time(
        lambda: model._state_derivative(np.r_[q, qd], tau, model.base_parameters()), args.repeat, 300
    )
    t_ctrl, _ = best_time(
        lambda: model._computed_torque(q.tolist(), qd.tolist(), tau.tolist(), th.tolist()), args.repeat, 300
    )
    t_reg, _ = best_time(lambda: model._momentum_equation(q, qd, tau), args.repeat, 300)
    t_run, res = best_time(
        lambda: balsi.simulate(sys, x0, args.horizon, method="DOP853", rtol=1e-9, atol=1e-11), args.repeat
    )
    return (label, n, model.n_params, t_rhs, t_plant, t_ctrl, t_reg, t_run, res.stats["n_rhs"])


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=3)
    parser.add_argument("--horizon", type=float, default=20.0)
    args = parser.parse_args(argv)

    rows = [measure(label, model, q0, q_des, args) for label, model, q0, q_des in robots_to_measure()]

    ref = rows[0]
    print(f"closed loop, every base parameter unknown, {args.horizon:g} s, best of {args.repeat} (CPU time)")
    print(f"{'robot':<16} {'n':>2} {'p':>3} {'rhs':>8} {'x':>6} {'plant':>6} {'ctrl':>6} {'regr':>6} "
          f"{'run [s]':>8} {'x':>6} {'n_rhs':>6} {'per rhs x':>9}")
    for label, n, p, t_rhs, t_plant, t_ctrl, t_reg, t_run, n_rhs in rows:
        print(
            f"{label:<16} {n:>2} {p:>3} {t_rhs * 1e6:>6.0f}us {t_rhs / ref[3]:>6.2f} {t_plant / ref[4]:>6.2f} "
            f"{t_ctrl / ref[5]:>6.2f} {t_reg / ref[6]:>6.2f} {t_run:>8.2f} {t_run / ref[7]:>6.2f} {n_rhs:>6} "
            f"{(t_run / n_rhs) / (ref[7] / ref[8]):>9.2f}"
        )
    print("x: ratio to the two-link native model (rhs: one loop right-hand side; plant, ctrl, regr: its parts;"
          " run: the whole simulation; per rhs: run time per right-hand-side evaluation).")


if __name__ == "__main__":
    main()
