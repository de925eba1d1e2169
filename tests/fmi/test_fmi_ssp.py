"""The closed loop as an SSP 1.0 archive: export-loop, load_ssp, a second reader (pyssp-standard), libcosim."""

from __future__ import annotations

import math
import zipfile

import numpy as np
import pytest

import balsi
from balsi.core import FMUError, InvalidArgumentError
from balsi.fmi import cosimulate, export_loop, load_ssp
from balsi.fmi.ssp import SSP_FILENAME, loop_connections

from support.fmi_fixtures import comm_samples

H, STOP = 1e-2, 8.0  # past the first update (trigger near 1.75 s) and the first period (6.75 s)
THETA = ["a1", "a2", "a3", "a4", "b1", "b2c", "b2s"]
PLANT = "resources/TwoLinkArmPlant-fmi2.fmu"
START = {"q1": 0.0, "q2": math.pi / 6, "qd1": -0.4, "qd2": -0.1}


@pytest.fixture(scope="module")
def archive(tmp_path_factory):
    return export_loop(tmp_path_factory.mktemp("ssp"), balsi.load_scenario("paper"), q0=[0.0, math.pi / 6],
                       qd0=[-0.4, -0.1], step=H, stop_time=STOP)


@pytest.fixture(scope="module")
def ssp_run(archive):
    with load_ssp(archive) as loop:
        return balsi.simulate(loop.diagram, horizon=loop.stop_time)


def test_archive_layout_and_schema(archive, tmp_path):
    assert archive.name == SSP_FILENAME
    with zipfile.ZipFile(archive) as zf:
        names = zf.namelist()
        assert names == ["SystemStructure.ssd", "resources/BaLSIController-fmi2.fmu", PLANT]
        zf.extract("SystemStructure.ssd", tmp_path)
    import xmlschema
    from pyssp_standard.standard import ModelicaStandard

    # the SSP 1.0 XML schema, as shipped with pyssp-standard
    schema = xmlschema.XMLSchema10(str(ModelicaStandard.schemas["ssd"]))
    xmlschema.validate(str(tmp_path / "SystemStructure.ssd"), schema)


def test_second_reader_lists_the_same_components_and_connections(archive):
    from pyssp_standard.ssp import SSP

    with SSP(archive, mode="r") as ssp, ssp.system_structure as ssd:
        comps = {c.name: c for c in ssd.system.elements}
        conns = {(f"{c.start_element}.{c.start_connector}", f"{c.end_element}.{c.end_connector}")
                 for c in ssd.system.connections}
        resources = sorted(str(r) for r in ssp.resources)
    assert set(comps) == {"controller", "plant"}
    assert conns == set(loop_connections(2))
    assert comps["controller"].source == "resources/BaLSIController-fmi2.fmu"
    assert any("TwoLinkArmPlant-fmi2.fmu" in r for r in resources)
    with load_ssp(archive) as loop:
        assert set(loop.connections) == conns and list(loop.blocks) == ["controller", "plant"]
        # the plant's a1 is its FMU's start value, the model's true base parameter
        assert loop.parameters["controller"]["T"] == 5.0 and loop.parameters["plant"]["a1"] == 3.34
        assert loop.blocks["plant"].default_state[1] == math.pi / 6  # q2's start value in the plant FMU
        assert (loop.step, loop.stop_time) == (H, STOP)


def test_round_trip_equals_the_fmu_to_fmu_run(archive, ssp_run, tmp_path):
    """export-loop -> load_ssp -> balsi.simulate against balsi.fmi.cosimulate of the same two FMUs."""
    with zipfile.ZipFile(archive) as zf:
        zf.extractall(tmp_path)
    res_cs = cosimulate({"controller": tmp_path / "resources/BaLSIController-fmi2.fmu", "plant": tmp_path / PLANT},
                        STOP, H, start_values={"plant": START})
    res = ssp_run
    names = ["controller_n_updates", "plant_q1", "plant_q2", "plant_qd1"] + [f"controller_{p}_hat" for p in THETA]
    got = comm_samples(res, res_cs.time, names)
    for k, n in enumerate(names):
        ref = res_cs[n.replace("_", ".", 1)]
        assert np.allclose(got[k], ref, rtol=0.0, atol=1e-12), n
    assert res_cs["controller.n_updates"][-1] == 2


