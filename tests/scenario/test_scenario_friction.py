"""Scenario keys friction, armature and coulomb_velocity, and the paper loop with friction."""

import numpy as np
import pytest

import balsi
from balsi.core import ScenarioError
from balsi.models import Pendulum

FRICTION = {"joint1": {"viscous": 0.3, "coulomb": 0.2}, "joint2": {"viscous": 0.1, "coulomb": 0.15}}
ARMATURE = {"joint1": 0.05, "joint2": 0.02}
EXTRA = ["joint2_ia", "joint1_fv", "joint2_fv", "joint1_fc", "joint2_fc"]


def paper_with_friction(**more):
    return balsi.load_scenario("paper").replace({
        "plant.friction": FRICTION, "plant.armature": ARMATURE,
        "identifier.unknown": ["a1", "a2", "a3", "a4", *EXTRA],
        **{f"identifier.theta_hat0.{n}": 0.0 for n in EXTRA}, **more,
    })


def test_keys_reach_the_model_and_survive_a_toml_round_trip():
    sc = paper_with_friction(**{"plant.coulomb_velocity": 0.02})
    case = sc.build()
    assert case.theta_names[7:] == tuple(EXTRA)
    assert case.model.coulomb_velocity == 0.02 and case.model.describe_base()["a1"] == "a1 + joint1_ia"
    again = balsi.Scenario.from_toml_text(sc.to_toml())
    assert again == sc and again.digest == sc.digest
    assert "friction = { joint1 = { viscous = 0.3, coulomb = 0.2 }" in sc.to_toml()
    assert sc.get("plant.friction.joint2.coulomb") == 0.15


def test_the_model_section_takes_the_keys_too():
    sc = balsi.load_scenario("pendulum").replace({
        "model": {"model": "pendulum", "friction": {"joint1": {"viscous": 0.1}}},
        "plant.friction": {"joint1": {"viscous": 0.1}},
    })
    case = sc.build()
    assert case.model.parameter_names == ("J", "mgl", "joint1_fv") and case.theta_true is not None


def test_a_factory_gets_them_as_keyword_arguments():
    sc = balsi.load_scenario("pendulum").replace(
        "plant", {"factory": "balsi.models:Pendulum", "m": 2.0, "armature": {"joint1": 0.1},
                  "friction": {"joint1": {"coulomb": 0.2}}, "coulomb_velocity": 0.03})
    model = sc.build().model
    assert isinstance(model, Pendulum) and model.parameter_names == ("J", "mgl", "joint1_fc")
    assert model.armature == {"joint1": 0.1} and model.coulomb_velocity == 0.03


@pytest.mark.parametrize("changes, message", [
    ({"plant.friction.joint3.viscous": 1.0}, "plant.friction.joint3: unknown joint; expected one of joint1, joint2"),
    ({"plant.friction.joint1.viscus": 1.0}, "plant.friction.joint1.viscus: unknown key; expected one of viscous"),
    ({"plant.friction.joint1.viscous": -0.1},
     "plant.friction.joint1.viscous: expected a non-negative number, got -0.1"),
    ({"plant.friction.joint1.coulomb": float("nan")}, "plant.friction.joint1.coulomb: expected a non-negative number"),
    ({"plant.friction.joint1": 0.3}, "plant.friction.joint1: expected a table, got 0.3"),
    ({"plant.armature.joint2": "big"}, 'plant.armature.joint2: expected a non-negative number, got "big"'),
    ({"plant.armature.elbow": 0.1}, "plant.armature.elbow: unknown joint"),
    ({"plant.coulomb_velocity": 0.0}, "plant.coulomb_velocity: expected a positive number, got 0.0"),
    ({"model": {"model": "two_link", "friction": {"joint1": {"dry": 1.0}}}}, "model.friction.joint1.dry: unknown key"),
])
def test_bad_keys_are_errors_naming_them(changes, message):
    with pytest.raises(ScenarioError, match=message):
        balsi.load_scenario("paper").replace(changes)


def test_an_fmu_plant_takes_its_friction_as_start_values():
    with pytest.raises(ScenarioError, match="plant.friction: unknown key; expected one of fmu, interface"):
        balsi.load_scenario("paper-fmu").replace("plant.friction", FRICTION)


def test_a_factory_whose_model_has_other_joints_is_refused_at_the_build():
    sc = balsi.load_scenario("pendulum").replace(
        "plant", {"factory": "balsi.models:Pendulum", "friction": {"elbow": {"coulomb": 0.2}}})
    with pytest.raises(ScenarioError, match=r"Pendulum.friction: unknown joint 'elbow'; expected one of joint1"):
        sc.build()


def _identified(backend):
    sc = paper_with_friction(**{"simulation.backend": backend})
    case = sc.build()
    res = balsi.simulate(case)
    theta = np.asarray(res.events[-1].info["theta_after"])
    truth = case.theta_true
    for name in case.unknown:
        i = case.theta_names.index(name)
        assert abs(theta[i] - truth[i]) <= 1e-6 * max(abs(truth[i]), 1.0), name
    assert np.linalg.norm(res.x[:2, -1] - case.q_des) < 1e-3  # and the loop regulates
    return theta


def test_the_paper_loop_identifies_friction_and_armature_on_the_python_path():
    _identified("python")


@pytest.mark.slow
def test_the_paper_loop_identifies_friction_and_armature_compiled():
    _identified("compiled")
