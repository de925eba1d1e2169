"""Joint friction and armature of a :class:`~balsi.models.RigidBodyModel`: the joint terms.

Per moving joint j, up to three standard parameters, each linear in its coefficient:

- armature ``{joint}.ia``: the rotor inertia reflected through the gearbox, added to M_jj;
- viscous friction ``{joint}.fv``: the torque fv_j q̇_j;
- Coulomb friction ``{joint}.fc``: the torque fc_j s(q̇_j), s(v) = tanh(v / v_c) a regularised
  sign.

So the plant is (M + I_a) q̈ + C q̇ + G + F_v q̇ + F_c s(q̇) = τ, and its momentum form
d/dt((M + I_a) q̇) = τ + (Cᵀq̇ − G) − F_v q̇ − F_c s(q̇): the armature adds the column
e_j q̇_j to Y_M, the friction terms the columns −e_j q̇_j and −e_j s(q̇_j) to Y_CG.

A term is part of the model when it is declared: a non-zero ``<dynamics damping>`` (viscous) or
``friction`` (Coulomb) in the URDF, a non-zero ``model.damping``, ``model.friction`` or
``model.armature`` of a pinocchio model, or an entry of the ``friction=`` and ``armature=``
mappings (which override the others, and declare a term even at zero so that it can be
estimated). Undeclared terms are absent, so a robot without friction keeps its parameters.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from ..core.errors import InvalidArgumentError

__all__ = ["JointTerms", "JOINT_KINDS", "FRICTION_KEYS", "COULOMB_VELOCITY", "regularised_sign"]

#: Default v_c of the regularised sign (rad/s or m/s).
COULOMB_VELOCITY = 0.01

#: The joint terms in their order within a joint: armature, viscous, Coulomb.
JOINT_KINDS = ("ia", "fv", "fc")
#: The keys of one joint's ``friction=`` entry, and the term each sets.
FRICTION_KEYS = {"viscous": "fv", "coulomb": "fc"}
# Units of each term on a revolute and on a prismatic joint.
_UNITS = {
    "ia": ("kg*m^2", "kg"),
    "fv": ("N*m*s/rad", "N*s/m"),
    "fc": ("N*m", "N"),
}


def regularised_sign(v: Any, velocity: float) -> Any:
    """s(v) = tanh(v / v_c), the Coulomb term's regularised sign.

    Examples
    --------
    >>> float(regularised_sign(1.0, 0.01))
    1.0
    """
    return np.tanh(np.asarray(v, dtype=float) / velocity)


def _coefficient(value: Any, where: str) -> float:
    try:
        out = float(value)
    except (TypeError, ValueError):
        raise InvalidArgumentError(f"{where}: expected a finite number >= 0, got {value!r}") from None
    if not (math.isfinite(out) and out >= 0.0):
        raise InvalidArgumentError(f"{where}: expected a finite number >= 0, got {value!r}")
    return out


def _joint_index(name: Any, joints: Sequence[str], fixed: Sequence[str], where: str) -> int:
    if name in joints:
        return list(joints).index(name)
    if name in fixed:
        raise InvalidArgumentError(
            f"{where}: joint {name!r} does not move (it is fixed or locked), so it has no friction or "
            f"armature; the moving joints are {list(joints)}"
        )
    raise InvalidArgumentError(f"{where}: expected a joint name, got {name!r}; the moving joints are {list(joints)}")


@dataclass(frozen=True)
class JointTerms:
    """The declared joint terms of a robot and their true values.

    Attributes
    ----------
    joint_names : tuple of str
        The robot's moving joints, in coordinate order.
    terms : tuple of (int, str)
        (joint index, kind) of each declared term, in joint order and, within a joint, in
        :data:`JOINT_KINDS` order.
    values : tuple of float
        The true coefficient of each term.
    prismatic : tuple of bool
        Which joints slide (units in N and kg instead of N·m and kg m²).
    velocity : float
        v_c of the Coulomb terms' regularised sign (rad/s or m/s).

    Examples
    --------
    >>> jt = JointTerms.declare(("j1", "j2"), (False, False), friction={"j2": {"viscous": 0.5}}, velocity=0.01)
    >>> jt.names, jt.values
    (('j2.fv',), (0.5,))
    """

    joint_names: tuple[str, ...]
    terms: tuple[tuple[int, str], ...]
    values: tuple[float, ...]
    prismatic: tuple[bool, ...]
    velocity: float

    @classmethod
    def declare(
        cls,
        joint_names: Sequence[str],
        prismatic: Sequence[bool],
        *,
        friction: Mapping[str, Mapping[str, Any]] | None = None,
        armature: Mapping[str, Any] | None = None,
        defaults: Mapping[tuple[str, str], float] | None = None,
        fixed: Sequence[str] = (),
        velocity: float,
    ) -> JointTerms:
        """Collect the declared terms: ``defaults`` (non-zero ones) overridden by the mappings.

        Parameters
        ----------
        joint_names, prismatic
            The moving joints and which slide.
        friction : mapping, optional
            ``{joint: {"viscous": fv, "coulomb": fc}}`` (either key may be left out).
        armature : mapping, optional
            ``{joint: ia}``.
        defaults : mapping, optional
            ``{(joint, kind): value}`` read from the robot's description; zeros are not declared.
        fixed : sequence of str
            Joints that exist but do not move (named in the errors).
        velocity : float
            v_c > 0 of the regularised sign.

        Raises
        ------
        InvalidArgumentError
            For an unknown or fixed joint, an unknown friction key, or a coefficient that is
            negative or not finite.
        """
        joints = tuple(joint_names)
        if not (isinstance(velocity, (int, float)) and math.isfinite(velocity) and velocity > 0.0):
            raise InvalidArgumentError(f"coulomb_velocity: expected a finite number > 0 (rad/s), got {velocity!r}")
        table: dict[tuple[int, str], float] = {}
        for (name, kind), value in dict(defaults or {}).items():
            where = f"{name}.{kind}"
            v = _coefficient(value, where)
            if v != 0.0:
                table[(_joint_index(name, joints, fixed, where), kind)] = v
        if friction is not None and not isinstance(friction, Mapping):
            raise InvalidArgumentError(f"friction: expected a mapping of joint names to tables, got {friction!r}")
        for name, entry in dict(friction or {}).items():
            where = f"friction.{name}"
            i = _joint_index(name, joints, fixed, "friction")
            if not isinstance(entry, Mapping) or not entry:
                raise InvalidArgumentError(
                    f"{where}: expected a table {{viscous = …, coulomb = …}}, got {entry!r}"
                )
            for key, value in entry.items():
                if key not in FRICTION_KEYS:
                    raise InvalidArgumentError(f"{where}: expected the keys viscous and coulomb, got {key!r}")
                table[(i, FRICTION_KEYS[key])] = _coefficient(value, f"{where}.{key}")
        if armature is not None and not isinstance(armature, Mapping):
            raise InvalidArgumentError(f"armature: expected a mapping of joint names to numbers, got {armature!r}")
        for name, value in dict(armature or {}).items():
            table[(_joint_index(name, joints, fixed, "armature"), "ia")] = _coefficient(value, f"armature.{name}")
        order = sorted(table, key=lambda t: (t[0], JOINT_KINDS.index(t[1])))
        return cls(joints, tuple(order), tuple(table[t] for t in order), tuple(map(bool, prismatic)), float(velocity))

    # -- names -------------------------------------------------------------------------

    @property
    def size(self) -> int:
        """The number of declared terms."""
        return len(self.terms)

    @property
    def names(self) -> tuple[str, ...]:
        """Standard parameter names, ``"{joint}.{kind}"``."""
        return tuple(f"{self.joint_names[i]}.{k}" for i, k in self.terms)

    @property
    def units(self) -> tuple[str, ...]:
        """The unit of each term."""
        return tuple(_UNITS[k][int(self.prismatic[i])] for i, k in self.terms)

    def of_joint(self, name: str) -> list[int]:
        """Positions (within the terms) of one joint's terms."""
        i = self.joint_names.index(name)
        return [k for k, (j, _) in enumerate(self.terms) if j == i]

    def mapping(self) -> tuple[dict[str, dict[str, float]], dict[str, float]]:
        """The terms as ``(friction, armature)`` mappings, the keywords that rebuild them."""
        friction: dict[str, dict[str, float]] = {}
        armature: dict[str, float] = {}
        keys = {v: k for k, v in FRICTION_KEYS.items()}
        for (i, kind), value in zip(self.terms, self.values):
            if kind == "ia":
                armature[self.joint_names[i]] = value
            else:
                friction.setdefault(self.joint_names[i], {})[keys[kind]] = value
        return friction, armature

    def vectors(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Per joint (ia, fv, fc) at the true values, zero where undeclared (pinocchio's fields)."""
        out = {k: np.zeros(len(self.joint_names)) for k in JOINT_KINDS}
        for (i, kind), value in zip(self.terms, self.values):
            out[kind][i] = value
        return out["ia"], out["fv"], out["fc"]

    # -- regressors ------------------------------------------------------------------------

    def regressor(self, acceleration: np.ndarray | None, velocity: np.ndarray | None) -> np.ndarray:
        """The terms' columns of ia a + fv v + fc s(v): shape (n_dof, size).

        ``acceleration`` (a, for the armature) and ``velocity`` (v, for the friction) may be None
        for zero. Y_M(q, q̇) takes (q̇, None), −Y_CG takes (None, q̇), the inverse-dynamics
        regressor (q̈, q̇).
        """
        out = np.zeros((len(self.joint_names), len(self.terms)))
        s = None if velocity is None else regularised_sign(velocity, self.velocity)
        for col, (i, kind) in enumerate(self.terms):
            if kind == "ia":
                out[i, col] = 0.0 if acceleration is None else acceleration[i]
            elif velocity is not None and s is not None:
                out[i, col] = velocity[i] if kind == "fv" else s[i]
        return out
