"""Any fixed-base rigid-body robot (revolute and prismatic joints) from a URDF, via pinocchio.

Standard parameters: ten per body, π_k = [m, m·c (3), Ī (6)] in pinocchio's order
``[m, mx, my, mz, Ixx, Ixy, Iyy, Ixz, Iyz, Izz]``, with Ī the rotational inertia about
the body frame's origin and c the centre of mass, both in the body (link) frame. The
momentum-form quantities of :mod:`balsi.models.euler_lagrange` are linear in π, and
pinocchio gives their regressors exactly (no finite differences):

- M(q) v = Y_M(q, v) π, Y_M the joint-torque regressor at (q, q̇ = 0, q̈ = v) without gravity;
- G(q) = Y_G(q) π, the joint-torque regressor at (q, 0, 0) with gravity;
- ∂T/∂q: T = Σ_k ½ V_kᵀ I_k V_k with V_k body k's velocity in its own frame; since I_k is
  symmetric, ∂T/∂q_i = Σ_k (∂V_k/∂q_i)ᵀ I_k V_k, so body k's block of the regressor is
  (∂V_k/∂q)ᵀ B(V_k) with B(V) the body regressor of I V;
- Cᵀ q̇ − G = ∂L/∂q, so Y_CG = (∂T/∂q regressor) − Y_G.

The model's θ are the base parameters β = K π (:mod:`balsi.models.base_parameters`). Every
θ-dependent quantity is computed from the base regressors, so it is exact and linear for
any θ, physical or not: M's columns are Y_M(q, e_i) θ, the bias C q̇ + G is the torque
regressor at (q, q̇, 0) times θ, and the Christoffel matrix C (Ṁ = C + Cᵀ) comes from
polarising the quadratic form x ↦ C(q, x) x. Only the plant at the true θ uses pinocchio's
articulated-body algorithm on the physical inertias.
"""

from __future__ import annotations

import math
import os
import re
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np

from ..core.checks import as_matrix, as_vector
from ..core.errors import InvalidArgumentError, MissingDependencyError
from .base_parameters import BaseReduction, format_combination, reduce_columns
from .euler_lagrange import EulerLagrangeModel
from .friction import COULOMB_VELOCITY, TERM_KINDS
from .rigid_body_joints import JointTerms
from .urdf_checks import check_urdf

if TYPE_CHECKING:
    from .kernels import ModelKernel

__all__ = ["RigidBodyModel", "Payload", "STANDARD_SUFFIXES", "STANDARD_UNITS", "transform_standard_parameters"]

#: Names of the ten standard parameters of a body, in pinocchio's order.
STANDARD_SUFFIXES = ("m", "mx", "my", "mz", "Ixx", "Ixy", "Iyy", "Ixz", "Iyz", "Izz")
#: Their units: mass, first moment m·c, rotational inertia.
STANDARD_UNITS = ("kg",) + ("kg*m",) * 3 + ("kg*m^2",) * 6

_REVOLUTE = {"JointModelRX", "JointModelRY", "JointModelRZ", "JointModelRevoluteUnaligned"}
_PRISMATIC = {"JointModelPX", "JointModelPY", "JointModelPZ", "JointModelPrismaticUnaligned"}
# Continuous (unbounded revolute) joints store (cos q, sin q) in pinocchio's configuration.
_UNBOUNDED = {"JointModelRUBX", "JointModelRUBY", "JointModelRUBZ", "JointModelRevoluteUnboundedUnaligned"}


def _pinocchio() -> Any:
    try:
        import pinocchio
    except ImportError as exc:
        raise MissingDependencyError(
            "RigidBodyModel needs the rigid-body library pinocchio; install the robots extra: "
            "pip install balsi[robots]"
        ) from exc
    return pinocchio


def _symmetric(values: Sequence[float]) -> np.ndarray:
    ixx, ixy, iyy, ixz, iyz, izz = values
    return np.array([[ixx, ixy, ixz], [ixy, iyy, iyz], [ixz, iyz, izz]])


def _lower(mat: np.ndarray) -> np.ndarray:
    return np.array([mat[0, 0], mat[0, 1], mat[1, 1], mat[0, 2], mat[1, 2], mat[2, 2]])


def transform_standard_parameters(pi: Any, rotation: Any, translation: Any) -> np.ndarray:
    """Express a body's ten standard parameters in another frame.

    A frame F sits at ``translation`` p with orientation ``rotation`` R in frame B (a point
    x_F of F is x_B = R x_F + p). Given π in F, return π in B: m' = m, h' = R h + m p and
    Ī' = R Ī Rᵀ + m(|p|² 1 − p pᵀ) + 2 (p·Rh) 1 − (Rh) pᵀ − p (Rh)ᵀ. The map is linear in π
    and divides by nothing, so it holds for any π (physical or not).

    Parameters
    ----------
    pi : array_like, shape (10,)
        Standard parameters in F.
    rotation : array_like, shape (3, 3)
        R, F's axes in B.
    translation : array_like, shape (3,)
        p, F's origin in B.

    Returns
    -------
    ndarray, shape (10,)

    Examples
    --------
    A 2 kg point mass at F's origin, F one metre along x:

    >>> transform_standard_parameters([2, 0, 0, 0, 0, 0, 0, 0, 0, 0], np.eye(3), [1, 0, 0]).tolist()
    [2.0, 2.0, 0.0, 0.0, 0.0, 0.0, 2.0, 0.0, 0.0, 2.0]
    """
    pi = as_vector(pi, "pi", 10)
    R = as_matrix(rotation, "rotation", (3, 3))
    p = as_vector(translation, "translation", 3)
    m, h, inertia = pi[0], pi[1:4], _symmetric(pi[4:])
    rh = R @ h
    out = R @ inertia @ R.T + m * (p @ p * np.eye(3) - np.outer(p, p))
    out += 2.0 * (p @ rh) * np.eye(3) - np.outer(rh, p) - np.outer(p, rh)
    return np.concatenate(([m], rh + m * p, _lower(out)))


def _transform_matrix(rotation: np.ndarray, translation: np.ndarray) -> np.ndarray:
    """The 10 x 10 matrix of :func:`transform_standard_parameters` (it is linear)."""
    return np.column_stack([transform_standard_parameters(e, rotation, translation) for e in np.eye(10)])


