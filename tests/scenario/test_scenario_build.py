"""Scenario.build(): the pendulum model against a symbolic derivation, the built loops, plants
from Python factories written by the test, noise, and the arm's FMU as plant."""

import math
import textwrap

import control as ct
import numpy as np
import pytest
import sympy as sp

import balsi
from balsi.hybrid import SimulationOptions
from balsi.models import Pendulum
from balsi.scenario import Scenario, load_scenario
from balsi.scenario.build import build_case

# -- the pendulum model -------------------------------------------------------------------

PENDULUM_PARAMETERS = [{}, {"m": 2.3, "lc": 0.71, "I": 0.04, "g": 9.80665}, {"m": 0.2, "lc": 0.0, "I": 0.3}]


def symbolic_pendulum():
    """Euler–Lagrange from the geometry: a rigid body on a pivot, angle from the downward vertical."""
    q, w, m, lc, inertia, g = sp.symbols("q w m lc I g", real=True)
    com = sp.Matrix([lc * sp.sin(q), -lc * sp.cos(q)])  # y up, the body hangs at q = 0
    v = com.diff(q) * w
    kinetic = (m * v.dot(v) + inertia * w**2) / 2
    potential = m * g * com[1]
    M = sp.diff(kinetic, w, 2)
    G = sp.diff(potential, q)
    args = (q, w, m, lc, inertia, g)
    return {
        "M": sp.lambdify(args, M), "G": sp.lambdify(args, G), "momentum": sp.lambdify(args, M * w),
        "rate": sp.lambdify(args, -G), "energy": sp.lambdify(args, kinetic + potential),
    }


@pytest.mark.parametrize("params", PENDULUM_PARAMETERS)
def test_pendulum_matches_a_symbolic_derivation(params):
    sym = symbolic_pendulum()
    model = Pendulum(**params)
    phys = (model.m, model.lc, model.I, model.g)
    theta = model.base_parameters()
    rng = np.random.default_rng(3)
    for q, w in rng.uniform(-4.0, 4.0, size=(20, 2)):
        args = (q, w, *phys)
        assert model.mass_matrix([q])[0, 0] == pytest.approx(float(sym["M"](*args)), rel=1e-13)
        assert model.gravity([q])[0] == pytest.approx(float(sym["G"](*args)), rel=1e-12, abs=1e-12)
        assert model.coriolis_matrix([q], [w])[0, 0] == 0.0
        expected = float(sym["momentum"](*args))
        assert (model.momentum_regressor([q], [w]) @ theta)[0] == pytest.approx(expected, rel=1e-13)
        assert (model.momentum_rate_regressor([q], [w]) @ theta)[0] == pytest.approx(
            float(sym["rate"](*args)), rel=1e-12, abs=1e-12)
        assert model.energy([q], [w]) == pytest.approx(float(sym["energy"](*args)), rel=1e-12, abs=1e-12)


def test_pendulum_rejects_unphysical_parameters():
    for kwargs, message in [({"m": 0.0}, "Pendulum.m must be positive"), ({"lc": -1.0}, "Pendulum.lc must be >= 0"),
                            ({"g": math.nan}, "Pendulum.g must be a finite number"),
                            ({"I": 0.0, "lc": 0.0}, "inertia about the pivot")]:
        with pytest.raises(balsi.InvalidArgumentError, match=message):
            Pendulum(**kwargs)


# -- built-in scenarios -------------------------------------------------------------------


def test_pendulum_scenario_identifies_both_parameters_and_regulates():
    case = load_scenario("pendulum").build()
    assert case.theta_names == ("J", "mgl") and case.unknown == ("J", "mgl")
    np.testing.assert_array_equal(case.theta_true, Pendulum().base_parameters())
    np.testing.assert_array_equal(case.theta_hat0, [0.3, 3.0])
    res = balsi.simulate(case)
    first = res.events.filter(block="identifier")[0]
    assert first.info["rank"] == 2
    np.testing.assert_allclose(first.info["theta_after"], case.theta_true, rtol=1e-7)
    assert abs(res.output("e_q1")[-1]) < 2e-3 and res.t[-1] == case.horizon
    # The companion loop keeps θ̂0 and does not regulate.
    fixed = load_scenario("pendulum").build(identify=False)
    assert fixed.estimator_block.name == "estimate" and not fixed.identify
    res_fixed = balsi.simulate(fixed)
    assert len(res_fixed.events) == 0 and abs(res_fixed.output("e_q1")[-1]) > 0.5
    np.testing.assert_array_equal(res_fixed.output("mgl_hat"), 3.0)


