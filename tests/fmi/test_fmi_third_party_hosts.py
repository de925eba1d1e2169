"""balsi's exported FMUs and SSP in two third-party hosts, against ``balsi run``.

- The FMU Manipulation Toolbox's FMU Container (``fmu_manipulation_toolbox``): one FMI 3.0 FMU
  built by the toolbox around balsi's exported controller and plant FMUs (FMI 3.0), connected by
  name with :func:`balsi.fmi.ssp.loop_connections`; fmpy runs the container.
- ecos (``ecospy``, a C++ co-simulation engine): it reads the SSP that ``balsi fmu export-loop``
  writes (its FMI 2.0 FMUs and connections) and steps it to the horizon.

The loops are ``three-link`` (3 joints, 12 unknown base parameters) and ``ur5-payload`` (6
joints, the payload's 10 parameters), 20 s at h = 1e-3, the cases of ``test_fmi_any_robot.py``,
whose fixture and checks are reused: the final estimate must match ``balsi run``'s (the Python
path: the continuous loop integrated by SciPy, rerun here, 1.4 s for ur5-payload, so no stored
golden is needed) to 1e-4 relative and the final tracking error be within 10× of its own.
Measured (container / ecos): relative estimate error 1.8e-9 / 2.1e-9 (three-link), 2.4e-11 /
2.4e-11 (ur5-payload); final tracking error 2.3 / 1.1 (three-link), 0.63 / 0.33 (ur5-payload)
times the Python run's. ur5-payload adds about 40 s to the module on a loaded machine, most
of it exporting and compiling its FMUs.

ecos is driven through ecospy's Python API on its native library (the same engine as its
``ecos simulate`` CLI): ecospy 0.7.2's wheel installs the ``ecos`` executable without its
execute bit on Linux, so the CLI cannot be called from an installed environment.
"""

from __future__ import annotations

import os
import shutil

import numpy as np
import pytest
from test_fmi_any_robot import (
    STOP,
    H,
    built,  # noqa: F401  (the shared fixture, found by pytest by name)
    check,
)

from balsi.fmi.ssp import loop_connections

ROBOTS = pytest.mark.parametrize("built", ["three-link", "ur5-payload"], indirect=True)
IN_CI = os.environ.get("CI", "").lower() == "true"


def _ecospy():
    """The ecospy module; skip (fail in CI) where it is missing or its native library cannot load."""
    try:
        import ecospy  # loads libecosc.so, which links Debian's libtbb12
    except ImportError:
        pytest.skip("ecospy not installed (the test extra brings it)")
    except OSError as exc:
        if IN_CI:
            pytest.fail(f"ecos is required in CI (.ci/run installs libtbb12): {exc}")
        pytest.skip(f"ecospy's native library does not load (Debian package libtbb12); required in CI: {exc}")
    return ecospy


@pytest.mark.slow
@ROBOTS
def test_fmu_manipulation_toolbox_container_runs_controller_and_plant(built, tmp_path):
    pytest.importorskip("fmu_manipulation_toolbox")
    from fmpy import simulate_fmu
    from fmu_manipulation_toolbox.assembly import AssemblyNode

    # The toolbox names an embedded FMU by its file in the build folder.
    for unit, key in (("controller", "ctrl3"), ("plant", "plant3")):
        shutil.copy(built[key], tmp_path / f"{unit}.fmu")
    node = AssemblyNode("Loop.fmu", step_size=H, auto_link=False, auto_input=False, auto_output=False)
    node.add_fmu("controller.fmu")
    node.add_fmu("plant.fmu")
    for src, dst in loop_connections(built["n"], built["applied"]):
        (su, sv), (du, dv) = src.split(".", 1), dst.split(".", 1)
        node.add_link(f"{su}.fmu", sv, f"{du}.fmu", dv)
    n = built["n"]
    for p in built["names"]:
        node.add_output("controller.fmu", f"{p}_hat", f"{p}_hat")
    for i in range(1, n + 1):
        node.add_output("plant.fmu", f"q{i}", f"q{i}")
        node.add_output("plant.fmu", f"qd{i}", f"qd{i}")
    node.make_fmu(tmp_path, fmi_version=3)
    res = simulate_fmu(str(tmp_path / "Loop.fmu"), stop_time=STOP, step_size=H, output_interval=0.5)
    assert res["time"][-1] == pytest.approx(STOP)
    theta = np.array([res[f"{p}_hat"][-1] for p in built["names"]])
    check(built, theta, [res[f"q{i}"][-1] for i in range(1, n + 1)], [res[f"qd{i}"][-1] for i in range(1, n + 1)])


@pytest.mark.slow
@ROBOTS
def test_ecos_runs_the_exported_ssp(built):
    ecospy = _ecospy()
    EcosLib, EcosSimulation = ecospy.EcosLib, ecospy.EcosSimulation

    EcosLib.set_log_level("warn")
    with EcosSimulation(ssp_path=str(built["archive"]), step_size=H) as sim:
        assert sim.init()
        # A step count, not step_until: ecos sums the step into its clock, and at 1e-3 the sum
        # reaches 19.999000000001, one step short, when step_until(20.0) stops.
        sim.step(int(round(STOP / H)))
        assert sim.get_time() == pytest.approx(STOP)
        theta = np.array([sim.get_real(f"controller::{p}_hat") for p in built["names"]])
        n = built["n"]
        q = [sim.get_real(f"plant::q{i}") for i in range(1, n + 1)]
        qd = [sim.get_real(f"plant::qd{i}") for i in range(1, n + 1)]
        sim.terminate()
    check(built, theta, q, qd)
