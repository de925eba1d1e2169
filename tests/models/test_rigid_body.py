"""RigidBodyModel: exact regressors and matrices against pinocchio's own algorithms,
the base-parameter reduction, payloads, and the two-link URDF against TwoLinkArm."""

import math

import numpy as np
import pytest

pin = pytest.importorskip("pinocchio")

import balsi
from balsi.models import RigidBodyModel, TwoLinkArm, robots
from balsi.models.rigid_body import transform_standard_parameters

N_STATES = 1000


def random_states(model, n, seed):
    rng = np.random.default_rng(seed)
    for _ in range(n):
        yield rng.uniform(-math.pi, math.pi, model.n_dof), 2.0 * rng.standard_normal(model.n_dof)


def pinocchio_terms(pm, pd, qp, v):
    """M, C, g from pinocchio's crba, computeCoriolisMatrix and computeGeneralizedGravity."""
    M = np.array(pin.crba(pm, pd, qp))
    M = np.triu(M) + np.triu(M, 1).T  # crba fills the upper triangle
    C = np.array(pin.computeCoriolisMatrix(pm, pd, qp, v))
    g = np.array(pin.computeGeneralizedGravity(pm, pd, qp))
    return M, C, g


@pytest.mark.parametrize("name", ["three_link_spatial", "ur5_like"])
def test_regressors_match_pinocchio_at_1000_states(name):
    model = robots.load_robot(name, gravity=(0.4, -0.7, -9.81))
    pm = model.physical_model()
    pd = pm.createData()
    beta = model.base_parameters()
    worst = np.zeros(5)
    for q, v in random_states(model, N_STATES, seed=1):
        M, C, g = pinocchio_terms(pm, pd, q, v)
        worst = np.maximum(
            worst,
            np.array(
                [
                    np.abs(model.momentum_regressor(q, v) @ beta - M @ v).max(),
                    np.abs(model.momentum_rate_regressor(q, v) @ beta - (C.T @ v - g)).max(),
                    np.abs(model.mass_matrix(q) - M).max(),
                    np.abs(model.gravity(q) - g).max(),
                    np.abs(model.coriolis_matrix(q, v) @ v - C @ v).max(),
                ]
            ),
        )
    assert worst.max() < 1e-10, worst  # absolute, for velocities of a few rad/s


def test_coriolis_matrix_is_christoffel_and_mdot_is_c_plus_ct():
    model = robots.load_robot("ur5_like")
    pm = model.physical_model()
    pd = pm.createData()
    for q, v in random_states(model, 20, seed=2):
        C = model.coriolis_matrix(q, v)
        # Ṁ from pinocchio's analytic derivative dM/dt = C_pin + C_pinᵀ (also valid for pinocchio's C).
        Cp = np.array(pin.computeCoriolisMatrix(pm, pd, q, v))
        np.testing.assert_allclose(C + C.T, Cp + Cp.T, atol=1e-11)
        # Christoffel: C(q, x) y = C(q, y) x.
        y = np.linspace(-1.0, 1.0, model.n_dof)
        np.testing.assert_allclose(C @ y, model.coriolis_matrix(q, y) @ v, atol=1e-11)


def test_mass_matrix_derivative_by_central_differences_along_a_path():
    """Independent of pinocchio's C: Ṁ q̇ from differences of M along q(t) = q + t q̇."""
    model = robots.load_robot("three_link_spatial")
    for q, v in random_states(model, 5, seed=3):
        h = 1e-5
        mdot = (model.mass_matrix(q + h * v) - model.mass_matrix(q - h * v)) / (2 * h)
        C = model.coriolis_matrix(q, v)
        np.testing.assert_allclose(C + C.T, mdot, atol=1e-7)


