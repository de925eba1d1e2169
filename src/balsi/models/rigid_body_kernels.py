"""Compiled kernels of :class:`~balsi.models.RigidBodyModel`: tree dynamics in numba.

The kernels read the robot from a float64 constant vector ``c`` (:func:`pack_constants`)
instead of pinocchio, so the compiled simulator can call them without Python. Sizes are
read from ``c`` too: every robot shares one compiled copy of each function.

Conventions are pinocchio's: each joint has its own frame; body quantities are expressed
in it; spatial vectors are ``[linear (3), angular (3)]``; a body's standard parameters are
π = [m, mx, my, mz, Ixx, Ixy, Iyy, Ixz, Iyz, Izz] (first moment m·c, inertia about the
frame's origin). The kernels:

- :func:`forward_kinematics`: every joint frame's placement in the base frame;
- :func:`joint_torque_regressor`: Y(q, v, a) with τ = Y π (pinocchio's
  ``computeJointTorqueRegressor``). A forward pass gives the body velocities and
  accelerations; body k's 6 x 10 force regressor B_k goes to the base frame once, and the
  block of joint i (i supporting k) is (⁰X_i S_i)ᵀ ⁰X_k* B_k: the joint axes are carried
  to the base frame instead of every regressor up the tree;
- :func:`standard_momentum_regressors`: in one such sweep, Y_M(q, q̇) = Y(q, 0, q̇) without
  gravity, and Y_CG = ∂T/∂q regressor − Y_G (as RigidBodyModel computes it). Body k's
  velocity V_k has ∂V_k/∂q_i = ᵏX_i (V_i × S_i) for each joint i supporting it, so the
  kinetic-energy gradient's block is (V_i × S_i)ᵀ ⁱX_k* B(V_k), B(V) the regressor of the
  momentum I V: Y_M's projection of B(V_k) with another axis. Here (and in
  :func:`regressor`) the axes go to body k's frame instead, where s · I(π) V has a closed
  form in π (ten coefficients, no 6 x 10 regressor formed);
- :func:`momentum_equation`, :func:`mass_and_bias` and :func:`regressor`: the model
  kernels of the compiled-kernel contract, in base parameters θ, joint friction and armature
  (:mod:`balsi.models.rigid_body_joints`) included.

Base parameters: the model's regressors are Y_std P with P mapping the robot bodies'
regressor columns to the standard ones (payload columns are body columns times the
payload's frame map), and its base regressor keeps the columns ``independent`` of the
reduction; so Y_base = Y_body S with S = P[:, independent] (``c`` stores S sparse).
:func:`momentum_equation` applies S to the regressors. :func:`mass_and_bias` instead maps
θ to body parameters π̃ = S θ, which need not be physical, and runs the composite-rigid-
body algorithm and recursive Newton–Euler on them: Y_body(q, v, a) π̃ = Y_base θ, so M and
C q̇ + G equal the regressor forms of :class:`~balsi.models.RigidBodyModel` for any θ, at
O(n²) cost instead of n regressor evaluations.

Joint terms: joint i's armature, viscous and Coulomb coefficients are (ia_i, fv_i, fc_i) = S_J θ
rows 3 i, 3 i + 1, 3 i + 2, a second sparse map. They add ia_i to M_ii, fv_i q̇_i + fc_i s(q̇_i)
to the bias (s(v) = tanh(v / v_c)), the column e_i q̇_i (ia) to Y_M and e_i q̇_i (fv) and
e_i s(q̇_i) (fc) to −Y_CG.

The layout of ``c`` (float64; counts and indices stored as floats), for readers in other
languages::

    header   n, p, nnz, g_x, g_y, g_z                                  6
    joints   per joint: parent (−1: the base), kind (0 revolute or     17 n
             continuous, 1 prismatic), axis (3), placement in the
             parent joint's frame: rotation (9, row-major), translation (3)
    S        row pointers (10 n + 1), column indices (nnz), values (nnz)
    tail     v_c, nnz_J, then S_J: row pointers (3 n + 1), column       2 + 3 n + 1 + 2 nnz_J
             indices (nnz_J), values (nnz_J)

S has a row per body parameter (row 10 k + c: body k's c-th standard parameter), S_J a row per
joint term (row 3 i + t, t = 0 armature, 1 viscous, 2 Coulomb of joint i); both map to the p
base parameters. The tail comes last, so that a reader of the first three parts sees a robot
without friction and armature as before; a robot with them has nnz_J > 0.
"""

from __future__ import annotations

import math
from typing import Any

import numba
import numpy as np

from ..core.errors import InvalidArgumentError
from .friction import COULOMB_VELOCITY
from .kernels import ModelKernel

__all__ = [
    "pack_constants",
    "rigid_body_kernel",
    "forward_kinematics",
    "joint_torque_regressor",
    "standard_momentum_regressors",
    "momentum_equation",
    "regressor",
    "mass_and_bias",
]

# Layout of c: see the module docstring.
_HEADER = 6
_JOINT = 17
_REVOLUTE = 0
_PRISMATIC = 1

_REVOLUTE_KINDS = {
    "JointModelRX", "JointModelRY", "JointModelRZ", "JointModelRevoluteUnaligned",
    "JointModelRUBX", "JointModelRUBY", "JointModelRUBZ", "JointModelRevoluteUnboundedUnaligned",
}
_PRISMATIC_KINDS = {"JointModelPX", "JointModelPY", "JointModelPZ", "JointModelPrismaticUnaligned"}


