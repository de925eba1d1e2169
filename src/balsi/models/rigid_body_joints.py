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

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from ..core.errors import InvalidArgumentError
from .friction import COULOMB_VELOCITY, FRICTION_KEYS, TERM_KINDS, coulomb_sign, friction_terms

__all__ = ["JointTerms", "WHERE"]

#: How errors in the friction and armature keywords name their owner.
WHERE = "RigidBodyModel"
# Units of each term on a revolute and on a prismatic joint.
_UNITS = {
    "ia": ("kg*m^2", "kg"),
    "fv": ("N*m*s/rad", "N*s/m"),
    "fc": ("N*m", "N"),
}


def _check_moving(table: Any, label: str, joints: Sequence[str], fixed: Sequence[str]) -> None:
    """A joint that exists but does not move gets its own message (the shared check says unknown)."""
    if isinstance(table, Mapping):
        for name in table:
            if name in fixed and name not in joints:
                raise InvalidArgumentError(
                    f"{label}: joint {name!r} does not move (it is fixed or locked), so it has no friction or "
                    f"armature; the moving joints are {', '.join(joints)}"
                )


@dataclass(frozen=True)
class JointTerms:
    """The declared joint terms of a robot and their true values.

    Parameters
    ----------
    joint_names : tuple of str
        The robot's moving joints, in coordinate order.
    terms : tuple of (int, str)
        (joint index, kind) of each declared term: the armatures, then the viscous, then the
        Coulomb terms, each in joint order (as every model's friction terms,
        :mod:`balsi.models.friction`).
    values : tuple of float
        The true coefficient of each term.
    prismatic : tuple of bool
        Which joints slide (units in N and kg instead of N·m and kg m²).
    velocity : float
        v_c of the Coulomb terms' regularised sign (rad/s or m/s).

    Examples
    --------
    >>> jt = JointTerms.declare(("j1", "j2"), (False, False), friction={"j2": {"viscous": 0.5}})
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
        velocity: Any = COULOMB_VELOCITY,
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
            ``{(joint, kind): value}`` from the robot's description (URDF, pinocchio's fields);
            zeros declare nothing.
        fixed : sequence of str
            Joints that exist but do not move (named in the errors).
        velocity : float
            v_c > 0 of the regularised sign.

        Raises
        ------
        InvalidArgumentError
            For an unknown or fixed joint, an unknown friction key, or a coefficient that is
            negative or not finite (:func:`balsi.models.friction.friction_terms`).
        """
        joints = tuple(joint_names)
        _check_moving(friction, f"{WHERE}.friction", joints, fixed)
        _check_moving(armature, f"{WHERE}.armature", joints, fixed)
        given = friction_terms(joints, friction, armature, WHERE, velocity)
        table = {(t.joint, t.kind): t.value for t in given.terms}
        for (name, kind), value in dict(defaults or {}).items():
            i = joints.index(name)
            if value != 0.0 and (i, kind) not in table:
                table[(i, kind)] = float(value)
        order = sorted(table, key=lambda t: (TERM_KINDS.index(t[1]), t[0]))
        return cls(joints, tuple(order), tuple(table[t] for t in order), tuple(map(bool, prismatic)),
                   given.coulomb_velocity)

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
        out = {k: np.zeros(len(self.joint_names)) for k in TERM_KINDS}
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
        for col, (i, kind) in enumerate(self.terms):
            if kind == "ia":
                out[i, col] = 0.0 if acceleration is None else acceleration[i]
            elif velocity is not None:
                v = float(velocity[i])
                out[i, col] = v if kind == "fv" else coulomb_sign(v, self.velocity)
        return out
