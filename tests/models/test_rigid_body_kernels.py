"""The numba kernels of RigidBodyModel against pinocchio's algorithms and the Python class.

Independent references: pinocchio's forward kinematics, computeJointTorqueRegressor, crba,
computeCoriolisMatrix, computeGeneralizedGravity and aba, on the physical model and on
copies with random physical inertias (so every regressor column is exercised). The Python
methods of RigidBodyModel are the second reference, at random (unphysical) base θ. Joint
friction and armature: pinocchio's crba, rnea and aba take ``model.armature``; the friction
torque is computed joint by joint from ``model.damping`` and ``model.friction`` (which
pinocchio's dynamics leave out).
"""

import functools
import math

import numpy as np
import pytest

from balsi.models.kernels import ModelKernel

pin = pytest.importorskip("pinocchio")

from balsi.control import inverse_dynamics_regressor
from balsi.core.errors import InvalidArgumentError, MissingDependencyError
from balsi.core.kernels import kernel_module, resolve
from balsi.models import RigidBodyModel, robots
from balsi.models import rigid_body_kernels as rk
from balsi.models.rigid_body import transform_standard_parameters

N_STATES = 200
ABS = 1e-10  # absolute, for velocities of a few rad/s
REL = 1e-13  # relative to the reference's largest entry, against the Python class
GRAVITY = (0.4, -0.7, -9.81)
PAYLOAD_INERTIA = [[0.004, 0.0003, -0.0002], [0.0003, 0.005, 0.0001], [-0.0002, 0.0001, 0.002]]


def _skewed_urdf(path):
    """three_link_spatial with a continuous waist and joint axes off the frame's axes."""
    text = robots.robot_path("three_link_spatial").read_text()
    text = text.replace('<joint name="waist" type="revolute">', '<joint name="waist" type="continuous">')
    for old, new in [
        ('<axis xyz="0 0 1"/>\n    <limit lower="-3.1416"', '<axis xyz="0.6 0 0.8"/>\n    <limit lower="-3.1416"'),
        ('<axis xyz="0 1 0"/>', '<axis xyz="0 -1 0"/>'),
        ('<axis xyz="0 0 1"/>\n    <limit lower="-0.2"', '<axis xyz="0.48 0.6 -0.64"/>\n    <limit lower="-0.2"'),
    ]:
        assert old in text
        text = text.replace(old, new)
    path.write_text(text)
    return path


def _continuous_urdf(path):
    text = robots.robot_path("two_link_planar").read_text().replace('type="revolute"', 'type="continuous"')
    path.write_text(text)
    return path


def _example_robot(name):
    try:
        return robots.load_robot(name, gravity=GRAVITY)
    except MissingDependencyError:
        pytest.skip("example-robot-data is not installed")


def _ur5_payload():
    ur = robots.load_robot("ur5_like", gravity=GRAVITY)
    return ur.with_payload("tool0", 2.0, [0.01, 0.02, 0.05], PAYLOAD_INERTIA)


UR5_JOINTS = ("shoulder_pan_joint", "shoulder_lift_joint", "elbow_joint", "wrist_1_joint", "wrist_2_joint",
              "wrist_3_joint")


def _ur5_friction():
    """Viscous and Coulomb friction on every joint, armatures on three (the first one's is regrouped)."""
    friction = {j: {"viscous": 0.4 + 0.3 * i, "coulomb": 1.5 - 0.2 * i} for i, j in enumerate(UR5_JOINTS)}
    armature = {"shoulder_pan_joint": 0.8, "elbow_joint": 0.3, "wrist_3_joint": 0.02}
    ur = robots.load_robot("ur5_like", gravity=GRAVITY, friction=friction, armature=armature)
    return ur.with_payload("tool0", 2.0, [0.01, 0.02, 0.05], PAYLOAD_INERTIA).with_unknown(
        ["payload", "elbow_joint", "wrist_1_joint.fc"]
    )


