"""The controller and plant FMUs of any scenario, in outside hosts, against ``balsi run``.

For ``three-link`` (3 joints, 12 unknown base parameters) and ``ur5-payload`` (6 joints, the
payload's 10 parameters unknown, a consistent Θ), and the paper's arm with the plant's
``tau_applied`` left unconnected: ``balsi fmu export-loop`` writes the SSP, libcosim runs it
(a Jacobi host) and fmpy's FMU Container runs the same two FMUs (FMI 3.0) connected by name;
20 s at h = 1e-3. The independent reference is the Python path (``balsi.simulate`` of the
scenario's case: the continuous loop, integrated by SciPy): the FMUs' final estimate must
match it to 1e-4 relative and their final tracking error be within 10× of its own.
Measured (libcosim / FMU Container / Gauss–Seidel plant first): relative estimate error
2.9e-9 / 2.2e-9 / 2.2e-9 (three-link), 2.4e-11 (ur5-payload), 1.1e-11 (paper without
tau_applied); final tracking error 0.35–1.3 times the Python run's when it was 1e-10 to 1e-8, and 1e-11 to
1e-10 rad once the Python run reaches 1e-12 (the floor :data:`ERROR_FLOOR` explains).
"""

from __future__ import annotations

import zipfile

import numpy as np
import pytest
from fmpy.validation import validate_fmu

import balsi
from balsi.fmi import export_controller, export_loop
from balsi.fmi.export_plant import export_plant
from balsi.fmi.ssp import loop_connections

from support.fmi_masters import run
from support.fmu_container import container, run_container

H, STOP = 1e-3, 20.0
#: (scenario, connect the plant's tau_applied)
LOOPS = {"three-link": True, "ur5-payload": True, "paper": False}


def tracking_error(q, qd, q_des) -> float:
    return float(np.sqrt(np.sum((np.asarray(q) - q_des) ** 2) + np.sum(np.asarray(qd) ** 2)))


@pytest.fixture(scope="module", params=sorted(LOOPS))
def built(request, tmp_path_factory):
    name = request.param
    sc = balsi.load_scenario(name).replace("simulation.horizon", STOP)
    case = sc.build()
    folder = tmp_path_factory.mktemp(name)
    applied = LOOPS[name]
    archive = export_loop(folder, case, q0=sc.initial.q or None, qd0=sc.initial.qd or None, step=H,
                          applied=applied)
    (ctrl3,) = export_controller(folder / "fmi3", case, fmi_versions=["3.0"], windows=False)
    (plant3,) = export_plant(case.model, folder / "fmi3", q0=sc.initial.q or None, qd0=sc.initial.qd or None,
                             fmi_versions=["3.0"], windows=False)
    py = balsi.simulate(case)
    names = case.model.parameter_names
    theta = np.array([py.output(f"{p}_hat")[-1] for p in names])
    n = case.model.n_dof
    q_des = np.asarray(case.q_des)
    err = tracking_error([py.output(f"q{i}")[-1] for i in range(1, n + 1)],
                         [py.output(f"qd{i}")[-1] for i in range(1, n + 1)], q_des)
    kinds = {"trigger": 1, "period": 2}
    events = [(kinds[e.info["kind"]], int(e.info["rank"]), int(e.info["deferred"]))
              for e in py.events if e.block == "identifier"]
    return dict(name=name, case=case, archive=archive, ctrl3=ctrl3.path, plant3=plant3.path, theta=theta,
                error=err, names=names, n=n, q_des=q_des, applied=applied, folder=folder, events=events)


#: Below this the final tracking error is the offset left by the estimate's last digits (the
#: gravity term of θ̂ − θ over the gains: 1e-11 to 1e-10 rad here, where the Python run,
#: at 1e-12); a ratio between two such offsets says nothing.
ERROR_FLOOR = 1e-9


def check(b, theta, q, qd):
    rel = np.max(np.abs(theta - b["theta"])) / np.max(np.abs(b["theta"]))
    assert rel <= 1e-4, (b["name"], rel)
    assert tracking_error(q, qd, b["q_des"]) <= 10.0 * max(b["error"], ERROR_FLOOR), b["name"]


