"""The compiled C co-simulation host (benchmarks/c_host) against balsi's own master, balsi.fmi.cosimulate.

Both masters make the same FMI calls on the same binaries at the same communication
points t_k = k h (the C host follows cosimulate's Gauss–Seidel schedule), so their
results agree to the last bit (measured: identical final values on the paper case, 2.5 s
and 20 s at h = 1e-3). The tolerance checked, 1e-12 relative and absolute, leaves room for
nothing but rounding. Independently of both masters the estimate must be the arm's
true parameters (the identifier is exact to O(h⁴), see test_fmi_hosts) and the arm
must reach the set-point.
"""

from __future__ import annotations

import importlib.util
import math
import subprocess
from pathlib import Path

import numpy as np
import pytest
from fmpy import read_model_description

from balsi.core.errors import FMUError, InvalidArgumentError, MissingDependencyError
from balsi.fmi import build_fmu, cosimulate

_PATH = Path(__file__).resolve().parents[2] / "benchmarks" / "c_host.py"
_spec = importlib.util.spec_from_file_location("c_host", _PATH)
c_host = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(c_host)

TRUE = np.array([3.34, 0.97, 1.2, 0.0])  # a1..a4 of the paper's arm
Q_DES = (-math.pi / 2, 0.0)
LOOP = [(f"arm.{n}", f"controller.{n}") for n in ("q1", "q2", "qd1", "qd2")] + \
       [(f"controller.{n}", f"arm.{n}") for n in ("tau1", "tau2")]
START = {"arm": c_host.PAPER_START}
TOL = 1e-12

needs_cc = pytest.mark.skipif(c_host.c_compiler() is None, reason="no C compiler ($CC, cc or gcc) to build the "
                              "C host and the FMUs")


@pytest.fixture(scope="module")
def built(tmp_path_factory):
    if c_host.c_compiler() is None:
        pytest.skip("no C compiler ($CC, cc or gcc) to build the C host and the FMUs")
    folder = tmp_path_factory.mktemp("c-host")
    host = c_host.build_host(folder / "cache")  # raises on any compiler warning
    plant, controller = c_host.paper_fmus(folder)
    return host, plant, controller


def run_both(built, stop, h, start=START, connections=None):
    host, plant, controller = built
    c = c_host.run_c_host(plant, controller, h, stop, start, connections, host=host)
    py = cosimulate({"controller": controller, "arm": plant}, stop, h, start_values=start, connections=connections)
    return c, py


def assert_same_final_values(c, py):
    assert set(c["outputs"]) == set(py.signals)  # every numeric output of both units
    for name, value in c["outputs"].items():
        assert value == pytest.approx(py[name][-1], rel=TOL, abs=TOL), name
    assert c["t_end"] == py.time[-1] and c["steps"] == py.time.size - 1
    assert c["terminated"] is None and py.stop_reason is None
    assert c["loop_seconds"] > 0.0 and c["loop_cpu_seconds"] >= 0.0


def estimate(c):
    return np.array([c["outputs"][f"controller.{p}_hat"] for p in ("a1", "a2", "a3", "a4")])


@needs_cc
def test_paper_case_agrees_with_cosimulate_past_the_first_update(built):
    c, py = run_both(built, 2.5, 1e-3)
    assert_same_final_values(c, py)
    assert c["steps"] == 2500
    assert c["outputs"]["controller.n_updates"] == 1 and c["outputs"]["controller.last_kind"] == 1  # the trigger
    assert np.max(np.abs(estimate(c) - TRUE)) <= 1e-9  # the initial guess is off by up to 1.0


@needs_cc
@pytest.mark.slow
def test_paper_case_agrees_with_cosimulate_over_20_s(built):
    c, py = run_both(built, 20.0, 1e-3)
    assert_same_final_values(c, py)
    out = c["outputs"]
    assert out["controller.n_updates"] == 4 and out["controller.last_kind"] == 2  # trigger, then the periods
    assert np.max(np.abs(estimate(c) - TRUE)) <= 1e-9
    assert abs(out["arm.q1"] - Q_DES[0]) <= 1e-6 and abs(out["arm.q2"] - Q_DES[1]) <= 1e-6  # the final error


@needs_cc
def test_explicit_connections_and_typed_start_values(built):
    """Without the plant's tau_applied the controller uses its own record of the torque (an Integer
    output says which); with the trigger off (a Boolean) nothing updates before T = 5."""
    c, py = run_both(built, 3.0, 1e-2, connections=LOOP)
    assert_same_final_values(c, py)
    assert c["outputs"]["controller.torque_source_used"] in (2, 3, 4)  # own outputs, chosen by the data
    start = {"arm": c_host.PAPER_START, "controller": {"trigger_enabled": np.False_, "torque_source": np.int64(1)}}
    c, py = run_both(built, 3.0, 1e-2, start=start, connections=LOOP)
    assert_same_final_values(c, py)
    assert c["outputs"]["controller.n_updates"] == 0 and c["outputs"]["controller.torque_source_used"] == 1