@pytest.mark.parametrize("name", ["two_link_planar", "three_link_spatial", "ur5_like"])
def test_base_rank_equals_rank_of_the_stacked_inverse_dynamics_regressor(name):
    model = robots.load_robot(name, gravity=(0.0, 9.81, 0.0) if name == "two_link_planar" else (0, 0, -9.81))
    pm = model.physical_model()
    pd = pm.createData()
    rng = np.random.default_rng(4)
    rows = []
    for _ in range(40):
        q, v, a = (rng.uniform(-math.pi, math.pi, model.n_dof), rng.standard_normal(model.n_dof),
                   rng.standard_normal(model.n_dof))
        rows.append(np.array(pin.computeJointTorqueRegressor(pm, pd, q, v, a)))
    W = np.vstack(rows)
    s = np.linalg.svd(W, compute_uv=False)
    rank = int(np.sum(s > 1e-9 * s[0]))
    assert model.n_params == rank
    K = model.base_matrix()
    assert np.linalg.matrix_rank(K) == rank
    # The reduction loses nothing: W π = W_b K π for random π.
    pi = rng.standard_normal(K.shape[1])
    np.testing.assert_allclose(
        W @ pi, W[:, list(model._reduction.independent)] @ (K @ pi), atol=1e-10 * np.abs(W).max()
    )


def test_describe_base_names_every_base_parameter_readably():
    arm = robots.load_robot("two_link_planar", gravity=(0, 9.81, 0))
    desc = arm.describe_base()
    assert list(desc) == list(arm.parameter_names)
    assert desc == {
        "link1_mx": "link1.mx + link2.m",
        "link1_my": "link1.my",
        "link1_Izz": "link1.Izz + link2.m",
        "link2_mx": "link2.mx",
        "link2_my": "link2.my",
        "link2_Izz": "link2.Izz",
    }
    ur = robots.load_robot("ur5_like")
    assert len(set(ur.parameter_names)) == ur.n_params == 36
    assert all(name.isidentifier() for name in ur.parameter_names)
    assert ur.standard_parameter_names[-10:][0] == "wrist_3_link.m"
    assert ur.standard_parameter_names[-1] == "wrist_3_link.Izz"


# -- the two-link URDF against TwoLinkArm -------------------------------------------------


def two_link_pair():
    tl = TwoLinkArm()  # gravity_sign = -1: eq. (45), gravity along +y
    urdf = robots.load_robot("two_link_planar", gravity=(0.0, 9.81, 0.0))
    return tl, urdf


def change_of_coordinates(tl, urdf, n=60):
    """L with Y_TL L = Y_URDF on the columns both models share, from regressors at random states."""
    A, B = [], []
    for q, v in random_states(urdf, n, seed=5):
        A.append(np.vstack((tl.momentum_regressor(q, v), tl.momentum_rate_regressor(q, v))))
        B.append(np.vstack((urdf.momentum_regressor(q, v), urdf.momentum_rate_regressor(q, v))))
    A, B = np.vstack(A), np.vstack(B)
    L, *_ = np.linalg.lstsq(A, B, rcond=None)
    return L, np.linalg.norm(A @ L - B, axis=0) / np.linalg.norm(B, axis=0)


def test_two_link_change_of_coordinates_is_exact_on_the_shared_parameters():
    tl, urdf = two_link_pair()
    L, misfit = change_of_coordinates(tl, urdf)
    names = urdf.parameter_names
    # link1.my (link 1's centre of mass off its axis) changes gravity through sin q1, which
    # TwoLinkArm's model has no term for; every other base parameter maps exactly.
    outside = [n for n, r in zip(names, misfit) if r > 1e-12]
    assert outside == ["link1_my"]
    shared = [i for i, n in enumerate(names) if n != "link1_my"]
    # The map is the textbook one: a1 = Izz1 + Izz2 (about the joints, incl. m2 l1²), a2 = Izz2, ...
    expected = np.zeros((7, 6))
    i = {n: k for k, n in enumerate(names)}
    expected[0, [i["link1_Izz"], i["link2_Izz"]]] = 1.0
    expected[1, i["link2_Izz"]] = 1.0
    expected[2, i["link2_mx"]] = tl.l1
    expected[3, i["link2_my"]] = -tl.l1
    expected[4, i["link1_mx"]] = tl.g
    expected[5, i["link2_mx"]] = tl.g
    expected[6, i["link2_my"]] = -tl.g
    np.testing.assert_allclose(L[:, shared], expected[:, shared], atol=1e-12)
    np.testing.assert_allclose(expected @ urdf.base_parameters(), tl.base_parameters(), atol=1e-12)


