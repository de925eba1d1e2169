"""The arm FMUs against the Python plant balsi.models.TwoLinkArm under the same torques."""

from __future__ import annotations

import numpy as np
import pytest

import balsi
from balsi.core import periodic_event
from balsi.fmi import load
from balsi.models import TwoLinkArm

from support.fmi_fixtures import VERSIONS, comm_samples, fmus  # noqa: F401 - pytest fixture

NAMES = ["q1", "q2", "qd1", "qd2"]


def torque(t):
    return np.array([np.sin(t), 0.5 * np.cos(2.0 * t)])


def python_reference(arm, x0, horizon, t_eval):
    return balsi.simulate(arm.plant(), x0, horizon, inputs=torque, t_eval=t_eval, rtol=1e-12, atol=1e-13)


@pytest.mark.parametrize("v", VERSIONS)
@pytest.mark.slow
def test_model_exchange_matches_the_python_plant_over_20_s(fmus, v):
    arm = TwoLinkArm()
    x0 = [0.1, 0.5, 0.0, 0.2]
    t = np.linspace(0.0, 20.0, 401)
    ref = python_reference(arm, x0, 20.0, t)
    with load(fmus.path("TwoLinkArm", v), "me", name="arm") as block:
        assert block.state_labels == NAMES and block.input_labels == ["tau1", "tau2"]
        assert block.feedthrough is False
        res = balsi.simulate(block, x0, 20.0, inputs=torque, t_eval=t, rtol=1e-12, atol=1e-13)
    assert np.max(np.abs(res.x - ref.x)) <= 1e-6
    assert np.max(np.abs(res.y[:4] - res.x)) == 0.0  # the first outputs are the states
    assert res.y.shape[0] == 6  # then tau1_applied, tau2_applied (the torque at the last event)
    assert np.ptp(ref.x[0]) > 1.0  # the arm really moves


@pytest.mark.parametrize("v", VERSIONS)
def test_parameters_map_to_the_python_model(fmus, v):
    params = dict(m1=1.3, l1=0.9, lc1=0.4, I1=0.1, me=1.5, lce=0.5, Ie=0.2, delta_e=0.3, g=9.0)
    arm = TwoLinkArm(**params, gravity_sign=1)
    x0 = [0.2, -0.4, 0.3, 0.0]
    t = np.linspace(0.0, 5.0, 101)
    ref = python_reference(arm, x0, 5.0, t)
    with load(fmus.path("TwoLinkArm", v), "me", start_values={**params, "gravity_sign": 1}) as block:
        res = balsi.simulate(block, x0, 5.0, inputs=torque, t_eval=t, rtol=1e-12, atol=1e-13)
        theta = block.instance.channel(["a1", "a2", "a3", "a4", "b1", "b2c", "b2s"]).get()
    assert np.max(np.abs(res.x - ref.x)) <= 1e-7
    assert np.allclose(theta, arm.base_parameters(), rtol=1e-14, atol=1e-14)


@pytest.mark.parametrize("v", VERSIONS)
def test_friction_and_armature_parameters_map_to_the_python_model(fmus, v):
    """The FMU's ia, fv, fc, coulomb_velocity: the same terms as TwoLinkArm(friction=, armature=)."""
    values = dict(ia1=0.05, ia2=0.02, fv1=0.3, fv2=0.1, fc1=0.2, fc2=0.15, coulomb_velocity=0.05)
    arm = TwoLinkArm(friction={"joint1": {"viscous": 0.3, "coulomb": 0.2}, "joint2": {"viscous": 0.1, "coulomb": 0.15}},
                     armature={"joint1": 0.05, "joint2": 0.02}, coulomb_velocity=0.05)
    x0 = [0.2, -0.4, 0.3, 0.0]
    t = np.linspace(0.0, 5.0, 101)
    ref = python_reference(arm, x0, 5.0, t)
    plain = python_reference(TwoLinkArm(), x0, 5.0, t)
    rng = np.random.default_rng(21)
    with load(fmus.path("TwoLinkArm", v), "me", start_values=values) as block:
        res = balsi.simulate(block, x0, 5.0, inputs=torque, t_eval=t, rtol=1e-12, atol=1e-13)
        for _ in range(100):  # the FMU's C right-hand side at random states
            x, u = np.concatenate((rng.normal(0, 2, 2), rng.normal(0, 0.1, 2))), rng.normal(0, 5, 2)
            want = np.concatenate((x[2:], arm.forward_dynamics(x[:2], x[2:], u)))
            np.testing.assert_allclose(block.updfcn(5.0, x, u, None), want, rtol=1e-12, atol=1e-12)
    assert np.max(np.abs(res.x - ref.x)) <= 1e-7
    assert np.max(np.abs(plain.x - ref.x)) > 0.1  # the terms matter


