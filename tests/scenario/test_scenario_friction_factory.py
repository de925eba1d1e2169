"""The scenario keys friction and armature on a factory whose model is a plain subclass.

The factory takes no friction keywords, so the scenario adds the terms with ``with_friction``;
checked against the described Pendulum with the same terms (an independent implementation) and
by the identifier recovering the true friction coefficients.
"""

import numpy as np
import pytest

import balsi
from balsi.core import ScenarioError
from balsi.models import Pendulum

FACTORY = '''
import math
import numpy as np
from balsi.models import EulerLagrangeModel


class Plain(EulerLagrangeModel):
    n_dof, parameter_names = 1, ("J", "mgl")

    def __init__(self, m):
        self.m = m

    def base_parameters(self):
        return np.array([0.25 + self.m * 0.25, self.m * 9.81 * 0.5])

    def _mass_matrix(self, q, th):
        return np.array([[th[0]]])

    def _coriolis_matrix(self, q, qd, th):
        return np.zeros((1, 1))

    def _gravity(self, q, th):
        return np.array([th[1] * math.sin(q[0])])

    def _momentum_regressor(self, q, qd):
        return np.array([[qd[0], 0.0]])

    def _momentum_rate_regressor(self, q, qd):
        return np.array([[0.0, -math.sin(q[0])]])


def plain(m=1.0):
    return Plain(m)


def block(m=1.0):
    return Plain(m).plant()
'''


def scenario(tmp_path, function="plain", **more):
    path = tmp_path / "make.py"
    path.write_text(FACTORY)
    return balsi.load_scenario("pendulum").replace({
        "plant": {"factory": f"{path}:{function}", "m": 2.0, "armature": {"joint1": 0.1},
                  "friction": {"joint1": {"viscous": 0.3, "coulomb": 0.2}}, "coulomb_velocity": 0.03},
        "identifier.unknown": ["joint1_fv", "joint1_fc"],
        "identifier.theta_hat0": {"joint1_fv": 0.1, "joint1_fc": 0.5},
        "simulation.horizon": 3.0, "identifier.period": 1.0, **more,
    })


def test_a_plain_factory_model_gets_the_terms_and_the_loop_identifies_them(tmp_path):
    case = scenario(tmp_path).build(trust=True)
    model = case.model
    described = Pendulum(m=2.0, friction={"joint1": {"viscous": 0.3, "coulomb": 0.2}}, armature={"joint1": 0.1},
                         coulomb_velocity=0.03)
    assert type(model).__name__ == "Plain" and model.parameter_names == described.parameter_names
    np.testing.assert_allclose(case.theta_true, described.base_parameters(), rtol=1e-14)
    rng = np.random.default_rng(5)
    for q, qd, tau in rng.normal(0.0, 1.0, (20, 3)):
        np.testing.assert_allclose(model.forward_dynamics([q], [qd], [tau]),
                                   described.forward_dynamics([q], [qd], [tau]), rtol=1e-12, atol=1e-12)
    res = balsi.simulate(case)  # the model has no kernels: the Python path
    theta = np.asarray(res.events[-1].info["theta_after"])
    np.testing.assert_allclose(theta, described.base_parameters(), rtol=1e-6)


def test_a_factory_block_cannot_take_the_terms(tmp_path):
    with pytest.raises(ScenarioError, match=r"plant: friction, armature, coulomb_velocity: expected a factory that "
                                            r"takes them or returns an EulerLagrangeModel, got .*block returning"):
        scenario(tmp_path, "block").build(trust=True)


def test_a_bad_joint_is_named(tmp_path):
    sc = scenario(tmp_path).replace("plant.armature", {"elbow": 0.1})
    with pytest.raises(ScenarioError, match=r"Plain.armature: unknown joint 'elbow'; expected one of joint1"):
        sc.build(trust=True)
