"""Every column of the compiled momentum regressors against pinocchio, not only their products.

Y_M is compared entry by entry with pinocchio's torque regressor elsewhere; Y_CG has no
regressor in pinocchio, only its products Y_CG π = Cᵀ(q, q̇) q̇ − G(q) for physical bodies π.
Here, at each state, 10 n random physical parameter sets Π (a basis of the body parameters,
almost surely) go through pinocchio's computeCoriolisMatrix and computeGeneralizedGravity:
Y_CG Π = [Cᵀ q̇ − G]_Π pins every column of Y_CG (and Y_M Π = [M q̇]_Π every column of Y_M).
"""

import numpy as np
import pytest

pin = pytest.importorskip("pinocchio")

from test_rigid_body_kernels import BUILDERS, _built, pinocchio_dynamics, random_inertia, states

from balsi.models import rigid_body_kernels as rk

ROBOTS = ["skewed_axes", "ur5_like", "ur5_like_payload", "three_link_spatial"]
REL = 1e-12


@pytest.mark.parametrize("name", ROBOTS)
def test_every_momentum_regressor_column_matches_pinocchio(name, tmp_path_factory):
    assert name in BUILDERS
    robot = _built(name, tmp_path_factory.getbasetemp())
    n = robot.n_dof
    c = robot.model_kernel().constants
    rng = np.random.default_rng(11)
    models, basis = [], []
    for _ in range(10 * n):  # each a copy of the robot's bodies with random physical inertias
        pm = robot.pinocchio_model
        pm.armature = np.zeros(n)
        for j in range(1, pm.njoints):
            pm.inertias[j] = random_inertia(rng)
        models.append((pm, pm.createData()))
        basis.append(np.concatenate([np.array(pm.inertias[j].toDynamicParameters()) for j in range(1, pm.njoints)]))
    P = np.array(basis).T  # (10 n, 10 n)
    assert np.linalg.matrix_rank(P) == 10 * n
    Ym, Ycg = np.full((n, 10 * n), np.nan), np.full((n, 10 * n), np.nan)
    for q, v, _ in states(robot, 5, seed=12):
        qp = robot.pinocchio_configuration(q)
        rk.standard_momentum_regressors(q, v, c, Ym, Ycg)
        mv, rate = np.empty((n, 10 * n)), np.empty((n, 10 * n))
        for k, (pm, pd) in enumerate(models):
            M, _, ctv, g = pinocchio_dynamics(pm, pd, qp, v)
            mv[:, k], rate[:, k] = M @ v, ctv - g
        for what, Y, ref in (("Y_M", Ym, mv), ("Y_CG", Ycg, rate)):
            err = float(np.abs(Y @ P - ref).max())
            assert err <= REL * max(1.0, float(np.abs(ref).max())), f"{name} {what}: error {err:.3g}"