def pack_constants(model: Any, column_map: Any, coulomb_velocity: float = COULOMB_VELOCITY) -> np.ndarray:
    """The constant vector ``c`` of a pinocchio robot, for the kernels of this module.

    Parameters
    ----------
    model : pinocchio.Model
        A fixed-base tree of one-degree-of-freedom revolute, continuous or prismatic
        joints (locked joints already folded in, as ``pinocchio.buildReducedModel`` does);
        its gravity is packed.
    column_map : array_like, shape (10 n_dof, n_params) or (13 n_dof, n_params)
        S: the base regressor is the body regressor times S, and S_J (the last 3 n_dof rows,
        if given) the joint terms' (see the module docstring).
    coulomb_velocity : float
        v_c > 0 of the Coulomb terms' regularised sign.

    Returns
    -------
    ndarray
        ``c`` (layout in the module docstring).

    Raises
    ------
    InvalidArgumentError
        For an unsupported joint, a parent listed after its child, or a ``column_map`` of
        the wrong shape or with non-finite entries.

    Examples
    --------
    >>> import pinocchio as pin
    >>> c = pack_constants(pin.buildSampleModelManipulator(), np.eye(60)[:, :3])
    >>> int(c[0]), int(c[1]), int(c[2])
    (6, 3, 3)
    """
    import pinocchio as pin

    if not isinstance(model, pin.Model):
        raise InvalidArgumentError(f"model must be a pinocchio.Model, got {type(model).__name__}")
    n = int(model.njoints) - 1
    if n < 1 or model.nv != n:
        raise InvalidArgumentError(f"model: expected one velocity per joint, got nv={model.nv} for {n} joints")
    S = np.asarray(column_map, dtype=float)
    if S.ndim != 2 or S.shape[0] not in (10 * n, 13 * n) or not np.all(np.isfinite(S)):
        raise InvalidArgumentError(
            f"column_map must be a finite (10 n_dof = {10 * n} or 13 n_dof = {13 * n}, n_params) array, "
            f"got shape {S.shape}"
        )
    v_c = float(coulomb_velocity)
    if not (np.isfinite(v_c) and v_c > 0.0):
        raise InvalidArgumentError(f"coulomb_velocity: expected a finite number > 0, got {coulomb_velocity!r}")
    SJ = S[10 * n :] if S.shape[0] == 13 * n else np.zeros((3 * n, S.shape[1]))
    S = S[: 10 * n]
    data = model.createData()
    pin.forwardKinematics(model, data, pin.neutral(model))
    joints = np.empty((n, _JOINT))
    for j in range(1, n + 1):
        kind = model.joints[j].shortname()
        name = model.names[j]
        if kind not in _REVOLUTE_KINDS | _PRISMATIC_KINDS:
            raise InvalidArgumentError(f"model: joint {name!r} has the unsupported type {kind}")
        parent = int(model.parents[j])
        if parent >= j:
            raise InvalidArgumentError(f"model: joint {name!r} comes before its parent")
        # The motion subspace is [u, 0] (prismatic) or [0, u] (revolute) in the joint's frame.
        subspace = np.asarray(data.joints[j].S, dtype=float).reshape(6)
        prismatic = kind in _PRISMATIC_KINDS
        axis = subspace[:3] if prismatic else subspace[3:]
        placement = model.jointPlacements[j]
        joints[j - 1, 0] = parent - 1
        joints[j - 1, 1] = _PRISMATIC if prismatic else _REVOLUTE
        joints[j - 1, 2:5] = axis
        joints[j - 1, 5:14] = np.asarray(placement.rotation, dtype=float).reshape(9)
        joints[j - 1, 14:17] = np.asarray(placement.translation, dtype=float)
    rows, cols = np.nonzero(S)
    rowptr = np.searchsorted(rows, np.arange(10 * n + 1))
    header = [n, S.shape[1], rows.size, *np.asarray(model.gravity.linear, dtype=float)]
    jrows, jcols = np.nonzero(SJ)
    tail = [v_c, jrows.size, *np.searchsorted(jrows, np.arange(3 * n + 1)), *jcols, *SJ[jrows, jcols]]
    return np.concatenate((header, joints.reshape(-1), rowptr, cols, S[rows, cols], tail)).astype(np.float64)


def rigid_body_kernel(model: Any, column_map: Any, coulomb_velocity: float = COULOMB_VELOCITY) -> ModelKernel:
    """The :class:`ModelKernel` of a robot: this module's kernels and its ``c``.

    Parameters
    ----------
    model, column_map, coulomb_velocity
        As for :func:`pack_constants`.

    Returns
    -------
    ModelKernel

    Examples
    --------
    >>> import pinocchio as pin
    >>> rigid_body_kernel(pin.buildSampleModelManipulator(), np.eye(60)).mass_and_bias
    'balsi.models.rigid_body_kernels:mass_and_bias'
    """
    return ModelKernel(
        mass_and_bias=f"{__name__}:mass_and_bias",
        momentum_equation=f"{__name__}:momentum_equation",
        constants=pack_constants(model, column_map, coulomb_velocity),
        regressor=f"{__name__}:regressor",
    )


# -- spatial algebra ---------------------------------------------------------------------------
# Small values are tuples (no allocation): 3-vectors, rotations (9, row-major), spatial
# vectors (6, [linear, angular]), body parameters (10). Per-joint values live in one array
# J (a row per joint, columns below), filled by the forward pass.

_R, _P, _R0, _P0, _V, _A, _S0, _AUX, _PI = 0, 9, 12, 21, 24, 30, 36, 42, 48
_WIDTH = 58


@numba.njit(cache=True)
def _get3(a: Any, i: int, o: int) -> Any:
    return a[i, o], a[i, o + 1], a[i, o + 2]


@numba.njit(cache=True)
def _get6(a: Any, i: int, o: int) -> Any:
    return a[i, o], a[i, o + 1], a[i, o + 2], a[i, o + 3], a[i, o + 4], a[i, o + 5]


@numba.njit(cache=True)
def _get9(a: Any, i: int, o: int) -> Any:
    return (
        a[i, o], a[i, o + 1], a[i, o + 2], a[i, o + 3], a[i, o + 4], a[i, o + 5], a[i, o + 6], a[i, o + 7],
        a[i, o + 8],
    )  # fmt: skip


