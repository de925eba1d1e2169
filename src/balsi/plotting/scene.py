"""What the 3-D view draws: a robot's bodies, their shapes, and their poses along a trajectory.

A URDF robot is posed by pinocchio's forward kinematics, one body per joint (the pose of the
joint's frame, ``data.oMi``); its shapes are the URDF's visual geometry read by pinocchio
(meshes decimated, one copy per file), or, where the URDF has none, simple link geometry: a
rod from each joint to the next, a drum along each revolute joint's axis, a block on each
prismatic one. The built-in :class:`~balsi.models.TwoLinkArm` and
:class:`~balsi.models.Pendulum` are drawn from their own lengths in a vertical plane.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from ..core.errors import InvalidArgumentError
from ..models import Pendulum, TwoLinkArm
from ..scenario.case import Case
from . import meshes as mesh_lib

__all__ = ["Part", "RobotScene", "robot_scene", "urdf_path"]

#: Colours of the simple geometry (RGB in [0, 1]).
LINK_COLOUR = (0.55, 0.62, 0.71)
JOINT_COLOUR = (0.24, 0.29, 0.37)
BASE_COLOUR = (0.33, 0.36, 0.40)
PAYLOAD_COLOUR = (0.93, 0.55, 0.16)
#: Density that sizes a payload's ball from its mass [kg/m³] (aluminium).
PAYLOAD_DENSITY = 2700.0


@dataclass(frozen=True)
class Part:
    """One shape: a mesh placed in a body's frame.

    Parameters
    ----------
    body : int
        Index of the body that carries it (−1: fixed in the world).
    mesh : int
        Index into :attr:`RobotScene.meshes`.
    placement : ndarray, shape (3, 4)
        ``[A | p]``: the mesh's points x go to ``A x + p`` in the body's frame (A may scale).
    colour : tuple of 3 floats
    """

    body: int
    mesh: int
    placement: np.ndarray
    colour: tuple[float, float, float]


@dataclass
class RobotScene:
    """A robot ready to draw.

    Parameters
    ----------
    body_names : list of str
        One per posed body.
    meshes : list of (vertices, triangles)
    parts : list of Part
    pose : callable
        ``pose(q)`` for joint coordinates q of shape (n, n_dof): the bodies' poses, shape
        (n, n_bodies, 3, 4), each ``[R | p]`` in the world frame.
    source : str
        Where the shapes came from (``"urdf visuals"``, ``"simple link geometry"``, ``"model lengths"``).
    """

    body_names: list[str]
    meshes: list[mesh_lib.Mesh]
    parts: list[Part]
    pose: Callable[[np.ndarray], np.ndarray]
    source: str
    _index: dict[str, int] = field(default_factory=dict, repr=False)

    def add_mesh(self, key: str, make: Callable[[], mesh_lib.Mesh]) -> int:
        """Index of the mesh named ``key``, made once and shared by every part that uses it."""
        if key not in self._index:
            self._index[key] = len(self.meshes)
            self.meshes.append(make())
        return self._index[key]


def _placement(rotation: np.ndarray, translation: Any, scale: Any = (1.0, 1.0, 1.0)) -> np.ndarray:
    return np.column_stack((np.asarray(rotation, dtype=float) * np.asarray(scale, dtype=float)[None, :],
                            np.asarray(translation, dtype=float)))


def _frame_to(axis: np.ndarray) -> np.ndarray:
    """A rotation whose z column is the unit vector ``axis``."""
    z = axis / np.linalg.norm(axis)
    x = np.cross([0.0, 1.0, 0.0] if abs(z[1]) < 0.9 else [1.0, 0.0, 0.0], z)
    x /= np.linalg.norm(x)
    return np.column_stack((x, np.cross(z, x), z))


def _rod(scene: RobotScene, body: int, a: Any, b: Any, radius: float, colour: tuple[float, float, float]) -> None:
    a, b = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
    length = float(np.linalg.norm(b - a))
    if length < 1e-9:
        return
    m = scene.add_mesh("cylinder", mesh_lib.unit_cylinder)
    scene.parts.append(Part(body, m, _placement(_frame_to(b - a), (a + b) / 2, (radius, radius, length / 2)), colour))


def _ball(scene: RobotScene, body: int, centre: Any, radius: float, colour: tuple[float, float, float]) -> None:
    m = scene.add_mesh("sphere", mesh_lib.unit_sphere)
    scene.parts.append(Part(body, m, _placement(np.eye(3), centre, (radius,) * 3), colour))


def urdf_path(case: Case) -> Path | None:
    """The URDF file of a case's robot, or None when it was not given by one.

    Parameters
    ----------
    case : Case
    """
    from ..models.robots import robot_path
    from ..scenario.spec import BUILTIN_PREFIX

    sc = case.scenario
    spec = sc.model if sc.model is not None else sc.plant
    text = getattr(spec, "urdf", None)
    if not text:
        return None
    return robot_path(text[len(BUILTIN_PREFIX):]) if text.startswith(BUILTIN_PREFIX) else Path(text)


def robot_scene(model: Any, urdf: Path | None = None) -> RobotScene:
    """The scene of a robot: its bodies and shapes.

    Parameters
    ----------
    model : EulerLagrangeModel
        A URDF robot (:class:`~balsi.models.RigidBodyModel`), a TwoLinkArm or a Pendulum.
    urdf : Path, optional
        The URDF file of a RigidBodyModel, whose visual shapes are drawn if it has any
        (otherwise, and without it: simple link geometry).

    Raises
    ------
    InvalidArgumentError
        For a model that is neither a URDF robot nor a built-in TwoLinkArm or Pendulum.
    """
    if isinstance(model, TwoLinkArm):
        return _two_link_scene(model)
    if isinstance(model, Pendulum):
        return _pendulum_scene(model)
    if hasattr(model, "pinocchio_model"):
        return _urdf_scene(model, urdf)
    raise InvalidArgumentError(
        f"model: expected a URDF robot, TwoLinkArm or Pendulum to draw, got {type(model).__name__} "
        "(balsi draws a robot from its URDF or from the built-in models' lengths)"
    )


def _planar_pose(phi: np.ndarray, origin: np.ndarray, sigma: float) -> np.ndarray:
    """Poses of links in the vertical x–z plane: angle phi from x, 'up' opposite gravity (σ)."""
    c, s = np.cos(phi), np.sin(phi)
    out = np.zeros(phi.shape + (3, 4))
    out[..., 0, 0], out[..., 2, 0] = c, sigma * s       # x: along the link
    out[..., 0, 1], out[..., 2, 1] = -s, sigma * c      # y: in the plane
    out[..., 1, 2] = -sigma                             # z: the joint axis, normal to the plane
    out[..., :, 3] = origin
    return out


def _two_link_scene(arm: TwoLinkArm) -> RobotScene:
    sigma = float(arm.gravity_sign)  # gravity along −σ y: the picture's up (+z) is σ y

    def pose(q: np.ndarray) -> np.ndarray:
        q = np.asarray(q, dtype=float).reshape(-1, 2)
        elbow = np.column_stack((arm.l1 * np.cos(q[:, 0]), np.zeros(len(q)), sigma * arm.l1 * np.sin(q[:, 0])))
        out = np.empty((len(q), 2, 3, 4))
        out[:, 0] = _planar_pose(q[:, 0], np.zeros((len(q), 3)), sigma)
        out[:, 1] = _planar_pose(q[:, 0] + q[:, 1], elbow, sigma)
        return out

    scene = RobotScene(["link1", "link2"], [], [], pose, "model lengths")
    r = 0.04 * (arm.l1 + 2 * arm.lce)
    com2 = 2 * arm.lce * np.array([math.cos(arm.delta_e), -math.sin(arm.delta_e), 0.0])
    _rod(scene, 0, (0, 0, 0), (arm.l1, 0, 0), r, LINK_COLOUR)
    _rod(scene, 1, (0, 0, 0), com2, 0.8 * r, LINK_COLOUR)
    for body in (0, 1):
        _rod(scene, body, (0, 0, -1.4 * r), (0, 0, 1.4 * r), 1.5 * r, JOINT_COLOUR)
    _ball(scene, 1, com2 / 2, 1.6 * r, PAYLOAD_COLOUR)
    _rod(scene, -1, (0, 1.5 * r, 0), (0, 3 * r, 0), 2.5 * r, BASE_COLOUR)  # behind the drum, not flush with it
    return scene


def _pendulum_scene(p: Pendulum) -> RobotScene:
    def pose(q: np.ndarray) -> np.ndarray:
        q = np.asarray(q, dtype=float).reshape(-1, 1)
        return _planar_pose(q[:, 0] - math.pi / 2, np.zeros((len(q), 3)), 1.0)[:, None]

    scene = RobotScene(["link"], [], [], pose, "model lengths")
    length = p.lc if p.lc > 0 else 0.5
    r = 0.05 * length
    _rod(scene, 0, (0, 0, 0), (length, 0, 0), r, LINK_COLOUR)
    _ball(scene, 0, (length, 0, 0), 3 * r, PAYLOAD_COLOUR)
    _rod(scene, 0, (0, 0, -1.6 * r), (0, 0, 1.6 * r), 1.8 * r, JOINT_COLOUR)
    _rod(scene, -1, (0, 1.7 * r, 0), (0, 4 * r, 0), 3 * r, BASE_COLOUR)
    return scene


def _urdf_scene(model: Any, path: Path | None) -> RobotScene:
    import pinocchio as pin

    pm = model.pinocchio_model
    data = pm.createData()
    nb = pm.njoints - 1

    def pose(q: np.ndarray) -> np.ndarray:
        q = np.asarray(q, dtype=float).reshape(-1, model.n_dof)
        out = np.empty((len(q), nb, 3, 4))
        for k, row in enumerate(q):
            pin.forwardKinematics(pm, data, model.pinocchio_configuration(row))
            for j in range(nb):
                out[k, j] = data.oMi[j + 1].homogeneous[:3, :]
        return out

    scene = RobotScene([str(pm.names[j]) for j in range(1, pm.njoints)], [], [], pose, "urdf visuals")
    if path is None or not _add_urdf_visuals(scene, pm, path):
        scene.source = "simple link geometry"
        _add_simple_links(scene, pm, pin, set(range(-1, nb)))
    else:  # bodies the URDF gives no visual still get simple geometry, so none is invisible
        bare = set(range(nb)) - {p.body for p in scene.parts}
        if bare:
            scene.source = "urdf visuals and simple link geometry"
            _add_simple_links(scene, pm, pin, bare)
    _add_payloads(scene, model, pm)
    return scene


def _add_urdf_visuals(scene: RobotScene, pm: Any, path: Path) -> bool:
    """The URDF's visual shapes, if it has any pinocchio can read; False otherwise."""
    import pinocchio as pin

    dirs = [str(p) for p in Path(path).resolve().parents][:6]
    try:
        geom = pin.buildGeomFromUrdf(pm, str(path), pin.GeometryType.VISUAL, package_dirs=dirs)
    except (ValueError, RuntimeError):
        return False
    added = 0
    for obj in geom.geometryObjects:
        mesh = _shape(scene, obj)
        if mesh is None:
            continue
        index, scale = mesh
        M = obj.placement.homogeneous[:3, :]
        colour = tuple(float(min(c, 0.82)) for c in np.asarray(obj.meshColor)[:3])
        scene.parts.append(Part(int(obj.parentJoint) - 1, index, _placement(M[:, :3], M[:, 3], scale), colour))  # type: ignore[arg-type]
        added += 1
    return added > 0


