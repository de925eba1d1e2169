"""Joint friction and rotor inertia (armature) as terms of an Euler–Lagrange model.

Per joint j, with the rate q̇_j: viscous friction f_v,j q̇_j, Coulomb friction f_c,j s(q̇_j) and
an armature i_a,j (rotor inertia reflected through the gearbox) on M's diagonal:

    (M(q) + I_a) q̈ + C(q, q̇) q̇ + G(q) + F_v q̇ + F_c s(q̇) = τ,

with s(v) = tanh(v / v_c) (:mod:`balsi.models.friction_equations`, one function for the plant,
the identifier and the controller). Every term is linear in its coefficient, so the momentum
form keeps its shape: d/dt((M + I_a) q̇) = τ + Cᵀq̇ − G − F_v q̇ − F_c s(q̇). An armature adds the
column q̇_j (row j) to Y_M; a viscous and a Coulomb term add −q̇_j and −s(q̇_j) (row j) to Y_CG.

The parameters are named ``{joint}_ia``, ``{joint}_fv`` and ``{joint}_fc`` and come after the
model's own in θ: the armatures, then the viscous, then the Coulomb terms, each in joint
order, only those the model was given. A term that cannot be told apart from the model's own
parameters (the first joint's armature of a planar arm only ever appears with the inertia
about that joint) is regrouped onto them by the numerical base-parameter reduction
(:func:`balsi.models.base_parameters.reduce_columns`): it then has no entry of its own and the
parameter it joins keeps its name (``a1`` stands for ``a1 + joint1_ia``). For instance:

>>> terms = friction_terms(("joint1", "joint2"), {"joint2": {"viscous": 0.3}}, {"joint1": 0.01}, "arm")
>>> terms.names
('joint1_ia', 'joint2_fv')
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from ..core.errors import InvalidArgumentError
from .base_parameters import format_combination, reduce_columns
from .friction_equations import joint_friction

__all__ = [
    "JointTable", "COULOMB_VELOCITY", "TERM_KINDS", "FRICTION_KEYS", "JointTerm", "FrictionTerms", "FrictionLayout",
    "friction_terms", "regroup", "check_coulomb_velocity",
]

#: Default v_c of s(v) = tanh(v / v_c), in rad/s (m/s for a prismatic joint): the one home of
#: the default (see docs/method.md for the bound on |sign(v) − s(v)| and the solver's cost).
COULOMB_VELOCITY = 1e-2
#: The kinds of term, in θ's order: armature, viscous, Coulomb.
TERM_KINDS = ("ia", "fv", "fc")
#: The keys of a joint's ``friction`` entry and the kinds they set.
FRICTION_KEYS = {"viscous": "fv", "coulomb": "fc"}
_UNITS = {  # (revolute, prismatic)
    "ia": ("kg*m^2", "kg"), "fv": ("N*m*s/rad", "N*s/m"), "fc": ("N*m", "N"),
}


class JointTable(Mapping[str, Any]):
    """An immutable, hashable copy of a friction or armature setting (tables nested as such).

    A model keeps its settings in this form, so a frozen model stays hashable and a caller's
    later change to the dictionary it passed does not reach the model.

    Examples
    --------
    >>> t = JointTable({"joint1": {"viscous": 0.3}})
    >>> t["joint1"]["viscous"], t == {"joint1": {"viscous": 0.3}}, hash(t) == hash(JointTable(t))
    (0.3, True, True)
    """

    def __init__(self, data: Mapping[str, Any]) -> None:
        self._data = {k: JointTable(v) if isinstance(v, Mapping) else v for k, v in data.items()}

    def __getitem__(self, key: str) -> Any:
        return self._data[key]

    def __iter__(self) -> Any:
        return iter(self._data)

    def __len__(self) -> int:
        return len(self._data)

    def __hash__(self) -> int:
        return hash(tuple(sorted(self._data.items())))

    def __eq__(self, other: object) -> bool:
        return isinstance(other, Mapping) and dict(self.items()) == dict(other.items())

    def __repr__(self) -> str:
        return repr({k: dict(v) if isinstance(v, JointTable) else v for k, v in self._data.items()})


@dataclass(frozen=True)
class JointTerm:
    """One friction or armature term.

    Parameters
    ----------
    kind : {"ia", "fv", "fc"}
        Armature, viscous or Coulomb.
    joint : int
        The joint's position in q.
    name : str
        The parameter's name, ``{joint name}_{kind}``.
    value : float
        Its coefficient (≥ 0).
    """

    kind: str
    joint: int
    name: str
    value: float


@dataclass(frozen=True)
class FrictionTerms:
    """The friction and armature terms a model was given, in θ's order.

    Parameters
    ----------
    joints : tuple of str
        The model's joint names.
    terms : tuple of JointTerm
        Armatures, then viscous, then Coulomb terms, each in joint order.
    coulomb_velocity : float
        v_c of the regularised sign.
    """

    joints: tuple[str, ...]
    terms: tuple[JointTerm, ...]
    coulomb_velocity: float

    @property
    def names(self) -> tuple[str, ...]:
        """The terms' parameter names."""
        return tuple(t.name for t in self.terms)

    @property
    def values(self) -> np.ndarray:
        """The terms' coefficients."""
        return np.array([t.value for t in self.terms], dtype=float)

    def columns(self, qd: Any) -> np.ndarray:
        """The terms' columns of [[Y_M], [−Y_CG]] at the rates ``qd``, shape (2n, len(terms)).

        Examples
        --------
        >>> t = friction_terms(("j",), {"j": {"viscous": 1.0, "coulomb": 1.0}}, {"j": 1.0}, "m")
        >>> t.columns([0.0]).tolist()
        [[0.0, 0.0, 0.0], [0.0, 0.0, 0.0]]
        """
        n = len(self.joints)
        out = np.zeros((2 * n, len(self.terms)))
        for k, t in enumerate(self.terms):
            v = float(qd[t.joint])
            if t.kind == "ia":
                out[t.joint, k] = v
            elif t.kind == "fv":
                out[n + t.joint, k] = v
            else:
                out[n + t.joint, k] = coulomb_sign(v, self.coulomb_velocity)
        return out