@numba.njit(cache=True)
def _get10(a: Any, i: int, o: int) -> Any:
    return (
        a[i, o], a[i, o + 1], a[i, o + 2], a[i, o + 3], a[i, o + 4], a[i, o + 5], a[i, o + 6], a[i, o + 7],
        a[i, o + 8], a[i, o + 9],
    )  # fmt: skip


@numba.njit(cache=True)
def _column(F: Any, r0: int, k: int) -> Any:
    return F[r0, k], F[r0 + 1, k], F[r0 + 2, k], F[r0 + 3, k], F[r0 + 4, k], F[r0 + 5, k]


@numba.njit(cache=True)
def _put_column(F: Any, r0: int, k: int, v: Any) -> None:
    F[r0, k], F[r0 + 1, k], F[r0 + 2, k], F[r0 + 3, k], F[r0 + 4, k], F[r0 + 5, k] = v


@numba.njit(cache=True)
def _put(a: Any, i: int, o: int, v: Any) -> None:
    for k in numba.literal_unroll(range(len(v))):
        a[i, o + k] = v[k]


@numba.njit(cache=True)
def _cross(a: Any, b: Any) -> Any:
    return a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]


@numba.njit(cache=True)
def _rot(R: Any, x: Any) -> Any:
    """R x."""
    return (
        R[0] * x[0] + R[1] * x[1] + R[2] * x[2],
        R[3] * x[0] + R[4] * x[1] + R[5] * x[2],
        R[6] * x[0] + R[7] * x[1] + R[8] * x[2],
    )


@numba.njit(cache=True)
def _rot_t(R: Any, x: Any) -> Any:
    """Rᵀ x."""
    return (
        R[0] * x[0] + R[3] * x[1] + R[6] * x[2],
        R[1] * x[0] + R[4] * x[1] + R[7] * x[2],
        R[2] * x[0] + R[5] * x[1] + R[8] * x[2],
    )


@numba.njit(cache=True)
def _matmul(A: Any, B: Any) -> Any:
    return (
        A[0] * B[0] + A[1] * B[3] + A[2] * B[6], A[0] * B[1] + A[1] * B[4] + A[2] * B[7],
        A[0] * B[2] + A[1] * B[5] + A[2] * B[8],
        A[3] * B[0] + A[4] * B[3] + A[5] * B[6], A[3] * B[1] + A[4] * B[4] + A[5] * B[7],
        A[3] * B[2] + A[4] * B[5] + A[5] * B[8],
        A[6] * B[0] + A[7] * B[3] + A[8] * B[6], A[6] * B[1] + A[7] * B[4] + A[8] * B[7],
        A[6] * B[2] + A[7] * B[5] + A[8] * B[8],
    )  # fmt: skip


@numba.njit(cache=True)
def _add6(a: Any, b: Any) -> Any:
    return a[0] + b[0], a[1] + b[1], a[2] + b[2], a[3] + b[3], a[4] + b[4], a[5] + b[5]


@numba.njit(cache=True)
def _scale6(s: float, a: Any) -> Any:
    return s * a[0], s * a[1], s * a[2], s * a[3], s * a[4], s * a[5]


@numba.njit(cache=True)
def _dot6(a: Any, b: Any) -> float:
    return a[0] * b[0] + a[1] * b[1] + a[2] * b[2] + a[3] * b[3] + a[4] * b[4] + a[5] * b[5]


@numba.njit(cache=True)
def _motion_cross(v: Any, w: Any) -> Any:
    """v × w for motions: [ω × w_lin + v_lin × w_ang, ω × w_ang]."""
    a = _cross(v[3:], w[:3])
    b = _cross(v[:3], w[3:])
    e = _cross(v[3:], w[3:])
    return a[0] + b[0], a[1] + b[1], a[2] + b[2], e[0], e[1], e[2]


@numba.njit(cache=True)
def _force_cross(v: Any, f: Any) -> Any:
    """v ×* f: [ω × f_lin, v_lin × f_lin + ω × f_ang]."""
    a = _cross(v[3:], f[:3])
    b = _cross(v[:3], f[:3])
    e = _cross(v[3:], f[3:])
    return a[0], a[1], a[2], b[0] + e[0], b[1] + e[1], b[2] + e[2]


@numba.njit(cache=True)
def _motion_to_child(R: Any, p: Any, v: Any) -> Any:
    """A parent-frame motion in the child's frame (child at R, p in the parent)."""
    w = v[3:]
    a = _cross(w, p)
    lin = _rot_t(R, (v[0] + a[0], v[1] + a[1], v[2] + a[2]))
    ang = _rot_t(R, w)
    return lin[0], lin[1], lin[2], ang[0], ang[1], ang[2]


@numba.njit(cache=True)
def _motion_to_parent(R: Any, p: Any, v: Any) -> Any:
    """A child-frame motion in the parent's frame: [R v_lin + p × R ω, R ω]."""
    ang = _rot(R, v[3:])
    lin = _rot(R, v[:3])
    a = _cross(p, ang)
    return lin[0] + a[0], lin[1] + a[1], lin[2] + a[2], ang[0], ang[1], ang[2]


@numba.njit(cache=True)
def _force_to_parent(R: Any, p: Any, f: Any) -> Any:
    """A child-frame force in the parent's frame: [R f_lin, R f_ang + p × R f_lin]."""
    lin = _rot(R, f[:3])
    ang = _rot(R, f[3:])
    a = _cross(p, lin)
    return lin[0], lin[1], lin[2], ang[0] + a[0], ang[1] + a[1], ang[2] + a[2]


