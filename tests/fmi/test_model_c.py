"""The model-C interface (balsi.fmi.model_c): the generated C against the Python models."""

from __future__ import annotations

import ctypes
import shutil
import subprocess

import numpy as np
import pytest

from balsi.core import FMUError
from balsi.fmi.model_c import MODEL_HEADER, model_sources
from balsi.models import Pendulum, TwoLinkArm

from support.model_cases import UserPendulum

_ARRAY = np.ctypeslib.ndpointer(dtype=np.float64, flags="C_CONTIGUOUS")
_FLAGS = ["-std=c99", "-O2", "-Wall", "-Wextra", "-Werror", "-Wpedantic", "-Wshadow", "-Wconversion", "-fPIC",
          "-shared"]


class ModelC:
    """A model's C sources compiled into a shared library, called through ctypes."""

    def __init__(self, model, tmp_path):
        if shutil.which("gcc") is None:
            pytest.skip("gcc is not installed")
        self.model = model
        sources = model_sources(model)
        for name, text in sources.items():
            (tmp_path / name).write_text(text)
        # a reader of the header's arrays, so the test sees the values the C compiler parsed
        (tmp_path / "read_arrays.c").write_text(
            f'#include "{MODEL_HEADER}"\n'
            "int balsi_test_n(int k) { return k == 0 ? BALSI_N_DOF : k == 1 ? BALSI_N_THETA : BALSI_N_CONST; }\n"
            "void balsi_test_arrays(double *c, double *theta) {\n"
            "    int i;\n    for (i = 0; i < BALSI_N_CONST; i++) c[i] = BALSI_CONSTANTS[i];\n"
            "    for (i = 0; i < BALSI_N_THETA; i++) theta[i] = BALSI_THETA_TRUE[i];\n}\n"
        )
        c_files = [str(tmp_path / n) for n in sorted(sources) if n.endswith(".c")] + [str(tmp_path / "read_arrays.c")]
        lib = tmp_path / "libmodel.so"
        subprocess.run(["gcc", *_FLAGS, *c_files, "-o", str(lib), "-lm"], check=True, capture_output=True, text=True)
        self.lib = ctypes.CDLL(str(lib))
        self.lib.balsi_mass_and_bias.argtypes = [_ARRAY] * 6
        self.lib.balsi_momentum_equation.argtypes = [_ARRAY] * 5
        self.lib.balsi_test_arrays.argtypes = [_ARRAY] * 2
        self.n, self.p, self.k = (self.lib.balsi_test_n(i) for i in range(3))
        self.c, self.theta_true = np.zeros(max(self.k, 1)), np.zeros(self.p)
        self.lib.balsi_test_arrays(self.c, self.theta_true)

    def mass_and_bias(self, q, qd, theta):
        M, b = np.zeros((self.n, self.n)), np.zeros(self.n)
        self.lib.balsi_mass_and_bias(np.array(q, float), np.array(qd, float), np.array(theta, float), self.c, M, b)
        return M, b

    def momentum_equation(self, q, qd, tau):
        W = np.zeros((2 * self.n, self.p + 1))
        self.lib.balsi_momentum_equation(np.array(q, float), np.array(qd, float), np.array(tau, float), self.c, W)
        return W


def close(a, b, rtol=1e-12):
    """Relative agreement on the scale of the larger array (entries may be exact zeros)."""
    scale = max(np.max(np.abs(a)), np.max(np.abs(b)), 1e-300)
    return np.max(np.abs(np.asarray(a) - np.asarray(b))) <= rtol * scale


ARM_FRICTION = {"friction": {"joint1": {"viscous": 0.4}, "joint2": {"viscous": 0.3, "coulomb": 0.2}},
                "armature": {"joint1": 0.01, "joint2": 0.02}}
DESCRIBED = {
    "paper-arm": (TwoLinkArm(), None),
    "arm-delta": (TwoLinkArm(gravity_sign=1, delta_e=0.3), None),
    "pendulum": (Pendulum(), None),
    "arm-friction": (TwoLinkArm(**ARM_FRICTION), TwoLinkArm()),
    "pendulum-friction": (Pendulum(friction={"joint1": {"viscous": 0.1, "coulomb": 0.05}}, armature={"joint1": 0.03}),
                          Pendulum()),
}


