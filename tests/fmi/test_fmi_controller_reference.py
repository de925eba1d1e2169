"""The controller FMU's own reference generator (``reference_source = 1``) against balsi's blocks.

Independent references: balsi's reference blocks (:mod:`balsi.control.references`, numpy) for
the generator's values at every sample (to 1e-12), the certainty-equivalence law of
:class:`balsi.control.CertaintyEquivalenceController` for the torque it gives, and the Python
run of a scenario with a moving reference for the loop a host with only the plant and the
controller runs (libcosim on ``export-loop``'s SSP, which has no reference component).
Measured on the paper's arm with a sinusoid, 10 s at h = 1e-3 under libcosim without
``tau_applied``: estimate within 2e-12 relative of ``balsi run``'s, final tracking error 1.00
times its own; the same loop reading the unconnected reference inputs (their start values, the
reference at t = 0) ends 55 times further off.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
from fmpy.fmi1 import FMICallException

import balsi
from balsi.cases import paper_theta_hat0
from balsi.control import (
    CertaintyEquivalenceController,
    ConstantReference,
    MinimumJerkReference,
    SinusoidalReference,
    TrajectoryReference,
)
from balsi.core import InvalidArgumentError
from balsi.fmi.controller_config import config_from_case, two_link_config
from balsi.fmi.controller_reference import generator_of
from balsi.fmi.export import start_values
from balsi.models import TwoLinkArm

from support.fmi_fixtures import fmus  # noqa: F401 - pytest fixture
from support.fmi_masters import Unit

REF = ["q1_ref", "q2_ref", "qd1_ref", "qd2_ref", "qdd1_ref", "qdd2_ref"]
X = ["q1", "q2", "qd1", "qd2"]
BLOCKS = {
    "constant": ConstantReference([0.4, -0.7]),
    "sinusoid": SinusoidalReference([0.5, 0.2], [1.3, 2.0], [0.1, -0.4], [-1.0, 0.3]),
    # starts at 0.3 s and ends at 0.8 s: the samples cover before, during and after the move
    "minimum_jerk": MinimumJerkReference([0.1, -0.2], [1.0, 0.5], 0.5, 0.3),
}


def generating(block, **options):
    cfg = two_link_config(theta_hat0=paper_theta_hat0(), **options)
    return start_values(dataclasses.replace(cfg, generator=generator_of(block, 2, 1)))


@pytest.mark.parametrize("kind", sorted(BLOCKS))
def test_the_generator_is_balsis_reference_block(fmus, kind):
    block, h = BLOCKS[kind], 0.05
    unit = Unit(fmus.path("BaLSIController", "2.0"), "controller")
    rng = np.random.default_rng(7)
    try:
        # the paper's export reads its inputs; its parameters switch it to the generator
        unit.initialize(0.0, 2.0, {**generating(block), "q1_des": 9.0, "qd1_des": 9.0})
        for k in range(25):
            t = k * h
            unit.set_inputs(dict(zip(X, rng.uniform(-1.0, 1.0, 4))))
            want = np.concatenate(block.evaluate(t))
            fresh = np.array(unit.get(REF))  # fresh inputs: the sample is at the FMU's time t
            unit.step(t, h)
            taken = np.array(unit.get(REF))  # after doStep (the FMU at t + h): still the sample at t
            assert np.allclose(fresh, want, rtol=1e-12, atol=1e-12), (t, fresh, want)
            assert np.allclose(taken, want, rtol=1e-12, atol=1e-12), (t, taken, want)
    finally:
        unit.close()


def test_the_law_reads_the_generator_at_the_predicted_point(fmus):
    """With hold compensation the law is evaluated at the state predicted by l = h/2 (no delay)
    and at the generator's reference at t + l itself (not its Taylor step)."""
    block, h = BLOCKS["sinusoid"], 0.05
    ctrl = CertaintyEquivalenceController(TwoLinkArm(), alpha=1.0, beta=1.0)
    theta = paper_theta_hat0()
    xs = [np.array([0.1, 0.2, -0.3, 0.4]), np.array([0.12, 0.18, -0.25, 0.41])]
    unit = Unit(fmus.path("BaLSIController", "2.0"), "controller")
    try:
        unit.initialize(0.0, 2.0, generating(block, trigger=False, period=None))
        unit.set_inputs(dict(zip(X, xs[0])))
        q_des, qd_des, qdd_des = block.evaluate(0.0)
        want = ctrl.torque(xs[0][:2], xs[0][2:], q_des, qd_des, qdd_des, theta)  # no sample yet: no lead
        assert np.allclose(unit.get(["tau1", "tau2"]), want, rtol=1e-13, atol=1e-12)
        unit.step(0.0, h)
        unit.set_inputs(dict(zip(X, xs[1])))
        lead, a = 0.5 * h, (xs[1][2:] - xs[0][2:]) / h
        q, qd = xs[1][:2] + lead * xs[1][2:] + 0.5 * lead**2 * a, xs[1][2:] + lead * a
        want = ctrl.torque(q, qd, *block.evaluate(h + lead), theta)
        assert np.allclose(unit.get(["tau1", "tau2"]), want, rtol=1e-13, atol=1e-12)
    finally:
        unit.close()