@numba.njit(cache=True)
def _inertia_times(pi: Any, v: Any) -> Any:
    """I(π) v: [m v_lin + ω × h, h × v_lin + Ī ω] (linear in π, physical or not)."""
    m = pi[0]
    h = pi[1:4]
    w = v[3:]
    a = _cross(w, h)
    b = _cross(h, v[:3])
    return (
        m * v[0] + a[0],
        m * v[1] + a[1],
        m * v[2] + a[2],
        b[0] + pi[4] * w[0] + pi[5] * w[1] + pi[7] * w[2],
        b[1] + pi[5] * w[0] + pi[6] * w[1] + pi[8] * w[2],
        b[2] + pi[7] * w[0] + pi[8] * w[1] + pi[9] * w[2],
    )


@numba.njit(cache=True)
def _momentum_regressor_body(v: Any, F: Any, r0: int) -> None:
    """F[r0 : r0 + 6] (6 x 10) with I(π) v = F π: pinocchio's bodyRegressor(0, v)."""
    for r in range(r0, r0 + 6):
        for k in range(10):
            F[r, k] = 0.0
    vx, vy, vz, wx, wy, wz = v
    F[r0, 0], F[r0 + 1, 0], F[r0 + 2, 0] = vx, vy, vz  # m
    # h: linear ω × e_k, angular e_k × v_lin
    F[r0 + 1, 1], F[r0 + 2, 1], F[r0 + 4, 1], F[r0 + 5, 1] = wz, -wy, -vz, vy
    F[r0, 2], F[r0 + 2, 2], F[r0 + 3, 2], F[r0 + 5, 2] = -wz, wx, vz, -vx
    F[r0, 3], F[r0 + 1, 3], F[r0 + 3, 3], F[r0 + 4, 3] = wy, -wx, -vy, vx
    # Ī ω, Ī = [[Ixx, Ixy, Ixz], [Ixy, Iyy, Iyz], [Ixz, Iyz, Izz]]
    F[r0 + 3, 4] = wx
    F[r0 + 3, 5], F[r0 + 4, 5] = wy, wx
    F[r0 + 4, 6] = wy
    F[r0 + 3, 7], F[r0 + 5, 7] = wz, wx
    F[r0 + 4, 8], F[r0 + 5, 8] = wz, wy
    F[r0 + 5, 9] = wz


@numba.njit(cache=True)
def _params_to_parent(R: Any, p: Any, pi: Any) -> Any:
    """Ten body parameters moved from the child's frame to the parent's.

    m' = m, h' = R h + m p, Ī' = R Ī Rᵀ + m(|p|² 1 − p pᵀ) + 2 (p·Rh) 1 − (Rh) pᵀ − p (Rh)ᵀ
    (:func:`balsi.models.rigid_body.transform_standard_parameters`).
    """
    m = pi[0]
    rh = _rot(R, pi[1:4])
    ixx, ixy, iyy, ixz, iyz, izz = pi[4], pi[5], pi[6], pi[7], pi[8], pi[9]
    # T = R Ī, then R Ī Rᵀ (six distinct entries)
    t00 = R[0] * ixx + R[1] * ixy + R[2] * ixz
    t01 = R[0] * ixy + R[1] * iyy + R[2] * iyz
    t02 = R[0] * ixz + R[1] * iyz + R[2] * izz
    t10 = R[3] * ixx + R[4] * ixy + R[5] * ixz
    t11 = R[3] * ixy + R[4] * iyy + R[5] * iyz
    t12 = R[3] * ixz + R[4] * iyz + R[5] * izz
    t20 = R[6] * ixx + R[7] * ixy + R[8] * ixz
    t21 = R[6] * ixy + R[7] * iyy + R[8] * iyz
    t22 = R[6] * ixz + R[7] * iyz + R[8] * izz
    pp = p[0] * p[0] + p[1] * p[1] + p[2] * p[2]
    d = m * pp + 2.0 * (p[0] * rh[0] + p[1] * rh[1] + p[2] * rh[2])
    return (
        m,
        rh[0] + m * p[0],
        rh[1] + m * p[1],
        rh[2] + m * p[2],
        t00 * R[0] + t01 * R[1] + t02 * R[2] + d - m * p[0] * p[0] - 2.0 * rh[0] * p[0],
        t00 * R[3] + t01 * R[4] + t02 * R[5] - m * p[0] * p[1] - rh[0] * p[1] - p[0] * rh[1],
        t10 * R[3] + t11 * R[4] + t12 * R[5] + d - m * p[1] * p[1] - 2.0 * rh[1] * p[1],
        t00 * R[6] + t01 * R[7] + t02 * R[8] - m * p[0] * p[2] - rh[0] * p[2] - p[0] * rh[2],
        t10 * R[6] + t11 * R[7] + t12 * R[8] - m * p[1] * p[2] - rh[1] * p[2] - p[1] * rh[2],
        t20 * R[6] + t21 * R[7] + t22 * R[8] + d - m * p[2] * p[2] - 2.0 * rh[2] * p[2],
    )


# -- kinematics -----------------------------------------------------------------------------


@numba.njit(cache=True)
def _parent(c: Any, i: int) -> int:
    return int(c[_HEADER + _JOINT * i])


@numba.njit(cache=True)
def _subspace(c: Any, i: int) -> Any:
    """Joint i's motion subspace S_i in its own frame: [u, 0] (prismatic) or [0, u]."""
    base = _HEADER + _JOINT * i
    ux, uy, uz = c[base + 2], c[base + 3], c[base + 4]
    if int(c[base + 1]) == _PRISMATIC:
        return ux, uy, uz, 0.0, 0.0, 0.0
    return 0.0, 0.0, 0.0, ux, uy, uz