@pytest.mark.parametrize("name", list(DESCRIBED))
def test_described_model_c_is_its_equations(name, tmp_path):
    model, rigid = DESCRIBED[name]
    lib = ModelC(model, tmp_path)
    assert (lib.n, lib.p, lib.k) == (model.n_dof, model.n_params, len(model.constants()))
    assert np.array_equal(lib.theta_true, model.base_parameters())  # exact: the literals round-trip
    assert np.array_equal(lib.c[: lib.k], model.constants())
    rng = np.random.default_rng(3)
    n = model.n_dof
    for _ in range(20):
        q, qd, tau = rng.uniform(-3, 3, n), rng.uniform(-3, 3, n), rng.uniform(-5, 5, n)
        qd[0] = rng.uniform(-0.02, 0.02)  # a rate where tanh(q̇ / v_c) is far from its sign
        theta = model.base_parameters() * rng.uniform(0.5, 1.5, model.n_params)
        M, b = lib.mass_and_bias(q, qd, theta)
        # the Python path: M from inverse dynamics at q̇ = 0, the bias from inverse dynamics at q̈ = 0
        assert close(M, model.mass_matrix(q, theta))
        assert close(b, model.inverse_dynamics(q, qd, np.zeros(n), theta))
        W = lib.momentum_equation(q, qd, tau)
        assert close(W[:n, :-1], model.momentum_regressor(q, qd))
        assert close(W[n:, :-1], -model.momentum_rate_regressor(q, qd))
        assert np.array_equal(W[n:, -1], tau) and not W[:n, -1].any()
        assert close(W[:n, :-1] @ theta, M @ qd)  # the momentum form's meaning: Y_M θ = M q̇
        if rigid is None:
            assert close(b, model.coriolis_matrix(q, qd, theta) @ qd + model.gravity(q, theta))
            continue
        # the joint terms against the same model without them, written out here in numpy
        ia, fv, fc = (np.array([model_terms.get(f"joint{j + 1}", 0.0) for j in range(n)]) for model_terms in (
            model.armature or {}, {k: v.get("viscous", 0.0) for k, v in (model.friction or {}).items()},
            {k: v.get("coulomb", 0.0) for k, v in (model.friction or {}).items()}))
        friction = fv * qd + fc * np.tanh(qd / model.coulomb_velocity)
        M, b = lib.mass_and_bias(q, qd, model.base_parameters())
        assert close(M, rigid.mass_matrix(q) + np.diag(ia))
        assert close(b, rigid.coriolis_matrix(q, qd) @ qd + rigid.gravity(q) + friction)
        W = lib.momentum_equation(q, qd, tau)
        theta_true = model.base_parameters()
        assert close(W[:n, :-1] @ theta_true, (rigid.mass_matrix(q) + np.diag(ia)) @ qd)
        rate = rigid.momentum_rate_regressor(q, qd) @ rigid.base_parameters()  # Cᵀq̇ − G without the terms
        assert close(-W[n:, :-1] @ theta_true, rate - friction)


def test_a_python_only_model_has_no_c_form():
    with pytest.raises(FMUError, match=r"UserPendulum has no C form.*DescribedModel.*RigidBodyModel"):
        model_sources(UserPendulum())


def _robots():
    from balsi.models import robots

    yield "three-link", lambda: robots.load_robot("three_link_spatial")
    yield "three-link-friction", lambda: robots.load_robot(
        "three_link_spatial", friction={"waist": {"viscous": 0.4, "coulomb": 0.2}, "extension": {"viscous": 1.0}},
        armature={"waist": 0.02, "shoulder": 0.05})
    ur5_payload = lambda: robots.load_robot("ur5_like").with_payload(  # noqa: E731 - as the ur5-payload scenario
        "tool0", 2.0, [0.01, 0.0, 0.05], [4e-3, 5e-3, 2e-3]).with_unknown(["payload"])
    yield "ur5-payload", ur5_payload
    yield "ur5-erd-payload", lambda: robots.load_robot("ur5").with_payload("tool0", 1.5, [0.0, 0.02, 0.04],
                                                                            [3e-3, 2e-3, 4e-3])
    yield "panda", lambda: robots.load_robot("panda")
    yield "branched", _branched_tree