def _shape(scene: RobotScene, obj: Any) -> tuple[int, tuple[float, ...]] | None:
    g = obj.geometry
    kind = type(g).__name__
    if kind == "Box":
        return scene.add_mesh("box", mesh_lib.unit_box), tuple(float(h) for h in g.halfSide)
    if kind == "Cylinder":
        r = float(g.radius)
        return scene.add_mesh("cylinder", mesh_lib.unit_cylinder), (r, r, float(g.halfLength))
    if kind == "Sphere":
        r = float(g.radius)
        return scene.add_mesh("sphere", mesh_lib.unit_sphere), (r, r, r)
    raw = mesh_lib.fcl_mesh(g)
    if raw is None or len(raw[1]) == 0:
        return None
    key = f"{obj.meshPath}|{tuple(np.asarray(obj.meshScale).tolist())}"
    return scene.add_mesh(key, lambda: mesh_lib.decimate(raw)), (1.0, 1.0, 1.0)


def _joint_axis(joint: Any) -> np.ndarray | None:
    """Unit axis of a revolute or prismatic joint in its own frame (None for others)."""
    name = joint.shortname()
    if hasattr(joint, "axis"):
        return np.asarray(joint.axis, dtype=float)
    for letter, axis in (("X", (1.0, 0.0, 0.0)), ("Y", (0.0, 1.0, 0.0)), ("Z", (0.0, 0.0, 1.0))):
        if name.endswith(letter):
            return np.array(axis)
    return None


