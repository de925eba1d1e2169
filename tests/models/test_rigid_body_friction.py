"""Joint friction and armature of RigidBodyModel against independent references.

- The mass matrix with armature against pinocchio's ``crba`` on a model of its own (built from
  the URDF by pinocchio, ``model.armature`` set by hand).
- The friction torques against a joint-by-joint computation from pinocchio's ``model.damping``
  and ``model.friction``, which pinocchio's URDF reader fills from ``<dynamics>``.
- The momentum equation d/dt((M + I_a) q̇) = τ + Cᵀq̇ − G − F_v q̇ − F_c s(q̇) by brute-force
  quadrature along a trajectory integrated by SciPy, with pinocchio's M, C and G.
- The base reduction against the numerical rank of the stacked standard regressor.
- Bad input: negative, NaN, unknown joints, fixed or locked joints.
"""

import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp
from scipy.linalg import null_space

pin = pytest.importorskip("pinocchio")

from balsi.core.errors import InvalidArgumentError
from balsi.identify import PhysicallyConsistentSet
from balsi.models import RigidBodyModel, robots

from support.quadrature import cumulative

JOINTS = ("shoulder_pan_joint", "shoulder_lift_joint", "elbow_joint", "wrist_1_joint", "wrist_2_joint",
          "wrist_3_joint")
FRICTION = {j: {"viscous": 0.5 + 0.2 * i, "coulomb": 2.0 - 0.25 * i} for i, j in enumerate(JOINTS)}
ARMATURE = {j: 0.9 - 0.15 * i for i, j in enumerate(JOINTS)}
GRAVITY = (0.3, -0.2, -9.81)


def dynamics_urdf(path):
    """ur5_like with <dynamics damping friction> on every joint (FRICTION's values)."""
    text = robots.robot_path("ur5_like").read_text()
    for j in JOINTS:
        opening = f'<joint name="{j}" type="revolute">'
        assert text.count(opening) == 1
        tag = f'<dynamics damping="{FRICTION[j]["viscous"]}" friction="{FRICTION[j]["coulomb"]}"/>'
        text = text.replace(opening, opening + tag)
    path.write_text(text)
    return path


@pytest.fixture(scope="module")
def urdf(tmp_path_factory):
    return dynamics_urdf(tmp_path_factory.mktemp("urdf") / "ur5_dynamics.urdf")


@pytest.fixture(scope="module")
def robot(urdf):
    return RigidBodyModel.from_urdf(urdf, gravity=GRAVITY, armature=ARMATURE).with_payload(
        "tool0", 1.5, [0.01, -0.02, 0.04], [3e-3, 4e-3, 2e-3]
    )


@pytest.fixture(scope="module")
def reference(urdf, robot):
    """pinocchio's own model of the file, its payload folded in, armature set by hand."""
    pm = pin.buildModelFromUrdf(str(urdf))
    pm.gravity = pin.Motion(np.array(GRAVITY), np.zeros(3))
    frame = pm.frames[pm.getFrameId("tool0")]
    c = np.array([0.01, -0.02, 0.04])
    payload = pin.Inertia(1.5, c, np.diag([3e-3, 4e-3, 2e-3]))
    pm.inertias[frame.parentJoint] = pm.inertias[frame.parentJoint] + frame.placement.act(payload)
    pm.armature = np.array([ARMATURE[j] for j in JOINTS])
    return pm


def states(n, count, seed):
    rng = np.random.default_rng(seed)
    for _ in range(count):
        # rates from 0.1 v_c to a few rad/s: the Coulomb term from linear to saturated
        yield rng.uniform(-math.pi, math.pi, n), rng.standard_normal(n) * 10.0 ** rng.uniform(-3, 0.5, n)


def friction_by_hand(pm, v, v_c):
    return np.array([pm.damping[i] * v[i] + pm.friction[i] * math.tanh(v[i] / v_c) for i in range(len(v))])


