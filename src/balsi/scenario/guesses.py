"""``identifier.theta_hat0``: the initial estimate, which every unknown parameter needs.

Starting an unknown parameter at the identification model's value silently starts it at
the truth whenever the model is the plant, so a run would "identify" what it was given.
Here every unknown parameter needs a guess: by value, through a body's guess in physical
form (a rigid-body model), or all at once with ``theta_hat0 = "model"`` (the model's
values, said on purpose).

A body's physical guess ``{mass, com, inertia}`` (centre of mass and inertia about it in the
body's frame, as a payload is given) becomes that body's ten standard parameters π_b; a base
parameter β_i = K_i π is guessed from it when every standard parameter β_i combines belongs to
guessed bodies.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

from ..core.errors import ScenarioError
from ..models.euler_lagrange import EulerLagrangeModel

__all__ = ["initial_estimate", "body_standard_parameters", "KEY", "MODEL_GUESS"]

#: The scenario key of the guess.
KEY = "identifier.theta_hat0"
#: The TOML spelling of "start at the identification model's values".
MODEL_GUESS = "model"


def body_standard_parameters(guess: Mapping[str, Any]) -> np.ndarray:
    """A rigid body's ten standard parameters from its mass, centre of mass and inertia about it.

    Parameters
    ----------
    guess : mapping
        ``mass`` [kg], ``com`` (3) [m] and ``inertia`` [kg·m²] about the centre of mass: 3
        diagonal values or a 3x3 matrix, in the body frame's axes.

    Returns
    -------
    ndarray, shape (10,)
        [m, m·c, I about the frame's origin (Ixx, Ixy, Iyy, Ixz, Iyz, Izz)], the order of
        :attr:`balsi.models.RigidBodyModel.standard_parameter_names`.

    Examples
    --------
    >>> body_standard_parameters({"mass": 2.0, "com": [1.0, 0.0, 0.0], "inertia": [0.0, 0.0, 0.0]}).tolist()
    [2.0, 2.0, 0.0, 0.0, 0.0, 0.0, 2.0, 0.0, 0.0, 2.0]
    """
    m = float(guess["mass"])
    c = np.asarray(guess["com"], dtype=float)
    inertia = np.asarray(guess["inertia"], dtype=float)
    inertia = np.diag(inertia) if inertia.ndim == 1 else inertia
    about = inertia + m * (c @ c * np.eye(3) - np.outer(c, c))  # parallel axis theorem
    return np.array([m, *(m * c), about[0, 0], about[0, 1], about[1, 1], about[0, 2], about[1, 2], about[2, 2]])


def _body_guesses(bodies: Mapping[str, Any], model: EulerLagrangeModel, names: Sequence[str],
                  unknown: Sequence[str]) -> dict[str, float]:
    """Base-parameter guesses from the bodies guessed in physical form."""
    if not hasattr(model, "base_matrix"):
        first = next(iter(bodies))
        raise ScenarioError(f"{KEY}.{first}: a guess in physical form (mass, com, inertia) needs a rigid-body "
                            f"model (plant.urdf or model.urdf), not {type(model).__name__}")
    robot: Any = model  # a RigidBodyModel, known by what it has (importing it needs the optional pinocchio)
    K = np.asarray(robot.base_matrix())
    std = list(robot.standard_parameter_names)
    prefix = [s.rpartition(".")[0] for s in std]
    # A body has ten standard parameters; the others (a joint's friction, armature) belong to none.
    owner = [b if prefix.count(b) == 10 else "" for b in prefix]
    pi = np.zeros(len(std))
    covered = np.zeros(len(std), dtype=bool)
    for body, guess in bodies.items():
        cols = [j for j, b in enumerate(owner) if b == body]
        if len(cols) != 10:
            listed = ", ".join(dict.fromkeys(b for b in owner if b))
            raise ScenarioError(f"{KEY}.{body}: unknown body; expected a parameter name or one of the bodies "
                                f"{listed}")
        pi[cols] = body_standard_parameters(guess)
        covered[cols] = True
    out: dict[str, float] = {}
    for i, name in enumerate(names):
        involved = np.flatnonzero(K[i])
        hit = covered[involved]
        if name not in unknown or not hit.any():
            continue  # a known parameter takes the model's value whatever the guesses
        if not hit.all():
            guessed = sorted({owner[j] for j in involved[hit]})
            missing = sorted({owner[j] or std[j] for j in involved[~hit]})
            raise ScenarioError(
                f"{KEY}.{guessed[0]}: base parameter {name} combines {', '.join(guessed)} with {', '.join(missing)}; "
                f"guess those bodies too, or give {name} by value"
            )
        out[name] = float(K[i, involved] @ pi[involved])
    for body in bodies:
        own = {j for j, b in enumerate(owner) if b == body}
        if not any(name in out and own & set(np.flatnonzero(K[i])) for i, name in enumerate(names)):
            raise ScenarioError(f"{KEY}.{body}: {body}'s parameters enter no unknown base parameter "
                                "(identifier.unknown), so its guess is not used")
    return out


def initial_estimate(theta_hat0: Mapping[str, Any] | str, model: EulerLagrangeModel,
                     unknown: Sequence[str]) -> np.ndarray:
    """θ̂0 in the model's parameter order; known parameters take the model's values.

    Parameters
    ----------
    theta_hat0 : mapping or str
        ``identifier.theta_hat0``: numbers by parameter name and bodies in physical form,
        or ``"model"``.
    model : EulerLagrangeModel
        The identification model.
    unknown : sequence of str
        The estimated parameters.

    Raises
    ------
    ScenarioError
        An unknown parameter without a guess (naming every such parameter), a guess of a
        known or unknown name, a body guess that does not determine its base parameters, or
        one given twice.

    Examples
    --------
    >>> from balsi.models import Pendulum
    >>> initial_estimate({"J": 0.3, "mgl": 3.0}, Pendulum(), ["J", "mgl"]).tolist()
    [0.3, 3.0]
    >>> initial_estimate({"J": 0.3}, Pendulum(), ["J", "mgl"])
    Traceback (most recent call last):
    ...
    balsi.core.errors.ScenarioError: identifier.theta_hat0: expected a guess for every unknown parameter, \
missing mgl; give its value (identifier.theta_hat0.mgl = ...), or theta_hat0 = "model" to start at the \
identification model's values
    """
    names = tuple(model.parameter_names)
    theta = np.asarray(model.base_parameters(), dtype=float).copy()
    if isinstance(theta_hat0, str):
        if theta_hat0 != MODEL_GUESS:
            raise ScenarioError(f'{KEY}: expected a table of initial estimates or "{MODEL_GUESS}", got "{theta_hat0}"')
        return theta
    values = {k: v for k, v in theta_hat0.items() if not isinstance(v, Mapping)}
    bodies = {k: v for k, v in theta_hat0.items() if isinstance(v, Mapping)}
    for p in values:
        if p not in names:
            raise ScenarioError(f"{KEY}.{p}: unknown parameter; expected one of {', '.join(names)}")
        if p not in unknown:
            raise ScenarioError(f"{KEY}.{p}: {p} is known (not in identifier.unknown); it takes the model's value")
    from_bodies = _body_guesses(bodies, model, names, unknown) if bodies else {}
    twice = sorted(set(values) & set(from_bodies))
    if twice:
        raise ScenarioError(f"{KEY}.{twice[0]}: given twice, by value and by the body guess that determines it")
    guess = {**values, **from_bodies}
    missing = [p for p in unknown if p not in guess]
    if missing:
        raise ScenarioError(
            f"{KEY}: expected a guess for every unknown parameter, missing {', '.join(missing)}; give "
            f"{'its value' if len(missing) == 1 else 'their values'} ({KEY}.{missing[0]} = ...), or "
            f'theta_hat0 = "{MODEL_GUESS}" to start at the identification model\'s values'
        )
    for p, value in guess.items():
        theta[names.index(p)] = value
    return theta