def test_two_link_urdf_equals_two_link_arm_at_1000_states():
    tl, urdf = two_link_pair()
    L, _ = change_of_coordinates(tl, urdf)
    shared = [k for k, n in enumerate(urdf.parameter_names) if n != "link1_my"]
    L = L[:, shared]
    rng = np.random.default_rng(6)
    worst = 0.0
    for k, (q, v) in enumerate(random_states(urdf, N_STATES, seed=7)):
        beta = urdf.base_parameters()
        if k % 2:  # also random β in the shared coordinates, physical or not
            beta = beta.copy()
            beta[shared] = rng.uniform(-3.0, 3.0, len(shared))
        theta = L @ beta[shared]
        pairs = [
            (urdf.mass_matrix(q, beta), tl.mass_matrix(q, theta)),
            (urdf.coriolis_matrix(q, v, beta), tl.coriolis_matrix(q, v, theta)),
            (urdf.gravity(q, beta), tl.gravity(q, theta)),
            (urdf.momentum_regressor(q, v)[:, shared], tl.momentum_regressor(q, v) @ L),
            (urdf.momentum_rate_regressor(q, v)[:, shared], tl.momentum_rate_regressor(q, v) @ L),
        ]
        worst = max(worst, max(np.abs(a - b).max() for a, b in pairs))
    assert worst < 1e-12


def test_paper_scenario_on_the_urdf_plant_gives_the_same_events_and_estimates():
    from balsi.cases import paper

    _, urdf = two_link_pair()
    ref = balsi.simulate(paper(horizon=12.0))
    run = balsi.simulate(paper(horizon=12.0, plant=urdf.plant(name="arm")))
    a = ref.events.filter(block="identifier")
    b = run.events.filter(block="identifier")
    assert len(a) == len(b) >= 2
    for ea, eb in zip(a, b):
        assert ea.kind == eb.kind and ea.info["rank"] == eb.info["rank"]
        assert abs(ea.t - eb.t) < 1e-9
        np.testing.assert_allclose(eb.info["theta_after"], ea.info["theta_after"], atol=1e-8)


def test_loop_in_urdf_coordinates_matches_two_link_arm_loop():
    """Controller and identifier on the URDF model (6 base parameters, all unknown) against
    TwoLinkArm's (7, all unknown) from the same physical initial guess."""
    import control as ct

    from balsi.control import CertaintyEquivalenceController, ConstantReference
    from balsi.hybrid.routing import initial_state
    from balsi.identify import BaLSIIdentifier, MomentumRegression

    tl, urdf = two_link_pair()
    L, _ = change_of_coordinates(tl, urdf)
    guess = urdf.standard_parameters().reshape(2, 10) * np.array([[0.7], [1.4]])  # links 30 % light, 40 % heavy
    beta0 = urdf.standard_to_base(guess.ravel())
    theta0 = L @ beta0

    def run(model, th0):
        blocks = [
            model.plant(name="arm") if model is urdf else urdf.plant(name="arm"),
            ConstantReference([-math.pi / 2, 0.0]),
            CertaintyEquivalenceController(model),
            BaLSIIdentifier(MomentumRegression(model), th0, period=5.0),
        ]
        sys = ct.interconnect(blocks, inputs=[], outputs=["e_q1", "e_q2"], check_unused=False)
        x0 = initial_state(sys, {"arm": [0.0, math.pi / 6, -0.4, -0.1]})
        return balsi.simulate(sys, x0, 10.5, method="DOP853", rtol=1e-10, atol=1e-12)

    ra, rb = run(tl, theta0), run(urdf, beta0)
    ea, eb = ra.events, rb.events
    assert len(ea) == len(eb) >= 2
    assert ea[0].info["rank"] == 7 and eb[0].info["rank"] == 6
    for a, b in zip(ea, eb):
        assert a.kind == b.kind and abs(a.t - b.t) < 1e-9
        np.testing.assert_allclose(L @ b.info["theta_after"], a.info["theta_after"], atol=1e-7)
    np.testing.assert_allclose(eb[0].info["theta_after"], urdf.base_parameters(), atol=1e-7)


# -- payloads and partly known parameters -------------------------------------------------