def test_case_fields_are_typed():
    sc = load_scenario("paper").replace({"simulation.horizon": 2.0, "simulation.max_step": 0.05})
    case = sc.build()
    assert case.scenario == sc and case.name == "paper" and case.identify
    assert case.solver == SimulationOptions(method="DOP853", rtol=1e-9, atol=1e-11, max_step=0.05)
    assert case.signals["q"] == ("q1", "q2") and case.signals["theta_hat"][0] == "a1_hat"
    np.testing.assert_allclose(case.q_des, [-math.pi / 2, 0.0])
    assert case.t_eval[0] == 0.0 and case.t_eval[-1] == 2.0 and case.t_eval.size == 201
    assert case.plant_block.name == "plant" and case.estimator_block.name == "identifier"
    assert case.period == 5.0 and case.margin.gain == 0.8 and case.lyapunov.velocity_weight == 2.5
    # The read-only views for code written before the typed fields.
    assert case.meta["theta_names"] == case.theta_names and case.blocks["controller"] is case.controller_block
    with pytest.raises(TypeError):
        case.meta["period"] = 1.0  # type: ignore[index]


def test_other_references_update_laws_and_parameter_sets():
    sc = load_scenario("paper").replace({
        "reference": {"kind": "sinusoid", "amplitude": 0.2, "frequency": [1.0, 2.0], "offset": [-1.5, 0.0]},
        "identifier.update": "relaxed", "identifier.gamma": 50.0,
        "identifier.parameter_set": "box", "identifier.bounds": {"a1": [0.0, 10.0]},
        "simulation.horizon": 1.0,
    })
    case = sc.build()
    np.testing.assert_allclose(case.reference_block.amplitude, [0.2, 0.2])
    np.testing.assert_allclose(case.q_des, [-1.5 + 0.2 * math.sin(1.0), 0.2 * math.sin(2.0)])
    ident = case.estimator_block
    assert ident.update_law.gamma == 50.0
    assert ident.parameter_set.lower[0] == 0.0 and ident.parameter_set.upper[0] == 10.0
    assert np.isinf(ident.parameter_set.upper[1])
    jerk = load_scenario("pendulum").replace(
        "reference", {"kind": "minimum_jerk", "q_start": [0.0], "q_end": [1.0], "duration": 2.0}).build()
    np.testing.assert_allclose(jerk.q_des, [1.0])


def test_noise_makes_the_measurements_noisy_and_keeps_the_true_state():
    case = load_scenario("pendulum").replace({"noise.angle": 1e-3, "noise.rate": 2e-3, "noise.seed": 4,
                                              "simulation.horizon": 1.0}).build()
    res = balsi.simulate(case)
    measured, true = res.output("q1"), res.state("plant_q1")
    nq, nqd = case.plant_block.noise
    assert (nq.std, nqd.std, nq.seed) == (1e-3, 2e-3, 8)
    np.testing.assert_allclose(measured - true, nq.sample(res.t)[0], atol=1e-15)
    assert 0 < np.max(np.abs(measured - true)) < 1e-2
    with pytest.raises(balsi.ScenarioError, match="^noise: measurement noise needs a plant given by a model"):
        load_scenario("paper-fmu").replace("noise.angle", 1e-3).build()


# -- plants from Python factories ---------------------------------------------------------

MODULE = '''
import math
import numpy as np
import control as ct
from balsi.models import EulerLagrangeModel


class Cart(EulerLagrangeModel):
    """A cart on a spring with Coulomb-free viscous damping: m x'' + k x = f; theta = [m, k]."""

    n_dof, parameter_names = 1, ("mass", "stiffness")

    def __init__(self, mass=2.0, stiffness=3.0):
        self.mass, self.stiffness = mass, stiffness

    def base_parameters(self):
        return np.array([self.mass, self.stiffness])

    def _mass_matrix(self, q, th):
        return np.array([[th[0]]])

    def _coriolis_matrix(self, q, qd, th):
        return np.zeros((1, 1))

    def _gravity(self, q, th):
        return np.array([th[1] * q[0]])

    def _momentum_regressor(self, q, qd):
        return np.array([[qd[0], 0.0]])

    def _momentum_rate_regressor(self, q, qd):
        return np.array([[0.0, -q[0]]])


def cart(mass=2.0, stiffness=3.0):
    return Cart(mass, stiffness)


def cart_block(mass=2.0, stiffness=3.0):
    """The same cart as a bare python-control block (its parameters unknown to balsi)."""
    return ct.nlsys(lambda t, x, u, p: [x[1], (u[0] - stiffness * x[0]) / mass], None,
                    inputs=["tau1"], states=["q1", "qd1"], outputs=["q1", "qd1"], name="cart")
'''