def _three_link_friction():
    """A prismatic joint's friction and armature; the waist's Coulomb term declared at 0."""
    friction = {"extension": {"viscous": 3.0, "coulomb": 2.0}, "waist": {"coulomb": 0.0}}
    return robots.load_robot(
        "three_link_spatial", gravity=GRAVITY, friction=friction, armature={"extension": 0.5, "shoulder": 0.1},
        coulomb_velocity=0.05,
    )


BUILDERS = {
    "two_link_planar": lambda tmp: robots.load_robot("two_link_planar", gravity=(0.0, 9.81, 0.0)),
    "two_link_continuous": lambda tmp: RigidBodyModel.from_urdf(_continuous_urdf(tmp / "c.urdf"), gravity=GRAVITY),
    "three_link_spatial": lambda tmp: robots.load_robot("three_link_spatial", gravity=GRAVITY),
    "skewed_axes": lambda tmp: RigidBodyModel.from_urdf(_skewed_urdf(tmp / "s.urdf"), gravity=GRAVITY).with_payload(
        "slider", 0.7, [0.02, -0.01, 0.1], [0.002, 0.003, 0.001]
    ),
    "ur5_like": lambda tmp: robots.load_robot("ur5_like", gravity=GRAVITY),
    "ur5_like_locked": lambda tmp: robots.load_robot(
        "ur5_like", gravity=GRAVITY, locked_joints={"elbow_joint": -0.6, "wrist_3_joint": 0.3}
    ),
    "ur5_like_payload": lambda tmp: _ur5_payload(),
    "ur5_like_payload_unknown": lambda tmp: _ur5_payload().with_unknown(["payload"]),
    "ur5": lambda tmp: _example_robot("ur5"),
    "panda": lambda tmp: _example_robot("panda"),  # <dynamics damping> on its joints: viscous friction
    "ur5_like_friction": lambda tmp: _ur5_friction(),
    "three_link_friction": lambda tmp: _three_link_friction(),
}


@functools.cache
def _built(name, tmp):
    return BUILDERS[name](tmp)


@pytest.fixture(params=list(BUILDERS))
def robot(request, tmp_path_factory):
    return _built(request.param, tmp_path_factory.getbasetemp())


def states(model, n, seed):
    rng = np.random.default_rng(seed)
    for _ in range(n):
        yield (
            rng.uniform(-math.pi, math.pi, model.n_dof),
            2.0 * rng.standard_normal(model.n_dof),
            rng.standard_normal(model.n_dof),
        )


def kernel_arrays(model):
    """Output arrays filled with NaN: a kernel must write every entry."""
    n, p = model.n_dof, model.n_params
    return np.full((n, n), np.nan), np.full(n, np.nan), np.full((2 * n, p + 1), np.nan)


def assert_close(actual, reference, *, rel=None, atol=ABS, what=""):
    err = float(np.abs(np.asarray(actual) - np.asarray(reference)).max())
    assert err <= atol, f"{what}: error {err:.3g} above {atol:.1g}"
    if rel is not None:
        scale = max(1.0, float(np.abs(reference).max()))
        assert err <= rel * scale, f"{what}: error {err:.3g} above {rel:.1g} x {scale:.3g}"


def pinocchio_dynamics(pm, pd, qp, v):
    """M, C q̇, Cᵀ q̇ and G from pinocchio's crba, computeCoriolisMatrix, computeGeneralizedGravity."""
    M = np.array(pin.crba(pm, pd, qp))
    M = np.triu(M) + np.triu(M, 1).T  # crba fills the upper triangle
    C = np.array(pin.computeCoriolisMatrix(pm, pd, qp, v))
    g = np.array(pin.computeGeneralizedGravity(pm, pd, qp))
    return M, C @ v, C.T @ v, g


def joint_friction(robot, pm, v):
    """F_v q̇ + F_c tanh(q̇ / v_c), joint by joint from pinocchio's damping and friction fields."""
    return np.array([pm.damping[i] * v[i] + pm.friction[i] * math.tanh(v[i] / robot.coulomb_velocity)
                     for i in range(robot.n_dof)])