def test_the_export_generates_a_moving_reference_and_reads_a_set_point():
    sine = balsi.load_scenario("paper").replace({"reference": {"kind": "sinusoid", "amplitude": [0.3, 0.2],
                                                               "frequency": [1.0, 1.5]}})
    cfg = config_from_case(sine)
    assert (cfg.generator.kind, cfg.generator.source) == ("sinusoid", 1)
    assert cfg.generator.amplitude.tolist() == [0.3, 0.2]
    assert config_from_case(sine, reference_source=0).generator.source == 0
    paper = config_from_case(balsi.load_scenario("paper"))
    assert (paper.generator.kind, paper.generator.source) == ("constant", 0)
    assert paper.generator.offset.tolist() == pytest.approx([-math.pi / 2, 0.0])


def test_a_reference_without_a_c_form_is_read_from_the_inputs():
    ramp = TrajectoryReference(lambda t: [t, 0.0], lambda t: [1.0, 0.0], lambda t: [0.0, 0.0], n_dof=2)
    assert generator_of(ramp, 2).kind is None and generator_of(ramp, 2).source == 0
    with pytest.raises(InvalidArgumentError, match="reference_source: the FMU cannot generate a TrajectoryReference"):
        generator_of(ramp, 2, 1)
    with pytest.raises(InvalidArgumentError, match=r"reference_source: expected 0 \(the inputs\) or 1"):
        generator_of(BLOCKS["sinusoid"], 2, 2)


@pytest.mark.parametrize("change", [
    {"reference_source": 2},
    {"reference_kind": -1},  # the generator asked for, none exported
    {"reference_kind": 3},
    {"reference_kind": 2, "ref_duration": 0.0},
    {"ref_amplitude1": math.inf},
])
def test_the_fmu_refuses_a_bad_generator(fmus, change):
    unit = Unit(fmus.path("BaLSIController", "2.0"), "controller")
    try:
        with pytest.raises(FMICallException):  # the parameter check at fmi2ExitInitializationMode
            unit.initialize(0.0, 1.0, {**generating(BLOCKS["sinusoid"]), **change})
    finally:
        unit.close()


@pytest.mark.slow
def test_a_host_with_only_plant_and_controller_runs_a_moving_reference(tmp_path):
    """libcosim (Jacobi) on export-loop's SSP: no reference component, no tau_applied."""
    pytest.importorskip("libcosimpy")
    from libcosimpy.CosimExecution import CosimExecution
    from libcosimpy.CosimLogging import CosimLogLevel, log_output_level
    from libcosimpy.CosimObserver import CosimObserver

    from balsi.fmi import export_loop

    h, stop = 1e-3, 10.0
    sc = balsi.load_scenario("paper").replace({"simulation.horizon": stop, "reference": {
        "kind": "sinusoid", "amplitude": [0.3, 0.2], "frequency": [1.0, 1.5], "offset": [-math.pi / 2, 0.0]}})
    case = sc.build()
    names = case.model.parameter_names
    py = balsi.simulate(case)
    theta = np.array([py.output(f"{p}_hat")[-1] for p in names])

    def tracking(q, qd):
        q_des, qd_des, _ = case.reference_block.evaluate(stop)
        return float(np.sqrt(np.sum((np.asarray(q) - q_des) ** 2) + np.sum((np.asarray(qd) - qd_des) ** 2)))

    e_py = tracking([py.output(f"q{i}")[-1] for i in (1, 2)], [py.output(f"qd{i}")[-1] for i in (1, 2)])
    archive = export_loop(tmp_path, case, q0=sc.initial.q, qd0=sc.initial.qd, step=h, applied=False)
    log_output_level(CosimLogLevel.ERROR)
    ratios = {}
    for source in (1, 0):  # the export's default for a moving reference (the generator), then the inputs
        ex = CosimExecution.from_ssp_file(str(archive))
        idx = {s.name.decode(): s.index for s in ex.slave_infos()}
        c, p = idx["controller"], idx["plant"]
        cv = {v.name.decode(): v.reference for v in ex.slave_variables(c)}
        pv = {v.name.decode(): v.reference for v in ex.slave_variables(p)}
        if source == 0:
            ex.integer_initial_value(c, cv["reference_source"], 0)
        last = CosimObserver.create_last_value()
        ex.add_observer(last)
        assert ex.simulate_until(int(round(stop * 1e9)))
        got = np.array(last.last_real_values(c, [cv[f"{k}_hat"] for k in names]))
        assert np.max(np.abs(got - theta)) <= 1e-4 * np.max(np.abs(theta))  # identification: either way
        q = last.last_real_values(p, [pv[f"q{i}"] for i in (1, 2)])
        qd = last.last_real_values(p, [pv[f"qd{i}"] for i in (1, 2)])
        ratios[source] = tracking(q, qd) / e_py
    assert ratios[1] <= 10.0, ratios
    # the unconnected inputs hold the reference at t = 0 (measured 55 times off at 10 s): the check can fail
    assert ratios[0] > 10.0, ratios
