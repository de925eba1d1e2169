"""The benchmark's hand-fused implementation of the paper loop agrees with balsi.

The hand-fused loop (benchmarks/bench_paper.py) writes plant, controller and moment
filter as one numpy function and handles the events with scipy's solve_ivp: an
independent implementation of the same closed loop.
"""

import importlib.util
from pathlib import Path

import numpy as np

import balsi
from balsi.cases import paper


def test_hand_fused_paper_loop_reproduces_balsi():
    path = Path(__file__).resolve().parents[2] / "benchmarks" / "bench_paper.py"
    spec = importlib.util.spec_from_file_location("bench_paper", path)
    bench = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(bench)
    case = paper(horizon=12.0)
    res = balsi.simulate(case)
    t, y = bench.hand_fused(case)()
    for k, name in enumerate(["q1", "q2", "qd1", "qd2"]):
        np.testing.assert_allclose(
            np.interp(case.t_eval, t, y[k]), np.interp(case.t_eval, res.t, res.output(name)), atol=1e-6
        )
    nc = case.blocks["identifier"].moments.size
    np.testing.assert_allclose(y[4 + nc : 4 + nc + 7, -1], res.x[4 + nc : 4 + nc + 7, -1], rtol=1e-9, atol=1e-9)