def test_payload_matches_pinocchio_with_the_body_appended():
    ur = robots.load_robot("ur5_like")
    com, inertia = np.array([0.01, -0.02, 0.06]), np.array([[4e-3, 1e-4, 0], [1e-4, 5e-3, 2e-4], [0, 2e-4, 2e-3]])
    loaded = ur.with_payload("tool0", 2.0, com, inertia)
    # Independent: pinocchio's own composition of the payload with the flange frame.
    pm = ur.pinocchio_model
    frame = pm.frames[pm.getFrameId("tool0")]
    body = frame.placement.act(pin.Inertia(2.0, com, inertia))
    pm.appendBodyToJoint(frame.parentJoint, body, pin.SE3.Identity())
    pd = pm.createData()
    beta = loaded.base_parameters()
    for q, v in random_states(ur, 50, seed=8):
        M, C, g = pinocchio_terms(pm, pd, q, v)
        np.testing.assert_allclose(loaded.mass_matrix(q), M, atol=1e-12)
        np.testing.assert_allclose(loaded.momentum_rate_regressor(q, v) @ beta, C.T @ v - g, atol=1e-11)
        np.testing.assert_allclose(
            loaded.forward_dynamics(q, v, np.zeros(6)), pin.aba(pm, pd, q, v, np.zeros(6)), atol=1e-9
        )
    assert loaded.n_params == ur.n_params  # a payload on the last link adds no new base parameter
    # On the link's own frame the payload's parameters add to the link's one for one.
    on_link = ur.with_payload("wrist_3_link", 2.0, com, inertia).describe_base()
    assert on_link["wrist_3_link_mx"] == "wrist_3_link.mx + payload.mx"
    assert on_link["wrist_3_link_Iyy"] == "wrist_3_link.Iyy + payload.Iyy"
    # On tool0 (rotated, 82.3 mm out) the combinations carry the frame's offset.
    assert loaded.describe_base()["wrist_3_link_Iyz"] == "wrist_3_link.Iyz + 0.0823·payload.my - payload.Iyz"


def test_transform_of_standard_parameters_matches_pinocchio_se3_action():
    rng = np.random.default_rng(9)
    inertia = pin.Inertia.Random()
    X = pin.SE3.Random()
    np.testing.assert_allclose(
        transform_standard_parameters(inertia.toDynamicParameters(), X.rotation, X.translation),
        X.act(inertia).toDynamicParameters(),
        atol=1e-12,
    )
    assert rng is not None


def test_with_unknown_splits_theta_into_the_payload_and_the_known_robot():
    ur = robots.load_robot("ur5_like").with_payload("tool0", 2.0, [0, 0, 0.05], [4e-3, 4e-3, 2e-3])
    split = ur.with_unknown(["payload"])
    n_u = len(split.unknown_parameters)
    assert split.unknown_parameters == split.parameter_names[:n_u]
    assert all(n.startswith("payload_") for n in split.unknown_parameters)
    # With the links known, all ten parameters of a payload on a 6R arm's flange are identifiable.
    assert n_u == 10
    # Same dynamics in either parametrisation.
    for q, v in random_states(ur, 20, seed=10):
        np.testing.assert_allclose(split.mass_matrix(q), ur.mass_matrix(q), atol=1e-12)
        np.testing.assert_allclose(
            split.momentum_rate_regressor(q, v) @ split.base_parameters(),
            ur.momentum_rate_regressor(q, v) @ ur.base_parameters(),
            atol=1e-11,
        )
    # The payload's base parameters depend on the payload alone.
    K = split.base_matrix()
    payload_cols = [i for i, n in enumerate(split.standard_parameter_names) if n.startswith("payload.")]
    robot_cols = [i for i in range(K.shape[1]) if i not in payload_cols]
    assert np.all(K[:n_u][:, robot_cols] == 0.0) and np.all(K[n_u:][:, payload_cols] == 0.0)
    assert ur.with_unknown(["payload.m", "payload.mx"]).unknown_parameters == ("payload_m", "payload_mx")


def test_locked_joints_and_continuous_joints(tmp_path):
    ur = robots.load_robot("ur5_like", locked_joints={"elbow_joint": 0.3})
    assert ur.n_dof == 5 and "elbow_joint" not in ur.joint_names
    pm = ur.physical_model()
    pd = pm.createData()
    for q, v in random_states(ur, 10, seed=11):
        M, _, _ = pinocchio_terms(pm, pd, q, v)
        np.testing.assert_allclose(ur.mass_matrix(q), M, atol=1e-12)
    text = robots.robot_path("two_link_planar").read_text().replace('type="revolute"', 'type="continuous"')
    path = tmp_path / "continuous.urdf"
    path.write_text(text)
    cont = RigidBodyModel.from_urdf(path, gravity=(0, 9.81, 0))
    rev = robots.load_robot("two_link_planar", gravity=(0, 9.81, 0))
    assert cont.pinocchio_configuration([0.3, -0.2]).shape == (4,)
    for q, v in random_states(rev, 20, seed=12):
        np.testing.assert_allclose(cont.mass_matrix(q), rev.mass_matrix(q), atol=1e-12)
        np.testing.assert_allclose(cont.momentum_rate_regressor(q, v), rev.momentum_rate_regressor(q, v), atol=1e-12)