def test_libcosim_runs_the_archive_and_agrees(archive, ssp_run):
    pytest.importorskip("libcosimpy")
    from libcosimpy.CosimEnums import CosimVariableType
    from libcosimpy.CosimExecution import CosimExecution
    from libcosimpy.CosimLogging import CosimLogLevel, log_output_level
    from libcosimpy.CosimObserver import CosimObserver

    log_output_level(CosimLogLevel.ERROR)
    ex = CosimExecution.from_ssp_file(str(archive))  # the step comes from the archive's OSP annotation
    idx = {s.name.decode(): s.index for s in ex.slave_infos()}
    c, a = idx["controller"], idx["plant"]
    cv = {v.name.decode(): v.reference for v in ex.slave_variables(c)}
    av = {v.name.decode(): v.reference for v in ex.slave_variables(a)}
    n = int(round(STOP / H))
    obs = CosimObserver.create_time_series(buffer_size=n + 2)
    ex.add_observer(obs)
    obs.start_time_series(a, av["q2"], CosimVariableType.REAL)
    last = CosimObserver.create_last_value()
    ex.add_observer(last)
    assert ex.simulate_until(int(round(STOP * 1e9)))
    assert ex.status().current_time == int(round(STOP * 1e9))
    q2 = obs.time_series_real_samples(a, av["q2"], 0, 2)[2]
    assert abs(q2[0] - math.pi / 6) < 0.01  # the plant starts where the archive says
    th = np.array(last.last_real_values(c, [cv[f"{p}_hat"] for p in THETA]))
    res = ssp_run
    ref = np.array([res.output(f"controller_{p}_hat")[-1] for p in THETA])
    assert np.max(np.abs(th - ref)) <= 1e-7  # both exact to O(h^4) (libcosim's schedule is Jacobi-like)
    assert last.last_integer_values(c, [cv["n_updates"]])[0] == res.output("controller_n_updates")[-1] == 2


def test_bad_archives_and_steps_are_refused(archive, tmp_path):
    bad = tmp_path / "bad.ssp"
    bad.write_bytes(b"not a zip")
    with pytest.raises(FMUError, match="not an SSP archive"):
        load_ssp(bad)
    evil = tmp_path / "evil.ssp"
    with zipfile.ZipFile(archive) as src, zipfile.ZipFile(evil, "w") as dst:
        text = src.read("SystemStructure.ssd").decode().replace(PLANT, "../TwoLinkArm.fmu")
        dst.writestr("SystemStructure.ssd", text)
        dst.writestr("resources/BaLSIController-fmi2.fmu", src.read("resources/BaLSIController-fmi2.fmu"))
    with pytest.raises(FMUError, match="not a file inside the archive"):
        load_ssp(evil)
    with pytest.raises(InvalidArgumentError, match="does not fit the horizon"):
        load_ssp(archive, step=0.03)
    with pytest.raises(InvalidArgumentError, match="does not fit the horizon"):
        export_loop(tmp_path, balsi.load_scenario("paper"), step=0.3, stop_time=1.0)
    with pytest.raises(InvalidArgumentError, match="q0"):
        export_loop(tmp_path, balsi.load_scenario("paper"), q0=[1.0])
    with pytest.raises(InvalidArgumentError, match="with a case, the options are"):
        export_loop(tmp_path, balsi.load_scenario("paper"), period=2.0)
    assert not (tmp_path / SSP_FILENAME).exists()


def test_cli_export_loop_and_up_front_validation(tmp_path, capsys):
    from balsi.cli import main

    out = tmp_path / "loop"
    assert main(["fmu", "export-loop", "pendulum", "--out", str(out), "--step", "0.01", "--stop-time", "2",
                 "--set", "identifier.period=none", "--set", "initial.q=[-0.1]", "--no-tau-applied"]) == 0
    assert f"wrote {out / SSP_FILENAME}" in capsys.readouterr().out
    with load_ssp(out / SSP_FILENAME) as loop:
        assert loop.parameters["controller"]["period_enabled"] is False and loop.step == 0.01
        assert loop.blocks["plant"].default_state[0] == -0.1
        assert set(loop.connections) == set(loop_connections(1, applied=False))
    cases = [
        (["--set", "identifier.period=0"], "identifier.period"),
        (["--set", "identifier.margin=-1"], "identifier.margin"),
        (["--step", "0.3", "--stop-time", "1"], "does not fit the horizon"),
        (["--set", "initial.q=[1, 2, 3]"], "initial.q"),
        (["--set", "controller.alpha=[1, 2, 3]"], "controller.alpha"),
        (["--host-delay", "2"], "--host-delay"),
    ]
    for extra, message in cases:
        target = tmp_path / "refused"
        try:
            code = main(["fmu", "export-loop", "pendulum", "--out", str(target), *extra])
        except SystemExit as exc:  # argparse refuses bad option values itself
            code = exc.code
        assert code == 2, extra
        assert message in capsys.readouterr().err, extra
        assert not target.exists()  # refused before anything was built


def test_cli_export_loop_refuses_a_plant_that_is_not_the_model(tmp_path, capsys):
    from balsi.cli import main

    assert main(["fmu", "export-loop", "paper-fmu", "--out", str(tmp_path / "x")]) == 2
    assert "SCENARIO: expected a plant that is the identification model" in capsys.readouterr().err