def test_urdf_dynamics_are_read_as_pinocchio_reads_them(urdf, robot, reference):
    assert robot.friction == FRICTION and robot.armature == ARMATURE
    np.testing.assert_array_equal(reference.damping, [FRICTION[j]["viscous"] for j in JOINTS])
    np.testing.assert_array_equal(reference.friction, [FRICTION[j]["coulomb"] for j in JOINTS])
    physical = robot.physical_model()
    for field in ("damping", "friction", "armature"):
        np.testing.assert_array_equal(getattr(physical, field), getattr(reference, field))
    # The keywords override the file's values, term by term.
    over = RigidBodyModel.from_urdf(urdf, friction={"elbow_joint": {"coulomb": 0.0}})
    assert over.friction["elbow_joint"] == {"viscous": FRICTION["elbow_joint"]["viscous"], "coulomb": 0.0}
    assert "elbow_joint.fc" in over.standard_parameter_names  # declared at 0: estimable


def test_mass_matrix_with_armature_is_pinocchios_crba(robot, reference):
    data = reference.createData()
    theta = robot.base_parameters()
    for q, _ in states(robot.n_dof, 200, seed=1):
        M = np.array(pin.crba(reference, data, q))
        M = np.triu(M) + np.triu(M, 1).T
        np.testing.assert_allclose(robot.mass_matrix(q), M, rtol=0, atol=1e-12)
        np.testing.assert_allclose(robot.mass_matrix(q, theta), M, rtol=0, atol=1e-12)


def test_friction_torques_and_dynamics_against_pinocchio_and_a_joint_by_joint_sum(robot, reference):
    data = reference.createData()
    n, v_c = robot.n_dof, robot.coulomb_velocity
    rng = np.random.default_rng(2)
    for q, v in states(n, 200, seed=3):
        a, tau = rng.standard_normal(n), 10.0 * rng.standard_normal(n)
        f = friction_by_hand(reference, v, v_c)
        # pinocchio's rnea has the armature (I_a q̈) but no friction.
        rnea = np.array(pin.rnea(reference, data, q, v, a))
        np.testing.assert_allclose(robot.inverse_dynamics(q, v, a), rnea + f, rtol=0, atol=1e-10)
        np.testing.assert_allclose(robot.forward_dynamics(q, v, tau), pin.aba(reference, data, q, v, tau - f),
                                   rtol=1e-10, atol=1e-10)
        # Away from the truth (the Cholesky path), at the truth scaled by 1: the same.
        theta = robot.base_parameters() * (1.0 + 1e-15)
        np.testing.assert_allclose(robot.forward_dynamics(q, v, tau, theta), pin.aba(reference, data, q, v, tau - f),
                                   rtol=1e-9, atol=1e-9)
        # The momentum form's rate: Cᵀq̇ − G − F.
        C = np.array(pin.computeCoriolisMatrix(reference, data, q, v))
        g = np.array(pin.computeGeneralizedGravity(reference, data, q))
        Y = robot.momentum_rate_regressor(q, v)
        np.testing.assert_allclose(Y @ robot.base_parameters(), C.T @ v - g - f, rtol=0, atol=1e-10)
        M = np.array(pin.crba(reference, data, q))
        M = np.triu(M) + np.triu(M, 1).T
        np.testing.assert_allclose(robot.momentum_regressor(q, v) @ robot.base_parameters(), M @ v, atol=1e-11)


def test_the_coulomb_term_is_the_regularised_sign():
    arm = robots.load_robot("two_link_planar", friction={"joint2": {"coulomb": 2.0}}, coulomb_velocity=0.05)
    q, a = np.zeros(2), np.zeros(2)
    base = arm.inverse_dynamics(q, [0.0, 0.0], a)
    for v in (-1.0, -0.05, -1e-3, 0.0, 1e-3, 0.02, 3.0):
        extra = arm.inverse_dynamics(q, [0.0, v], a) - base
        # joint1 feels link2's Coriolis term, joint2 only its friction at q̇1 = 0
        assert extra[1] == pytest.approx(2.0 * math.tanh(v / 0.05), abs=1e-12)