SCENARIO = '''
name = "cart"
description = "a cart on a spring, written from scratch"

[plant]
factory = "{module}:cart"
mass = 1.5
stiffness = 4.0

[reference]
q_des = [0.5]

[identifier]
theta_hat0 = {{ mass = 1.0, stiffness = 2.0 }}
period = 1.0

[initial]
q = [0.0]

[simulation]
horizon = 6.0
'''


@pytest.fixture
def cart_module(tmp_path, monkeypatch):
    name = f"cart_factory_{abs(hash(str(tmp_path))) % 10**8}"
    (tmp_path / f"{name}.py").write_text(textwrap.dedent(MODULE))
    monkeypatch.syspath_prepend(str(tmp_path))
    return name


def test_scenario_from_scratch_with_a_factory_plant(cart_module, tmp_path):
    path = tmp_path / "cart.toml"
    path.write_text(SCENARIO.format(module=cart_module))
    sc = Scenario.from_toml(path).trust()
    assert Scenario.from_toml_text(sc.to_toml()) == sc
    case = sc.build()
    assert case.theta_names == ("mass", "stiffness") and case.model.mass == 1.5
    np.testing.assert_array_equal(case.theta_true, [1.5, 4.0])
    res = balsi.simulate(case)
    first = res.events.filter(block="identifier")[0]
    np.testing.assert_allclose(first.info["theta_after"], [1.5, 4.0], rtol=1e-7)
    assert abs(res.output("e_q1")[-1]) < 1e-2
    # Analytic check of the closed loop with the true parameters: backstepping with
    # alpha = beta = 1 gives e1'' + 2 e1' + 2 e1 = 0 once theta_hat = theta.
    t0 = first.t
    k0 = np.searchsorted(res.t, t0, side="right")
    e, ed = res.output("e_q1")[k0], res.output("e_qd1")[k0]
    t = res.t[-1] - res.t[k0]
    # e(t) = exp(-t) (A cos t + B sin t), A = e(0), B = e'(0) + e(0)
    expected = math.exp(-t) * (e * math.cos(t) + (ed + e) * math.sin(t))
    assert res.output("e_q1")[-1] == pytest.approx(expected, abs=1e-6)


def test_factory_returning_a_block_needs_a_model_and_has_no_truth(cart_module):
    text = SCENARIO.format(module=cart_module).replace(":cart\"", ":cart_block\"")
    sc = Scenario.from_toml_text(text).trust()
    with pytest.raises(balsi.ScenarioError, match="^model: required when the plant is not a model"):
        sc.build()
    sc = sc.replace("model", {"factory": f"{cart_module}:cart", "mass": 1.5, "stiffness": 4.0})
    case = sc.build()
    assert case.theta_true is None and isinstance(case.plant_block, ct.NonlinearIOSystem)
    res = balsi.simulate(case)
    np.testing.assert_allclose(res.events.filter(block="identifier")[0].info["theta_after"], [1.5, 4.0], rtol=1e-7)


def test_factory_errors(cart_module):
    sc = Scenario.from_toml_text(SCENARIO.format(module=cart_module)).trust()
    with pytest.raises(balsi.ScenarioError, match="^plant: the arguments do not fit"):
        sc.replace("plant.colour", "red").build()
    with pytest.raises(balsi.ScenarioError, match="^plant.factory: expected the factory to return"):
        sc.replace("plant", {"factory": "builtins:dict", "x": 4.0}).replace("model", {"model": "pendulum"}).build()


def test_build_overrides_for_python_callers():
    from balsi.identify import TwoLinkConsistentSet

    sc = load_scenario("paper").replace({"simulation.horizon": 1.0,
                                         "identifier.theta_hat0": {"a1": 3.0, "a2": 0.9, "a3": 1.0, "a4": 0.1}})
    case = build_case(sc, parameter_set=TwoLinkConsistentSet(1e-3), margin=lambda e: 2.0 * float(e @ e))
    assert case.margin(np.ones(4)) == 8.0


# -- the arm's own FMU -----------------------------------------------------------------------