@needs_cc
def test_a_unit_that_asks_to_terminate_ends_the_run_where_cosimulate_ends(built, tmp_path):
    host = built[0]
    body = build_fmu("Terminator", tmp_path, "2.0", windows=False).path
    h = 0.01
    c = c_host.run_units({"body": body}, 2.0, h, host=host)
    py = cosimulate({"body": body}, 2.0, h)
    assert c["terminated"] == "body" and py.stop_reason is not None
    assert c["t_end"] == py.time[-1]
    assert abs(c["t_end"] - math.sqrt(2.0 / 9.81)) <= h  # lands at sqrt(2 h0 / g)


@needs_cc
def test_bad_arguments_raise_typed_errors(built, tmp_path):
    host, plant, controller = built
    run = c_host.run_c_host
    with pytest.raises(InvalidArgumentError, match="does not fit"):
        run(plant, controller, 0.3, 1.0, START, host=host)
    with pytest.raises(InvalidArgumentError, match="step"):
        run(plant, controller, -1e-3, 1.0, START, host=host)
    with pytest.raises(InvalidArgumentError, match="no Real, Integer or Boolean variable 'q3'"):
        run(plant, controller, 1e-2, 1.0, {"arm": {"q3": 1.0}}, host=host)
    with pytest.raises(InvalidArgumentError, match="unknown units"):
        run(plant, controller, 1e-2, 1.0, {"robot": {"q1": 1.0}}, host=host)
    with pytest.raises(InvalidArgumentError, match="expected a 32-bit integer"):
        run(plant, controller, 1e-2, 1.0, {"controller": {"torque_source": 1.5}}, host=host)
    with pytest.raises(InvalidArgumentError, match="expected a bool"):
        run(plant, controller, 1e-2, 1.0, {"controller": {"trigger_enabled": 2}}, host=host)
    with pytest.raises(InvalidArgumentError, match="expected a real number"):
        run(plant, controller, 1e-2, 1.0, {"arm": {"q1": "zero"}}, host=host)
    with pytest.raises(InvalidArgumentError, match="not a Real output"):
        run(plant, controller, 1e-2, 1.0, START, [("controller.n_updates", "arm.tau1")], host=host)
    with pytest.raises(InvalidArgumentError, match="not a Real input"):
        run(plant, controller, 1e-2, 1.0, START, [("controller.tau1", "arm.q1")], host=host)
    with pytest.raises(InvalidArgumentError, match="'unit.variable'"):
        run(plant, controller, 1e-2, 1.0, START, [("tau1", "arm.tau1")], host=host)
    with pytest.raises(InvalidArgumentError, match="outputs"):
        run(plant, controller, 1e-2, 1.0, START, outputs=["arm.nothing"], host=host)
    with pytest.raises(FMUError):
        run(tmp_path / "missing.fmu", controller, 1e-2, 1.0, START, host=host)


@needs_cc
def test_the_host_checks_every_call_and_exits_non_zero(built, tmp_path):
    """Run the executable directly: a failing FMI call exits 1, a bad command line 2, with a message."""
    import zipfile

    host, plant, _ = built
    folder = tmp_path / "arm"
    with zipfile.ZipFile(plant) as zf:
        zf.extractall(folder)
    base = [str(host), "--stop", "1", "--step", "0.1"]
    unit = ["--unit", "arm", str(folder), "TwoLinkArm"]
    guid = read_model_description(str(plant)).guid

    def call(*args):
        return subprocess.run([*base, *args], capture_output=True, text=True)

    ok = call(*unit, guid, "--output", "arm", "r", "3", "arm.q1")
    assert ok.returncode == 0 and '"arm.q1": ' in ok.stdout
    bad_vr = call(*unit, guid, "--start", "arm", "r", "9999", "1.0")
    assert bad_vr.returncode == 1 and "fmi2SetReal (start value) returned fmi2Error" in bad_vr.stderr
    bad_guid = call(*unit, "not-the-guid")
    assert bad_guid.returncode == 1 and "fmi2Instantiate returned NULL" in bad_guid.stderr
    no_lib = call("--unit", "arm", str(folder), "NoSuchModel", guid)
    assert no_lib.returncode == 1 and "cannot load" in no_lib.stderr
    for args, message in [
        ((*unit, guid, "--connect", "arm", "3", "arm", "1"), "cannot feed itself"),
        ((*unit, guid, "--start", "arm", "x", "1", "0"), "variable kind"),
        ((*unit, guid, "--start", "robot", "r", "1", "0"), 'unknown unit "robot"'),
        ((*unit, guid, "--output", "arm", "r", "3", "bad label"), "letters, digits"),
        ((*unit, guid, "--step", "0.3"), "does not fit"),
        ((*unit,), "needs 4 argument(s)"),
        (("--frobnicate",), "unknown argument"),
    ]:
        proc = call(*args)
        assert proc.returncode == 2 and message in proc.stderr, (args, proc.stderr)


def test_no_compiler_raises_a_typed_error(tmp_path, monkeypatch):
    monkeypatch.delenv("CC", raising=False)
    monkeypatch.setenv("PATH", str(tmp_path))  # nothing on it
    assert c_host.c_compiler() is None
    with pytest.raises(MissingDependencyError, match="no C compiler"):
        c_host.build_host(tmp_path / "cache")


@needs_cc
def test_the_build_is_cached(built, tmp_path):
    host = built[0]
    assert c_host.build_host(host.parents[1]) == host  # same source, flags and compiler: no rebuild