def test_plant_block_integrates_pinocchio_forward_dynamics():
    model = robots.load_robot("three_link_spatial")
    blk = model.plant()
    assert blk.state_labels == ["q1", "q2", "q3", "qd1", "qd2", "qd3"]
    x, tau = np.array([0.1, -0.3, 0.05, 0.2, 0.0, -0.1]), np.array([1.0, -2.0, 3.0])
    pm = model.physical_model()
    np.testing.assert_allclose(
        blk.updfcn(0.0, x, tau, {})[3:], pin.aba(pm, pm.createData(), x[:3], x[3:], tau), atol=1e-12
    )
    # At a θ other than the true one the plant solves M q̈ = τ − C q̇ − G from the regressors.
    theta = 1.1 * model.base_parameters()
    M, bias = model.mass_matrix(x[:3], theta), model.inverse_dynamics(x[:3], x[3:], np.zeros(3), theta)
    np.testing.assert_allclose(
        model.forward_dynamics(x[:3], x[3:], tau, theta), np.linalg.solve(M, tau - bias), atol=1e-12
    )


@pytest.mark.parametrize("name", ["ur5", "panda"])
def test_example_robot_data_robots(name):
    try:
        path = robots.robot_path(name)
    except balsi.MissingDependencyError:
        pytest.skip("example-robot-data is not installed")
    # The Panda's fingers mimic each other: locked, as balsi requires of mimic joints.
    fingers = {"panda_finger_joint1": 0.0, "panda_finger_joint2": 0.0} if name == "panda" else {}
    model = RigidBodyModel.from_urdf(path, locked_joints=fingers)
    pm = model.physical_model()
    pd = pm.createData()
    beta = model.base_parameters()
    # The Panda's <dynamics damping> is viscous friction: pinocchio's URDF reader puts it in
    # model.damping (and Coulomb friction in model.friction), which its dynamics leave out.
    assert (name == "panda") == bool(model.friction)
    for q, v in random_states(model, 50, seed=13):
        M, C, g = pinocchio_terms(pm, pd, q, v)
        friction = pm.damping * v + pm.friction * np.tanh(v / model.coulomb_velocity)
        np.testing.assert_allclose(model.momentum_regressor(q, v) @ beta, M @ v, atol=1e-10)
        np.testing.assert_allclose(model.momentum_rate_regressor(q, v) @ beta, C.T @ v - g - friction, atol=1e-10)


# -- bad input ---------------------------------------------------------------------------


def test_missing_and_malformed_urdf(tmp_path):
    with pytest.raises(balsi.InvalidArgumentError, match="path: no URDF file"):
        RigidBodyModel.from_urdf(tmp_path / "nope.urdf")
    bad = tmp_path / "bad.urdf"
    bad.write_text("<robot name='x'><link name='a'></robot")
    with pytest.raises(balsi.InvalidArgumentError, match="not a valid URDF"):
        RigidBodyModel.from_urdf(bad)
    with pytest.raises(balsi.InvalidArgumentError, match="gravity must have length 3"):
        robots.load_robot("ur5_like", gravity=(0, -9.81))
    with pytest.raises(balsi.InvalidArgumentError, match="locked_joints: no joint 'knee'"):
        robots.load_robot("ur5_like", locked_joints=["knee"])
    with pytest.raises(balsi.InvalidArgumentError, match="name: no robot 'r2d2'"):
        robots.robot_path("r2d2")