def random_inertia(rng):
    """A random physical rigid body (mass, centre of mass, inertia about it)."""
    A = rng.standard_normal((3, 3))
    inertia = A @ A.T * 0.02 + 0.01 * np.eye(3)
    return pin.Inertia(rng.uniform(0.3, 4.0), rng.uniform(-0.2, 0.2, 3), inertia)


def random_physical(model, rng):
    """A pinocchio copy of the robot with random inertias, payloads folded in, and its θ = K π
    (the joints' friction and armature as the robot's)."""
    pm = model.pinocchio_model
    pis = []
    for j in range(1, pm.njoints):
        pm.inertias[j] = random_inertia(rng)
        pis.append(np.array(pm.inertias[j].toDynamicParameters()))
    for pl in model.payloads:
        pi = np.array(random_inertia(rng).toDynamicParameters())
        if pl.link in model.link_names and not pm.existFrame(pl.link):
            joint, R, t = model.link_names.index(pl.link) + 1, np.eye(3), np.zeros(3)
        else:
            frame = pm.frames[pm.getFrameId(pl.link)]
            joint, R, t = frame.parentJoint, frame.placement.rotation, frame.placement.translation
        moved = np.array(pm.inertias[joint].toDynamicParameters()) + transform_standard_parameters(pi, R, t)
        pm.inertias[joint] = pin.Inertia.FromDynamicParameters(moved)
        pis.append(pi)
    joint_terms = model.standard_parameters()[10 * len(model.body_names) :]
    return pm, model.standard_to_base(np.concatenate(pis + [joint_terms]))


# -- building blocks against pinocchio --------------------------------------------------------


def test_forward_kinematics_matches_pinocchio(robot):
    pm = robot.pinocchio_model
    pd = pm.createData()
    c = robot.model_kernel().constants
    n = robot.n_dof
    R, p = np.empty((n, 3, 3)), np.empty((n, 3))
    for q, _, _ in states(robot, N_STATES, seed=1):
        rk.forward_kinematics(q, c, R, p)
        pin.forwardKinematics(pm, pd, robot.pinocchio_configuration(q))
        for i in range(n):
            assert_close(R[i], pd.oMi[i + 1].rotation, atol=1e-13, what="rotation")
            assert_close(p[i], pd.oMi[i + 1].translation, atol=1e-13, what="translation")


def test_joint_torque_regressor_matches_pinocchio(robot):
    pm = robot.pinocchio_model  # the robot's own bodies: the kernel's standard columns
    pd = pm.createData()
    c = robot.model_kernel().constants
    n = robot.n_dof
    Y = np.empty((n, 10 * n))
    for q, v, a in states(robot, N_STATES, seed=2):
        rk.joint_torque_regressor(q, v, a, c, Y)
        ref = np.array(pin.computeJointTorqueRegressor(pm, pd, robot.pinocchio_configuration(q), v, a))
        assert_close(Y, ref, rel=REL, what="Y(q, v, a)")


def test_standard_momentum_regressors_match_pinocchio(robot):
    """Y_M is the torque regressor at (q, 0, q̇) without gravity; Y_CG π = Cᵀq̇ − G for any physical π."""
    pm0 = robot.pinocchio_model
    pm0.gravity = pin.Motion.Zero()
    pd0 = pm0.createData()
    c = robot.model_kernel().constants
    n = robot.n_dof
    Ym, Ycg = np.empty((n, 10 * n)), np.empty((n, 10 * n))
    rng = np.random.default_rng(3)
    randomised = [random_physical(robot, rng)[0] for _ in range(4)]
    for pm in randomised:  # the bodies' columns only: no armature
        pm.armature = np.zeros(n)
    for k, (q, v, _) in enumerate(states(robot, N_STATES, seed=4)):
        qp = robot.pinocchio_configuration(q)
        rk.standard_momentum_regressors(q, v, c, Ym, Ycg)
        ref = np.array(pin.computeJointTorqueRegressor(pm0, pd0, qp, np.zeros(n), v))
        assert_close(Ym, ref, rel=REL, what="Y_M")
        pm = randomised[k % len(randomised)]
        pd = pm.createData()
        pi = np.concatenate([np.array(pm.inertias[j].toDynamicParameters()) for j in range(1, pm.njoints)])
        M, _, ctv, g = pinocchio_dynamics(pm, pd, qp, v)
        assert_close(Ym @ pi, M @ v, what="Y_M π")
        assert_close(Ycg @ pi, ctv - g, what="Y_CG π")