@numba.njit(cache=True)
def _placements(q: Any, c: Any, J: Any) -> None:
    """Joint frames in their parents' frames (placement times joint motion) and in the base frame."""
    n = int(c[0])
    for i in range(n):
        base = _HEADER + _JOINT * i
        u = (c[base + 2], c[base + 3], c[base + 4])
        P = (
            c[base + 5], c[base + 6], c[base + 7], c[base + 8], c[base + 9], c[base + 10], c[base + 11],
            c[base + 12], c[base + 13],
        )  # fmt: skip
        t = (c[base + 14], c[base + 15], c[base + 16])
        if int(c[base + 1]) == _PRISMATIC:
            R = P
            d = _rot(P, u)
            p = (t[0] + q[i] * d[0], t[1] + q[i] * d[1], t[2] + q[i] * d[2])
        else:  # Rodrigues: cos 1 + sin [u]x + (1 - cos) u uᵀ
            sn = np.sin(q[i])
            co = np.cos(q[i])
            k = 1.0 - co
            ux, uy, uz = u
            rot = (
                co + k * ux * ux, k * ux * uy - sn * uz, k * ux * uz + sn * uy,
                k * uy * ux + sn * uz, co + k * uy * uy, k * uy * uz - sn * ux,
                k * uz * ux - sn * uy, k * uz * uy + sn * ux, co + k * uz * uz,
            )  # fmt: skip
            R = _matmul(P, rot)
            p = t
        _put(J, i, _R, R)
        _put(J, i, _P, p)
        parent = int(c[base])
        if parent < 0:
            _put(J, i, _R0, R)
            _put(J, i, _P0, p)
        else:
            Rp = _get9(J, parent, _R0)
            pp = _get3(J, parent, _P0)
            d = _rot(Rp, p)
            _put(J, i, _R0, _matmul(Rp, R))
            _put(J, i, _P0, (pp[0] + d[0], pp[1] + d[1], pp[2] + d[2]))


@numba.njit(cache=True)
def _forward(q: Any, v: Any, a: Any, c: Any, J: Any, with_bias: bool, with_a: bool) -> None:
    """Placements, body velocities V, accelerations A (−g at the base; V × S q̇ only
    ``with_bias``; S q̈ only ``with_a``) and the joint axes S in the base frame, into J."""
    n = int(c[0])
    _placements(q, c, J)
    base_acc = (-c[3], -c[4], -c[5], 0.0, 0.0, 0.0)
    for i in range(n):
        R = _get9(J, i, _R)
        p = _get3(J, i, _P)
        parent = _parent(c, i)
        S = _subspace(c, i)
        vs = _scale6(v[i], S)
        if parent < 0:
            V = vs
            A = _motion_to_child(R, p, base_acc)
        else:
            V = _add6(_motion_to_child(R, p, _get6(J, parent, _V)), vs)
            A = _motion_to_child(R, p, _get6(J, parent, _A))
        if with_bias:
            A = _add6(A, _motion_cross(V, vs))
        if with_a:
            A = _add6(A, _scale6(a[i], S))
        _put(J, i, _V, V)
        _put(J, i, _A, A)
        _put(J, i, _S0, _motion_to_parent(_get9(J, i, _R0), _get3(J, i, _P0), S))


@numba.njit(cache=True)
def forward_kinematics(q: Any, c: Any, R: Any, p: Any) -> None:
    """Every joint frame's placement in the base frame (pinocchio's ``data.oMi[1:]``).

    Parameters
    ----------
    q : ndarray, shape (n,)
        Joint coordinates (angles of continuous joints, not their cos and sin).
    c : ndarray
        From :func:`pack_constants`.
    R : ndarray, shape (n, 3, 3)
        Written: rotations (frame axes in base coordinates).
    p : ndarray, shape (n, 3)
        Written: origins in base coordinates.

    Examples
    --------
    >>> import pinocchio as pin
    >>> c = pack_constants(pin.buildSampleModelManipulator(), np.eye(60))
    >>> R, p = np.empty((6, 3, 3)), np.empty((6, 3))
    >>> forward_kinematics(np.zeros(6), c, R, p)
    >>> bool(np.allclose(R[0], np.eye(3)))
    True
    """
    n = int(c[0])
    J = np.empty((n, _WIDTH))
    _placements(q, c, J)
    for i in range(n):
        for r in range(3):
            p[i, r] = J[i, _P0 + r]
            for s in range(3):
                R[i, r, s] = J[i, _R0 + 3 * r + s]


# -- joint terms ---------------------------------------------------------------------------


@numba.njit(cache=True)
def _tail(c: Any) -> int:
    """Where the joint terms' part of ``c`` starts (v_c, nnz_J, then S_J)."""
    n = int(c[0])
    return _HEADER + _JOINT * n + 10 * n + 1 + 2 * int(c[2])


@numba.njit(cache=True)
def _joint_factor(kind: int, x: float, v_c: float) -> float:
    """The armature's (kind 0) or viscous term's (1) x itself, the Coulomb term's (2) s(x)."""
    return math.tanh(x / v_c) if kind == 2 else x


@numba.njit(cache=True)
def _add_joint_columns(acc: Any, vel: Any, c: Any, Y: Any, row0: int, friction_row0: int, sign: float) -> None:
    """Y[row0 + i, j] += S_J[3 i, j] acc_i, Y[friction_row0 + i, j] += sign S_J[3 i + t, j] f_t(vel_i)."""
    t0 = _tail(c)
    n = int(c[0])
    v_c = c[t0]
    ptr = t0 + 2
    idx = ptr + 3 * n + 1
    val = idx + int(c[t0 + 1])
    for r in range(3 * n):
        i, kind = r // 3, r % 3
        start, stop = int(c[ptr + r]), int(c[ptr + r + 1])
        if start == stop:
            continue
        if kind == 0:
            y, row = acc[i], row0 + i
        else:
            y, row = sign * _joint_factor(kind, vel[i], v_c), friction_row0 + i
        for e in range(start, stop):
            Y[row, int(c[idx + e])] += y * c[val + e]


