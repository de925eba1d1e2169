"""Ready-made robots: URDF files shipped with balsi, and example-robot-data's when installed.

- ``two_link_planar``: the source paper's planar arm (joints about z; load with
  ``gravity=(0, 9.81, 0)`` for the paper's eq. (45), ``(0, -9.81, 0)`` for the usual picture);
- ``three_link_spatial``: a revolute–revolute–prismatic spatial arm;
- ``ur5_like``: six revolute joints with a UR5's geometry and masses, a ``tool0`` flange frame;
- ``ur5``, ``panda``: the URDFs of the ``example-robot-data`` package (PyPI), if installed.
"""

from __future__ import annotations

import importlib.metadata
import os
from collections.abc import Mapping
from pathlib import Path
from typing import Any

from ...core.errors import InvalidArgumentError, MissingDependencyError

__all__ = ["robot_path", "available_robots", "load_robot"]

_HERE = Path(__file__).resolve().parent
_SHIPPED = {
    "two_link_planar": "two_link_planar.urdf",
    "three_link_spatial": "three_link_spatial.urdf",
    "ur5_like": "ur5_like.urdf",
}
_EXAMPLE_ROBOT_DATA = {
    "ur5": "ur_description/urdf/ur5_robot.urdf",
    "panda": "panda_description/urdf/panda.urdf",
}
# Joints load_robot locks unless told otherwise: the Panda's gripper fingers mimic each other,
# and balsi takes mimic joints only locked (see balsi.models.urdf_checks).
_DEFAULT_LOCKS: dict[str, dict[str, float]] = {
    "panda": {"panda_finger_joint1": 0.0, "panda_finger_joint2": 0.0},
}


def _example_robot_data(relative: str) -> Path:
    try:
        dist = importlib.metadata.distribution("example-robot-data")
    except importlib.metadata.PackageNotFoundError as exc:
        raise MissingDependencyError(
            "this robot comes from the example-robot-data package: pip install example-robot-data"
        ) from exc
    path = Path(str(dist.locate_file(f"cmeel.prefix/share/example-robot-data/robots/{relative}")))
    if not path.is_file():
        raise MissingDependencyError(f"example-robot-data is installed but has no {relative}")
    return path


def available_robots() -> tuple[str, ...]:
    """Names :func:`robot_path` accepts (example-robot-data's only when installed).

    Examples
    --------
    >>> available_robots()[:3]
    ('two_link_planar', 'three_link_spatial', 'ur5_like')
    """
    names = list(_SHIPPED)
    try:
        importlib.metadata.distribution("example-robot-data")
        names += list(_EXAMPLE_ROBOT_DATA)
    except importlib.metadata.PackageNotFoundError:
        pass
    return tuple(names)


def robot_path(name: str) -> Path:
    """The URDF file of a ready-made robot.

    Parameters
    ----------
    name : str
        One of ``two_link_planar``, ``three_link_spatial``, ``ur5_like``, ``ur5``, ``panda``.

    Returns
    -------
    pathlib.Path

    Raises
    ------
    InvalidArgumentError
        For an unknown name.
    MissingDependencyError
        For ``ur5`` or ``panda`` without example-robot-data.

    Examples
    --------
    >>> robot_path("ur5_like").name
    'ur5_like.urdf'
    """
    if name in _SHIPPED:
        return _HERE / _SHIPPED[name]
    if name in _EXAMPLE_ROBOT_DATA:
        return _example_robot_data(_EXAMPLE_ROBOT_DATA[name])
    raise InvalidArgumentError(
        f"name: no robot {name!r}; expected one of {list(_SHIPPED) + list(_EXAMPLE_ROBOT_DATA)}"
    )


def load_robot(name: str, **kwargs: Any) -> Any:
    """``RigidBodyModel.from_urdf(robot_path(name), **kwargs)``.

    The Panda's gripper fingers (mimic joints) are locked at 0 unless ``locked_joints``
    names them itself; the joints it names are locked besides.

    Parameters
    ----------
    name : str
        As for :func:`robot_path`.
    **kwargs
        Keywords of :meth:`RigidBodyModel.from_urdf` (``gravity``, ``locked_joints``, ``friction``, ...).

    Examples
    --------
    >>> load_robot("three_link_spatial").joint_names
    ('waist', 'shoulder', 'extension')
    """
    from ..rigid_body import RigidBodyModel

    path = os.fspath(robot_path(name))
    if name in _DEFAULT_LOCKS:
        given = kwargs.get("locked_joints", ())
        if isinstance(given, str):
            given = [given]
        given = dict(given) if isinstance(given, Mapping) else dict.fromkeys(given, 0.0)
        kwargs["locked_joints"] = {**_DEFAULT_LOCKS[name], **given}
    return RigidBodyModel.from_urdf(path, **kwargs)