# -- the model kernels -----------------------------------------------------------------------


def test_mass_and_bias_at_the_true_theta_is_the_physical_plant(robot):
    """M(q, θ_true) q̈ = τ − b is pinocchio's physical model: crba, C q̇ + G, and aba."""
    pm = robot.physical_model()
    pd = pm.createData()
    kernel = robot.model_kernel()
    fn, c = resolve(kernel.mass_and_bias), kernel.constants
    theta = robot.base_parameters()
    M, b, _ = kernel_arrays(robot)
    for q, v, tau in states(robot, N_STATES, seed=5):
        qp = robot.pinocchio_configuration(q)
        fn(q, v, theta, c, M, b)
        Mp, cv, _, g = pinocchio_dynamics(pm, pd, qp, v)
        f = joint_friction(robot, pm, v)
        assert_close(M, Mp, what="M")
        assert_close(b, cv + g + f, what="C q̇ + G + F")
        assert_close(np.linalg.solve(M, tau - b), np.array(pin.aba(pm, pd, qp, v, tau - f)), what="q̈")


def theta_friction(robot, theta, v):
    """F_v q̇ + F_c tanh(q̇ / v_c) with the coefficients θ holds (a friction term is never regrouped)."""
    names = robot.parameter_names
    out = np.zeros(robot.n_dof)
    for i, joint in enumerate(robot.joint_names):
        fv = theta[names.index(f"{joint}_fv")] if f"{joint}_fv" in names else 0.0
        fc = theta[names.index(f"{joint}_fc")] if f"{joint}_fc" in names else 0.0
        out[i] = fv * v[i] + fc * math.tanh(v[i] / robot.coulomb_velocity)
    return out


def test_mass_and_bias_at_random_theta_matches_the_python_class(robot):
    kernel = robot.model_kernel()
    fn, c = resolve(kernel.mass_and_bias), kernel.constants
    M, b, _ = kernel_arrays(robot)
    rng = np.random.default_rng(6)
    for q, v, _ in states(robot, N_STATES, seed=7):
        theta = robot.base_parameters() * rng.uniform(-2.0, 2.0, robot.n_params)  # unphysical in general
        fn(q, v, theta, c, M, b)
        assert_close(M, robot.mass_matrix(q, theta), rel=REL, what="M(q, θ)")
        bias = robot.coriolis_matrix(q, v, theta) @ v + robot.gravity(q, theta) + theta_friction(robot, theta, v)
        assert_close(b, bias, rel=REL, what="C q̇ + G + F")
        assert_close(b, robot.inverse_dynamics(q, v, np.zeros(robot.n_dof), theta), rel=REL, what="bias")


def test_mass_and_bias_at_random_physical_theta_matches_pinocchio(robot):
    """θ = K π of other physical inertias: the kernel at θ is pinocchio's model with those inertias."""
    kernel = robot.model_kernel()
    fn, c = resolve(kernel.mass_and_bias), kernel.constants
    M, b, _ = kernel_arrays(robot)
    rng = np.random.default_rng(8)
    models = [random_physical(robot, rng) for _ in range(4)]
    for k, (q, v, _) in enumerate(states(robot, N_STATES, seed=9)):
        pm, theta = models[k % len(models)]
        fn(q, v, theta, c, M, b)
        Mp, cv, _, g = pinocchio_dynamics(pm, pm.createData(), robot.pinocchio_configuration(q), v)
        assert_close(M, Mp, what="M")
        assert_close(b, cv + g + joint_friction(robot, pm, v), what="C q̇ + G + F")


