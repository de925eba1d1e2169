"""How to state a model's mathematics once: the candidates, measured in one run.

    python benchmarks/bench_equations.py [--repeat N] [--calls N]

For the two-link arm's momentum equation W = [[Y_M, 0], [−Y_CG, τ]] (the identifier's hot
path) and its mass-and-bias (the plant's and controller's), called from Python:

(a) the scalar-subset function of :mod:`balsi.models.two_link_equations`, interpreted (what
    the Python path runs), and the same function under numba called from Python;
(b) the same expressions derived symbolically with sympy and printed by ``lambdify`` (math
    module), plus the cost of importing sympy and deriving them, which a user would pay;
(c) a data-driven engine: W = T · f(q, q̇, τ), a fixed table T times a feature vector (the
    form a generic C engine driven by tables would take), evaluated with numpy.

Also the one-off costs: importing numba, and compiling the function on a cold cache (in a
fresh process with an empty cache folder). CPU times, best of --repeat; ratios against (a).
"""

from __future__ import annotations

import argparse
import math
import os
import subprocess
import sys
import tempfile
import textwrap
import time

import numpy as np

from balsi.models import TwoLinkArm
from balsi.models import two_link_equations as eq


def best_time(fn, repeat, calls):
    best = math.inf
    for _ in range(repeat):
        t0 = time.process_time()
        for _ in range(calls):
            fn()
        best = min(best, (time.process_time() - t0) / calls)
    return best


def in_fresh_process(code: str) -> float:
    """CPU seconds of ``code`` in a new interpreter with an empty numba cache."""
    with tempfile.TemporaryDirectory() as tmp:
        env = dict(os.environ, NUMBA_CACHE_DIR=tmp, BALSI_CACHE_DIR=tmp)
        script = textwrap.dedent(f"""
            import time
            t0 = time.process_time()
            {code}
            print(time.process_time() - t0)
        """)
        out = subprocess.run([sys.executable, "-c", script], env=env, check=True, capture_output=True, text=True)
    return float(out.stdout.split()[-1])


def sympy_momentum():
    """Candidate (b): derive the arm's momentum equation with sympy, print it as a function."""
    import sympy as sp

    q1, q2, w1, w2, t1, t2, sg = sp.symbols("q1 q2 w1 w2 t1 t2 sg")
    c2, s2 = sp.cos(q2), sp.sin(q2)
    r, w = 2 * w1 + w2, w1 * (w1 + w2)
    g1, gc, gs = sg * sp.cos(q1), sg * sp.cos(q1 + q2), sg * sp.sin(q1 + q2)
    W = sp.Matrix([
        [w1, w2, c2 * r, s2 * r, 0, 0, 0, 0],
        [0, w1 + w2, c2 * w1, s2 * w1, 0, 0, 0, 0],
        [0, 0, 0, 0, g1, gc, gs, t1],
        [0, 0, s2 * w, -c2 * w, 0, gc, gs, t2],
    ])
    return sp.lambdify((q1, q2, w1, w2, t1, t2, sg), W, modules=["math", "numpy"])