def test_momentum_equation_by_quadrature_along_a_simulated_trajectory(robot, reference):
    """p(t) − p(0) = ∫ τ + Cᵀq̇ − G − F dt with p = (M + I_a) q̇, all from pinocchio, along the
    trajectory of the balsi plant under a torque through rate reversals (the Coulomb term's
    steep part); and the same with balsi's regressors Y_M θ and Y_CG θ."""
    data = reference.createData()
    n, v_c, theta = robot.n_dof, robot.coulomb_velocity, robot.base_parameters()
    q0 = np.array([0.2, -1.0, 0.9, -0.6, 0.7, 0.1])
    hold = np.array(pin.computeGeneralizedGravity(reference, data, q0))

    def tau(t):
        return hold + np.array([8.0, 10.0, 6.0, 2.0, 2.0, 1.0]) * np.sin(2.0 * np.pi * t * np.arange(1, n + 1) / 3.0)

    plant = robot.plant()
    sol = solve_ivp(lambda t, x: plant.updfcn(t, x, tau(t), {}), (0.0, 1.5), np.r_[q0, np.zeros(n)],
                    method="DOP853", rtol=1e-12, atol=1e-12, dense_output=True)
    assert sol.success
    rates = sol.sol(np.linspace(0.0, 1.5, 301))[n:]
    assert np.all(np.any(np.diff(np.sign(rates), axis=1) != 0, axis=1))  # every joint reverses

    def momentum(x):
        M = np.array(pin.crba(reference, data, x[:n]))
        return (np.triu(M) + np.triu(M, 1).T) @ x[n:]

    def rate(t):
        x = sol.sol(t)
        q, v = x[:n], x[n:]
        C = np.array(pin.computeCoriolisMatrix(reference, data, q, v))
        g = np.array(pin.computeGeneralizedGravity(reference, data, q))
        return tau(t) + C.T @ v - g - friction_by_hand(reference, v, v_c)

    def balsi_rate(t):
        x = sol.sol(t)
        return tau(t) + robot.momentum_rate_regressor(x[:n], x[n:]) @ theta

    nodes = np.linspace(0.1, 1.5, 15)
    edges = np.linspace(0.0, 1.5, 601)
    integral = cumulative(rate, edges, nodes, 8)
    balsi_integral = cumulative(balsi_rate, edges, nodes, 8)
    p0 = momentum(sol.sol(0.0))
    for t, I, Ib in zip(nodes, integral, balsi_integral):
        x = sol.sol(t)
        dp = momentum(x) - p0
        scale = max(1.0, float(np.abs(dp).max()))
        assert np.abs(dp - I).max() < 1e-7 * scale, t
        assert np.abs(robot.momentum_regressor(x[:n], x[n:]) @ theta - momentum(x)).max() < 1e-11 * scale
        assert np.abs(Ib - I).max() < 1e-9 * scale, t


def test_the_first_joints_armature_is_grouped_with_the_link_inertia_about_its_axis(robot):
    base = robot.describe_base()
    # ur5_like's first joint turns about its link's z axis, fixed in the base: its armature
    # only ever appears with shoulder_link.Izz. The shoulder lift's axis is horizontal, at right
    # angles to the first: the upper arm's inertia about it appears on M's diagonal only,
    # so its armature joins upper_arm_link.Iyy.
    assert "shoulder_pan_joint_ia" not in robot.parameter_names
    assert base["shoulder_link_Izz"].endswith("+ shoulder_pan_joint.ia")
    assert base["upper_arm_link_Iyy"].endswith("+ shoulder_lift_joint.ia")
    for j in JOINTS[2:]:
        assert base[f"{j}_ia"] == f"{j}.ia"
    for j in JOINTS:
        assert base[f"{j}_fv"] == f"{j}.fv" and base[f"{j}_fc"] == f"{j}.fc"
    assert robot.parameter_units["elbow_joint_ia"] == "kg*m^2"
    assert robot.parameter_units["elbow_joint_fv"] == "N*m*s/rad" and robot.parameter_units["elbow_joint_fc"] == "N*m"
    # The base has the numerical rank of the standard regressor stacked at random states
    # (the joint terms' columns built here from their definitions), and reproduces it.
    rows, p = [], len(robot.standard_parameter_names)
    nb = p - 18  # the bodies' and the payload's columns; 18 joint terms follow
    for q, v in states(robot.n_dof, 40, seed=5):
        top = robot.standard_momentum_regressor(q, v)
        bottom = robot.standard_momentum_rate_regressor(q, v)
        rows += [top, bottom]
        np.testing.assert_array_equal(top[:, nb : nb + 6], np.diag(v))  # I_a q̇ (armature first)
        np.testing.assert_array_equal(bottom[:, nb + 6 : nb + 12], -np.diag(v))  # −F_v q̇
        np.testing.assert_allclose(bottom[:, nb + 12 :], -np.diag(np.tanh(v / robot.coulomb_velocity)), atol=1e-15)
    W = np.vstack(rows)
    assert np.linalg.matrix_rank(W, tol=1e-9 * np.linalg.norm(W, 2)) == robot.n_params
    # W = W_b K: whatever K forgets (its null space), the dynamics do not see.
    hidden = null_space(robot.base_matrix())
    assert np.abs(W @ hidden).max() < 1e-9 * np.abs(W).max()


