"""What the Coulomb term's v_c costs the explicit solver near q̇ ≈ 0, measured in one run.

    python benchmarks/bench_coulomb_velocity.py [VC ...]

The paper scenario (DOP853, rtol 1e-9, the Python path) with viscous and Coulomb friction and
armature on both joints, for each v_c of s(v) = tanh(v / v_c):

1. identified: the friction is among the unknowns (guess 0); once identified, the
   certainty-equivalence law cancels it and the solver no longer sees its slope;
2. not compensated: the same plant with θ̂ = θ̂0 throughout (friction guessed 0, no
   identifier): the arm comes to rest and the Coulomb slope f_c / v_c at q̇ ≈ 0 bounds the
   explicit solver's step.

Printed: accepted steps over the first 20 s, and steps per simulated second over
[20 s, 40 s] (the difference of a 40 s and a 20 s run), with the rate |q̇| at 40 s.
Step counts, not times: they do not depend on the machine.
"""

from __future__ import annotations

import sys

import numpy as np

import balsi

FRICTION = {"joint1": {"viscous": 0.3, "coulomb": 0.2}, "joint2": {"viscous": 0.1, "coulomb": 0.15}}
ARMATURE = {"joint1": 0.05, "joint2": 0.02}
EXTRA = ["joint2_ia", "joint1_fv", "joint2_fv", "joint1_fc", "joint2_fc"]


def steps(vc: float, horizon: float, identify: bool) -> tuple[int, float]:
    """Accepted steps and the final max |q̇| of one run."""
    sc = balsi.load_scenario("paper").replace({
        "plant.friction": FRICTION, "plant.armature": ARMATURE, "plant.coulomb_velocity": vc,
        "simulation.horizon": horizon, "identifier.unknown": ["a1", "a2", "a3", "a4", *EXTRA],
        **{f"identifier.theta_hat0.{n}": 0.0 for n in EXTRA},
    })
    res = balsi.simulate(sc.build(identify=identify))
    return int(res.stats["n_steps"]), float(np.abs(res.x[2:4, -1]).max())


def main(argv: list[str]) -> None:
    values = [float(v) for v in argv] or [0.1, 0.03, 0.01, 0.003, 0.001, 1e-4]
    print(f"{'v_c':>8} | identified: steps 0-20 s | not compensated: steps 0-20 s, steps/s 20-40 s, |qd|(40 s)")
    for vc in values:
        ident, _ = steps(vc, 20.0, True)
        short, _ = steps(vc, 20.0, False)
        long, rate = steps(vc, 40.0, False)
        print(f"{vc:8.0e} | {ident:25d} | {short:14d} {(long - short) / 20.0:16.1f} {rate:10.1e}", flush=True)


if __name__ == "__main__":
    main(sys.argv[1:])