def table_engine():
    """Candidate (c): W = T f, f = [w1, w2, c2 r, s2 r, w1 + w2, c2 w1, s2 w1, σ cos q1, σ c12, σ s12, τ1, τ2,
    s2 w, −c2 w]."""
    T = np.zeros((32, 14))
    for (i, j), k in {(0, 0): 0, (0, 1): 1, (0, 2): 2, (0, 3): 3, (1, 1): 4, (1, 2): 5, (1, 3): 6, (2, 4): 7,
                      (2, 5): 8, (2, 6): 9, (2, 7): 10, (3, 2): 12, (3, 3): 13, (3, 5): 8, (3, 6): 9,
                      (3, 7): 11}.items():
        T[8 * i + j, k] = 1.0

    def momentum(q, qd, tau, sg):
        q1, q2 = q
        w1, w2 = qd
        c2, s2 = math.cos(q2), math.sin(q2)
        r, w = 2.0 * w1 + w2, w1 * (w1 + w2)
        f = np.array((w1, w2, c2 * r, s2 * r, w1 + w2, c2 * w1, s2 * w1, sg * math.cos(q1), sg * math.cos(q1 + q2),
                      sg * math.sin(q1 + q2), tau[0], tau[1], s2 * w, -c2 * w))
        return (T @ f).reshape(4, 8)

    return momentum


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=5)
    parser.add_argument("--calls", type=int, default=20000)
    args = parser.parse_args()
    arm = TwoLinkArm()
    rng = np.random.default_rng(0)
    q, qd, tau = rng.normal(size=2), rng.normal(size=2), rng.normal(size=2)
    theta, c = arm.base_parameters(), arm.constants()
    from balsi.models.kernels import two_link_mass_and_bias, two_link_momentum_equation

    W, M, b = np.zeros((4, 8)), np.zeros((2, 2)), np.zeros(2)
    ca = np.array(c)
    two_link_momentum_equation(q, qd, tau, ca, W), two_link_mass_and_bias(q, qd, theta, ca, M, b)  # compile
    t0 = time.process_time()
    lam = sympy_momentum()
    derive = time.process_time() - t0
    engine = table_engine()
    for other in (lam(*q, *qd, *tau, c[0]), engine(q, qd, tau, c[0])):
        ref = np.zeros((4, 8))
        eq.momentum_equation(q.tolist(), qd.tolist(), tau.tolist(), c, ref)
        assert np.allclose(np.asarray(other, float), ref, rtol=1e-14, atol=1e-14)
    py = lambda: eq.momentum_equation(q.tolist(), qd.tolist(), tau.tolist(), c, np.zeros((4, 8)))  # noqa: E731
    rows = [
        ("(a) subset, interpreted", py),
        ("(a) subset, numba from Python", lambda: two_link_momentum_equation(q, qd, tau, ca, np.empty((4, 8)))),
        ("(b) sympy lambdify", lambda: np.asarray(lam(*q.tolist(), *qd.tolist(), *tau.tolist(), c[0]), float)),
        ("(c) table engine (numpy)", lambda: engine(q.tolist(), qd.tolist(), tau.tolist(), c[0])),
        ("the model's method arm._momentum_equation", lambda: arm._momentum_equation(q, qd, tau)),
        ("mass_and_bias: arm._mass_and_bias", lambda: arm._mass_and_bias(q, qd, theta)),
        ("plant hot path: arm._state_derivative", lambda: arm._state_derivative(np.r_[q, qd], tau, theta)),
    ]
    base = best_time(py, args.repeat, args.calls)
    print(f"{'momentum equation, called from Python':44s} {'us/call':>8s} {'/ (a)':>6s}")
    for label, fn in rows:
        t = best_time(fn, args.repeat, args.calls)
        print(f"{label:44s} {1e6 * t:8.3f} {t / base:6.2f}")
    print("\none-off costs (CPU s, fresh process, empty cache)")
    print(f"  import sympy                     {in_fresh_process('import sympy'):7.2f}")
    print(f"  sympy: import + derive + lambdify W {derive:4.2f}  (in this process)")
    print(f"  import numba                     {in_fresh_process('import numba'):7.2f}")
    print(f"  import balsi.models (no numba)   {in_fresh_process('import balsi.models'):7.2f}")
    compile_code = ("import numpy as np; from balsi.models.kernels import two_link_momentum_equation as f; "
                    "f(np.zeros(2), np.zeros(2), np.zeros(2), np.ones(1), np.empty((4, 8)))")
    print(f"  numba: import + compile W kernel {in_fresh_process(compile_code):7.2f}")
    c_code = ("from balsi.core.equations import parse_all; from balsi.core.equations_c import c_source; "
              "from balsi.models import two_link_equations as e; c_source(parse_all(e.FUNCTIONS), 'x_')")
    print(f"  translate the arm's equations to C {in_fresh_process(c_code):5.2f}")


if __name__ == "__main__":
    main()
