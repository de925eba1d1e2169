"""Acceptance checks of the identifier's numerical floor; prints what it measures, in one run.

    python benchmarks/numerics_acceptance.py [paper three-link sweeps ur5 noisy] [--draws 50]

- ``paper``: the paper case over 2000 s on both backends at rtol 1e-9 and on the Python path
  at rtol 1e-12: the number of triggers, and whether the event lists agree (kinds, times,
  which updates changed θ̂).
- ``three-link``: the distance of the final estimate from a tight reference (Python,
  rtol 1e-12) against the sensitivity bound the run itself reports, on both backends at the
  default tolerances.
- ``sweeps``: ``balsi sweep`` with --draws draws of the initial guess on paper and pendulum,
  once per backend: ``n_updates`` row by row.
- ``ur5``: the payload-only ur5 loop: the estimate's error after the first update and at the end.
- ``noisy``: ur5-payload with 1e-4 rad / 1e-3 rad/s noise, default settings, both backends:
  the final error and what the identifier did at each event.

Each part prints its numbers and a PASS/FAIL line for the property it checks.
"""

from __future__ import annotations

import argparse
import csv
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

import numpy as np

import balsi
from balsi.scenario import load_scenario


def _run(name: str, backend: str, **settings: Any) -> tuple[Any, Any]:
    sc = load_scenario(name).replace(settings) if settings else load_scenario(name)
    case = sc.build()
    t0 = time.perf_counter()
    res = balsi.simulate(case, backend=backend)
    events = list(res.events.filter(block="identifier"))
    print(f"  {name} {backend:8s} {settings}: {len(events)} events in {time.perf_counter() - t0:.1f} s")
    return case, events


def _signature(events: list[Any]) -> list[tuple[str, bool]]:
    return [(ev.info["kind"], bool(ev.info["changed"])) for ev in events]


def paper() -> bool:
    print("paper, 2000 s")
    runs = {
        "python 1e-9": _run("paper", "python", **{"simulation.horizon": 2000.0}),
        "compiled 1e-9": _run("paper", "compiled", **{"simulation.horizon": 2000.0}),
        "python 1e-12": _run("paper", "python", **{"simulation.horizon": 2000.0, "simulation.rtol": 1e-12,
                                                   "simulation.atol": 1e-14}),
    }
    ref = runs["python 1e-9"][1]
    ok = True
    for label, (_, events) in runs.items():
        triggers = sum(ev.info["kind"] == "trigger" for ev in events)
        same = _signature(events) == _signature(ref)
        dt = max(abs(a.t - b.t) for a, b in zip(events, ref)) if same else float("nan")
        print(f"  {label:14s} events {len(events)}, triggers {triggers}, updates that changed θ̂ "
              f"{sum(ev.info['changed'] for ev in events)}, same list as python 1e-9: {same}, max |Δt| {dt:.2e} s")
        ok = ok and same and triggers <= 5
    print("  PASS" if ok else "  FAIL")
    return ok


def three_link() -> bool:
    print("three-link: distance from a tight reference against the reported bound")
    ref_case, ref = _run("three-link", "python", **{"simulation.rtol": 1e-12, "simulation.atol": 1e-14})
    theta_ref = ref[-1].info["theta_after"]
    print(f"  reference: |θ̂ − θ_true| {np.linalg.norm(theta_ref - ref_case.theta_true):.3e}, "
          f"its own bound {ref[-1].info['sensitivity']:.3e}")
    ok = True
    for backend in ("python", "compiled"):
        case, events = _run("three-link", backend)
        last = events[-1].info
        dist = float(np.linalg.norm(last["theta_after"] - theta_ref))
        bound = last["sensitivity"] + ref[-1].info["sensitivity"]
        print(f"  {backend:8s}: |θ̂ − θ̂_ref| {dist:.3e}, reported bound {last['sensitivity']:.3e} "
              f"(+ the reference's {ref[-1].info['sensitivity']:.3e}), cond {last['cond']:.3e}, "
              f"rank {last['rank']}, deferred {last['deferred']}")
        for ev in events:
            i = ev.info
            print(f"      t {ev.t:8.4f} {i['kind']:8s} changed {i['changed']!s:5s} rank {i['rank']:2d} "
                  f"deferred {i['deferred']} cond {i['cond']:.2e} sensitivity {i['sensitivity']:.2e}")
        ok = ok and dist <= bound
    print("  PASS" if ok else "  FAIL")
    return ok