def test_momentum_equation_matches_the_python_class_and_pinocchio(robot):
    kernel = robot.model_kernel()
    fn, c = resolve(kernel.momentum_equation), kernel.constants
    pm = robot.physical_model()
    pd = pm.createData()
    n, theta = robot.n_dof, robot.base_parameters()
    _, _, W = kernel_arrays(robot)
    for q, v, tau in states(robot, N_STATES, seed=10):
        W[:] = np.nan  # every entry must be written
        fn(q, v, tau, c, W)
        assert_close(W[:n, :-1], robot.momentum_regressor(q, v), rel=REL, what="Y_M")
        assert_close(W[n:, :-1], -robot.momentum_rate_regressor(q, v), rel=REL, what="-Y_CG")
        assert np.all(W[:n, -1] == 0.0) and np.all(W[n:, -1] == tau)
        M, _, ctv, g = pinocchio_dynamics(pm, pd, robot.pinocchio_configuration(q), v)
        assert_close(W[:n, :-1] @ theta, M @ v, what="Y_M θ")
        assert_close(-W[n:, :-1] @ theta, ctv - g - joint_friction(robot, pm, v), what="Y_CG θ")


def test_regressor_matches_the_python_class_pinocchio_and_christoffel_symmetry(robot):
    """Y(q, q̇, v, a) θ = M a + C(q, q̇) v + G: against the Slotine–Li controller's Python regressor
    (RigidBodyModel's C), pinocchio's rnea at v = q̇ for other physical inertias, and C(q, x) y = C(q, y) x."""
    kernel = robot.model_kernel()
    fn, c = resolve(kernel.regressor), kernel.constants
    reference = inverse_dynamics_regressor(robot)
    n, p = robot.n_dof, robot.n_params
    Y, Y2 = np.empty((n, p)), np.empty((n, p))
    rng = np.random.default_rng(12)
    models = [random_physical(robot, rng) for _ in range(4)]
    zero = np.zeros(n)
    for k, (q, qd, a) in enumerate(states(robot, N_STATES, seed=13)):
        v = rng.standard_normal(n)
        fn(q, qd, v, a, c, Y)
        assert_close(Y, reference(q, qd, v, a), rel=REL, what="Y(q, q̇, v, a)")
        pm, theta = models[k % len(models)]
        fn(q, qd, qd, a, c, Y)
        rnea = np.array(pin.rnea(pm, pm.createData(), robot.pinocchio_configuration(q), qd, a))
        assert_close(Y @ theta, rnea + joint_friction(robot, pm, qd), what="Y(q, q̇, q̇, a) θ")
        fn(q, qd, v, zero, c, Y)
        fn(q, v, qd, zero, c, Y2)
        # C(q, v) q̇ + G + F(v) = C(q, q̇) v + G + F(q̇): the friction moves with the first argument.
        assert_close(Y2 @ theta - joint_friction(robot, pm, v), Y @ theta - joint_friction(robot, pm, qd),
                     what="C(q, v) q̇ + G = C(q, q̇) v + G")


PLANT_SOURCE = """\
import numba
import numpy as np

from balsi.models.rigid_body_kernels import mass_and_bias

N_PARAMS = {n_params}


@numba.njit(cache=True)
def derivative(t, x, u, p, dx):
    n = x.size // 2
    M = np.empty((n, n))
    b = np.empty(n)
    mass_and_bias(x[:n], x[n:], p[:N_PARAMS], p[N_PARAMS:], M, b)
    dx[:n] = x[n:]
    dx[n:] = np.linalg.solve(M, u - b)
"""


