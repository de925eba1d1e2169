"""Benchmark of RigidBodyModel's compiled kernels against its Python methods; prints ratios from one run.

    python benchmarks/bench_rigid_body_kernels.py [--repeat N] [--calls N]

For each robot (the shipped two_link_planar, three_link_spatial and ur5_like, ur5_like with
a payload, and example-robot-data's UR5 and Panda when installed), at the same random
states:

- ``python``: ``_mass_and_bias`` + ``_momentum_equation`` of :class:`RigidBodyModel` (the
  methods the plant, controller and identifier call; pinocchio regressors per call);
- ``kernel``: :func:`~balsi.models.rigid_body_kernels.mass_and_bias` +
  :func:`~balsi.models.rigid_body_kernels.momentum_equation` called from Python (numba's
  dispatch included);
- ``in numba``: the same two kernels called from a compiled loop, as the compiled
  simulator calls them (no Python in between);
- the plant: ``_forward_dynamics`` at the true θ (pinocchio's aba) against the kernel's
  M(q, θ) q̈ = τ − b solved in numba;
- the Slotine–Li regressor Y(q, q̇, v, a): :func:`balsi.control.inverse_dynamics_regressor`
  of the model against :func:`~balsi.models.rigid_body_kernels.regressor` in numba.

Ratios are of CPU times measured back to back in this process (best of --repeat batches);
absolute times are printed for context only: the machine is shared.
"""

from __future__ import annotations

import argparse
import math
import time

import numba
import numpy as np

from balsi.control import inverse_dynamics_regressor
from balsi.core.errors import MissingDependencyError
from balsi.models import robots
from balsi.models.rigid_body_kernels import mass_and_bias, momentum_equation, regressor


# Not cached: numba's cache of a caller does not notice a changed callee in another module.
@numba.njit
def _kernel_loop(Q, QD, TAU, theta, c, M, b, W):
    for k in range(Q.shape[0]):
        mass_and_bias(Q[k], QD[k], theta, c, M, b)
        momentum_equation(Q[k], QD[k], TAU[k], c, W)


@numba.njit
def _plant_loop(Q, QD, TAU, theta, c, M, b, out):
    for k in range(Q.shape[0]):
        mass_and_bias(Q[k], QD[k], theta, c, M, b)
        out[k] = np.linalg.solve(M, TAU[k] - b)


@numba.njit
def _regressor_loop(Q, QD, V, A, c, Y):
    for k in range(Q.shape[0]):
        regressor(Q[k], QD[k], V[k], A[k], c, Y)


def best_time(fn, repeat):
    """Best CPU time of ``repeat`` calls of ``fn`` (CPU time: the machine is shared)."""
    best = math.inf
    for _ in range(repeat):
        t0 = time.process_time()
        fn()
        best = min(best, time.process_time() - t0)
    return best


def robots_to_measure():
    g = (0.0, 0.0, -9.81)
    out = {
        "two_link_planar": robots.load_robot("two_link_planar", gravity=(0.0, 9.81, 0.0)),
        "three_link_spatial": robots.load_robot("three_link_spatial", gravity=g),
        "ur5_like": robots.load_robot("ur5_like", gravity=g),
        "ur5_like+payload": robots.load_robot("ur5_like", gravity=g).with_payload(
            "tool0", 2.0, [0.0, 0.0, 0.05], [0.004, 0.004, 0.002]
        ),
    }
    for name in ("ur5", "panda"):
        try:
            out[name] = robots.load_robot(name, gravity=g)
        except MissingDependencyError:
            print(f"({name}: example-robot-data is not installed, skipped)")
    return out


def measure(model, calls, repeat):
    n, p = model.n_dof, model.n_params
    rng = np.random.default_rng(0)
    Q = rng.uniform(-math.pi, math.pi, (calls, n))
    QD = rng.standard_normal((calls, n))
    TAU = rng.standard_normal((calls, n))
    theta = model.base_parameters()
    kernel = model.model_kernel()
    c = kernel.constants
    M, b, W = np.empty((n, n)), np.empty(n), np.empty((2 * n, p + 1))
    out = np.empty((calls, n))

    def python():
        for k in range(calls):
            model._mass_and_bias(Q[k], QD[k], theta)
            model._momentum_equation(Q[k], QD[k], TAU[k])

    def from_python():
        for k in range(calls):
            mass_and_bias(Q[k], QD[k], theta, c, M, b)
            momentum_equation(Q[k], QD[k], TAU[k], c, W)

    def python_plant():
        for k in range(calls):
            model._forward_dynamics(Q[k], QD[k], TAU[k], theta)

    Y_python = inverse_dynamics_regressor(model)
    Y = np.empty((n, p))

    def python_regressor():
        for k in range(calls):
            Y_python(Q[k], QD[k], QD[k], TAU[k])

    _kernel_loop(Q[:1], QD[:1], TAU[:1], theta, c, M, b, W)  # compile or load from the cache
    _plant_loop(Q[:1], QD[:1], TAU[:1], theta, c, M, b, out)
    _regressor_loop(Q[:1], QD[:1], QD[:1], TAU[:1], c, Y)
    # The same numbers first: the kernels must agree with the Python methods they replace.
    python_plant_out = np.array([model._forward_dynamics(Q[k], QD[k], TAU[k], theta) for k in range(calls)])
    _plant_loop(Q, QD, TAU, theta, c, M, b, out)
    agree = float(np.abs(out - python_plant_out).max())
    t = {
        "python": best_time(python, repeat),
        "kernel": best_time(from_python, repeat),
        "numba": best_time(lambda: _kernel_loop(Q, QD, TAU, theta, c, M, b, W), repeat),
        "aba": best_time(python_plant, repeat),
        "plant": best_time(lambda: _plant_loop(Q, QD, TAU, theta, c, M, b, out), repeat),
        "Y python": best_time(python_regressor, max(1, repeat // 2)),
        "Y numba": best_time(lambda: _regressor_loop(Q, QD, QD, TAU, c, Y), repeat),
    }
    return {k: v / calls for k, v in t.items()}, agree


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=5, help="batches per measurement (best is kept)")
    parser.add_argument("--calls", type=int, default=300, help="states per batch")
    args = parser.parse_args()
    header = (
        f"{'robot':20s} {'n':>2s} {'p':>3s} {'python µs':>10s} {'kernel µs':>10s} {'numba µs':>9s} "
        f"{'py/kernel':>9s} {'py/numba':>9s} {'aba µs':>8s} {'plant µs':>9s} {'aba/plant':>9s} {'|Δq̈|':>8s} "
        f"{'Y py µs':>8s} {'Y nb µs':>8s} {'Y ratio':>8s}"
    )
    print(header)
    for name, model in robots_to_measure().items():
        t, agree = measure(model, args.calls, args.repeat)
        us = {k: 1e6 * v for k, v in t.items()}
        print(
            f"{name:20s} {model.n_dof:2d} {model.n_params:3d} {us['python']:10.1f} {us['kernel']:10.2f} "
            f"{us['numba']:9.2f} {t['python'] / t['kernel']:9.0f} {t['python'] / t['numba']:9.0f} "
            f"{us['aba']:8.1f} {us['plant']:9.2f} {t['aba'] / t['plant']:9.1f} {agree:8.1e} "
            f"{us['Y python']:8.1f} {us['Y numba']:8.2f} {t['Y python'] / t['Y numba']:8.0f}"
        )


if __name__ == "__main__":
    main()