@pytest.mark.slow
def test_paper_fmu_builds_its_fmu_once_and_matches_the_python_plant(tmp_path, monkeypatch):
    monkeypatch.setenv("BALSI_CACHE_DIR", str(tmp_path / "cache"))
    sc = load_scenario("paper-fmu").replace("simulation.horizon", 3.0)
    case = sc.build()
    assert case.plant_block.nstates == 4
    np.testing.assert_array_equal(case.theta_true, case.model.base_parameters())  # declared: theta_true = "model"
    fmus = list((tmp_path / "cache" / "fmus").glob("*/TwoLinkArm-fmi2.fmu"))
    assert len(fmus) == 1
    stamp = fmus[0].stat().st_mtime_ns
    sc.build()  # cached: not rebuilt
    assert fmus[0].stat().st_mtime_ns == stamp
    res = balsi.simulate(case)
    python = load_scenario("paper").replace("simulation.horizon", 3.0).build()
    res_py = balsi.simulate(python)
    ev, ev_py = res.events.filter(block="identifier")[0], res_py.events.filter(block="identifier")[0]
    assert ev.t == pytest.approx(ev_py.t, abs=1e-6)
    np.testing.assert_allclose(ev.info["theta_after"], ev_py.info["theta_after"], rtol=1e-5, atol=1e-7)
    # Without the declaration the truth is unknown; a table must name every parameter.
    plant = {"fmu": "builtin:TwoLinkArm-fmi2", "interface": "me"}
    assert sc.replace("plant", plant).build().theta_true is None
    truth = dict(zip(case.theta_names, case.theta_true.tolist()))
    np.testing.assert_array_equal(sc.replace("plant.theta_true", truth).build().theta_true, case.theta_true)
    message = "^plant.theta_true: expected a value for every parameter, missing b2s"
    with pytest.raises(balsi.ScenarioError, match=message):
        sc.replace("plant.theta_true", {k: v for k, v in truth.items() if k != "b2s"}).build()
    with pytest.raises(balsi.ScenarioError, match="^plant.theta_true.zz: unknown parameter"):
        sc.replace("plant.theta_true", {**truth, "zz": 1.0}).build()
    with pytest.raises(balsi.ScenarioError, match='^plant.fmu: expected "builtin:NAME-fmi2"'):
        sc.replace("plant.fmu", "builtin:TwoLinkArm").build()
    with pytest.raises(balsi.ScenarioError, match="^plant.fmu: cannot build 'builtin:NoSuchModel-fmi2'"):
        sc.replace("plant.fmu", "builtin:NoSuchModel-fmi2").build()


# -- URDF plants (balsi.models.RigidBodyModel, from the robots work) ------------------------


def test_urdf_plants_call_the_urdf_loader_with_the_scenarios_settings(tmp_path, monkeypatch):
    """The wiring only: RigidBodyModel itself is tested where it lives. A stand-in records the calls."""
    import balsi.models

    calls = []

    class FakeRobot(Pendulum):
        @classmethod
        def from_urdf(cls, path, *, gravity=(0.0, 0.0, -9.81), locked_joints=()):
            calls.append(("from_urdf", path, gravity, locked_joints))
            return cls()

        def with_payload(self, link, mass, com, inertia, *, name="payload"):
            calls.append(("with_payload", link, mass, com, inertia.tolist(), name))
            return Pendulum(m=1.0 + mass)

    (tmp_path / "arm.urdf").write_text("<robot/>")
    text = textwrap.dedent('''
        name = "robot"
        [plant]
        urdf = "arm.urdf"
        gravity = [0.0, -9.81, 0.0]
        locked_joints = { wrist = 0.5 }
        payload = { link = "tool0", mass = 2.0, com = [0, 0, 0.05], inertia = [0.004, 0.004, 0.002] }
        [identifier]
        theta_hat0 = "model"
        [simulation]
        horizon = 1.0
    ''')
    sc = Scenario.from_toml_text(text, base_dir=tmp_path)
    assert Scenario.from_toml_text(sc.to_toml()) == sc
    with pytest.raises(balsi.ScenarioError, match="^plant.urdf: .*not a valid URDF"):
        sc.build()  # the real loader reads the file
    monkeypatch.setattr(balsi.models, "RigidBodyModel", FakeRobot, raising=False)
    case = sc.build()
    assert calls == [
        ("from_urdf", str((tmp_path / "arm.urdf").resolve()), (0.0, -9.81, 0.0), {"wrist": 0.5}),
        ("with_payload", "tool0", 2.0, [0.0, 0.0, 0.05], [0.004, 0.004, 0.002], "payload"),
    ]
    assert case.model.m == 3.0 and case.theta_true.tolist() == Pendulum(m=3.0).base_parameters().tolist()
    for bad, message in [({"gravity": [0.0, 1.0]}, "plant.gravity: expected 3 numbers"),
                         ({"payload": {"link": "x", "mass": 1.0, "com": [0, 0, 0]}}, "plant.payload.inertia: missing"),
                         ({"payload": {"link": "x", "mass": -1.0, "com": [0, 0, 0], "inertia": [1, 1, 1]}},
                          "plant.payload.mass: expected a positive number"),
                         ({"locked_joints": [1]}, "plant.locked_joints: expected a non-empty list of names")]:
        with pytest.raises(balsi.ScenarioError) as info:
            sc.replace({f"plant.{k}": v for k, v in bad.items()})
        assert str(info.value).startswith(message), str(info.value)
