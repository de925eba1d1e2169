"""``balsi robot describe URDF``: a robot's joints, links, frames and parameter names.

A scenario names a URDF robot's parameters (``identifier.unknown``, ``theta_hat0``,
``plant.theta_true``) by the names :class:`~balsi.models.RigidBodyModel` gives them; this
command prints them, with what each base parameter combines, so nobody has to read Python
to learn them. The joints and links are the URDF's own declarations (read after the same
checks as a load); the parameters are the model's.
"""

from __future__ import annotations

import argparse
import json
import math
import xml.etree.ElementTree as ET
from pathlib import Path
from typing import Any

from ..core.errors import InvalidArgumentError
from .options import floats, input_file

__all__ = ["register", "run_describe", "describe_robot", "format_robot"]


def register(sub: Any) -> None:
    """Add the ``robot`` sub-command with ``describe``.

    Examples
    --------
    >>> p = argparse.ArgumentParser()
    >>> register(p.add_subparsers(dest="command"))
    >>> p.parse_args(["robot", "describe", "arm.urdf", "--json"]).json
    True
    """
    robot = sub.add_parser("robot", help="describe a URDF robot: joints, links, frames, parameter names",
                           description="Inspect a URDF robot as balsi models it (balsi.models.RigidBodyModel).")
    actions = robot.add_subparsers(dest="robot_command", metavar="ACTION")
    actions.required = True
    d = actions.add_parser(
        "describe",
        help="print the joints (type, axis, limits, dynamics), links (mass), frames and the standard and base "
        "parameter names",
        description="Load a URDF file as balsi.models.RigidBodyModel and print its joints (type, parent and child, "
        "axis, limits, <dynamics> damping and friction), its links with their masses, its frames (payloads attach "
        "to a link or frame), its standard parameters (ten per body: m, mx, my, mz, Ixx, Ixy, Iyy, Ixz, Iyz, Izz, "
        "then the joint terms: {joint}.fv viscous, .fc Coulomb friction, .ia armature) and its base parameters, "
        "the identifiable combinations a scenario names in identifier.unknown and identifier.theta_hat0.",
    )
    d.add_argument("urdf", type=_urdf, help="the .urdf file, or builtin:NAME for a robot balsi ships or finds "
                   "(two_link_planar, three_link_spatial, ur5_like, ur5, panda), as in a scenario")
    d.add_argument("--gravity", type=floats, default=None, metavar="GX,GY,GZ",
                   help="gravity in the base frame [m/s^2] (default: the loader's 0,0,-9.81); which parameters "
                   "are identifiable depends on it (write --gravity=0,-9.81,0 when the first is negative)")
    d.add_argument("--json", action="store_true", help="print the description as JSON (for scripts)")
    d.set_defaults(func=run_describe)


def _floats(text: str | None, default: list[float]) -> list[float]:
    return [float(v) for v in text.split()] if text else default


def _attributes(el: ET.Element, keys: tuple[str, ...]) -> dict[str, float]:
    return {k: float(text) for k in keys if (text := el.get(k)) is not None}


def _joint(el: ET.Element) -> dict[str, Any]:
    limit, dynamics, axis = el.find("limit"), el.find("dynamics"), el.find("axis")
    lim = None if limit is None else _attributes(limit, ("lower", "upper", "effort", "velocity"))
    dyn = None if dynamics is None else _attributes(dynamics, ("damping", "friction"))
    parent, child = el.find("parent"), el.find("child")
    return {"name": el.get("name"), "type": el.get("type"),
            "parent": None if parent is None else parent.get("link"),
            "child": None if child is None else child.get("link"),
            "axis": None if el.get("type") == "fixed" else _floats(None if axis is None else axis.get("xyz"),
                                                                 [1.0, 0.0, 0.0]),  # URDF's default axis
            "limits": lim, "dynamics": dyn}


def _link(el: ET.Element) -> dict[str, Any]:
    mass = el.find("inertial/mass")
    return {"name": el.get("name"), "mass": None if mass is None else float(mass.get("value", "nan"))}