@numba.njit(cache=True)
def _add_joint_dynamics(qd: Any, theta: Any, c: Any, M: Any, b: Any) -> None:
    """M_ii += ia_i and b_i += fv_i q̇_i + fc_i s(q̇_i), the coefficients S_J θ."""
    t0 = _tail(c)
    n = int(c[0])
    v_c = c[t0]
    ptr = t0 + 2
    idx = ptr + 3 * n + 1
    val = idx + int(c[t0 + 1])
    for r in range(3 * n):
        i, kind = r // 3, r % 3
        coef = 0.0
        for e in range(int(c[ptr + r]), int(c[ptr + r + 1])):
            coef += c[val + e] * theta[int(c[idx + e])]
        if coef == 0.0:
            continue
        if kind == 0:
            M[i, i] += coef
        else:
            b[i] += coef * _joint_factor(kind, qd[i], v_c)


# -- regressors ---------------------------------------------------------------------------


@numba.njit(cache=True)
def joint_torque_regressor(q: Any, v: Any, a: Any, c: Any, Y: Any) -> None:
    """Y(q, v, a), τ = Y π in the bodies' standard parameters, with the packed gravity.

    As pinocchio's ``computeJointTorqueRegressor``: column block k belongs to joint k's
    body, π_k = [m, mx, my, mz, Ixx, Ixy, Iyy, Ixz, Iyz, Izz]. Body k's force regressor
    B(V_k, A_k) goes to the base frame once, and Y[i, block k] = (⁰X_i S_i)ᵀ ⁰X_k* B for
    each joint i supporting body k.

    Parameters
    ----------
    q, v, a : ndarray, shape (n,)
        Joint coordinates, velocities and accelerations.
    c : ndarray
        From :func:`pack_constants`.
    Y : ndarray, shape (n, 10 n)
        Written: the regressor.

    Examples
    --------
    >>> import pinocchio as pin
    >>> c = pack_constants(pin.buildSampleModelManipulator(), np.eye(60))
    >>> Y = np.empty((6, 60))
    >>> joint_torque_regressor(np.zeros(6), np.zeros(6), np.zeros(6), c, Y)
    >>> Y.shape
    (6, 60)
    """
    n = int(c[0])
    J = np.empty((n, _WIDTH))
    F = np.empty((12, 10))
    _forward(q, v, a, c, J, True, True)
    for i in range(n):
        for k in range(10 * n):
            Y[i, k] = 0.0
    for k in range(n):
        V = _get6(J, k, _V)
        _momentum_regressor_body(_get6(J, k, _A), F, 0)
        _momentum_regressor_body(V, F, 6)
        R0 = _get9(J, k, _R0)
        p0 = _get3(J, k, _P0)
        for col in range(10):  # B(V, A) = H(A) + V ×* H(V), to the base frame
            f = _add6(_column(F, 0, col), _force_cross(V, _column(F, 6, col)))
            _put_column(F, 0, col, _force_to_parent(R0, p0, f))
        i = k
        while i >= 0:
            S0 = _get6(J, i, _S0)
            for col in range(10):
                Y[i, 10 * k + col] = _dot6(S0, _column(F, 0, col))
            i = _parent(c, i)


@numba.njit(cache=True)
def _axis_coefficients(s: Any, V: Any) -> Any:
    """The ten coefficients of s · I(π) V in π = [m, m·c, Ī] (s a motion, V a motion, both
    in the body's frame): m s_lin·v + (m·c)·(s_lin × ω + v × s_ang) + s_ang·Ī ω.

    The sparse structure of I(π) V makes this a third of the work of forming its 6 x 10
    regressor and projecting each column on s.
    """
    sl0, sl1, sl2, sa0, sa1, sa2 = s
    v0, v1, v2, w0, w1, w2 = V
    return (
        sl0 * v0 + sl1 * v1 + sl2 * v2,
        sl1 * w2 - sl2 * w1 + v1 * sa2 - v2 * sa1,
        sl2 * w0 - sl0 * w2 + v2 * sa0 - v0 * sa2,
        sl0 * w1 - sl1 * w0 + v0 * sa1 - v1 * sa0,
        sa0 * w0,
        sa0 * w1 + sa1 * w0,
        sa1 * w1,
        sa0 * w2 + sa2 * w0,
        sa1 * w2 + sa2 * w1,
        sa2 * w2,
    )


@numba.njit(cache=True)
def _momentum_pass(q: Any, qd: Any, c: Any, Ym: Any, Ycg: Any, W: Any, sparse: bool) -> None:
    """Y_M and Y_CG in body parameters (``sparse`` False), or W's regressor blocks via S.

    Each joint i's axis S_i and kinetic-energy axis V_i × S_i go to the base frame once, and
    for every body k it supports into k's frame, where the blocks are closed forms
    (:func:`_axis_coefficients`): Y_M[i, k] = S_i · I V_k, the kinetic-energy gradient
    (V_i × S_i) · I V_k (∂V_k/∂q_i = ᵏX_i (V_i × S_i)), and the weight's S_i · I Ag_k,
    Ag_k = [−g, 0] in k's axes (the base's acceleration −g, pinocchio's convention).
    """
    n = int(c[0])
    nnz = int(c[2])
    ptr = _HEADER + _JOINT * n
    idx = ptr + 10 * n + 1
    val = idx + nnz
    J = np.empty((n, _WIDTH))
    _forward(q, qd, qd, c, J, False, False)
    for i in range(n):  # the kinetic-energy axes V_i × S_i in the base frame
        St = _motion_cross(_get6(J, i, _V), _subspace(c, i))
        _put(J, i, _AUX, _motion_to_parent(_get9(J, i, _R0), _get3(J, i, _P0), St))
    start = stop = 0
    w = (-c[3], -c[4], -c[5])
    for k in range(n):
        if sparse and c[ptr + 10 * k] == c[ptr + 10 * k + 10]:
            continue  # none of body k's parameters is in the base set
        R0 = _get9(J, k, _R0)
        p0 = _get3(J, k, _P0)
        V = _get6(J, k, _V)
        ag = _rot_t(R0, w)
        gravity = (ag[0], ag[1], ag[2], 0.0, 0.0, 0.0)
        i = k
        while i >= 0:
            s = _motion_to_child(R0, p0, _get6(J, i, _S0))
            ym = _axis_coefficients(s, V)
            yk = _axis_coefficients(_motion_to_child(R0, p0, _get6(J, i, _AUX)), V)
            yg = _axis_coefficients(s, gravity)  # only its first four are not zero
            for col in range(10):
                row = 10 * k + col
                if sparse:
                    start, stop = int(c[ptr + row]), int(c[ptr + row + 1])
                    if start == stop:
                        continue
                yc = yk[col] - yg[col] if col < 4 else yk[col]
                if sparse:
                    for e in range(start, stop):
                        j = int(c[idx + e])
                        W[i, j] += ym[col] * c[val + e]
                        W[n + i, j] -= yc * c[val + e]
                else:
                    Ym[i, row] = ym[col]
                    Ycg[i, row] = yc
            i = _parent(c, i)