def test_estimating_friction_of_a_joint_and_the_consistent_set():
    arm = robots.load_robot("three_link_spatial", friction={"extension": {"viscous": 3.0, "coulomb": 2.0}},
                            armature={"extension": 0.5})
    split = arm.with_unknown(["extension"])
    assert split.unknown_parameters == ("extension_ia", "extension_fv", "extension_fc")
    assert split.parameter_units["extension_ia"] == "kg" and split.parameter_units["extension_fv"] == "N*s/m"
    assert split.friction == arm.friction and split.armature == arm.armature  # carried by with_unknown
    Theta = PhysicallyConsistentSet(split)
    theta = split.base_parameters()
    assert Theta.contains(theta)
    negative = theta.copy()
    negative[split.parameter_names.index("extension_fc")] = -0.1  # friction cannot push
    assert not Theta.contains(negative)


BAD = "RigidBodyModel."


@pytest.mark.parametrize("kwargs, match", [
    ({"friction": {"elbow_joint": {"viscous": -1.0}}},
     r"friction\.elbow_joint\.viscous: expected a finite number >= 0, got -1\.0"),
    ({"friction": {"elbow_joint": {"coulomb": float("nan")}}},
     r"friction\.elbow_joint\.coulomb: expected a finite number >= 0, got nan"),
    ({"friction": {"elbow_joint": {"static": 1.0}}}, r"friction\.elbow_joint: unknown key 'static'"),
    ({"friction": {"elbow_joint": 1.0}}, r"friction\.elbow_joint: expected a table"),
    ({"friction": {"elbow": {"viscous": 1.0}}},
     r"friction: unknown joint 'elbow'; expected one of shoulder_pan_joint, "),
    ({"friction": {"tool0_fixed_joint": {"viscous": 1.0}}},
     r"friction: joint 'tool0_fixed_joint' does not move \(it is fixed or locked\)"),
    ({"armature": {"elbow_joint": -0.1}}, r"armature\.elbow_joint: expected a finite number >= 0, got -0\.1"),
    ({"armature": {"elbow_joint": "heavy"}}, r"armature\.elbow_joint: expected a finite number >= 0, got 'heavy'"),
    ({"armature": [0.1]}, r"armature: expected a mapping of joint names"),
    ({"coulomb_velocity": 0.0}, r"coulomb_velocity: expected a finite number > 0"),
    ({"locked_joints": ["elbow_joint"], "armature": {"elbow_joint": 0.1}},
     r"armature: joint 'elbow_joint' does not move"),
])
def test_bad_friction_and_armature_are_refused_by_name(kwargs, match):
    with pytest.raises(InvalidArgumentError, match="^" + BAD.replace(".", r"\.") + match):
        robots.load_robot("ur5_like", **kwargs)


def test_unknown_names_a_joint_without_terms():
    ur = robots.load_robot("ur5_like", friction={"elbow_joint": {"viscous": 1.0}})
    assert ur.with_unknown(["elbow_joint"]).unknown_parameters == ("elbow_joint_fv",)
    with pytest.raises(InvalidArgumentError, match=r"nor a joint with friction or armature.*\['elbow_joint'\]"):
        ur.with_unknown(["wrist_1_joint"])


def test_slotine_li_takes_a_robot_with_friction_and_its_regressor_cancels_the_friction():
    from balsi.control import SlotineLiController, inverse_dynamics_regressor

    arm = robots.load_robot("two_link_planar", friction={"joint2": {"viscous": 0.5, "coulomb": 0.3}},
                            armature={"joint2": 0.1})
    SlotineLiController(arm, arm.base_parameters())  # its linearity check includes F(q̇)
    Y = inverse_dynamics_regressor(arm)
    q, qd, a = np.array([0.3, -0.4]), np.array([0.2, -0.05]), np.array([1.0, 2.0])
    # At v = q̇: M a + C q̇ + G + F(q̇), the torque the plant needs (its forward dynamics inverted).
    tau = Y(q, qd, qd, a) @ arm.base_parameters()
    np.testing.assert_allclose(arm.forward_dynamics(q, qd, tau), a, atol=1e-12)