def test_a_generated_plant_kernel_composes_mass_and_bias_and_matches_aba(tmp_path, monkeypatch):
    """The contract's composition: a generated module imports the kernel by name; p = [θ, c]."""
    monkeypatch.setenv("BALSI_CACHE_DIR", str(tmp_path))
    model = _ur5_payload()
    kernel = model.model_kernel()
    name = kernel_module(PLANT_SOURCE.format(n_params=model.n_params), "rigid_body_plant_test")
    derivative = resolve(f"{name}:derivative")
    params = np.concatenate((model.base_parameters(), kernel.constants))
    pm = model.physical_model()
    pd = pm.createData()
    n = model.n_dof
    dx = np.empty(2 * n)
    for q, v, tau in states(model, N_STATES, seed=11):
        derivative(0.0, np.concatenate((q, v)), tau, params, dx)
        assert np.array_equal(dx[:n], v)
        assert_close(dx[n:], np.array(pin.aba(pm, pd, model.pinocchio_configuration(q), v, tau)), what="q̈")


# -- the kernel object and its constants ---------------------------------------------------


def test_model_kernel_names_importable_functions_and_freezes_its_constants():
    model = _built("ur5_like_payload_unknown", None)
    kernel = model.model_kernel()
    assert isinstance(kernel, ModelKernel)
    assert resolve(kernel.mass_and_bias) is rk.mass_and_bias
    assert resolve(kernel.momentum_equation) is rk.momentum_equation
    assert resolve(kernel.regressor) is rk.regressor
    assert kernel.constants.dtype == np.float64 and not kernel.constants.flags.writeable
    with pytest.raises(ValueError):
        kernel.constants[0] = 1.0
    # The split reorders θ (unknown payload parameters first): the constants follow it.
    plain = _ur5_payload().model_kernel().constants
    assert plain.shape != kernel.constants.shape or not np.array_equal(plain, kernel.constants)
    assert int(kernel.constants[1]) == model.n_params == len(model.parameter_names)


def test_robots_of_one_shape_share_the_compiled_functions():
    a = robots.load_robot("ur5_like", gravity=GRAVITY).model_kernel()
    b = robots.load_robot("ur5_like", gravity=(0.0, 0.0, -1.62)).model_kernel()
    assert a.mass_and_bias == b.mass_and_bias
    assert not np.array_equal(a.constants, b.constants)  # only the data differ


def test_pack_constants_rejects_bad_input():
    good = pin.buildSampleModelManipulator()
    with pytest.raises(InvalidArgumentError, match="model must be a pinocchio.Model"):
        rk.pack_constants("ur5", np.eye(60))
    with pytest.raises(InvalidArgumentError, match=r"column_map must be a finite \(10 n_dof = 60"):
        rk.pack_constants(good, np.eye(50))
    with pytest.raises(InvalidArgumentError, match="column_map must be a finite"):
        rk.pack_constants(good, np.full((60, 3), np.nan))
    spherical = pin.Model()
    spherical.addJoint(0, pin.JointModelSpherical(), pin.SE3.Identity(), "ball")
    with pytest.raises(InvalidArgumentError, match="expected one velocity per joint"):
        rk.pack_constants(spherical, np.eye(10))
    helical = pin.Model()
    helical.addJoint(0, pin.JointModelHZ(0.1), pin.SE3.Identity(), "screw")
    with pytest.raises(InvalidArgumentError, match="'screw' has the unsupported type JointModelHZ"):
        rk.pack_constants(helical, np.eye(10))


def test_model_kernel_rejects_bad_references_and_constants():
    with pytest.raises(InvalidArgumentError, match="mass_and_bias must be 'module:function'"):
        ModelKernel("no_colon", "m:f", [])
    with pytest.raises(InvalidArgumentError, match="momentum_equation must be 'module:function'"):
        ModelKernel("m:f", None, [])
    with pytest.raises(InvalidArgumentError, match="regressor must be 'module:function'"):
        ModelKernel("m:f", "m:g", [], regressor="m")
    with pytest.raises(InvalidArgumentError, match="constants must be finite"):
        ModelKernel("m:f", "m:g", [1.0, np.inf])
    assert ModelKernel("m:f", "m:g").regressor is None