@numba.njit(cache=True)
def standard_momentum_regressors(q: Any, qd: Any, c: Any, Ym: Any, Ycg: Any) -> None:
    """Y_M(q, q̇) and Y_CG(q, q̇) in the bodies' standard parameters.

    M(q) q̇ = Y_M π (the torque regressor at (q, 0, q̇) without gravity) and
    Cᵀ(q, q̇) q̇ − G(q) = ∂L/∂q = Y_CG π.

    Parameters
    ----------
    q, qd : ndarray, shape (n,)
        Joint coordinates and velocities.
    c : ndarray
        From :func:`pack_constants`.
    Ym, Ycg : ndarray, shape (n, 10 n)
        Written: the regressors.

    Examples
    --------
    >>> import pinocchio as pin
    >>> c = pack_constants(pin.buildSampleModelManipulator(), np.eye(60))
    >>> Ym, Ycg = np.empty((6, 60)), np.empty((6, 60))
    >>> standard_momentum_regressors(np.zeros(6), np.zeros(6), c, Ym, Ycg)
    >>> float(np.abs(Ym).max())
    0.0
    """
    for i in range(Ym.shape[0]):
        for k in range(Ym.shape[1]):
            Ym[i, k] = 0.0
            Ycg[i, k] = 0.0
    _momentum_pass(q, qd, c, Ym, Ycg, Ym, False)


@numba.njit(cache=True)
def momentum_equation(q: Any, qd: Any, tau: Any, c: Any, W: Any) -> None:
    """W = [[Y_M, 0], [−Y_CG, τ]] in base parameters (RigidBodyModel's ``_momentum_equation``).

    With the joint terms: Y_M has the armature's e_i q̇_i, −Y_CG the friction's e_i q̇_i and
    e_i s(q̇_i).

    Parameters
    ----------
    q, qd, tau : ndarray, shape (n,)
        Joint coordinates, velocities and torques.
    c : ndarray
        From :func:`pack_constants`.
    W : ndarray, shape (2 n, n_params + 1)
        Written.

    Examples
    --------
    >>> import pinocchio as pin
    >>> c = pack_constants(pin.buildSampleModelManipulator(), np.eye(60))
    >>> W = np.empty((12, 61))
    >>> momentum_equation(np.zeros(6), np.zeros(6), np.ones(6), c, W)
    >>> W[6:, -1].tolist()
    [1.0, 1.0, 1.0, 1.0, 1.0, 1.0]
    """
    n = int(c[0])
    last = W.shape[1] - 1
    for i in range(2 * n):
        for k in range(last + 1):
            W[i, k] = 0.0
    _momentum_pass(q, qd, c, W, W, W, True)
    _add_joint_columns(qd, qd, c, W, 0, n, 1.0)
    for i in range(n):
        W[n + i, last] = tau[i]