def coulomb_sign(v: float, coulomb_velocity: float) -> float:
    """s(v) = tanh(v / v_c), from :func:`~balsi.models.friction_equations.joint_friction`.

    Examples
    --------
    >>> round(coulomb_sign(1.0, 0.01), 12)
    1.0
    """
    y = [0.0, 0.0]
    joint_friction([v], [0.0, 0.0], [coulomb_velocity], y)
    return y[0]


def _coefficient(value: Any, label: str) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value) or value < 0:
        raise InvalidArgumentError(f"{label}: expected a finite number >= 0, got {value!r}")
    return float(value)


def check_coulomb_velocity(value: Any, label: str) -> float:
    """v_c as a float: a finite number > 0, else an error naming ``label``.

    Examples
    --------
    >>> check_coulomb_velocity(0.02, "coulomb_velocity")
    0.02
    """
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value) or value <= 0:
        raise InvalidArgumentError(f"{label}: expected a finite number > 0, got {value!r}")
    return float(value)


def _joint_mapping(value: Any, label: str, joints: Sequence[str]) -> Mapping[str, Any]:
    if value is None:
        return {}
    if not isinstance(value, Mapping):
        raise InvalidArgumentError(f"{label}: expected a mapping of joint names ({', '.join(joints)}), "
                                   f"got {type(value).__name__}")
    for joint in value:
        if joint not in joints:
            raise InvalidArgumentError(f"{label}: unknown joint {joint!r}; expected one of {', '.join(joints)}")
    return value


def friction_terms(
    joints: Sequence[str], friction: Any, armature: Any, where: str, coulomb_velocity: Any = COULOMB_VELOCITY,
) -> FrictionTerms:
    """Check and order a model's friction and armature settings.

    Parameters
    ----------
    joints : sequence of str
        The model's joint names, in q's order.
    friction : mapping or None
        ``{joint: {"viscous": f_v, "coulomb": f_c}}`` (either key may be left out).
    armature : mapping or None
        ``{joint: i_a}``.
    where : str
        What the settings belong to, for error messages (``"TwoLinkArm"``).
    coulomb_velocity : float
        v_c > 0.

    Returns
    -------
    FrictionTerms

    Raises
    ------
    InvalidArgumentError
        For an unknown joint or key, or a value that is not a finite number ≥ 0.

    Examples
    --------
    >>> friction_terms(("a",), {"b": {"viscous": 1.0}}, None, "m")
    Traceback (most recent call last):
    ...
    balsi.core.errors.InvalidArgumentError: m.friction: unknown joint 'b'; expected one of a
    """
    joints = tuple(joints)
    vc = check_coulomb_velocity(coulomb_velocity, f"{where}.coulomb_velocity")
    fric = _joint_mapping(friction, f"{where}.friction", joints)
    arm = _joint_mapping(armature, f"{where}.armature", joints)
    values: dict[str, dict[int, float]] = {kind: {} for kind in TERM_KINDS}
    for joint, entry in fric.items():
        label = f"{where}.friction.{joint}"
        if not isinstance(entry, Mapping) or not entry:
            got = "an empty table (leave the joint out for no friction)" if isinstance(entry, Mapping) else \
                type(entry).__name__
            raise InvalidArgumentError(f"{label}: expected a table with keys viscous, coulomb, got {got}")
        for key, value in entry.items():
            if key not in FRICTION_KEYS:
                raise InvalidArgumentError(f"{label}: unknown key {key!r}; expected viscous or coulomb")
            values[FRICTION_KEYS[key]][joints.index(joint)] = _coefficient(value, f"{label}.{key}")
    for joint, value in arm.items():
        values["ia"][joints.index(joint)] = _coefficient(value, f"{where}.armature.{joint}")
    terms = tuple(
        JointTerm(kind, j, f"{joints[j]}_{kind}", values[kind][j])
        for kind in TERM_KINDS for j in sorted(values[kind])
    )
    return FrictionTerms(joints, terms, vc)


