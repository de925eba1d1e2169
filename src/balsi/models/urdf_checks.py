"""Checks of a URDF file before pinocchio reads it: every number a robot's dynamics uses.

pinocchio's URDF reader (urdfdom) logs some errors and carries on: a link whose
``<mass value="nan"/>`` does not parse loads with mass 0, and a negative or non-physical
inertia, or a ``<mimic>`` tag, is taken as written. These checks read the file first and
refuse, naming the link or joint and the value:

- every number of ``<origin>``, ``<axis>``, ``<mass>`` and ``<inertia>`` is a finite float;
- a link's ``<inertial>`` has a positive mass and an inertia whose principal moments satisfy
  the triangle inequalities (I₁ + I₂ ≥ I₃, so each is ≥ 0): the rigid body is physically
  consistent. The limits a point mass (zero inertia) and a thin rod (one zero moment) are
  allowed; an ``<inertial>`` of mass 0 is allowed only with zero inertia (a massless link, the
  same as a link without ``<inertial>``);
- a joint axis is not the zero vector;
- ``<mimic>`` joints are refused unless both the joint and the one it mimics are locked
  (``locked_joints``, at positions the relation allows): balsi would otherwise move the
  mimicking joint as an independent degree of freedom, a different robot from the file's;
- ``<dynamics damping=… friction=…>`` is the joint's viscous and Coulomb friction
  (:mod:`balsi.models.rigid_body_joints`): each is a finite number ≥ 0, and a non-zero one
  only on a joint that moves (not on a fixed joint; a locked joint's is left out with it).

Document type declarations (``<!DOCTYPE``, ``<!ENTITY``) are refused: a URDF never needs them,
and entity expansion is how an XML file grows without bound.
"""

from __future__ import annotations

import math
import os
import xml.etree.ElementTree as ET
from collections.abc import Mapping
from typing import Any

import numpy as np

from ..core.errors import InvalidArgumentError

__all__ = ["check_urdf", "check_inertia", "URDF_MAX_BYTES"]

#: The largest URDF file read (bytes); meshes live in other files, so real robots are far smaller.
URDF_MAX_BYTES = 64 * 1024 * 1024

# Relative tolerance of the triangle inequality: URDF exporters round to a few digits.
_TRIANGLE_RTOL = 1e-9


def _number(text: str | None, where: str, attr: str) -> float:
    if text is None:
        raise InvalidArgumentError(f"{where}: {attr} is missing; expected a finite number")
    try:
        value = float(text)
    except ValueError:
        raise InvalidArgumentError(f"{where}: {attr} expected a finite number, got {text!r}") from None
    if not math.isfinite(value):
        raise InvalidArgumentError(f"{where}: {attr} expected a finite number, got {text!r}")
    return value


def _triple(elem: ET.Element, attr: str, where: str, default: str) -> np.ndarray:
    text = elem.get(attr, default)
    parts = text.split()
    if len(parts) != 3:
        raise InvalidArgumentError(f"{where}: {attr} expected three numbers, got {text!r}")
    return np.array([_number(p, where, attr) for p in parts])


def _check_origin(parent: ET.Element, where: str) -> None:
    origin = parent.find("origin")
    if origin is not None:
        _triple(origin, "xyz", f"{where} <origin>", "0 0 0")
        _triple(origin, "rpy", f"{where} <origin>", "0 0 0")


def check_inertia(mass: float, inertia: Any, where: str) -> None:
    """Refuse a body whose mass and inertia no rigid body can have.

    Parameters
    ----------
    mass : float
        The body's mass (kg).
    inertia : array_like, shape (3, 3)
        Its rotational inertia about the centre of mass (kg m²).
    where : str
        Names the body in the message.

    Raises
    ------
    InvalidArgumentError
        If the mass is not finite and positive (mass 0 is allowed with zero inertia), or the
        principal moments break a triangle inequality (which also refuses negative ones).

    Examples
    --------
    >>> check_inertia(1.0, [[0.1, 0, 0], [0, 0.1, 0], [0, 0, 0.1]], "link a")
    >>> check_inertia(1.0, [[0.1, 0, 0], [0, 0.1, 0], [0, 0, 0.3]], "link a")
    Traceback (most recent call last):
    ...
    balsi.core.errors.InvalidArgumentError: link a: the inertia's principal moments [0.1, 0.1, 0.3] break ...
    """
    I = np.asarray(inertia, dtype=float)
    if not (math.isfinite(mass) and mass >= 0.0):
        raise InvalidArgumentError(f"{where}: mass expected a finite positive number (kg), got {mass!r}")
    if mass == 0.0:
        if np.any(I != 0.0):
            raise InvalidArgumentError(
                f"{where}: mass is 0 but the inertia is not; a massless link has zero inertia "
                "(or leave out <inertial>)"
            )
        return
    moments = np.linalg.eigvalsh(0.5 * (I + I.T))
    a, b, c = (float(m) for m in moments)
    tol = _TRIANGLE_RTOL * max(abs(a) + abs(b) + abs(c), 1e-300)
    shown = "[" + ", ".join(f"{m:.6g}" for m in (a, b, c)) + "]"
    if a < -tol:
        raise InvalidArgumentError(
            f"{where}: the inertia is not positive semidefinite: its principal moments are {shown}; "
            "no rigid body has a negative moment of inertia"
        )
    if a + b < c - tol:
        raise InvalidArgumentError(
            f"{where}: the inertia's principal moments {shown} break the triangle inequality "
            f"{a:.6g} + {b:.6g} ≥ {c:.6g}; no rigid body has them (is a moment mistyped, or given "
            "about another point?)"
        )


