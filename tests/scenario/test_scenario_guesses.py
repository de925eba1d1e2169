"""identifier.theta_hat0: every unknown parameter needs a guess; "model" on purpose; bodies in physical form."""

from __future__ import annotations

import xml.etree.ElementTree as ET

import numpy as np
import pytest

from balsi.core.errors import ScenarioError
from balsi.models.robots import robot_path
from balsi.scenario import Scenario, load_scenario


def test_an_unknown_parameter_without_a_guess_is_an_error_naming_every_one():
    sc = load_scenario("pendulum")
    with pytest.raises(ScenarioError, match=r'^identifier.theta_hat0: expected a guess for every unknown parameter, '
                       r'missing J, mgl; give their values \(identifier.theta_hat0.J = ...\), or theta_hat0 = "model"'):
        sc.replace("identifier.theta_hat0", {}).build()
    with pytest.raises(ScenarioError, match="missing mgl; give its value"):
        sc.replace("identifier.theta_hat0", {"J": 0.3}).build()
    # Known parameters need none: they take the model's values.
    case = sc.replace({"identifier.unknown": ["J"], "identifier.theta_hat0": {"J": 0.3}}).build()
    assert case.theta_hat0.tolist() == [0.3, 1.0 * 9.81 * 0.5]


def test_model_starts_at_the_models_values_and_round_trips():
    sc = load_scenario("pendulum").replace("identifier.theta_hat0", "model")
    assert 'theta_hat0 = "model"' in sc.to_toml() and Scenario.from_toml_text(sc.to_toml()) == sc
    # J = I + m lc², mgl = m g lc of the pendulum's parameters (I = 0.25, m = 1, lc = 0.5, g = 9.81)
    assert sc.build().theta_hat0.tolist() == pytest.approx([0.25 + 0.25, 9.81 * 0.5], rel=1e-15)
    with pytest.raises(ScenarioError, match=r'^identifier.theta_hat0: expected a table of initial estimates or '
                       r'"model" \(start at the model\'s values\), got "truth"$'):
        sc.replace("identifier.theta_hat0", "truth")
    with pytest.raises(ScenarioError, match="^identifier.theta_hat0: expected a table"):
        sc.replace("identifier.theta_hat0", 3.0)


def _urdf_bodies(name: str) -> dict[str, dict]:
    """Each link's mass, centre of mass and inertia about it in the link frame, read from the URDF with
    ElementTree and rotated by the inertial's rpy with scipy (independent of balsi and pinocchio)."""
    from scipy.spatial.transform import Rotation

    out = {}
    for link in ET.parse(robot_path(name)).getroot().iter("link"):
        inertial = link.find("inertial")
        if inertial is None:
            continue
        origin, i = inertial.find("origin"), inertial.find("inertia").attrib
        rpy = [float(v) for v in origin.get("rpy", "0 0 0").split()]
        R = Rotation.from_euler("xyz", rpy).as_matrix()  # URDF's fixed-axis roll, pitch, yaw
        I_c = np.array([[i["ixx"], i["ixy"], i["ixz"]], [i["ixy"], i["iyy"], i["iyz"]],
                        [i["ixz"], i["iyz"], i["izz"]]], dtype=float)
        out[link.get("name")] = {"mass": float(inertial.find("mass").get("value")),
                                 "com": [float(v) for v in origin.get("xyz").split()],
                                 "inertia": (R @ I_c @ R.T).tolist()}
    return out


def test_every_body_guessed_at_its_urdf_values_gives_the_true_base_parameters():
    sc = load_scenario("three-link")
    bodies = _urdf_bodies("three_link_spatial")
    assert sorted(bodies) == ["boom", "slider", "turret"]
    case = sc.replace("identifier.theta_hat0", bodies).build()
    np.testing.assert_allclose(case.theta_hat0, case.model.base_parameters(), rtol=1e-9, atol=1e-12)