@dataclass(frozen=True)
class Payload:
    """A rigid payload fixed to a link.

    Parameters
    ----------
    name : str
        Name of its standard parameters (``"{name}.m"`` ...).
    link : str
        The link (or fixed frame) it is attached to.
    mass : float
        Mass (kg).
    com : tuple of float
        Centre of mass in the link's frame (m).
    inertia : tuple of tuple of float
        Rotational inertia about the centre of mass, in the link frame's axes (kg m²).

    Examples
    --------
    >>> Payload("payload", "tool0", 1.0, (0.0, 0.0, 0.05), ((1e-3, 0, 0), (0, 1e-3, 0), (0, 0, 1e-3))).mass
    1.0
    """

    name: str
    link: str
    mass: float
    com: tuple[float, ...]
    inertia: tuple[tuple[float, ...], ...]

    def standard_parameters(self) -> np.ndarray:
        """π of the payload in the link's frame (inertia about the link frame's origin)."""
        c = np.asarray(self.com, dtype=float)
        about_origin = np.asarray(self.inertia, dtype=float) + self.mass * (c @ c * np.eye(3) - np.outer(c, c))
        return np.concatenate(([self.mass], self.mass * c, _lower(about_origin)))


def _identifier(text: str) -> str:
    """A signal-safe name: python-control reads '.' and a leading '-' in signal specs."""
    out = re.sub(r"\W", "_", text)
    return out if not out[:1].isdigit() else f"_{out}"