@pytest.mark.slow
def test_libcosim_runs_the_exported_loop(built):
    pytest.importorskip("libcosimpy")
    from libcosimpy.CosimExecution import CosimExecution
    from libcosimpy.CosimLogging import CosimLogLevel, log_output_level
    from libcosimpy.CosimObserver import CosimObserver

    log_output_level(CosimLogLevel.ERROR)
    ex = CosimExecution.from_ssp_file(str(built["archive"]))
    idx = {s.name.decode(): s.index for s in ex.slave_infos()}
    c, p = idx["controller"], idx["plant"]
    cv = {v.name.decode(): v.reference for v in ex.slave_variables(c)}
    pv = {v.name.decode(): v.reference for v in ex.slave_variables(p)}
    last = CosimObserver.create_last_value()
    ex.add_observer(last)
    assert ex.simulate_until(int(round(STOP * 1e9)))
    theta = np.array(last.last_real_values(c, [cv[f"{n}_hat"] for n in built["names"]]))
    n = built["n"]
    q = last.last_real_values(p, [pv[f"q{i}"] for i in range(1, n + 1)])
    qd = last.last_real_values(p, [pv[f"qd{i}"] for i in range(1, n + 1)])
    check(built, theta, q, qd)
    if not built["applied"]:  # the torque the plant held, found from the data: a Jacobi host's delay
        assert last.last_integer_values(c, [cv["loop_delay_steps"]])[0] == 1


@pytest.mark.slow
def test_the_fmu_container_runs_the_two_fmus_connected_by_name(built):
    assert validate_fmu(str(built["ctrl3"])) == [] and validate_fmu(str(built["plant3"])) == []
    n = built["n"]
    exposed = [f"controller.{p}_hat" for p in built["names"]] + [f"plant.q{i}" for i in range(1, n + 1)] + \
        [f"plant.qd{i}" for i in range(1, n + 1)]
    path = container({"controller": built["ctrl3"], "plant": built["plant3"]},
                     loop_connections(n, built["applied"]), exposed, H, built["folder"] / "Loop.fmu")
    res = run_container(path, STOP, H)
    theta = np.array([res[f"controller_{p}_hat"][-1] for p in built["names"]])
    check(built, theta, [res[f"plant_q{i}"][-1] for i in range(1, n + 1)],
          [res[f"plant_qd{i}"][-1] for i in range(1, n + 1)])


@pytest.mark.slow
def test_gauss_seidel_plant_first_runs_the_ssp_fmus(built, tmp_path):
    """The lean master's Gauss–Seidel schedule (the plant steps first) on the archive's FMI 2.0 FMUs;
    the FMU's identifier makes the Python one's decisions: the same events, each using and deferring
    the same number of directions of G (e.g. three-link's first update: 7 used, 3 deferred)."""
    with zipfile.ZipFile(built["archive"]) as zf:
        zf.extractall(tmp_path)
        members = [m for m in zf.namelist() if m.startswith("resources/")]
    ctrl = tmp_path / next(m for m in members if "BaLSIController" in m)
    plant = tmp_path / next(m for m in members if "BaLSIController" not in m)
    res = run({"controller": ctrl, "plant": plant}, loop_connections(built["n"], built["applied"]),
              ("gauss-seidel", ["plant", "controller"]), H, STOP)
    n = built["n"]
    theta = np.array([res[f"controller.{p}_hat"][-1] for p in built["names"]])
    idx = np.flatnonzero(np.diff(res["controller.n_updates"])) + 1
    got = [(int(res["controller.last_kind"][k]), int(res["controller.last_rank"][k]),
            int(res["controller.last_deferred"][k])) for k in idx]
    assert got == built["events"]
    check(built, theta, [res[f"plant.q{i}"][-1] for i in range(1, n + 1)],
          [res[f"plant.qd{i}"][-1] for i in range(1, n + 1)])
