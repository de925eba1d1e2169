"""The controller FMU under other hosts' schedules: first-update timing, exactness, cost.

    PYTHONPATH=src:tests python benchmarks/bench_fmi_hosts.py [--h 1e-2 1e-3] [--stop 20]
        [--masters jacobi gs-controller-first gs-plant-first libcosim] [--no-hold-compensation]
        [--fmi-version 2.0]

For each master and communication step h, on the paper scenario with the controller and
arm FMUs built from fmus/ (balsi's build) and the lean fmpy masters of tests/support/fmi_masters.py
(libcosim through libcosimpy, when installed):

- ``steps``: (first update - the Python run's) / h, the Python run being balsi.simulate of
  the continuous loop (trigger at 1.74543 s);
- ``plant``: the same for the arm's own V(e) (from its outputs, linear interpolation between
  points) crossing the first threshold: where the loop crosses, independent of when the
  controller notices;
- ``err first`` / ``err last``: largest |a_i - a_i,true| after the first / last update;
- ``track``: the arm's largest |q - q_des|, |qd| at ``stop``;
- ``time``: wall time of the run (the machine may be shared: for context only), and the
  communication steps per second.
"""

from __future__ import annotations

import argparse
import math
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))

import balsi  # noqa: E402
from balsi.cases import paper, paper_theta_hat0  # noqa: E402
from balsi.fmi import build_fmu, export_controller  # noqa: E402

from support.fmi_masters import (  # noqa: E402
    APPLIED,
    LOOP,
    SCHEDULES,
    THETA,
    estimate_history,
    libcosim_paper_loop,
    paper_start,
    run,
)

TRUE = np.array([3.34, 0.97, 1.2, 0.0])
Q_DES = np.array([-math.pi / 2, 0.0])
WEIGHTS = (1.0, 2.5)  # the scenario's V = (|e1|^2 + 2.5 |e2|^2) / 2


def plant_crossing(t: np.ndarray, q: np.ndarray, qd: np.ndarray, threshold: float) -> float:
    V = 0.5 * (WEIGHTS[0] * np.sum((q - Q_DES[:, None]) ** 2, 0) + WEIGHTS[1] * np.sum(qd**2, 0))
    g = V - threshold
    k = np.flatnonzero((g[1:] >= 0.0) & (g[:-1] < 0.0) & (t[1:] > 1.0))[0]
    return float(t[k] + (t[k + 1] - t[k]) * g[k] / (g[k] - g[k + 1]))


def fmpy_master(paths, schedule, h, stop, controller):
    res = run(paths, LOOP + APPLIED, SCHEDULES[schedule], h, stop, {"arm": paper_start(), "controller": controller})
    arm = {n: res[f"arm.{n}"] for n in ("q1", "q2", "qd1", "qd2")}
    return res.time, estimate_history(res), arm, float(res["controller.threshold"][1])


def libcosim(paths, h, stop, controller):
    from libcosimpy.CosimEnums import CosimVariableType
    from libcosimpy.CosimObserver import CosimObserver

    ex, c, a, vr = libcosim_paper_loop(paths["controller"], paths["arm"], h, controller)
    n = int(round(stop / h))
    obs = CosimObserver.create_time_series(buffer_size=n + 2)
    ex.add_observer(obs)
    reals = [(c, "last_update_time"), (c, "threshold")] + [(c, f"{p}_hat") for p in THETA] + \
        [(a, x) for x in ("q1", "q2", "qd1", "qd2")]
    for i, x in reals:
        obs.start_time_series(i, vr[i][x], CosimVariableType.REAL)
    for x in ("n_updates", "last_kind"):
        obs.start_time_series(c, vr[c][x], CosimVariableType.INTEGER)
    assert ex.simulate_until(int(round(stop * 1e9)))
    s = {x: np.array(obs.time_series_real_samples(i, vr[i][x], 1, n)[2]) for i, x in reals}
    s.update({x: np.array(obs.time_series_integer_samples(c, vr[c][x], 1, n)[2]) for x in ("n_updates", "last_kind")})
    idx = np.flatnonzero(np.diff(s["n_updates"])) + 1
    events = [(float(s["last_update_time"][k]), int(s["last_kind"][k]), np.array([s[f"{p}_hat"][k] for p in THETA]))
              for k in idx]
    t = np.arange(1, n + 1) * h
    return t, events, {x: s[x] for x in ("q1", "q2", "qd1", "qd2")}, float(s["threshold"][1])


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--h", type=float, nargs="+", default=[1e-2, 1e-3])
    ap.add_argument("--stop", type=float, default=20.0)
    ap.add_argument("--masters", nargs="+", default=[*sorted(SCHEDULES), "libcosim"])
    ap.add_argument("--no-hold-compensation", action="store_true")
    ap.add_argument("--fmi-version", default="2.0", choices=["2.0", "3.0"])
    args = ap.parse_args()
    ref = balsi.simulate(paper(horizon=2.5))
    t_py = next(e.t for e in ref.events if e.block == "identifier")
    controller = {"hold_compensation": False} if args.no_hold_compensation else {}
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp)
        export_controller(out, fmi_versions=[args.fmi_version], theta_hat0=paper_theta_hat0())
        build_fmu("TwoLinkArm", out, args.fmi_version, windows=False)
        v = args.fmi_version[0]
        paths = {"controller": out / f"BaLSIController-fmi{v}.fmu", "arm": out / f"TwoLinkArm-fmi{v}.fmu"}
        print(f"Python run's first update: t = {t_py:.6f} s; FMI {args.fmi_version}, stop = {args.stop} s, "
              f"hold_compensation = {not args.no_hold_compensation}")
        print(f"{'master':22s} {'h':>7s} {'steps':>7s} {'plant':>7s} {'err first':>10s} {'err last':>10s} "
              f"{'track':>8s} {'time':>8s} {'steps/s':>9s}")
        for h in args.h:
            for m in args.masters:
                if m == "libcosim" and args.fmi_version != "2.0":
                    continue
                t0 = time.perf_counter()
                t, events, arm, thr = (libcosim(paths, h, args.stop, controller) if m == "libcosim"
                                       else fmpy_master(paths, m, h, args.stop, controller))
                wall = time.perf_counter() - t0
                q = np.array([arm["q1"], arm["q2"]])
                qd = np.array([arm["qd1"], arm["qd2"]])
                cross = plant_crossing(t, q, qd, thr)
                end = np.max(np.abs(np.concatenate([q[:, -1] - Q_DES, qd[:, -1]])))
                first, last = (np.max(np.abs(events[i][2][:4] - TRUE)) for i in (0, -1))
                print(f"{m:22s} {h:7.0e} {(events[0][0] - t_py) / h:+7.2f} {(cross - t_py) / h:+7.2f} "
                      f"{first:10.1e} {last:10.1e} "
                      f"{end:8.1e} {wall:7.1f}s {args.stop / h / wall:9.0f}", flush=True)


if __name__ == "__main__":
    main()