def describe_robot(path: str | Path, gravity: list[float] | None = None) -> dict[str, Any]:
    """A URDF robot's declarations and balsi's names for its parameters, as plain data.

    Parameters
    ----------
    path : path-like
        The URDF file.
    gravity : list of 3 floats, optional
        Gravity in the base frame (default: :meth:`RigidBodyModel.from_urdf`'s).

    Returns
    -------
    dict
        ``robot`` (its name), ``path``, ``gravity``, ``joints`` (every URDF joint: ``name``,
        ``type``, ``parent``, ``child``, ``axis``, ``limits``, ``dynamics``, ``moves``: whether
        it is a coordinate of the model), ``links`` (``name``, ``mass``), ``frames`` (``name``,
        ``type``, ``joint``: the joint it moves with), ``standard_parameters`` (names),
        ``joint_terms`` (the standard parameters that are a joint's friction or armature) and
        ``base_parameters`` (``name``, ``unit``, ``combines``: the combination of standard
        parameters it stands for).

    Raises
    ------
    InvalidArgumentError
        A missing or malformed URDF (as :meth:`RigidBodyModel.from_urdf`), or a bad gravity.

    Examples
    --------
    >>> from balsi.models.robots import robot_path
    >>> d = describe_robot(robot_path("two_link_planar"), gravity=[0.0, 9.81, 0.0])
    >>> [j["name"] for j in d["joints"] if j["moves"]], d["base_parameters"][0]["name"]
    (['joint1', 'joint2'], 'link1_mx')
    """
    from ..models import RigidBodyModel

    kwargs: dict[str, Any] = {}
    if gravity is not None:
        try:
            gravity = [float(g) for g in gravity]
        except (TypeError, ValueError):
            raise InvalidArgumentError(f"--gravity: expected 3 numbers gx,gy,gz, got {gravity!r}") from None
        if len(gravity) != 3:
            raise InvalidArgumentError(f"--gravity: expected 3 numbers gx,gy,gz, got {len(gravity)}")
        if not all(math.isfinite(g) for g in gravity):
            raise InvalidArgumentError(f"--gravity: expected 3 finite numbers gx,gy,gz, got "
                                       f"{','.join(repr(float(g)) for g in gravity)}")
        kwargs["gravity"] = tuple(gravity)
    model = RigidBodyModel.from_urdf(path, **kwargs)  # the file's checks first, then pinocchio's reading
    root = ET.parse(path).getroot()
    pin_model = model.pinocchio_model
    frames = [{"name": f.name, "type": str(f.type).rpartition(".")[2],
               "joint": str(pin_model.names[f.parentJoint]) if f.parentJoint > 0 else None}
              for f in pin_model.frames if f.name != "universe"]
    combos = model.describe_base()
    std = list(model.standard_parameter_names)
    bodies = set(model.body_names)
    return {
        "robot": root.get("name"),
        "path": str(path),
        "gravity": [float(g) for g in model.gravity_vector],
        "joints": [{**_joint(j), "moves": j.get("name") in model.joint_names} for j in root.iter("joint")],
        "links": [_link(el) for el in root.iter("link")],
        "frames": frames,
        "standard_parameters": std,
        "joint_terms": [s for s in std if s.rpartition(".")[0] not in bodies],
        "base_parameters": [{"name": n, "unit": model.parameter_units.get(n), "combines": combos[n]}
                            for n in model.parameter_names],
    }


def _table(rows: list[list[str]]) -> list[str]:
    widths = [max(len(r[k]) for r in rows) for k in range(len(rows[0]))]
    return ["  " + "  ".join(c.ljust(w) for c, w in zip(r, widths)).rstrip() for r in rows]


def _g(x: float | None) -> str:
    return "-" if x is None else f"{x:g}"


def format_robot(d: dict[str, Any]) -> str:
    """The text ``balsi robot describe`` prints for :func:`describe_robot`'s result.

    Examples
    --------
    >>> from balsi.models.robots import robot_path
    >>> print(format_robot(describe_robot(robot_path("two_link_planar"))).splitlines()[0])  # doctest: +ELLIPSIS
    robot two_link_planar (.../two_link_planar.urdf): 2 moving joints, gravity [0, 0, -9.81] m/s^2
    """
    moving = sum(j["moves"] for j in d["joints"])
    lines = [f"robot {d['robot']} ({d['path']}): {moving} moving joint{'s' if moving != 1 else ''}, "
             f"gravity [{', '.join(_g(g) for g in d['gravity'])}] m/s^2", "joints:"]
    rows = [["name", "type", "parent -> child", "axis", "lower", "upper", "effort", "velocity", "damping",
             "friction"]]
    for j in d["joints"]:
        lim, dyn = j["limits"] or {}, j["dynamics"] or {}
        rows.append([j["name"], j["type"],
                     f"{j['parent']} -> {j['child']}", "-" if j["axis"] is None else " ".join(_g(a) for a in j["axis"]),
                     *(_g(lim.get(k)) for k in ("lower", "upper", "effort", "velocity")),
                     *(_g(dyn.get(k)) for k in ("damping", "friction"))])
    lines += _table(rows)
    lines.append("links: " + ", ".join(f"{el['name']} ({_g(el['mass'])} kg)" for el in d["links"]))
    lines.append("frames: " + ", ".join(f"{f['name']} ({f['type'].lower()}, on {f['joint'] or 'the base'})"
                                         for f in d["frames"]))
    std = d["standard_parameters"]
    lines.append(f"standard parameters ({len(std)}): {', '.join(std)}")
    lines.append(f"joint terms (friction, armature): {', '.join(d['joint_terms']) or 'none'}")
    base = d["base_parameters"]
    lines.append(f"base parameters ({len(base)}; the names identifier.unknown and identifier.theta_hat0 take):")
    lines += _table([[b["name"], f"[{b['unit'] or '?'}]", "= " + b["combines"]] for b in base])
    return "\n".join(lines)


def _urdf(text: str) -> Path:
    """argparse type of URDF: a path, or ``builtin:NAME`` as a scenario's ``urdf`` key takes it."""
    from ..scenario.spec import BUILTIN_PREFIX

    if not text.startswith(BUILTIN_PREFIX):
        return input_file(text)
    from ..models.robots import robot_path

    try:
        return robot_path(text[len(BUILTIN_PREFIX):])
    except InvalidArgumentError as exc:
        raise argparse.ArgumentTypeError(str(exc).removeprefix("name: ")) from exc


def run_describe(args: argparse.Namespace) -> int:
    """Execute ``balsi robot describe``.

    Examples
    --------
    >>> from balsi.cli import main
    >>> main(["robot", "describe", "arm.urdf"])  # doctest: +SKIP
    robot arm (arm.urdf): 2 moving joints, gravity [0, 0, -9.81] m/s^2
    ...
    0
    """
    description = describe_robot(args.urdf, args.gravity)
    print(json.dumps(description, indent=2) if args.json else format_robot(description))
    return 0