def _branched_tree():
    """Two branches off the first joint (one with an unaligned axis and a prismatic joint), random placements."""
    import pinocchio as pin

    from balsi.models import RigidBodyModel

    rng = np.random.default_rng(5)
    m = pin.Model()
    m.gravity = pin.Motion(np.array([0.0, 0.0, -9.81, 0.0, 0.0, 0.0]))
    unaligned = pin.JointModelRevoluteUnaligned(np.array([0.6, 0.0, 0.8]))
    # depth first (pinocchio's crba assumes each subtree's joints are contiguous)
    joints = [(0, pin.JointModelRZ()), (1, pin.JointModelRY()), (2, pin.JointModelRX()), (1, unaligned),
              (4, pin.JointModelPX())]
    for k, (parent, joint) in enumerate(joints):
        place = pin.SE3(pin.rpy.rpyToMatrix(*rng.uniform(-1, 1, 3)), rng.uniform(-0.3, 0.3, 3))
        j = m.addJoint(parent, joint, place, f"j{k + 1}")
        inertia = pin.Inertia(rng.uniform(0.5, 2), rng.uniform(-0.1, 0.1, 3), np.diag(rng.uniform(0.01, 0.05, 3)))
        m.appendBodyToJoint(j, inertia, pin.SE3.Identity())
    return RigidBodyModel.from_pinocchio(m)


ROBOTS = dict(_robots())


@pytest.mark.filterwarnings("ignore:.*joint friction is ignored")
@pytest.mark.parametrize("name", list(ROBOTS))
def test_rigid_body_engine_matches_pinocchio_and_the_numba_kernels(name, tmp_path):
    pin = pytest.importorskip("pinocchio")
    from balsi.models import robots

    if name.startswith(("ur5-erd", "panda")) and "panda" not in robots.available_robots():
        pytest.skip("example-robot-data is not installed")
    from balsi.models import rigid_body_kernels as rbk
    from balsi.models.rigid_body_joints import COULOMB_VELOCITY

    model = ROBOTS[name]()
    lib = ModelC(model, tmp_path)
    kernel = model.model_kernel()
    c = np.asarray(kernel.constants)
    assert (lib.n, lib.p, lib.k) == (model.n_dof, model.n_params, c.size)
    assert np.array_equal(lib.c, c) and np.array_equal(lib.theta_true, model.base_parameters())
    physical = model.physical_model()
    data = physical.createData()
    v_c = COULOMB_VELOCITY
    if name.endswith("friction"):  # the joint terms are there, in pinocchio's fields too
        assert physical.armature.any() and physical.damping.any() and physical.friction.any()
    rng = np.random.default_rng(11)
    n, theta_true = model.n_dof, model.base_parameters()
    for _ in range(10):
        q, qd, tau = rng.uniform(-2, 2, n), rng.uniform(-2, 2, n), rng.uniform(-5, 5, n)
        qp = model.pinocchio_configuration(q)
        # at the true parameters, pinocchio on the physical model (payload folded into its link;
        # crba adds its armature, rnea leaves its damping and friction to us)
        M, b = lib.mass_and_bias(q, qd, theta_true)
        assert close(M, pin.crba(physical, data, qp)) and close(M, M.T, 0.0)
        friction = physical.damping * qd + physical.friction * np.tanh(qd / v_c)
        assert close(b, pin.rnea(physical, data, qp, qd, np.zeros(n)) + friction)
        W = lib.momentum_equation(q, qd, tau)
        C = pin.computeCoriolisMatrix(physical, data, qp, qd)
        G = pin.computeGeneralizedGravity(physical, data, qp)
        assert close(W[:n, :-1] @ theta_true, M @ qd)
        assert close(-W[n:, :-1] @ theta_true, C.T @ qd - G - friction)
        assert np.array_equal(W[n:, -1], tau) and not W[:n, -1].any()
        # the Python path's regressors (pinocchio's) and the numba kernels, entry by entry
        assert close(W[:n, :-1], model.momentum_regressor(q, qd))
        assert close(W[n:, :-1], -model.momentum_rate_regressor(q, qd))
        Wk = np.zeros_like(W)
        rbk.momentum_equation(q, qd, tau, c, Wk)
        assert close(W, Wk)
        # any θ (not physical): the kernels, and the Python path's regressor forms
        theta = theta_true * rng.uniform(0.5, 1.5, model.n_params) + rng.normal(0, 0.01, model.n_params)
        M, b = lib.mass_and_bias(q, qd, theta)
        Mk, bk = np.zeros((n, n)), np.zeros(n)
        rbk.mass_and_bias(q, qd, theta, c, Mk, bk)
        assert close(M, Mk) and close(b, bk)
        assert close(M, model.mass_matrix(q, theta))
        assert close(b, model.inverse_dynamics(q, qd, np.zeros(n), theta))  # pinocchio's regressors, friction too
