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
  ``computeJointTorqueRegressor``), by a forward pass for the body velocities and
  accelerations and a backward pass carrying each body's 6 x 10 force regressor to the
  joints that support it;
- :func:`standard_momentum_regressors`: in one such pass, Y_M(q, q̇) = Y(q, 0, q̇) without
  gravity, and Y_CG = ∂T/∂q regressor − Y_G. Body k's velocity V_k has
  ∂V_k/∂q_i = ᵏX_i (V_i × S_i) for each joint i supporting it, so the kinetic-energy
  gradient's block is (V_i × S_i)ᵀ ⁱX_k* B(V_k), B(V) the regressor of the momentum I V:
  the same backward pass as Y_M's (which projects B(V_k) on S_i) with another axis;
- :func:`momentum_equation` and :func:`mass_and_bias`: the model kernels of the
  compiled-kernel contract, in base parameters θ.

Base parameters: the model's regressors are Y_std P with P mapping the robot bodies'
regressor columns to the standard ones (payload columns are body columns times the
payload's frame map), and its base regressor keeps the columns ``independent`` of the
reduction; so Y_base = Y_body S with S = P[:, independent] (``c`` stores S sparse).
:func:`momentum_equation` applies S to the regressors. :func:`mass_and_bias` instead maps
θ to body parameters π̃ = S θ, which need not be physical, and runs the composite-rigid-
body algorithm and recursive Newton–Euler on them: Y_body(q, v, a) π̃ = Y_base θ, so M and
C q̇ + G equal the regressor forms of :class:`~balsi.models.RigidBodyModel` for any θ, at
O(n²) cost instead of n regressor evaluations.
"""

from __future__ import annotations

import dataclasses
from typing import Any

import numba
import numpy as np

from ..core.errors import InvalidArgumentError

__all__ = [
    "ModelKernel",
    "pack_constants",
    "rigid_body_kernel",
    "forward_kinematics",
    "joint_torque_regressor",
    "standard_momentum_regressors",
    "momentum_equation",
    "mass_and_bias",
]

# Layout of c: a header, one record per joint, then S in compressed-row form.
#   header: n_dof, n_params, nnz, gravity (3)
#   joint:  parent (-1: the base), kind (0 revolute or continuous, 1 prismatic), axis (3),
#           placement in the parent joint's frame: rotation (9, row-major), translation (3)
#   S:      row pointers (10 n_dof + 1), then nnz column indices, then nnz values
_HEADER = 6
_JOINT = 17
_REVOLUTE = 0
_PRISMATIC = 1

_REVOLUTE_KINDS = {
    "JointModelRX", "JointModelRY", "JointModelRZ", "JointModelRevoluteUnaligned",
    "JointModelRUBX", "JointModelRUBY", "JointModelRUBZ", "JointModelRevoluteUnboundedUnaligned",
}
_PRISMATIC_KINDS = {"JointModelPX", "JointModelPY", "JointModelPZ", "JointModelPrismaticUnaligned"}


@dataclasses.dataclass(frozen=True)
class ModelKernel:
    """The compiled form of an Euler–Lagrange model (the compiled-kernel contract).

    Parameters
    ----------
    mass_and_bias : str
        ``"module:function"``, ``fn(q, qd, theta, c, M, b)`` writing M(q, θ) into M and
        C(q, q̇, θ) q̇ + G(q, θ) into b.
    momentum_equation : str
        ``"module:function"``, ``fn(q, qd, tau, c, W)`` writing [[Y_M, 0], [−Y_CG, τ]]
        (shape 2 n_dof x (n_params + 1)) into W.
    constants : ndarray
        ``c``, the model's own constants (read-only float64).

    Examples
    --------
    >>> k = ModelKernel("m:mass_and_bias", "m:momentum_equation", [9.81])
    >>> k.constants
    array([9.81])
    """

    mass_and_bias: str
    momentum_equation: str
    constants: Any

    def __post_init__(self) -> None:
        for role in ("mass_and_bias", "momentum_equation"):
            ref = getattr(self, role)
            if not isinstance(ref, str) or ref.count(":") != 1 or not all(ref.split(":")):
                raise InvalidArgumentError(f"ModelKernel {role} must be 'module:function', got {ref!r}")
        c = np.array(self.constants, dtype=np.float64).reshape(-1)
        if not np.all(np.isfinite(c)):
            raise InvalidArgumentError("ModelKernel constants must be finite")
        c.setflags(write=False)
        object.__setattr__(self, "constants", c)


def pack_constants(model: Any, column_map: Any) -> np.ndarray:
    """The constant vector ``c`` of a pinocchio robot, for the kernels of this module.

    Parameters
    ----------
    model : pinocchio.Model
        A fixed-base tree of one-degree-of-freedom revolute, continuous or prismatic
        joints (locked joints already folded in, as ``pinocchio.buildReducedModel`` does);
        its gravity is packed.
    column_map : array_like, shape (10 n_dof, n_params)
        S: the base regressor is the body regressor times S (see the module docstring).

    Returns
    -------
    ndarray
        ``c`` (the layout is private to this module).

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
    if S.ndim != 2 or S.shape[0] != 10 * n or not np.all(np.isfinite(S)):
        raise InvalidArgumentError(f"column_map must be a finite (10 n_dof = {10 * n}, n_params) array, got {S.shape}")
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
    return np.concatenate((header, joints.reshape(-1), rowptr, cols, S[rows, cols])).astype(np.float64)


def rigid_body_kernel(model: Any, column_map: Any) -> ModelKernel:
    """The :class:`ModelKernel` of a robot: this module's kernels and its ``c``.

    Parameters
    ----------
    model, column_map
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
        constants=pack_constants(model, column_map),
    )


# -- spatial algebra (3-vectors and 6-vectors [linear, angular] as array slices) ---------------


@numba.njit(cache=True)
def _cross(a: Any, b: Any, out: Any) -> None:
    x = a[1] * b[2] - a[2] * b[1]
    y = a[2] * b[0] - a[0] * b[2]
    z = a[0] * b[1] - a[1] * b[0]
    out[0], out[1], out[2] = x, y, z


@numba.njit(cache=True)
def _motion_cross(v: Any, w: Any, out: Any) -> None:
    """out = v × w for motions: [ω × w_lin + v_lin × w_ang, ω × w_ang]."""
    a = np.empty(3)
    b = np.empty(3)
    _cross(v[3:], w[:3], a)
    _cross(v[:3], w[3:], b)
    _cross(v[3:], w[3:], out[3:])
    out[0], out[1], out[2] = a[0] + b[0], a[1] + b[1], a[2] + b[2]


@numba.njit(cache=True)
def _force_cross(v: Any, f: Any, out: Any) -> None:
    """out = v ×* f: [ω × f_lin, v_lin × f_lin + ω × f_ang]."""
    a = np.empty(3)
    b = np.empty(3)
    _cross(v[:3], f[:3], a)
    _cross(v[3:], f[3:], b)
    _cross(v[3:], f[:3], out[:3])
    out[3], out[4], out[5] = a[0] + b[0], a[1] + b[1], a[2] + b[2]


@numba.njit(cache=True)
def _inertia_times(pi: Any, v: Any, out: Any) -> None:
    """out = I(π) v: [m v_lin + ω × h, h × v_lin + Ī ω] (linear in π, physical or not)."""
    m = pi[0]
    h = pi[1:4]
    wx, wy, wz = v[3], v[4], v[5]
    a = np.empty(3)
    b = np.empty(3)
    _cross(v[3:], h, a)
    _cross(h, v[:3], b)
    out[0] = m * v[0] + a[0]
    out[1] = m * v[1] + a[1]
    out[2] = m * v[2] + a[2]
    out[3] = b[0] + pi[4] * wx + pi[5] * wy + pi[7] * wz
    out[4] = b[1] + pi[5] * wx + pi[6] * wy + pi[8] * wz
    out[5] = b[2] + pi[7] * wx + pi[8] * wy + pi[9] * wz


@numba.njit(cache=True)
def _momentum_regressor_body(v: Any, out: Any) -> None:
    """out (6 x 10) with I(π) v = out π: pinocchio's bodyRegressor(0, v)."""
    out[:, :] = 0.0
    vx, vy, vz, wx, wy, wz = v[0], v[1], v[2], v[3], v[4], v[5]
    out[0, 0], out[1, 0], out[2, 0] = vx, vy, vz  # m
    # h: linear ω × e_k, angular e_k × v_lin
    out[1, 1], out[2, 1], out[4, 1], out[5, 1] = wz, -wy, -vz, vy
    out[0, 2], out[2, 2], out[3, 2], out[5, 2] = -wz, wx, vz, -vx
    out[0, 3], out[1, 3], out[3, 3], out[4, 3] = wy, -wx, -vy, vx
    # Ī ω, Ī = [[Ixx, Ixy, Ixz], [Ixy, Iyy, Iyz], [Ixz, Iyz, Izz]]
    out[3, 4] = wx
    out[3, 5], out[4, 5] = wy, wx
    out[4, 6] = wy
    out[3, 7], out[5, 7] = wz, wx
    out[4, 8], out[5, 8] = wz, wy
    out[5, 9] = wz


@numba.njit(cache=True)
def _body_regressor(v: Any, a: Any, out: Any) -> None:
    """out (6 x 10) with I a + v ×* (I v) = out π: pinocchio's bodyRegressor(v, a)."""
    hv = np.empty((6, 10))
    _momentum_regressor_body(v, hv)
    _momentum_regressor_body(a, out)
    col = np.empty(6)
    res = np.empty(6)
    for k in range(10):
        for r in range(6):
            col[r] = hv[r, k]
        _force_cross(v, col, res)
        for r in range(6):
            out[r, k] += res[r]


@numba.njit(cache=True)
def _motion_to_child(R: Any, p: Any, v: Any, out: Any) -> None:
    """A parent-frame motion in the child's frame (child at R, p in the parent)."""
    w = v[3:]
    lin = np.empty(3)
    _cross(w, p, lin)
    lin[0] += v[0]
    lin[1] += v[1]
    lin[2] += v[2]
    for r in range(3):
        out[r] = R[0, r] * lin[0] + R[1, r] * lin[1] + R[2, r] * lin[2]
        out[3 + r] = R[0, r] * w[0] + R[1, r] * w[1] + R[2, r] * w[2]


@numba.njit(cache=True)
def _force_to_parent(R: Any, p: Any, f: Any, out: Any) -> None:
    """A child-frame force in the parent's frame: [R f_lin, R f_ang + p × R f_lin]."""
    lin = np.empty(3)
    ang = np.empty(3)
    for r in range(3):
        lin[r] = R[r, 0] * f[0] + R[r, 1] * f[1] + R[r, 2] * f[2]
        ang[r] = R[r, 0] * f[3] + R[r, 1] * f[4] + R[r, 2] * f[5]
    arm = np.empty(3)
    _cross(p, lin, arm)
    for r in range(3):
        out[r] = lin[r]
        out[3 + r] = ang[r] + arm[r]


@numba.njit(cache=True)
def _regressor_to_parent(R: Any, p: Any, F: Any) -> None:
    """Every column of a 6 x 10 force regressor to the parent's frame, in place."""
    col = np.empty(6)
    res = np.empty(6)
    for k in range(10):
        for r in range(6):
            col[r] = F[r, k]
        _force_to_parent(R, p, col, res)
        for r in range(6):
            F[r, k] = res[r]


@numba.njit(cache=True)
def _params_to_parent(R: Any, p: Any, pi: Any, out: Any) -> None:
    """Add to ``out`` ten body parameters moved from the child's frame to the parent's.

    m' = m, h' = R h + m p, Ī' = R Ī Rᵀ + m(|p|² 1 − p pᵀ) + 2 (p·Rh) 1 − (Rh) pᵀ − p (Rh)ᵀ
    (:func:`balsi.models.rigid_body.transform_standard_parameters`).
    """
    m = pi[0]
    inertia = np.empty((3, 3))
    inertia[0, 0], inertia[0, 1], inertia[1, 1] = pi[4], pi[5], pi[6]
    inertia[0, 2], inertia[1, 2], inertia[2, 2] = pi[7], pi[8], pi[9]
    inertia[1, 0], inertia[2, 0], inertia[2, 1] = pi[5], pi[7], pi[8]
    rh = np.empty(3)
    for r in range(3):
        rh[r] = R[r, 0] * pi[1] + R[r, 1] * pi[2] + R[r, 2] * pi[3]
    tmp = np.empty((3, 3))
    for r in range(3):
        for s in range(3):
            tmp[r, s] = R[r, 0] * inertia[0, s] + R[r, 1] * inertia[1, s] + R[r, 2] * inertia[2, s]
    rot = np.empty((3, 3))
    for r in range(3):
        for s in range(3):
            rot[r, s] = tmp[r, 0] * R[s, 0] + tmp[r, 1] * R[s, 1] + tmp[r, 2] * R[s, 2]
    pp = p[0] * p[0] + p[1] * p[1] + p[2] * p[2]
    prh = p[0] * rh[0] + p[1] * rh[1] + p[2] * rh[2]
    for r in range(3):
        for s in range(3):
            diag = m * pp + 2.0 * prh if r == s else 0.0
            rot[r, s] += diag - m * p[r] * p[s] - rh[r] * p[s] - p[r] * rh[s]
    out[0] += m
    for r in range(3):
        out[1 + r] += rh[r] + m * p[r]
    out[4] += rot[0, 0]
    out[5] += rot[0, 1]
    out[6] += rot[1, 1]
    out[7] += rot[0, 2]
    out[8] += rot[1, 2]
    out[9] += rot[2, 2]


# -- kinematics -----------------------------------------------------------------------------


@numba.njit(cache=True)
def _subspace(c: Any, i: int, out: Any) -> None:
    """Joint i's motion subspace S_i in its own frame."""
    base = _HEADER + _JOINT * i
    out[:] = 0.0
    off = 0 if int(c[base + 1]) == _PRISMATIC else 3
    out[off] = c[base + 2]
    out[off + 1] = c[base + 3]
    out[off + 2] = c[base + 4]


@numba.njit(cache=True)
def _joint_placements(q: Any, c: Any, R: Any, p: Any) -> None:
    """R[i], p[i]: joint i's frame in its parent's frame at q (placement times joint motion)."""
    n = int(c[0])
    for i in range(n):
        base = _HEADER + _JOINT * i
        ux, uy, uz = c[base + 2], c[base + 3], c[base + 4]
        P = c[base + 5 : base + 14]
        t = c[base + 14 : base + 17]
        J = np.empty((3, 3))
        if int(c[base + 1]) == _PRISMATIC:
            J[:, :] = 0.0
            J[0, 0] = J[1, 1] = J[2, 2] = 1.0
            for r in range(3):
                p[i, r] = t[r] + q[i] * (P[3 * r] * ux + P[3 * r + 1] * uy + P[3 * r + 2] * uz)
        else:  # Rodrigues: cos 1 + sin [u]x + (1 - cos) u uᵀ
            s = np.sin(q[i])
            co = np.cos(q[i])
            k = 1.0 - co
            J[0, 0], J[0, 1], J[0, 2] = co + k * ux * ux, k * ux * uy - s * uz, k * ux * uz + s * uy
            J[1, 0], J[1, 1], J[1, 2] = k * uy * ux + s * uz, co + k * uy * uy, k * uy * uz - s * ux
            J[2, 0], J[2, 1], J[2, 2] = k * uz * ux - s * uy, k * uz * uy + s * ux, co + k * uz * uz
            for r in range(3):
                p[i, r] = t[r]
        for r in range(3):
            for s_ in range(3):
                R[i, r, s_] = P[3 * r] * J[0, s_] + P[3 * r + 1] * J[1, s_] + P[3 * r + 2] * J[2, s_]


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
    Rl = np.empty((n, 3, 3))
    pl = np.empty((n, 3))
    _joint_placements(q, c, Rl, pl)
    for i in range(n):
        parent = int(c[_HEADER + _JOINT * i])
        if parent < 0:
            R[i, :, :] = Rl[i]
            p[i, :] = pl[i]
            continue
        for r in range(3):
            p[i, r] = p[parent, r] + R[parent, r, 0] * pl[i, 0] + R[parent, r, 1] * pl[i, 1] + R[parent, r, 2] * pl[i, 2]
            for s in range(3):
                R[i, r, s] = R[parent, r, 0] * Rl[i, 0, s] + R[parent, r, 1] * Rl[i, 1, s] + R[parent, r, 2] * Rl[i, 2, s]


@numba.njit(cache=True)
def _velocities(q: Any, qd: Any, c: Any, R: Any, p: Any, V: Any, Ag: Any) -> None:
    """Placements, body velocities V[i] and gravity accelerations Ag[i] (−g at the base), local."""
    n = int(c[0])
    _joint_placements(q, c, R, p)
    base_g = np.zeros(6)
    base_g[0], base_g[1], base_g[2] = -c[3], -c[4], -c[5]
    zero = np.zeros(6)
    S = np.empty(6)
    for i in range(n):
        parent = int(c[_HEADER + _JOINT * i])
        if parent < 0:
            _motion_to_child(R[i], p[i], zero, V[i])
            _motion_to_child(R[i], p[i], base_g, Ag[i])
        else:
            _motion_to_child(R[i], p[i], V[parent], V[i])
            _motion_to_child(R[i], p[i], Ag[parent], Ag[i])
        _subspace(c, i, S)
        for r in range(6):
            V[i, r] += S[r] * qd[i]


# -- regressors ---------------------------------------------------------------------------


@numba.njit(cache=True)
def joint_torque_regressor(q: Any, v: Any, a: Any, c: Any, Y: Any) -> None:
    """Y(q, v, a), τ = Y π in the bodies' standard parameters, with the packed gravity.

    As pinocchio's ``computeJointTorqueRegressor``: column block k belongs to joint k's
    body, π_k = [m, mx, my, mz, Ixx, Ixy, Iyy, Ixz, Iyz, Izz].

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
    R = np.empty((n, 3, 3))
    p = np.empty((n, 3))
    V = np.empty((n, 6))
    A = np.empty((n, 6))
    _joint_placements(q, c, R, p)
    A0 = np.zeros(6)
    A0[0], A0[1], A0[2] = -c[3], -c[4], -c[5]
    zero = np.zeros(6)
    S = np.empty(6)
    vs = np.empty(6)
    cr = np.empty(6)
    for i in range(n):
        parent = int(c[_HEADER + _JOINT * i])
        _motion_to_child(R[i], p[i], zero if parent < 0 else V[parent], V[i])
        _motion_to_child(R[i], p[i], A0 if parent < 0 else A[parent], A[i])
        _subspace(c, i, S)
        for r in range(6):
            vs[r] = S[r] * v[i]
            V[i, r] += vs[r]
        _motion_cross(V[i], vs, cr)
        for r in range(6):
            A[i, r] += S[r] * a[i] + cr[r]
    Y[:, :] = 0.0
    F = np.empty((6, 10))
    for k in range(n):
        _body_regressor(V[k], A[k], F)
        i = k
        while True:
            _subspace(c, i, S)
            for col in range(10):
                acc = 0.0
                for r in range(6):
                    acc += S[r] * F[r, col]
                Y[i, 10 * k + col] = acc
            parent = int(c[_HEADER + _JOINT * i])
            if parent < 0:
                break
            _regressor_to_parent(R[i], p[i], F)
            i = parent


@numba.njit(cache=True)
def _momentum_pass(q: Any, qd: Any, c: Any, Ym: Any, Ycg: Any, W: Any, sparse: bool) -> None:
    """Y_M and Y_CG in body parameters (``sparse`` False), or W's regressor blocks via S."""
    n = int(c[0])
    n_par = int(c[1])
    nnz = int(c[2])
    ptr = _HEADER + _JOINT * n
    idx = ptr + 10 * n + 1
    val = idx + nnz
    R = np.empty((n, 3, 3))
    p = np.empty((n, 3))
    V = np.empty((n, 6))
    Ag = np.empty((n, 6))
    _velocities(q, qd, c, R, p, V, Ag)
    F1 = np.empty((6, 10))  # body k's momentum regressor B(V_k), carried up the tree
    F2 = np.empty((6, 10))  # its gravity-force regressor B(0, Ag_k)
    S = np.empty(6)
    St = np.empty(6)
    start = stop = 0
    for k in range(n):
        _momentum_regressor_body(V[k], F1)
        _momentum_regressor_body(Ag[k], F2)
        i = k
        while True:
            _subspace(c, i, S)
            _motion_cross(V[i], S, St)  # ∂V_k/∂q_i = ᵏX_i (V_i × S_i)
            for col in range(10):
                row = 10 * k + col
                if sparse:
                    start, stop = int(c[ptr + row]), int(c[ptr + row + 1])
                    if start == stop:
                        continue
                ym = 0.0
                yc = 0.0
                for r in range(6):
                    ym += S[r] * F1[r, col]
                    yc += St[r] * F1[r, col] - S[r] * F2[r, col]
                if sparse:
                    for e in range(start, stop):
                        j = int(c[idx + e])
                        W[i, j] += ym * c[val + e]
                        W[n + i, j] -= yc * c[val + e]
                else:
                    Ym[i, row] = ym
                    Ycg[i, row] = yc
            parent = int(c[_HEADER + _JOINT * i])
            if parent < 0:
                break
            _regressor_to_parent(R[i], p[i], F1)
            _regressor_to_parent(R[i], p[i], F2)
            i = parent
    if sparse:
        for i in range(n):
            W[i, n_par] = 0.0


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
    Ym[:, :] = 0.0
    Ycg[:, :] = 0.0
    _momentum_pass(q, qd, c, Ym, Ycg, Ym, False)


@numba.njit(cache=True)
def momentum_equation(q: Any, qd: Any, tau: Any, c: Any, W: Any) -> None:
    """W = [[Y_M, 0], [−Y_CG, τ]] in base parameters (RigidBodyModel's ``_momentum_equation``).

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
    W[:, :] = 0.0
    _momentum_pass(q, qd, c, W, W, W, True)
    for i in range(n):
        W[n + i, W.shape[1] - 1] = tau[i]


# -- dynamics -----------------------------------------------------------------------------


@numba.njit(cache=True)
def mass_and_bias(q: Any, qd: Any, theta: Any, c: Any, M: Any, b: Any) -> None:
    """M(q, θ) and C(q, q̇, θ) q̇ + G(q, θ) in base parameters θ, exact for any θ.

    The bodies' parameters π̃ = S θ go through the composite-rigid-body algorithm (M) and
    recursive Newton–Euler at q̈ = 0 (the bias); both are linear in π̃, so they equal
    RigidBodyModel's regressor forms.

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
    pi = np.zeros((n, 10))
    for k in range(n):
        for col in range(10):
            row = 10 * k + col
            acc = 0.0
            for e in range(int(c[ptr + row]), int(c[ptr + row + 1])):
                acc += c[val + e] * theta[int(c[idx + e])]
            pi[k, col] = acc
    R = np.empty((n, 3, 3))
    p = np.empty((n, 3))
    V = np.empty((n, 6))
    A = np.empty((n, 6))
    f = np.empty((n, 6))
    _joint_placements(q, c, R, p)
    A0 = np.zeros(6)
    A0[0], A0[1], A0[2] = -c[3], -c[4], -c[5]
    zero = np.zeros(6)
    S = np.empty(6)
    vs = np.empty(6)
    tmp = np.empty(6)
    h = np.empty(6)
    for i in range(n):  # Newton–Euler, forward: velocities, accelerations, body forces
        parent = int(c[_HEADER + _JOINT * i])
        _motion_to_child(R[i], p[i], zero if parent < 0 else V[parent], V[i])
        _motion_to_child(R[i], p[i], A0 if parent < 0 else A[parent], A[i])
        _subspace(c, i, S)
        for r in range(6):
            vs[r] = S[r] * qd[i]
            V[i, r] += vs[r]
        _motion_cross(V[i], vs, tmp)
        for r in range(6):
            A[i, r] += tmp[r]
        _inertia_times(pi[i], A[i], f[i])
        _inertia_times(pi[i], V[i], h)
        _force_cross(V[i], h, tmp)
        for r in range(6):
            f[i, r] += tmp[r]
    F = np.empty(6)
    for i in range(n - 1, -1, -1):  # backward: joint torques, and composite inertias for M
        _subspace(c, i, S)
        acc = 0.0
        for r in range(6):
            acc += S[r] * f[i, r]
        b[i] = acc
        _inertia_times(pi[i], S, F)  # pi[i] is complete: children come after their parent
        acc = 0.0
        for r in range(6):
            acc += S[r] * F[r]
        M[i, i] = acc
        j = i
        while True:
            parent = int(c[_HEADER + _JOINT * j])
            if parent < 0:
                break
            _force_to_parent(R[j], p[j], F, tmp)
            F[:] = tmp
            j = parent
            _subspace(c, j, S)
            acc = 0.0
            for r in range(6):
                acc += S[r] * F[r]
            M[i, j] = acc
            M[j, i] = acc
        parent = int(c[_HEADER + _JOINT * i])
        if parent >= 0:
            _force_to_parent(R[i], p[i], f[i], tmp)
            for r in range(6):
                f[parent, r] += tmp[r]
            _params_to_parent(R[i], p[i], pi[i], pi[parent])