def _reach(pm: Any) -> float:
    total = sum(float(np.linalg.norm(pm.jointPlacements[j].translation)) for j in range(1, pm.njoints))
    return max(total, 0.1)


def _add_simple_links(scene: RobotScene, pm: Any, pin: Any, bodies: set[int]) -> None:
    """Rods, drums and blocks for the given bodies (−1: the base)."""
    r = 0.03 * _reach(pm)
    children: dict[int, list[np.ndarray]] = {j: [] for j in range(pm.njoints)}
    for j in range(1, pm.njoints):
        children[pm.parents[j]].append(np.array(pm.jointPlacements[j].translation))
    for f in pm.frames:
        if f.type in (pin.FrameType.BODY, pin.FrameType.FIXED_JOINT, pin.FrameType.OP_FRAME) and f.parentJoint >= 0:
            p = np.array(f.placement.translation)
            if np.linalg.norm(p) > 1e-9:
                children[f.parentJoint].append(p)
    if -1 in bodies:
        _rod(scene, -1, (0, 0, -0.6 * r), (0, 0, 0), 2.4 * r, BASE_COLOUR)
    for j in range(pm.njoints):
        body = j - 1
        if body not in bodies:
            continue
        ends = children[j] or ([2.0 * np.array(pm.inertias[j].lever)] if j > 0 else [])
        for end in ends:
            _rod(scene, body, (0, 0, 0), end, 0.7 * r, LINK_COLOUR)
        if j == 0:
            continue
        axis = _joint_axis(pm.joints[j])
        if axis is None:
            _ball(scene, body, (0, 0, 0), 1.2 * r, JOINT_COLOUR)
        elif pm.joints[j].shortname().startswith(("JointModelP", "JointModelPrismatic")):
            # a rod that slides back into the parent's, so the extension reads as telescopic
            back = float(np.linalg.norm(pm.jointPlacements[j].translation)) or 0.3 * _reach(pm)
            _rod(scene, body, -back * axis, (0, 0, 0), 0.45 * r, LINK_COLOUR)
            m = scene.add_mesh("box", mesh_lib.unit_box)
            block = _placement(_frame_to(axis), (0, 0, 0), (1.1 * r, 1.1 * r, 1.8 * r))
            scene.parts.append(Part(body, m, block, JOINT_COLOUR))
        else:
            _rod(scene, body, -1.3 * r * axis, 1.3 * r * axis, 1.15 * r, JOINT_COLOUR)


def _add_payloads(scene: RobotScene, model: Any, pm: Any) -> None:
    for pl in getattr(model, "payloads", ()):
        if not pm.existFrame(pl.link):
            continue
        frame = pm.frames[pm.getFrameId(pl.link)]
        centre = frame.placement.act(np.asarray(pl.com, dtype=float))
        radius = (3.0 * pl.mass / (4.0 * math.pi * PAYLOAD_DENSITY)) ** (1.0 / 3.0)
        _ball(scene, int(frame.parentJoint) - 1, centre, radius, PAYLOAD_COLOUR)