def _check_link(link: ET.Element) -> None:
    name = link.get("name", "?")
    inertial = link.find("inertial")
    if inertial is None:
        return
    where = f"link {name!r}"
    _check_origin(inertial, f"{where} <inertial>")
    mass_el = inertial.find("mass")
    if mass_el is None:
        raise InvalidArgumentError(f"{where}: <inertial> has no <mass value=…>")
    mass = _number(mass_el.get("value"), where, "mass")
    inertia_el = inertial.find("inertia")
    if inertia_el is None:
        raise InvalidArgumentError(f"{where}: <inertial> has no <inertia ixx=… iyy=… izz=… ixy=… ixz=… iyz=…>")
    v = {k: _number(inertia_el.get(k), where, f"inertia {k}") for k in ("ixx", "iyy", "izz", "ixy", "ixz", "iyz")}
    matrix = [[v["ixx"], v["ixy"], v["ixz"]], [v["ixy"], v["iyy"], v["iyz"]], [v["ixz"], v["iyz"], v["izz"]]]
    check_inertia(mass, matrix, where)


def _check_mimic(name: str, mimic: ET.Element, locked: Mapping[str, float]) -> None:
    """A mimic joint is accepted only locked together with its leader, at consistent positions."""
    where = f"joint {name!r}"
    leader = mimic.get("joint", "?")
    multiplier = _number(mimic.get("multiplier", "1"), where, "mimic multiplier")
    offset = _number(mimic.get("offset", "0"), where, "mimic offset")
    if name not in locked or leader not in locked:
        raise InvalidArgumentError(
            f"{where}: mimics joint {leader!r} (<mimic>); balsi does not support mimic joints: it would move "
            "this joint independently, a different robot. Lock both joints, e.g. "
            f"locked_joints={{{leader!r}: 0.0, {name!r}: {offset!r}}}, or make the mimicking joint fixed"
        )
    expected = multiplier * float(locked[leader]) + offset
    if abs(float(locked[name]) - expected) > 1e-9 * max(1.0, abs(expected)):
        raise InvalidArgumentError(
            f"locked_joints: {name!r} mimics {leader!r} ({multiplier:g}·q + {offset:g}), so it is locked at "
            f"{expected!r} when {leader!r} is locked at {locked[leader]!r}; got {locked[name]!r}"
        )


def _check_dynamics(joint: ET.Element, where: str) -> None:
    """``<dynamics damping friction>``: finite and ≥ 0, and zero on a joint that does not move."""
    dynamics = joint.find("dynamics")
    if dynamics is None:
        return
    for attr in ("damping", "friction"):
        if attr not in dynamics.attrib:
            continue
        text = dynamics.get(attr)
        value = _number(text, where, f"<dynamics> {attr}")
        if value < 0.0:
            raise InvalidArgumentError(f"{where}: <dynamics> {attr} expected a finite number >= 0, got {text!r}")
        if value != 0.0 and joint.get("type") == "fixed":
            raise InvalidArgumentError(
                f"{where}: <dynamics> {attr}={text!r} on a fixed joint; a joint that does not move has no "
                "friction (remove it, or make the joint revolute, continuous or prismatic)"
            )


def _check_joint(joint: ET.Element, locked: Mapping[str, float]) -> None:
    """Check one joint."""
    name = joint.get("name", "?")
    where = f"joint {name!r}"
    _check_origin(joint, where)
    mimic = joint.find("mimic")
    if mimic is not None:
        _check_mimic(name, mimic, locked)
    axis = joint.find("axis")
    if axis is not None and joint.get("type") in ("revolute", "continuous", "prismatic"):
        if not np.any(_triple(axis, "xyz", f"{where} <axis>", "1 0 0") != 0.0):
            raise InvalidArgumentError(f"{where} <axis>: xyz expected a non-zero direction, got {axis.get('xyz')!r}")
    if name not in locked:  # a locked joint is removed with its friction
        _check_dynamics(joint, where)


def check_urdf(path: str | os.PathLike[str], locked: Mapping[str, float] | None = None) -> None:
    """Read a URDF and refuse what pinocchio would load wrongly or not at all.

    Parameters
    ----------
    path : path-like
        The URDF file.
    locked : mapping of str to float, optional
        The joints that will be locked, and where: a mimic joint is accepted only when it and
        the joint it mimics are both locked, at positions the mimic relation allows.

    Raises
    ------
    InvalidArgumentError
        Naming the link or joint and the value (see the module's docstring for the rules).

    Examples
    --------
    >>> from balsi.models import robots
    >>> check_urdf(robots.robot_path("two_link_planar"))
    """
    path = os.fspath(path)
    size = os.path.getsize(path)
    if size > URDF_MAX_BYTES:
        raise InvalidArgumentError(f"path: {path!r} holds {size} bytes; a URDF is expected below {URDF_MAX_BYTES}")
    with open(path, "rb") as fh:
        data = fh.read()
    if b"<!DOCTYPE" in data or b"<!ENTITY" in data:
        raise InvalidArgumentError(f"path: {path!r} has a document type declaration (<!DOCTYPE/<!ENTITY); "
                                   "a URDF needs none, and balsi does not expand entities")
    try:
        root = ET.fromstring(data)
    except ET.ParseError as exc:
        raise InvalidArgumentError(f"path: {path!r} is not a valid URDF: {exc}") from None
    if root.tag != "robot":
        raise InvalidArgumentError(f"path: {path!r} is not a URDF: its root element is <{root.tag}>, not <robot>")
    for link in root.findall("link"):
        _check_link(link)
    for joint in root.findall("joint"):
        _check_joint(joint, {} if locked is None else locked)