@numba.njit(cache=True)
def regressor(q: Any, qd: Any, v: Any, a: Any, c: Any, Y: Any) -> None:
    """Y(q, q̇, v, a) in base parameters: M(q) a + C(q, q̇) v + G(q) + F(q̇) = Y θ (for Slotine–Li).

    M includes the armature, F(q̇) = F_v q̇ + F_c s(q̇) the friction at the measured rate.

    C is RigidBodyModel's Coriolis matrix (Christoffel symbols, Ṁ = C + Cᵀ): C(q, q̇) v is
    the symmetric bilinear form of the bias C(q, x) x at (q̇, v). Recursive Newton–Euler's
    quadratic terms are polarised body by body: each body's acceleration gets
    ½ (V(q̇) × S v_i + V(v) × S q̇_i) and its force ½ (V(q̇) ×* I V(v) + V(v) ×* I V(q̇)).

    Parameters
    ----------
    q, qd, v, a : ndarray, shape (n,)
        Joint coordinates and velocities, the velocity C multiplies, the acceleration.
    c : ndarray
        From :func:`pack_constants`.
    Y : ndarray, shape (n, n_params)
        Written.

    Examples
    --------
    >>> import pinocchio as pin
    >>> c = pack_constants(pin.buildSampleModelManipulator(), np.eye(60))
    >>> Y = np.empty((6, 60))
    >>> regressor(np.zeros(6), np.zeros(6), np.zeros(6), np.zeros(6), c, Y)
    >>> float(np.abs(Y[:, 0]).max())  # the first body's mass weighs on no joint
    0.0
    """
    n = int(c[0])
    nnz = int(c[2])
    ptr = _HEADER + _JOINT * n
    idx = ptr + 10 * n + 1
    val = idx + nnz
    J = np.empty((n, _WIDTH))
    _placements(q, c, J)
    base_acc = (-c[3], -c[4], -c[5], 0.0, 0.0, 0.0)
    for i in range(n):  # V(q̇) in _V, V(v) in _AUX, the polarised acceleration in _A
        R = _get9(J, i, _R)
        p = _get3(J, i, _P)
        parent = _parent(c, i)
        S = _subspace(c, i)
        s1 = _scale6(qd[i], S)
        s2 = _scale6(v[i], S)
        if parent < 0:
            V1 = s1
            V2 = s2
            A = _motion_to_child(R, p, base_acc)
        else:
            V1 = _add6(_motion_to_child(R, p, _get6(J, parent, _V)), s1)
            V2 = _add6(_motion_to_child(R, p, _get6(J, parent, _AUX)), s2)
            A = _motion_to_child(R, p, _get6(J, parent, _A))
        A = _add6(A, _add6(_scale6(a[i], S), _scale6(0.5, _add6(_motion_cross(V1, s2), _motion_cross(V2, s1)))))
        _put(J, i, _V, V1)
        _put(J, i, _AUX, V2)
        _put(J, i, _A, A)
        _put(J, i, _S0, _motion_to_parent(_get9(J, i, _R0), _get3(J, i, _P0), S))
    for i in range(n):
        for j in range(Y.shape[1]):
            Y[i, j] = 0.0
    for k in range(n):
        if c[ptr + 10 * k] == c[ptr + 10 * k + 10]:
            continue  # none of body k's parameters is in the base set
        V1 = _get6(J, k, _V)
        V2 = _get6(J, k, _AUX)
        A = _get6(J, k, _A)
        R0 = _get9(J, k, _R0)
        p0 = _get3(J, k, _P0)
        i = k
        while i >= 0:
            # s · (I A + ½ (V1 ×* I V2 + V2 ×* I V1)) in k's frame, with s · (V ×* f) = −(V × s) · f
            s = _motion_to_child(R0, p0, _get6(J, i, _S0))
            ya = _axis_coefficients(s, A)
            y1 = _axis_coefficients(_motion_cross(V1, s), V2)
            y2 = _axis_coefficients(_motion_cross(V2, s), V1)
            for col in range(10):
                row = 10 * k + col
                start, stop = int(c[ptr + row]), int(c[ptr + row + 1])
                if start == stop:
                    continue
                y = ya[col] - 0.5 * (y1[col] + y2[col])
                for e in range(start, stop):
                    Y[i, int(c[idx + e])] += y * c[val + e]
            i = _parent(c, i)
    _add_joint_columns(a, qd, c, Y, 0, 0, 1.0)


# -- dynamics -----------------------------------------------------------------------------


@numba.njit(cache=True)
def mass_and_bias(q: Any, qd: Any, theta: Any, c: Any, M: Any, b: Any) -> None:
    """M(q, θ) and C(q, q̇, θ) q̇ + G(q, θ) + F(q̇, θ) in base parameters θ, exact for any θ.

    The bodies' parameters π̃ = S θ go through the composite-rigid-body algorithm (M) and
    recursive Newton–Euler at q̈ = 0 (the bias); both are linear in π̃, so they equal
    RigidBodyModel's regressor forms. The joint terms S_J θ add the armature to M's diagonal
    and the friction F_v q̇ + F_c s(q̇) to the bias.

    Parameters
    ----------
    q, qd : ndarray, shape (n,)
        Joint coordinates and velocities.
    theta : ndarray, shape (n_params,)
        Base parameters (the model's θ).
    c : ndarray
        From :func:`pack_constants`.
    M : ndarray, shape (n, n)
        Written: the mass matrix.
    b : ndarray, shape (n,)
        Written: the bias.

    Examples
    --------
    >>> import pinocchio as pin
    >>> c = pack_constants(pin.buildSampleModelManipulator(), np.eye(60))
    >>> M, b = np.empty((6, 6)), np.empty(6)
    >>> mass_and_bias(np.zeros(6), np.zeros(6), np.zeros(60), c, M, b)
    >>> float(np.abs(M).max()), float(np.abs(b).max())
    (0.0, 0.0)
    """
    n = int(c[0])
    nnz = int(c[2])
    ptr = _HEADER + _JOINT * n
    idx = ptr + 10 * n + 1
    val = idx + nnz
    J = np.empty((n, _WIDTH))
    _forward(q, qd, qd, c, J, True, False)
    M[:, :] = 0.0  # joints on different branches (a hand's two fingers) do not couple
    for k in range(n):  # π̃ = S θ (later the composite inertias)
        for col in range(10):
            row = 10 * k + col
            acc = 0.0
            for e in range(int(c[ptr + row]), int(c[ptr + row + 1])):
                acc += c[val + e] * theta[int(c[idx + e])]
            J[k, _PI + col] = acc
    for i in range(n):  # body forces I a + v ×* I v
        pi = _get10(J, i, _PI)
        V = _get6(J, i, _V)
        f = _add6(_inertia_times(pi, _get6(J, i, _A)), _force_cross(V, _inertia_times(pi, V)))
        _put(J, i, _AUX, f)
    for i in range(n - 1, -1, -1):  # backward: joint torques, and composite inertias for M
        S = _subspace(c, i)
        f = _get6(J, i, _AUX)
        b[i] = _dot6(S, f)
        pi = _get10(J, i, _PI)  # complete: children come after their parent
        # In the base frame, M[i, j] = (⁰X_j S_j)ᵀ ⁰X_i* (I_i^c S_i) for j supporting i.
        F0 = _force_to_parent(_get9(J, i, _R0), _get3(J, i, _P0), _inertia_times(pi, S))
        j = i
        while j >= 0:
            m_ij = _dot6(_get6(J, j, _S0), F0)
            M[i, j] = m_ij
            M[j, i] = m_ij
            j = _parent(c, j)
        parent = _parent(c, i)
        if parent >= 0:
            R = _get9(J, i, _R)
            p = _get3(J, i, _P)
            _put(J, parent, _AUX, _add6(_get6(J, parent, _AUX), _force_to_parent(R, p, f)))
            moved = _params_to_parent(R, p, pi)
            for k in range(10):
                J[parent, _PI + k] += moved[k]
    _add_joint_dynamics(qd, theta, c, M, b)