def test_floating_base_and_unsupported_joints(tmp_path):
    floating = pin.buildModelFromUrdf(str(robots.robot_path("ur5_like")), pin.JointModelFreeFlyer())
    with pytest.raises(balsi.InvalidArgumentError, match="floating base"):
        RigidBodyModel.from_pinocchio(floating)
    text = robots.robot_path("two_link_planar").read_text()
    path = tmp_path / "floating.urdf"
    path.write_text(text.replace('name="joint1" type="revolute"', 'name="joint1" type="floating"'))
    with pytest.raises(balsi.InvalidArgumentError, match="floating base"):
        RigidBodyModel.from_urdf(path)
    path = tmp_path / "planar.urdf"
    path.write_text(text.replace('name="joint2" type="revolute"', 'name="joint2" type="planar"'))
    with pytest.raises(balsi.InvalidArgumentError, match="unsupported type JointModelPlanar"):
        RigidBodyModel.from_urdf(path)
    spherical = pin.Model()
    spherical.addJoint(0, pin.JointModelSpherical(), pin.SE3.Identity(), "ball")
    with pytest.raises(balsi.InvalidArgumentError, match="'ball' has the unsupported type JointModelSpherical"):
        RigidBodyModel.from_pinocchio(spherical)
    with pytest.raises(balsi.InvalidArgumentError, match="must be a pinocchio.Model"):
        RigidBodyModel.from_pinocchio("ur5")


def test_bad_payloads_and_unknown_names():
    ur = robots.load_robot("ur5_like")
    with pytest.raises(balsi.InvalidArgumentError, match="link: the robot has no link or frame 'gripper'"):
        ur.with_payload("gripper", 1.0, [0, 0, 0], [1e-3] * 3)
    with pytest.raises(balsi.InvalidArgumentError, match="link: 'base_link' is fixed to the base"):
        ur.with_payload("base_link", 1.0, [0, 0, 0], [1e-3] * 3)
    with pytest.raises(balsi.InvalidArgumentError, match="mass must be positive"):
        ur.with_payload("tool0", 0.0, [0, 0, 0], [1e-3] * 3)
    with pytest.raises(balsi.InvalidArgumentError, match="triangle inequality"):
        ur.with_payload("tool0", 1.0, [0, 0, 0], [1e-3, 1e-3, 3e-3])
    with pytest.raises(balsi.InvalidArgumentError, match="com must have length 3"):
        ur.with_payload("tool0", 1.0, [0, 0], [1e-3] * 3)
    loaded = ur.with_payload("tool0", 1.0, [0, 0, 0], [1e-3] * 3)
    with pytest.raises(balsi.InvalidArgumentError, match="payload name 'payload' is already used"):
        loaded.with_payload("tool0", 1.0, [0, 0, 0], [1e-3] * 3)
    with pytest.raises(balsi.InvalidArgumentError, match="unknown: 'payload.q' is neither"):
        loaded.with_unknown(["payload.q"])
    with pytest.raises(balsi.InvalidArgumentError, match="none of .'shoulder_link.m'. changes the dynamics"):
        ur.with_unknown(["shoulder_link.m"])  # a mass on the first joint's axis
    with pytest.raises(balsi.InvalidArgumentError, match="q must have length 6"):
        ur.mass_matrix([0.0] * 5)


def test_energy_is_conserved_without_torque():
    """An independent check of the whole plant: integrate q̈ = aba(q, q̇, 0) and watch ½q̇ᵀMq̇ + U."""
    from scipy.integrate import solve_ivp

    model = robots.load_robot("ur5_like").with_payload("tool0", 1.5, [0.0, 0.02, 0.04], [3e-3, 3e-3, 1e-3])
    theta = model.base_parameters()
    zero = np.zeros(model.n_dof)
    sol = solve_ivp(
        lambda t, x: model._state_derivative(x, zero, theta),
        (0.0, 1.0),
        np.r_[0.3, -1.0, 0.8, 0.2, -0.5, 0.1, 0.5, -0.3, 0.2, 1.0, -1.0, 2.0],
        method="DOP853",
        rtol=1e-10,
        atol=1e-12,
        dense_output=True,
    )
    energies = [model.energy(x[:6], x[6:]) for x in sol.sol(np.linspace(0.0, 1.0, 11)).T]
    assert np.ptp(energies) < 1e-7 * (1.0 + abs(energies[0]))
    # U in base parameters differs from pinocchio's by a constant only.
    pm = model.physical_model()
    pd = pm.createData()
    offsets = [
        model.energy(q, zero) - pin.computePotentialEnergy(pm, pd, q) for q, _ in random_states(model, 10, seed=14)
    ]
    assert np.ptp(offsets) < 1e-10