def test_the_fmu_friction_defaults_are_the_models():
    from balsi.fmi.build import sources_root
    from balsi.fmi.spec import read_spec
    from balsi.models.friction import COULOMB_VELOCITY

    spec = read_spec(sources_root() / "models" / "TwoLinkArm")
    assert spec.variable("coulomb_velocity").start == COULOMB_VELOCITY
    assert [spec.variable(n).start for n in ("ia1", "ia2", "fv1", "fv2", "fc1", "fc2")] == [0.0] * 6


def _zoh_reference(arm, x0, horizon, h):
    """The Python plant with the torque sampled at t_k = k h and held; a periodic event
    restarts the solver at every t_k so it never steps across a jump of the torque."""
    hold = lambda t: torque(np.floor(t / h + 1e-9) * h)  # noqa: E731
    tk = np.arange(0.0, horizon + h / 2, h)
    res = balsi.simulate(arm.plant(), x0, horizon, inputs=hold, events=[periodic_event("sample", h)],
                         rtol=1e-10, atol=1e-11)
    return tk, comm_samples(res, tk, NAMES)


def _cs_run(path, x0, horizon, h, cs_step=None):
    start = dict(zip(NAMES, x0))
    if cs_step is not None:
        start["cs_step"] = cs_step
    with load(path, "cs", step=h, start_values=start) as block:
        res = balsi.simulate(block, None, horizon, inputs=torque)
    tk = np.arange(0.0, horizon + h / 2, h)
    return tk, comm_samples(res, tk, NAMES)


X0_HANGING = [np.pi / 2 + 0.2, 0.3, 0.0, 0.0]  # near the hanging equilibrium: no chaotic growth


@pytest.mark.slow
def test_co_simulation_error_is_the_zoh_error_and_shrinks_with_the_step(fmus):
    """CS samples the torque at t_k and holds it: the difference to the continuous
    plant is first order in the communication step h; against the plant driven by the
    same held torque only the internal RK4 error remains."""
    arm = TwoLinkArm()
    horizon = 6.0
    smooth = balsi.simulate(arm.plant(), X0_HANGING, horizon, inputs=torque, rtol=1e-11, atol=1e-12)
    errors = {}
    for h in (0.04, 0.02):
        tk, X = _cs_run(fmus.path("TwoLinkArm", "2.0"), X0_HANGING, horizon, h)
        errors[h] = np.max(np.abs(X - _at(smooth, tk)))
        if h == 0.04:
            tz, Z = _zoh_reference(arm, X0_HANGING, horizon, h)
            assert np.max(np.abs(X - Z)) <= 1e-8  # default cs_step = 1e-3: the RK4 error only
    assert errors[0.04] <= 2.0 * 0.04 and errors[0.02] <= 2.0 * 0.02  # measured about 1.4 h
    assert 1.7 <= errors[0.04] / errors[0.02] <= 2.3  # first order in h


def _at(res, tk):
    return np.array([np.interp(tk, res.t, res.x[i]) for i in range(4)])


@pytest.mark.slow
def test_co_simulation_integrator_error_is_fourth_order_in_cs_step(fmus):
    """The internal RK4 error against a run with cs_step = 1e-3 (itself within 1e-8 of
    the independent ZOH reference, see the test above): 2^4 = 16 per halving."""
    horizon, h = 6.0, 0.04
    path = fmus.path("TwoLinkArm", "3.0")
    _, fine = _cs_run(path, X0_HANGING, horizon, h, cs_step=1e-3)
    err = {cs: np.max(np.abs(_cs_run(path, X0_HANGING, horizon, h, cs_step=cs)[1] - fine)) for cs in (0.02, 0.01)}
    assert 10.0 <= err[0.02] / err[0.01] <= 22.0
    assert err[0.01] <= 1e-4


def test_fmpy_model_exchange_agrees_with_balsi(fmus):
    """fmpy's own master (CVODE) on the FMU against balsi's Python plant."""
    from fmpy import simulate_fmu

    arm = TwoLinkArm()
    x0 = [0.1, 0.5, 0.0, 0.2]
    t = np.linspace(0.0, 2.0, 21)
    ref = balsi.simulate(arm.plant(), x0, 2.0, inputs=[0.3, -0.2], t_eval=t, rtol=1e-12, atol=1e-13)
    inp = np.array([(0.0, 0.3, -0.2), (2.0, 0.3, -0.2)], dtype=[("time", float), ("tau1", float), ("tau2", float)])
    out = simulate_fmu(str(fmus.path("TwoLinkArm", "3.0")), fmi_type="ModelExchange", stop_time=2.0,
                       relative_tolerance=1e-10, output_interval=0.1, input=inp,
                       start_values=dict(zip(NAMES, x0)))
    got = np.array([np.interp(t, out["time"], out[n]) for n in NAMES])
    assert np.max(np.abs(got - ref.x)) <= 1e-6