class RigidBodyModel(EulerLagrangeModel):
    """An Euler–Lagrange model of a fixed-base kinematic tree, identified in base parameters.

    Build it with :meth:`from_urdf` or :meth:`from_pinocchio`. θ is the vector of base
    parameters β = K π (:meth:`base_matrix`, :meth:`describe_base`); its names
    (:attr:`parameter_names`) are those of each base parameter's leading standard parameter
    with ``.`` replaced by ``_`` (``"wrist_3_link_m"`` stands for ``wrist_3_link.m`` plus
    whatever is grouped onto it), so they are valid signal names. The standard parameters
    are :attr:`standard_parameter_names` (``"wrist_3_link.m"``, ``"….mx"``, ``"….Ixx"``).
    :attr:`parameter_units` gives each base parameter's unit, its leading standard
    parameter's (``kg``, ``kg*m`` or ``kg*m^2``: what is grouped onto it comes with the lengths
    that make the units agree).

    A payload (:meth:`with_payload`) adds ten standard parameters of its own. To estimate
    only some standard parameters — a payload on a robot whose links are known —
    :meth:`with_unknown` splits θ into the base parameters of the unknown standard
    parameters followed by those of the known ones; pass :attr:`unknown_parameters` as
    ``unknown=`` to :class:`~balsi.identify.BaLSIIdentifier`, which then moves the known
    part of the dynamics to the right-hand side.

    Joint friction and armature (:mod:`balsi.models.rigid_body_joints`) are standard parameters
    too, after the bodies': ``"{joint}.ia"``, ``"{joint}.fv"``, ``"{joint}.fc"`` (base names
    ``{joint}_ia`` ...), for the terms the URDF or the keywords declare. The plant is
    (M + I_a) q̈ + C q̇ + G + F_v q̇ + F_c tanh(q̇ / v_c) = τ. An armature that cannot be told
    apart from a link's inertia (the first joint's, about a fixed axis) is grouped onto it.

    Joint coordinates: one per joint, the angle (rad) of a revolute or continuous joint, the
    displacement (m) of a prismatic one, in pinocchio's joint order (:attr:`joint_names`).

    Parameters
    ----------
    model : pinocchio.Model
        A fixed-base model with revolute, continuous or prismatic joints only; it is copied.
    payloads : sequence of Payload
        Payloads (see :meth:`with_payload`).
    unknown : sequence of str, optional
        Standard parameters estimated separately (see :meth:`with_unknown`).
    link_names : sequence of str, optional
        Name of each joint's child body (default: the first body frame on each joint, or the
        joint's name when the model has no frames).
    friction, armature, coulomb_velocity
        Joint friction and armature, over the model's ``damping``, ``friction`` and
        ``armature`` fields (see :meth:`from_urdf`).

    Raises
    ------
    InvalidArgumentError
        For a floating base, an unsupported joint type, or a mass matrix that is singular in
        every configuration (a joint that moves no mass).

    Examples
    --------
    >>> from balsi.models import robots
    >>> arm = RigidBodyModel.from_urdf(robots.robot_path("two_link_planar"), gravity=(0, 9.81, 0))
    >>> arm.n_dof, arm.n_params, arm.standard_parameter_names[:2]
    (2, 6, ('link1.m', 'link1.mx'))
    >>> arm.describe_base()["link1_Izz"]
    'link1.Izz + link2.m'
    """

    def __init__(
        self,
        model: Any,
        *,
        payloads: Sequence[Payload] = (),
        unknown: Sequence[str] | None = None,
        link_names: Sequence[str] | None = None,
        friction: Mapping[str, Mapping[str, float]] | None = None,
        armature: Mapping[str, float] | None = None,
        coulomb_velocity: float = COULOMB_VELOCITY,
    ) -> None:
        pin = _pinocchio()
        if not isinstance(model, pin.Model):
            raise InvalidArgumentError(f"model must be a pinocchio.Model, got {type(model).__name__}")
        self._pin = pin
        _check_joints(model)
        self.n_dof = int(model.nv)
        self.joint_names = tuple(str(model.names[j]) for j in range(1, model.njoints))
        self._prismatic = tuple(model.joints[j].shortname() in _PRISMATIC for j in range(1, model.njoints))
        bodies = tuple(link_names) if link_names is not None else _body_names(model)
        if len(bodies) != model.njoints - 1 or len(set(bodies)) != len(bodies):
            raise InvalidArgumentError(f"link_names must be {model.njoints - 1} distinct names, got {bodies!r}")
        self.link_names = bodies
        self._model = pin.Model(model)
        self._data = self._model.createData()
        self._model0 = pin.Model(model)
        self._model0.gravity = pin.Motion.Zero()
        self._data0 = self._model0.createData()
        self.gravity_vector = np.array(self._model.gravity.linear, dtype=float)
        self._unbounded = [
            (model.joints[j].idx_q, model.joints[j].idx_v)
            for j in range(1, model.njoints)
            if model.joints[j].shortname() in _UNBOUNDED
        ]
        self._zero_v = np.zeros(self.n_dof)

        # Standard parameters: the robot's bodies, then the payloads.
        nb = model.njoints - 1
        pis = [np.array(model.inertias[j].toDynamicParameters(), dtype=float) for j in range(1, model.njoints)]
        names = [f"{b}.{s}" for b in bodies for s in STANDARD_SUFFIXES]
        self.payloads = tuple(payloads)
        self._payload_maps: list[tuple[int, np.ndarray]] = []  # (body block, 10x10 map to it)
        physical = pin.Model(model)
        taken = set(bodies)
        for pl in self.payloads:
            if pl.name in taken:
                raise InvalidArgumentError(f"payload name {pl.name!r} is already used by a body or payload")
            taken.add(pl.name)
            joint, placement = _frame_on_joint(model, pl.link, bodies)
            T = _transform_matrix(np.asarray(placement.rotation), np.asarray(placement.translation))
            pi_pl = pl.standard_parameters()
            self._payload_maps.append((joint - 1, T))
            names += [f"{pl.name}.{s}" for s in STANDARD_SUFFIXES]
            pis.append(pi_pl)
            combined = np.asarray(physical.inertias[joint].toDynamicParameters()) + T @ pi_pl
            physical.inertias[joint] = pin.Inertia.FromDynamicParameters(combined)
        # Joint friction and armature: the model's own fields, overridden by the keywords.
        self._joints = _joint_terms(model, self.joint_names, self._prismatic, friction, armature, coulomb_velocity)
        names += list(self._joints.names)
        pis.append(np.array(self._joints.values, dtype=float))
        for target in (self._model, self._model0, physical):  # pinocchio's own fields hold them too
            target.armature, target.damping, target.friction = self._joints.vectors()
        self._physical = physical
        self._physical_data = physical.createData()
        _check_moves_mass(pin, physical, self._physical_data, self.joint_names)
        self.standard_parameter_names = tuple(names)
        self.body_names = tuple(bodies) + tuple(pl.name for pl in self.payloads)
        self._pi = np.concatenate(pis)
        self._n_bodies = nb
        units = [u for _ in self.body_names for u in STANDARD_UNITS] + list(self._joints.units)

        # Base parameters, reduced group by group (unknown standard parameters first).
        p_std = len(names)
        if unknown is None:
            groups = [list(range(p_std))]
            self._unknown_standard: tuple[str, ...] = ()
        else:
            unk = _expand_standard(unknown, names, self.body_names, self._joints)
            groups = [unk, [i for i in range(p_std) if i not in unk]]
            self._unknown_standard = tuple(names[i] for i in unk)
        n_samples = max(12, math.ceil(3 * p_std / (2 * self.n_dof)))
        rng = np.random.default_rng(0)
        W = np.vstack([self._sample_rows(rng) for _ in range(n_samples)])
        reduction = reduce_columns(W, [g for g in groups if g])
        self._reduction: BaseReduction = reduction
        self._cols = np.array(reduction.independent, dtype=int)
        base_names = [_identifier(names[j]) for j in reduction.independent]
        if len(set(base_names)) != len(base_names):  # link names that differ only in punctuation
            base_names = [f"{n}_{i}" for i, n in enumerate(base_names)]
        self.parameter_names = tuple(base_names)
        # A base parameter is its pivot standard parameter plus others times lengths: the pivot's unit.
        self.parameter_units = {b: units[j] for b, j in zip(base_names, reduction.independent)}
        n_unknown = sum(1 for j in reduction.independent if unknown is not None and j in groups[0])
        if unknown is not None and n_unknown == 0:
            raise InvalidArgumentError(
                f"unknown: none of {list(self._unknown_standard)} changes the dynamics, so none can be identified"
            )
        self.unknown_parameters = self.parameter_names[:n_unknown] if unknown is not None else self.parameter_names
        self._theta_true = reduction.matrix @ self._pi
        self._true_key = self._theta_true.tobytes()

    # -- construction -------------------------------------------------------------

    @classmethod
    def from_urdf(
        cls,
        path: str | os.PathLike[str],
        *,
        gravity: Sequence[float] = (0.0, 0.0, -9.81),
        locked_joints: Sequence[str] | Mapping[str, float] = (),
        friction: Mapping[str, Mapping[str, float]] | None = None,
        armature: Mapping[str, float] | None = None,
        coulomb_velocity: float = COULOMB_VELOCITY,
    ) -> RigidBodyModel:
        """Load a fixed-base robot from a URDF file.

        A joint's ``<dynamics damping="…" friction="…"/>`` is its viscous and Coulomb friction
        (``{joint}.fv``, ``{joint}.fc``); the ``friction`` and ``armature`` keywords override it.

        Parameters
        ----------
        path : path-like
            The URDF file (meshes are not read).
        gravity : sequence of 3 floats
            Gravitational acceleration in the base frame (m/s²).
        locked_joints : sequence of str or mapping of str to float
            Joints to remove from the model, held at 0 or at the given position.
        friction : mapping, optional
            ``{joint: {"viscous": fv, "coulomb": fc}}`` (N·m·s/rad and N·m; N·s/m and N on a
            prismatic joint), over the URDF's values; a term given here is part of the model
            even at 0 (so that it can be estimated).
        armature : mapping, optional
            ``{joint: ia}``, the rotor inertia reflected through the gearbox (kg m², or kg).
        coulomb_velocity : float
            v_c > 0 of the Coulomb terms' regularised sign tanh(q̇ / v_c).

        Returns
        -------
        RigidBodyModel

        Raises
        ------
        InvalidArgumentError
            If the file is missing or malformed, the base floats, a joint type is
            unsupported, a locked joint does not exist, or a number the dynamics use is
            wrong (naming the link or joint: a mass that is not finite and positive, an
            inertia no rigid body has, a zero axis, a ``<mimic>`` joint; see
            :func:`balsi.models.urdf_checks.check_urdf`), or a friction or armature that is
            negative, not finite, or on a joint that is unknown, fixed or locked.
        MissingDependencyError
            Without pinocchio (``pip install balsi[robots]``).

        Examples
        --------
        >>> from balsi.models import robots
        >>> ur = RigidBodyModel.from_urdf(robots.robot_path("ur5_like"), locked_joints={"wrist_3_joint": 0.0})
        >>> ur.n_dof, ur.joint_names[-1]
        (5, 'wrist_2_joint')
        """
        pin = _pinocchio()
        if not isinstance(path, (str, os.PathLike)):
            raise InvalidArgumentError(f"path: expected a path to a URDF file, got {type(path).__name__}")
        path = os.fspath(path)
        if not os.path.isfile(path):
            raise InvalidArgumentError(f"path: no URDF file at {path!r}")
        locks = _lock_positions(locked_joints)
        check_urdf(path, locks)  # urdfdom logs some errors and loads on (a NaN mass becomes 0)
        try:
            model = pin.buildModelFromUrdf(path)
        except (RuntimeError, ValueError) as exc:
            raise InvalidArgumentError(f"path: {path!r} is not a valid URDF: {exc}") from exc
        g = as_vector(gravity, "gravity", 3)
        model.gravity = pin.Motion(g, np.zeros(3))
        link_names = _body_names(model)
        if locked_joints:
            model, link_names = _lock(pin, model, locked_joints)
        return cls(model, link_names=link_names, friction=friction, armature=armature,
                   coulomb_velocity=coulomb_velocity)

    @classmethod
    def from_pinocchio(cls, model: Any) -> RigidBodyModel:
        """Wrap a pinocchio model (copied; its gravity is kept).

        Its non-zero ``damping``, ``friction`` and ``armature`` are the joints' viscous and
        Coulomb friction and armature.

        Parameters
        ----------
        model : pinocchio.Model
            A fixed-base model with revolute, continuous or prismatic joints.

        Returns
        -------
        RigidBodyModel

        Examples
        --------
        >>> import pinocchio as pin
        >>> RigidBodyModel.from_pinocchio(pin.buildSampleModelManipulator()).n_dof
        6
        """
        return cls(model)

    def with_payload(
        self, link: str, mass: float, com: Sequence[float], inertia: Any, *, name: str = "payload"
    ) -> RigidBodyModel:
        """The same robot carrying a rigid payload fixed to ``link``.

        The payload gets ten standard parameters of its own (``"payload.m"`` ...), in
        ``link``'s frame; the true dynamics include it.

        Parameters
        ----------
        link : str
            A link of the robot, or a frame fixed to one (e.g. ``"tool0"``).
        mass : float
            Mass (kg), > 0.
        com : sequence of 3 floats
            Centre of mass in ``link``'s frame (m).
        inertia : array_like, shape (3, 3) or (3,)
            Rotational inertia about the centre of mass in ``link``'s axes (kg m²); a
            length-3 vector is the diagonal.
        name : str
            Name of the payload's parameters.

        Returns
        -------
        RigidBodyModel

        Raises
        ------
        InvalidArgumentError
            If ``link`` does not exist, or the payload is not a physical rigid body.

        Examples
        --------
        >>> from balsi.models import robots
        >>> ur = RigidBodyModel.from_urdf(robots.robot_path("ur5_like"))
        >>> loaded = ur.with_payload("tool0", 2.0, [0, 0, 0.05], [0.004, 0.004, 0.002])
        >>> loaded.standard_parameter_names[-10], len(loaded.payloads)
        ('payload.m', 1)
        """
        if not isinstance(name, str) or not name:
            raise InvalidArgumentError(f"name must be a non-empty string, got {name!r}")
        mass_v = float(as_vector(mass, "mass", 1)[0])
        if not mass_v > 0.0:
            raise InvalidArgumentError(f"mass must be positive, got {mass!r}")
        c = as_vector(com, "com", 3)
        arr = np.asarray(inertia, dtype=float)
        I = np.diag(as_vector(arr, "inertia", 3)) if arr.ndim == 1 else as_matrix(arr, "inertia", (3, 3))
        if not np.allclose(I, I.T, rtol=0.0, atol=1e-12 * max(1.0, float(np.abs(I).max()))):
            raise InvalidArgumentError("inertia must be symmetric")
        lam = np.linalg.eigvalsh(0.5 * (I + I.T))
        if lam[0] < 0.0 or lam[2] > lam[0] + lam[1] + 1e-12 * lam[2]:
            raise InvalidArgumentError(
                f"inertia must be positive semidefinite with principal moments obeying the triangle inequality, "
                f"got principal moments {lam.tolist()}"
            )
        if link not in self.link_names and not self._model.existFrame(link):
            raise InvalidArgumentError(
                f"link: the robot has no link or frame {link!r}; its links are {list(self.link_names)}"
            )
        pl = Payload(name, link, mass_v, tuple(c.tolist()), tuple(map(tuple, I.tolist())))
        unknown = list(self._unknown_standard) if self._unknown_standard else None
        return self._rebuild(payloads=self.payloads + (pl,), unknown=unknown)

    def with_unknown(self, unknown: Sequence[str]) -> RigidBodyModel:
        """The same robot with θ split into unknown and known base parameters.

        θ becomes [base parameters of the ``unknown`` standard parameters, base parameters
        of the others], each group reduced on its own regressor columns; the dynamics are
        unchanged. :attr:`unknown_parameters` names the first group: give it to
        :class:`~balsi.identify.BaLSIIdentifier` as ``unknown=``, and the known group's
        contribution moves to the right-hand side of the identification equation.

        Parameters
        ----------
        unknown : sequence of str
            Standard parameter names (``"payload.m"``) or body names (``"payload"``: all ten).

        Returns
        -------
        RigidBodyModel

        Examples
        --------
        >>> from balsi.models import robots
        >>> ur = RigidBodyModel.from_urdf(robots.robot_path("ur5_like"))
        >>> split = ur.with_payload("tool0", 2.0, [0, 0, 0.05], [0.004, 0.004, 0.002]).with_unknown(["payload"])
        >>> split.unknown_parameters[:3]
        ('payload_m', 'payload_mx', 'payload_my')
        """
        return self._rebuild(payloads=self.payloads, unknown=list(unknown))

    def _rebuild(self, *, payloads: Sequence[Payload], unknown: Sequence[str] | None) -> RigidBodyModel:
        friction, armature = self._joints.mapping()
        return RigidBodyModel(
            self._model, payloads=payloads, unknown=unknown, link_names=self.link_names, friction=friction,
            armature=armature, coulomb_velocity=self._joints.velocity,
        )

    # -- parameters ----------------------------------------------------------------

    @property
    def friction(self) -> dict[str, dict[str, float]]:
        """The declared friction terms and their true values, ``{joint: {"viscous": …, "coulomb": …}}``.

        Examples
        --------
        >>> from balsi.models import robots
        >>> arm = robots.load_robot("two_link_planar", friction={"joint2": {"viscous": 0.5}})
        >>> arm.friction, arm.standard_parameter_names[-1]
        ({'joint2': {'viscous': 0.5}}, 'joint2.fv')
        """
        return self._joints.mapping()[0]

    @property
    def armature(self) -> dict[str, float]:
        """The declared armatures (reflected rotor inertias) and their true values, ``{joint: ia}``."""
        return self._joints.mapping()[1]

    @property
    def coulomb_velocity(self) -> float:
        """v_c of the Coulomb terms' regularised sign tanh(q̇ / v_c) (rad/s, or m/s on a prismatic joint)."""
        return self._joints.velocity

    @property
    def prismatic_joints(self) -> tuple[bool, ...]:
        """Which joints are prismatic (in :attr:`joint_names` order).

        Examples
        --------
        >>> from balsi.models import robots
        >>> robots.load_robot("three_link_spatial").prismatic_joints
        (False, False, True)
        """
        return self._prismatic

    def standard_parameters(self) -> np.ndarray:
        """The true standard parameter vector π (ten per body, then per payload).

        Examples
        --------
        >>> from balsi.models import robots
        >>> RigidBodyModel.from_urdf(robots.robot_path("two_link_planar")).standard_parameters()[:2]
        array([1. , 0.5])
        """
        return self._pi.copy()

    def base_parameters(self) -> np.ndarray:
        """The true base parameters θ = β = K π."""
        return self._theta_true.copy()

    def base_matrix(self) -> np.ndarray:
        """K (n_params x n_standard), with β = K π.

        Examples
        --------
        >>> from balsi.models import robots
        >>> arm = RigidBodyModel.from_urdf(robots.robot_path("two_link_planar"), gravity=(0, 9.81, 0))
        >>> arm.base_matrix().shape
        (6, 20)
        """
        return self._reduction.matrix.copy()

    def describe_base(self) -> dict[str, str]:
        """Each base parameter as a named linear combination of standard parameters.

        Examples
        --------
        >>> from balsi.models import robots
        >>> arm = RigidBodyModel.from_urdf(robots.robot_path("two_link_planar"), gravity=(0, 9.81, 0))
        >>> arm.describe_base()["link1_mx"]
        'link1.mx + link2.m'
        """
        K, names = self._reduction.matrix, self.standard_parameter_names
        return {n: format_combination(K[i], names) for i, n in enumerate(self.parameter_names)}

    def standard_to_base(self, pi: Any) -> np.ndarray:
        """β = K π for a standard parameter vector.

        Examples
        --------
        >>> from balsi.models import robots
        >>> arm = RigidBodyModel.from_urdf(robots.robot_path("two_link_planar"))
        >>> bool(np.allclose(arm.standard_to_base(arm.standard_parameters()), arm.base_parameters()))
        True
        """
        return self._reduction.matrix @ as_vector(pi, "pi", len(self.standard_parameter_names))

    @property
    def pinocchio_model(self) -> Any:
        """A copy of the robot's pinocchio model (without payloads)."""
        return self._pin.Model(self._model)

    def physical_model(self) -> Any:
        """A copy of the pinocchio model with the true inertias, payloads included."""
        return self._pin.Model(self._physical)

    def pinocchio_configuration(self, q: Any) -> np.ndarray:
        """Pinocchio's configuration vector for joint coordinates q ((cos, sin) for continuous joints).

        Examples
        --------
        >>> from balsi.models import robots
        >>> arm = RigidBodyModel.from_urdf(robots.robot_path("two_link_planar"))
        >>> arm.pinocchio_configuration([0.1, 0.2])
        array([0.1, 0.2])
        """
        return self._qp(self._q(q))

    # -- standard regressors (validated) ------------------------------------------------

    def standard_momentum_regressor(self, q: Any, qd: Any) -> np.ndarray:
        """Y_M(q, q̇) in standard parameters: (M(q) + I_a) q̇ = Y_M π."""
        qd = self._q(qd, "qd")
        return self._std_momentum(self._qp(self._q(q)), qd)

    def standard_momentum_rate_regressor(self, q: Any, qd: Any) -> np.ndarray:
        """Y_CG(q, q̇) in standard parameters: Cᵀ q̇ − G − F_v q̇ − F_c s(q̇) = Y_CG π."""
        return self._std_rate(self._qp(self._q(q)), self._q(qd, "qd"))

    # -- pinocchio plumbing -----------------------------------------------------------

    def _qp(self, q: np.ndarray) -> np.ndarray:
        if not self._unbounded:
            return q
        out = np.empty(self._model.nq)
        iq = iv = 0
        for _jq, jv in self._unbounded:  # copy the bounded coordinates in between
            n = jv - iv
            out[iq : iq + n] = q[iv : iv + n]
            iq, iv = iq + n, iv + n
            out[iq], out[iq + 1] = math.cos(q[iv]), math.sin(q[iv])
            iq, iv = iq + 2, iv + 1
        out[iq:] = q[iv:]
        return out

    def _with_joints(self, Y: np.ndarray, acceleration: np.ndarray | None, velocity: np.ndarray | None) -> np.ndarray:
        """The inertial columns Y followed by the joint terms' for ia a + fv v + fc s(v)."""
        if not self._joints.size:
            return Y
        return np.hstack((Y, self._joints.regressor(acceleration, velocity)))

    def _std_momentum(self, qp: np.ndarray, v: np.ndarray) -> np.ndarray:
        """Y_M(q, q̇) in standard parameters, joint terms included."""
        Y = self._std_torque(self._model0, self._data0, qp, self._zero_v, v)
        return self._with_joints(Y, v, None)

    def _std_torque(self, model: Any, data: Any, qp: np.ndarray, v: np.ndarray, a: np.ndarray) -> np.ndarray:
        """The inertial columns (bodies, then payloads) of the joint-torque regressor."""
        # reshaped: pinocchio returns a one-joint robot's 1 x p regressor as a vector
        Y = np.array(self._pin.computeJointTorqueRegressor(model, data, qp, v, a)).reshape(self.n_dof, -1)
        if not self._payload_maps:
            return Y
        extra = [Y[:, 10 * b : 10 * b + 10] @ T for b, T in self._payload_maps]
        return np.hstack([Y] + extra)

    def _std_kinetic_gradient(self, qp: np.ndarray, v: np.ndarray) -> np.ndarray:
        pin, model, data = self._pin, self._model0, self._data0
        pin.computeForwardKinematicsDerivatives(model, data, qp, v, self._zero_v)
        out = np.zeros((self.n_dof, 10 * self._n_bodies))
        zero = pin.Motion.Zero()
        for j in range(1, model.njoints):
            dv_dq = pin.getJointVelocityDerivatives(model, data, j, pin.LOCAL)[0]
            out[:, 10 * (j - 1) : 10 * j] = dv_dq.T @ pin.bodyRegressor(zero, data.v[j])
        if not self._payload_maps:
            return out
        return np.hstack([out] + [out[:, 10 * b : 10 * b + 10] @ T for b, T in self._payload_maps])

    def _std_rate(self, qp: np.ndarray, v: np.ndarray) -> np.ndarray:
        """Y_CG(q, q̇) in standard parameters: ∂T/∂q − G, and −(F_v q̇ + F_c s(q̇)) for the joints."""
        gravity = self._std_torque(self._model, self._data, qp, self._zero_v, self._zero_v)
        Y = self._std_kinetic_gradient(qp, v) - gravity
        return Y if not self._joints.size else np.hstack((Y, -self._joints.regressor(None, v)))

    def _sample_rows(self, rng: np.random.Generator) -> np.ndarray:
        q = rng.uniform(-math.pi, math.pi, self.n_dof)
        v = rng.standard_normal(self.n_dof)
        qp = self._qp(q)
        return np.vstack((self._std_momentum(qp, v), self._std_rate(qp, v)))

    def _bias_base(
        self, qp: np.ndarray, v: np.ndarray, theta: np.ndarray, gravity: bool = True, friction: bool = True
    ) -> np.ndarray:
        """C q̇ (+ G with ``gravity``, + F_v q̇ + F_c s(q̇) with ``friction``) at θ."""
        model, data = (self._model, self._data) if gravity else (self._model0, self._data0)
        Y = self._with_joints(self._std_torque(model, data, qp, v, self._zero_v), None, v if friction else None)
        return Y[:, self._cols] @ theta

    # -- kernels ----------------------------------------------------------------------

    def _mass_matrix(self, q: np.ndarray, theta: np.ndarray) -> np.ndarray:
        qp, cols = self._qp(q), self._cols
        eye = np.eye(self.n_dof)
        return np.column_stack([self._std_momentum(qp, eye[i])[:, cols] @ theta for i in range(self.n_dof)])

    def _coriolis_matrix(self, q: np.ndarray, qd: np.ndarray, theta: np.ndarray) -> np.ndarray:
        # h(x) = C(q, x) x is a quadratic form with symmetric Christoffel symbols, so
        # C(q, q̇) e_j = ½ [h(q̇ + e_j) − h(q̇) − h(e_j)].
        qp = self._qp(q)
        eye = np.eye(self.n_dof)
        def h(x: np.ndarray) -> np.ndarray:  # the friction is no part of C
            return self._bias_base(qp, x, theta, gravity=False, friction=False)

        h0 = h(qd)
        cols = [0.5 * (h(qd + eye[j]) - h0 - h(eye[j])) for j in range(self.n_dof)]
        return np.column_stack(cols)

    def inverse_dynamics_regressor(self, q: Any, qd: Any, v: Any, a: Any) -> np.ndarray:
        """Y with Y θ = (M(q) + I_a) a + C(q, q̇) v + G(q) + F_v q̇ + F_c s(q̇), in base parameters.

        Slotine–Li's regressor; the friction is taken at the measured rate q̇, so that the
        controller cancels the plant's exactly. Four regressor evaluations of pinocchio: M a at
        (q, 0, a) without gravity, G at (q, 0, 0), and C(q, q̇) v by polarising the Christoffel
        form h(x) = C(q, x) x, which is symmetric: C(q, q̇) v = ½ [h(q̇ + v) − h(q̇) − h(v)].
        (Built column by column from M, C and G instead, it costs hundreds of evaluations on a
        six-joint arm.)

        Parameters
        ----------
        q, qd, v, a : array_like
            Joint positions and rates, and the reference rate and acceleration.

        Returns
        -------
        ndarray, shape (n_dof, n_params)

        Examples
        --------
        >>> from balsi.models import robots
        >>> arm = robots.load_robot("three_link_spatial")
        >>> q, qd, a = np.array([0.3, -0.2, 0.1]), np.array([0.1, 0.5, -0.3]), np.array([1.0, -2.0, 0.5])
        >>> Y = arm.inverse_dynamics_regressor(q, qd, qd, a)
        >>> bool(np.allclose(Y @ arm.base_parameters(), arm.inverse_dynamics(q, qd, a)))
        True
        """
        qp, z, m0, d0 = self._qp(np.asarray(q, dtype=float)), self._zero_v, self._model0, self._data0
        qd, v, a = (np.asarray(x, dtype=float) for x in (qd, v, a))

        def h(x: np.ndarray) -> np.ndarray:
            return self._std_torque(m0, d0, qp, x, z)

        total = (self._std_torque(m0, d0, qp, z, a) + 0.5 * (h(qd + v) - h(qd) - h(v))
                 + self._std_torque(self._model, self._data, qp, z, z))
        return self._with_joints(total, a, qd)[:, self._cols]

    def _gravity(self, q: np.ndarray, theta: np.ndarray) -> np.ndarray:
        return self._bias_base(self._qp(q), self._zero_v, theta, friction=False)

    def _friction(self, qd: np.ndarray, theta: np.ndarray) -> np.ndarray:
        """F_v q̇ + F_c s(q̇) at θ (zero for a robot without friction terms)."""
        if not self._joints.size:
            return np.zeros(self.n_dof)
        Y = np.zeros((self.n_dof, len(self.standard_parameter_names)))
        Y[:, -self._joints.size :] = self._joints.regressor(None, qd)
        return Y[:, self._cols] @ theta

    def _momentum_regressor(self, q: np.ndarray, qd: np.ndarray) -> np.ndarray:
        return self._std_momentum(self._qp(q), qd)[:, self._cols]

    def _momentum_rate_regressor(self, q: np.ndarray, qd: np.ndarray) -> np.ndarray:
        return self._std_rate(self._qp(q), qd)[:, self._cols]

    def _potential_energy(self, q: np.ndarray, theta: np.ndarray) -> float:
        # U = Y_U π; the base reduction keeps ∂U/∂q = G exact, so in base parameters U is
        # exact up to a constant that depends on θ only.
        Y = np.array(self._pin.computePotentialEnergyRegressor(self._model, self._data, self._qp(q))).reshape(1, -1)
        if self._payload_maps:
            Y = np.hstack([Y] + [Y[:, 10 * b : 10 * b + 10] @ T for b, T in self._payload_maps])
        Y = np.hstack((Y, np.zeros((1, self._joints.size))))  # the joint terms store no energy
        return float(Y[0, self._cols] @ theta)

    def _mass_and_bias(self, q: np.ndarray, qd: np.ndarray, theta: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        return self._mass_matrix(q, theta), self._bias_base(self._qp(q), qd, theta)

    def _forward_dynamics(self, q: np.ndarray, qd: np.ndarray, tau: np.ndarray, theta: np.ndarray) -> np.ndarray:
        if theta.tobytes() == self._true_key:  # the physical inertias: articulated-body algorithm
            # pinocchio's aba adds the armature to the joint inertias, but not the friction.
            tau = tau - self._friction(qd, theta) if self._joints.size else tau
            return np.array(self._pin.aba(self._physical, self._physical_data, self._qp(q), qd, tau))
        m, bias = self._mass_and_bias(q, qd, theta)
        return np.linalg.solve(m, tau - bias)

    def _state_derivative(self, x: np.ndarray, tau: np.ndarray, theta: np.ndarray) -> np.ndarray:
        n = self.n_dof
        return np.concatenate((x[n:], self._forward_dynamics(x[:n], x[n:], tau, theta)))

    def _computed_torque(self, q: Any, qd: Any, v: Any, theta: Any) -> np.ndarray:
        # (M + I_a) v + C q̇ + G + F_v q̇ + F_c s(q̇) in one regressor evaluation, exact for any θ.
        qp = self._qp(np.asarray(q, dtype=float))
        qd, v = np.asarray(qd, dtype=float), np.asarray(v, dtype=float)
        Y = self._with_joints(self._std_torque(self._model, self._data, qp, qd, v), v, qd)
        return Y[:, self._cols] @ np.asarray(theta, dtype=float)

    def _momentum_equation(self, q: np.ndarray, qd: np.ndarray, tau: np.ndarray) -> np.ndarray:
        n, cols = self.n_dof, self._cols
        qp = self._qp(q)
        out = np.empty((2 * n, cols.size + 1))
        out[:n, :-1] = self._std_momentum(qp, qd)[:, cols]
        out[:n, -1] = 0.0
        out[n:, :-1] = -self._std_rate(qp, qd)[:, cols]
        out[n:, -1] = tau
        return out

    def model_kernel(self) -> ModelKernel:
        """The compiled kernels of this robot (:mod:`balsi.models.rigid_body_kernels`).

        Their constants hold the kinematic tree, gravity, the map from the bodies' and the
        joint terms' regressor columns to the base ones (payloads and the unknown/known split
        included) and v_c of the Coulomb terms.

        Returns
        -------
        ModelKernel

        Examples
        --------
        >>> from balsi.models import robots
        >>> kernel = robots.load_robot("two_link_planar").model_kernel()
        >>> kernel.momentum_equation
        'balsi.models.rigid_body_kernels:momentum_equation'
        """
        from .rigid_body_kernels import rigid_body_kernel

        # Y_std = Y_body P: payload columns are their link's columns times the frame map; the
        # joint terms' are rows 10 n + 3 i + (0 armature, 1 viscous, 2 Coulomb) of joint i.
        nb, n = 10 * self._n_bodies, self.n_dof
        eye = np.eye(nb)
        P = np.zeros((nb + 3 * n, len(self.standard_parameter_names)))
        P[:nb, : self._pi.size - self._joints.size] = np.hstack(
            [eye] + [eye[:, 10 * b : 10 * b + 10] @ T for b, T in self._payload_maps]
        )
        first = self._pi.size - self._joints.size
        for k, (i, kind) in enumerate(self._joints.terms):
            P[nb + 3 * i + TERM_KINDS.index(kind), first + k] = 1.0
        return rigid_body_kernel(self._model, P[:, self._cols], self._joints.velocity)

    def __repr__(self) -> str:
        return (
            f"RigidBodyModel({self._model.name!r}, n_dof={self.n_dof}, n_params={self.n_params}, "
            f"payloads={[p.name for p in self.payloads]})"
        )


# -- helpers ------------------------------------------------------------------------


def _check_joints(model: Any) -> None:
    for j in range(1, model.njoints):
        kind = model.joints[j].shortname()
        name = model.names[j]
        if kind in ("JointModelFreeFlyer", "JointModelPlanar") and model.parents[j] == 0:
            raise InvalidArgumentError(
                f"model: joint {name!r} is a floating base ({kind}); RigidBodyModel supports fixed-base robots only"
            )
        if kind not in _REVOLUTE | _PRISMATIC | _UNBOUNDED:
            raise InvalidArgumentError(
                f"model: joint {name!r} has the unsupported type {kind}; "
                "supported are revolute, continuous and prismatic joints"
            )
    if model.njoints < 2:
        raise InvalidArgumentError("model: the robot has no moving joint")


def _check_moves_mass(pin: Any, model: Any, data: Any, joints: Sequence[str]) -> None:
    """Refuse a robot whose mass matrix is singular everywhere: a joint that moves no mass
    (or no inertia about its axis) has no dynamics, and its acceleration is undefined."""
    rng = np.random.default_rng(1)
    worst = np.zeros(model.nv)
    for k in range(4):
        q = pin.integrate(model, pin.neutral(model), rng.uniform(-np.pi, np.pi, model.nv) if k else np.zeros(model.nv))
        m = np.array(pin.crba(model, data, q))
        m = np.triu(m) + np.triu(m, 1).T
        eig = np.linalg.eigvalsh(m)
        if eig[0] > 1e-12 * max(eig[-1], 1e-300):
            return
        worst = np.maximum(worst, np.diag(m))
    still = [joints[i] for i in range(len(joints)) if worst[i] <= 1e-12 * max(float(worst.max()), 1e-300)]
    what = f"joint(s) {still} move no mass" if still else "its joints' motions are not independent"
    raise InvalidArgumentError(
        f"model: the mass matrix is singular in every configuration tried: {what}; give the links they "
        "carry a mass and inertia"
    )


def _joint_terms(
    model: Any,
    joints: Sequence[str],
    prismatic: Sequence[bool],
    friction: Mapping[str, Mapping[str, float]] | None,
    armature: Mapping[str, float] | None,
    velocity: float,
) -> JointTerms:
    """The declared joint terms: the pinocchio model's non-zero fields, then the keywords."""
    pin = _pinocchio()
    fields = {"ia": model.armature, "fv": model.damping, "fc": model.friction}
    defaults = {}
    for j, name in enumerate(joints, start=1):
        iv = model.joints[j].idx_v
        for kind in TERM_KINDS:
            defaults[(name, kind)] = float(np.asarray(fields[kind])[iv])
    fixed = [f.name for f in model.frames if f.type == pin.FrameType.FIXED_JOINT]
    return JointTerms.declare(
        joints, prismatic, friction=friction, armature=armature, defaults=defaults, fixed=fixed, velocity=velocity
    )


def _body_names(model: Any) -> tuple[str, ...]:
    """The child link of each joint: the first body frame on it (URDF link names)."""
    pin = _pinocchio()
    names = []
    for j in range(1, model.njoints):
        found = [f.name for f in model.frames if f.type == pin.FrameType.BODY and f.parentJoint == j]
        names.append(found[0] if found else str(model.names[j]))
    return tuple(names)


def _frame_on_joint(model: Any, link: str, bodies: Sequence[str]) -> tuple[int, Any]:
    """The joint a link or frame moves with, and the frame's placement in the joint's frame."""
    pin = _pinocchio()
    if link in bodies and not model.existFrame(link):
        return bodies.index(link) + 1, pin.SE3.Identity()
    if not model.existFrame(link):
        raise InvalidArgumentError(f"link: the robot has no link or frame {link!r}; its links are {list(bodies)}")
    frame = model.frames[model.getFrameId(link)]
    if frame.parentJoint == 0:
        raise InvalidArgumentError(f"link: {link!r} is fixed to the base; a payload there does not move")
    return int(frame.parentJoint), frame.placement


def _expand_standard(
    unknown: Sequence[str], names: Sequence[str], bodies: Sequence[str], joints: JointTerms
) -> list[int]:
    if isinstance(unknown, str):
        unknown = [unknown]
    out: list[int] = []
    first_joint_term = len(names) - joints.size
    for item in unknown:
        if item in bodies:
            out += [names.index(f"{item}.{s}") for s in STANDARD_SUFFIXES]
        elif item in names:
            out.append(list(names).index(item))
        elif item in joints.joint_names and joints.of_joint(item):
            out += [first_joint_term + k for k in joints.of_joint(item)]
        else:
            with_terms = sorted({joints.joint_names[i] for i, _ in joints.terms})
            raise InvalidArgumentError(
                f"unknown: {item!r} is neither a standard parameter, nor a body, nor a joint with friction or "
                f"armature; bodies are {list(bodies)}, joints with such terms {with_terms}"
            )
    if not out:
        raise InvalidArgumentError("unknown must name at least one standard parameter")
    return sorted(set(out))


def _lock_positions(locked: Sequence[str] | Mapping[str, float]) -> dict[str, float]:
    """``locked_joints`` as joint name → finite position (0 for a bare name)."""
    if isinstance(locked, str):
        locked = [locked]
    values = dict(locked) if isinstance(locked, Mapping) else dict.fromkeys(locked, 0.0)
    out = {}
    for name, value in values.items():
        try:
            out[str(name)] = float(value)
        except (TypeError, ValueError):
            raise InvalidArgumentError(f"locked_joints[{name!r}]: expected a finite position, got {value!r}") from None
        if not math.isfinite(out[str(name)]):
            raise InvalidArgumentError(f"locked_joints[{name!r}]: expected a finite position, got {value!r}")
    return out


def _lock(pin: Any, model: Any, locked: Sequence[str] | Mapping[str, float]) -> tuple[Any, tuple[str, ...]]:
    values = _lock_positions(locked)
    q_ref = pin.neutral(model)
    ids = []
    for name, value in values.items():
        if not model.existJointName(name):
            raise InvalidArgumentError(f"locked_joints: no joint {name!r}; joints are {list(model.names)[1:]}")
        jid = model.getJointId(name)
        joint = model.joints[jid]
        if joint.nq == 2:  # continuous
            q_ref[joint.idx_q : joint.idx_q + 2] = (math.cos(value), math.sin(value))
        else:
            q_ref[joint.idx_q] = float(value)
        ids.append(jid)
    reduced = pin.buildReducedModel(model, ids, q_ref)
    return reduced, _body_names(reduced)