def test_a_payload_guess_in_physical_form_is_its_standard_parameters():
    import pinocchio as pin

    sc = load_scenario("ur5-payload")
    guess = sc.identifier.theta_hat0["payload"]
    assert dict(guess) == {"mass": 0.25, "com": (0.01, 0.0, 0.05), "inertia": (5e-4, 6.25e-4, 2.5e-4)}
    case = sc.build()
    # pinocchio's own conversion: [m, m c, I about the frame origin] (its toDynamicParameters order)
    pi = pin.Inertia(0.25, np.array([0.01, 0.0, 0.05]), np.diag([5e-4, 6.25e-4, 2.5e-4])).toDynamicParameters()
    idx = [case.theta_names.index(n) for n in case.unknown]
    np.testing.assert_allclose(case.theta_hat0[idx], pi, rtol=1e-12, atol=1e-18)
    # 1/8 of the mass and of the inertias about the same centre of mass: 1/8 of every true parameter
    np.testing.assert_allclose(case.theta_hat0[idx], case.theta_true[idx] / 8, rtol=1e-12, atol=1e-18)


@pytest.mark.parametrize("guess, message", [
    ({"slider": {"mass": 1.0, "com": [0, 0, 0.1], "inertia": [0.01, 0.01, 0.002]}},
     r"^identifier.theta_hat0.slider: base parameter turret_Izz combines slider with boom, turret; guess those "
     r"bodies too, or give turret_Izz by value$"),
    ({"arm": {"mass": 1.0, "com": [0, 0, 0], "inertia": [0.1, 0.1, 0.1]}},
     r"^identifier.theta_hat0.arm: unknown body; expected a parameter name or one of the bodies turret, boom, slider$"),
    ({"slider": {"mass": 1.0, "com": [0, 0], "inertia": [0.1, 0.1, 0.1]}},
     r"^identifier.theta_hat0.slider.com: expected 3 numbers, got \[0, 0\]$"),
    ({"slider": {"mass": 1.0, "com": [0, 0, 0]}},
     r"^identifier.theta_hat0.slider.inertia: missing required key"),
    ({"slider": {"mass": -1.0, "com": [0, 0, 0], "inertia": [0.1, 0.1, 0.1]}},
     r"^identifier.theta_hat0.slider.mass: expected a positive number, got -1.0$"),
    ({"slider": {"mass": 1.0, "com": [0, 0, 0], "inertia": [0.1, 0.1, 0.1], "density": 3}},
     r"^identifier.theta_hat0.slider.density: unknown key; expected one of mass, com, inertia$"),
])
def test_bad_body_guesses_name_the_key(guess, message):
    with pytest.raises(ScenarioError, match=message):
        load_scenario("three-link").replace("identifier.theta_hat0", guess).build()


def test_a_body_guess_and_a_value_for_the_same_parameter_is_an_error():
    bodies = _urdf_bodies("three_link_spatial")
    with pytest.raises(ScenarioError, match="^identifier.theta_hat0.slider_m: given twice"):
        load_scenario("three-link").replace("identifier.theta_hat0", {**bodies, "slider_m": 1.0}).build()


def test_a_body_guess_that_no_unknown_parameter_uses_is_an_error():
    sc = load_scenario("ur5-payload")
    guess = {"payload": dict(sc.identifier.theta_hat0["payload"]),
             "wrist_3_link": {"mass": 0.2, "com": [0, 0, 0], "inertia": [1e-4, 1e-4, 1e-4]}}
    with pytest.raises(ScenarioError, match="^identifier.theta_hat0.wrist_3_link: wrist_3_link's parameters enter no "
                       "unknown base parameter"):
        sc.replace("identifier.theta_hat0", guess).build()


def test_a_physical_guess_needs_a_rigid_body_model():
    with pytest.raises(ScenarioError, match=r"^identifier.theta_hat0.link: a guess in physical form \(mass, com, "
                       r"inertia\) needs a rigid-body model"):
        load_scenario("pendulum").replace("identifier.theta_hat0", {
            "J": 0.3, "link": {"mass": 1.0, "com": [0, 0, 0], "inertia": [0.1, 0.1, 0.1]}}).build()