@dataclass(frozen=True)
class FrictionLayout:
    """Where a model's friction and armature terms sit in its θ.

    Parameters
    ----------
    terms : FrictionTerms
        The terms.
    n_rigid : int
        Length of the model's own θ (what its equations read: ``theta[:n_rigid]``).
    names : tuple of str
        The terms kept with an entry of their own, appended to θ.
    index : tuple of int
        Per term, its position in θ, or −1 when it is regrouped onto other parameters.
    matrix : ndarray, shape (n_rigid + len(names), n_rigid + len(terms))
        K, with θ = K [θ_rigid, term values].
    standard_names : tuple of str
        The model's own parameter names followed by every term's.
    """

    terms: FrictionTerms
    n_rigid: int
    names: tuple[str, ...]
    index: tuple[int, ...]
    matrix: np.ndarray
    standard_names: tuple[str, ...]

    def theta(self, rigid: Any) -> np.ndarray:
        """θ from the model's own parameters and the terms' values."""
        return self.matrix @ np.concatenate((np.asarray(rigid, dtype=float), self.terms.values))

    def describe(self) -> dict[str, str]:
        """Each entry of θ as a combination of the model's own parameters and the terms."""
        names = self.standard_names[: self.n_rigid] + self.names
        return {n: format_combination(row, self.standard_names) for n, row in zip(names, self.matrix)}

    def kept(self, kind: str) -> list[tuple[int, int]]:
        """``(joint, θ index)`` of the terms of ``kind`` that have an entry of their own."""
        return [(t.joint, k) for t, k in zip(self.terms.terms, self.index) if t.kind == kind and k >= 0]

    def units(self, prismatic: Sequence[bool]) -> dict[str, str]:
        """The unit of each kept term (rotational or translational by its joint)."""
        return {t.name: _UNITS[t.kind][int(bool(prismatic[t.joint]))]
                for t, k in zip(self.terms.terms, self.index) if k >= 0}


def regroup(
    terms: FrictionTerms, rigid_names: Sequence[str], rigid_rows: Callable[[np.ndarray, np.ndarray], np.ndarray],
) -> FrictionLayout:
    """Reduce [model's own parameters | terms] to a base and place the terms in θ.

    Parameters
    ----------
    terms : FrictionTerms
        The terms.
    rigid_names : sequence of str
        The model's own parameter names (already a base).
    rigid_rows : callable
        ``rows(q, qd)``: [[Y_M], [−Y_CG]] of the model's own parameters, shape (2n, len(rigid_names)).

    Returns
    -------
    FrictionLayout

    Raises
    ------
    InvalidArgumentError
        If the model's own parameters are not independent (not a base).
    """
    n, p0 = len(terms.joints), len(rigid_names)
    rng = np.random.default_rng(0)
    rows = []
    for i in range(max(12, math.ceil(3 * (p0 + len(terms.terms)) / (2 * n)))):
        q, qd = rng.uniform(-math.pi, math.pi, n), rng.normal(0.0, 1.0, n)
        if i % 2:  # rates about v_c too: s is then far from ±1
            qd = qd * terms.coulomb_velocity * 3.0
        rows.append(np.hstack((np.asarray(rigid_rows(q, qd), dtype=float), terms.columns(qd))))
    red = reduce_columns(np.vstack(rows))
    if tuple(red.independent[:p0]) != tuple(range(p0)):
        raise InvalidArgumentError(f"the model's parameters {list(rigid_names)} are not independent, so friction "
                                   "terms cannot be regrouped onto them")
    kept = red.independent[p0:]
    index = tuple(p0 + kept.index(p0 + k) if p0 + k in kept else -1 for k in range(len(terms.terms)))
    names = tuple(terms.terms[j - p0].name for j in kept)
    return FrictionLayout(terms, p0, names, index, red.matrix, tuple(rigid_names) + terms.names)