def _sweep(name: str, backend: str, draws: int, out: Path) -> dict[int, int]:
    cmd = [sys.executable, "-m", "balsi", "sweep", name, "--n", str(draws), "--vary",
           "identifier.theta_hat0=scale(uniform(0.3,1))", "--set", f"simulation.backend={backend}",
           "--out", str(out), "--workers", "1", "--no-figures", "--quiet"]
    t0 = time.perf_counter()
    subprocess.run(cmd, check=True)
    with open(out / "runs.csv", newline="") as fh:
        rows = {int(r["run_id"]): int(float(r["n_updates"])) for r in csv.DictReader(fh) if r["status"] == "ok"}
    print(f"  {name} {backend:8s}: {len(rows)} runs ok in {time.perf_counter() - t0:.0f} s, "
          f"n_updates counts {np.bincount(list(rows.values())).tolist()}")
    return rows


def sweeps(draws: int) -> bool:
    print(f"sweeps of {draws} draws: n_updates on both backends")
    ok = True
    with tempfile.TemporaryDirectory() as tmp:
        for name in ("paper", "pendulum"):
            py = _sweep(name, "python", draws, Path(tmp) / f"{name}-py")
            cp = _sweep(name, "compiled", draws, Path(tmp) / f"{name}-cp")
            differ = [k for k in py if py[k] != cp.get(k)]
            print(f"  {name}: rows {len(py)} / {len(cp)}, rows whose n_updates differ: {differ}")
            ok = ok and not differ and len(py) == len(cp) == draws
    print("  PASS" if ok else "  FAIL")
    return ok


def ur5() -> bool:
    print("ur5-payload: refinement of an ill-conditioned first estimate (default settings)")
    ok = True
    for backend in ("python", "compiled"):
        case, events = _run("ur5-payload", backend)
        errs = [float(np.linalg.norm(ev.info["theta_after"] - case.theta_true)) for ev in events]
        first = next(i for i, ev in enumerate(events) if ev.info["changed"])
        fall = errs[first] / errs[-1]
        print(f"  {backend:8s}: error after the first update {errs[first]:.3e} (cond {events[first].info['cond']:.2e}, "
              f"deferred {events[first].info['deferred']}), at the end {errs[-1]:.3e}: falls {fall:.2e}x")
        ok = ok and fall >= 100.0
    print("  PASS" if ok else "  FAIL")
    return ok


def noisy() -> bool:
    print("ur5-payload with 1e-4 rad / 1e-3 rad/s noise, default settings")
    ok = True
    settings = {"noise.angle": 1e-4, "noise.rate": 1e-3}
    for backend in ("python", "compiled"):
        case, events = _run("ur5-payload", backend, **settings)
        e0 = float(np.linalg.norm(case.theta_hat0 - case.theta_true))
        err = float(np.linalg.norm(events[-1].info["theta_after"] - case.theta_true))
        fallbacks = sum(ev.info["fallback"] is not None for ev in events)
        print(f"  {backend:8s}: |θ̂0 − θ| {e0:.3e} → |θ̂ − θ| {err:.3e}; {len(events)} events, "
              f"{sum(ev.info['changed'] for ev in events)} changed θ̂, {fallbacks} relaxed fallbacks, "
              f"last: rank {events[-1].info['rank']}, deferred {events[-1].info['deferred']}, "
              f"floor {events[-1].info['floor']:.2e}")
        ok = ok and np.isfinite(err) and err < e0
    print("  PASS" if ok else "  FAIL")
    return ok


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("parts", nargs="*", default=["paper", "three-link", "sweeps", "ur5", "noisy"])
    parser.add_argument("--draws", type=int, default=50)
    args = parser.parse_args()
    checks = {"paper": paper, "three-link": three_link, "sweeps": lambda: sweeps(args.draws), "ur5": ur5,
              "noisy": noisy}
    results = {part: checks[part]() for part in args.parts}
    print("summary:", ", ".join(f"{k} {'PASS' if v else 'FAIL'}" for k, v in results.items()))


if __name__ == "__main__":
    main()
