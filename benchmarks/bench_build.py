"""Per-run setup cost of a sweep run (what runs in Python before and around the integration).

    python benchmarks/bench_build.py [--repeat 50]

1. Closing the paper case's loop: ``balsi.core.connect_by_name`` against
   ``control.interconnect`` (the same system; the ratio is of CPU times in this process).
2. ``Scenario.build()`` of the paper case, whole.
3. ``FlatDiagram`` of the paper case (built by every ``simulate`` call).
4. One identifier update of the paper case (window Gram matrix, update law, recentring),
   the reset that runs at every event.

Absolute times are printed for context only: the machine is shared.
"""

from __future__ import annotations

import argparse
import time
from collections.abc import Callable

import control as ct
import numpy as np

import balsi
from balsi.core import connect_by_name
from balsi.hybrid.routing import FlatDiagram
from balsi.scenario import load_scenario


def best(fn: Callable[[], object], repeat: int) -> float:
    """Best CPU time of ``repeat`` calls [s], after one warm-up call."""
    fn()
    times = []
    for _ in range(repeat):
        t0 = time.process_time()
        fn()
        times.append(time.process_time() - t0)
    return min(times)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=50)
    args = parser.parse_args()
    n = args.repeat

    scenario = load_scenario("paper").replace("simulation.backend", "compiled")
    case = scenario.build()
    blocks, outputs, name = case.system.syslist, case.system.output_labels, case.system.name
    t_ct = best(lambda: ct.interconnect(blocks, inputs=[], outputs=outputs, name=name, check_unused=False), n)
    t_own = best(lambda: connect_by_name(blocks, outputs, name=name), n)
    print(f"1. closing the paper loop: control.interconnect {t_ct * 1e3:.2f} ms, connect_by_name "
          f"{t_own * 1e3:.2f} ms: {t_ct / t_own:.1f}x faster")
    print(f"2. Scenario.build() of the paper case: {best(scenario.build, n) * 1e3:.2f} ms")
    print(f"3. FlatDiagram of the paper case: {best(lambda: FlatDiagram(case.system), n) * 1e3:.2f} ms")

    res = balsi.simulate(case, backend="compiled")
    event = res.events[0]
    identifier = case.estimator_block
    decl = next(e for e in identifier.events if e.name == event.name)
    diagram = FlatDiagram(case.system)
    leaf = diagram.leaf(identifier.name)
    diagram.evaluate(event.t, np.asarray(event.x_before, dtype=float), np.zeros(0))
    x, u = np.asarray(event.x_before[leaf.x0 : leaf.x1], dtype=float), leaf.u.copy()
    t_reset = best(lambda: decl.reset(event.t, x.copy(), u, leaf.params), n)
    print(f"4. one identifier update ({event.kind} at t = {event.t:.3f} s): {t_reset * 1e6:.0f} us")


if __name__ == "__main__":
    main()
