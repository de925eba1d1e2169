"""What a run's header and warnings must say honestly: a changed scenario, an identifier that never updated.

A scenario changed with ``--set``, or a copy of a built-in edited by hand, keeps the
built-in's ``description``, which then describes another loop. :func:`scenario_changes`
lists what differs, and :func:`describe_scenario` says so next to the description.
:func:`identifier_warnings` explains a run whose identifier left θ̂ at θ̂0, and says when
the initial guess already was the truth (:func:`guess_is_truth`): such a run shows no
identification, whatever its figures look like.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import TYPE_CHECKING, Any

import numpy as np

if TYPE_CHECKING:  # pragma: no cover
    from ..scenario.scenario import Scenario
    from .case import Case

__all__ = ["scenario_changes", "describe_scenario", "identifier_warnings", "guess_is_truth", "TRUTH_RTOL"]

#: A guess this close to the truth (relative, entry by entry) counts as the truth itself.
TRUTH_RTOL = 1e-12


def _flat(doc: Mapping[str, Any], prefix: str = "") -> dict[str, Any]:
    out: dict[str, Any] = {}
    for key, value in doc.items():
        if isinstance(value, Mapping) and value:
            out.update(_flat(value, f"{prefix}{key}."))
        else:
            out[f"{prefix}{key}"] = value
    return out


def _origin(sc: Scenario) -> Scenario | None:
    """The built-in whose name or description the scenario carries, if any."""
    from ..scenario.registry import builtin_scenarios
    from ..scenario.scenario import load_scenario

    builtins = builtin_scenarios()
    if sc.name in builtins:
        return load_scenario(sc.name)
    for name, text in builtins.items():
        if sc.description and text == sc.description:
            return load_scenario(name)
    return None


def scenario_changes(sc: Scenario, overrides: Sequence[str] = ()) -> dict[str, Any]:
    """How ``sc`` differs from what its name and description promise.

    Parameters
    ----------
    sc : Scenario
        The scenario that ran.
    overrides : sequence of str
        The dotted keys set on the command line (``--set``).

    Returns
    -------
    dict
        ``{"set": [...keys...], "builtin": NAME or None, "differs": [...keys...]}``: the
        keys ``--set`` changed, and the built-in the scenario carries the name or description
        of, with the keys in which it differs from it (``--set`` ones included).

    Examples
    --------
    >>> from balsi.scenario import load_scenario
    >>> sc = load_scenario("pendulum").replace("identifier.period", 3.5)
    >>> scenario_changes(sc, ["identifier.period"])
    {'set': ['identifier.period'], 'builtin': 'pendulum', 'differs': ['identifier.period']}
    """
    origin = _origin(sc)
    differs: list[str] = []
    if origin is not None and origin.digest != sc.digest:
        mine, theirs = _flat(sc.to_doc()), _flat(origin.to_doc())
        differs = sorted(k for k in set(mine) | set(theirs) if k != "name" and mine.get(k) != theirs.get(k))
    return {"set": list(dict.fromkeys(overrides)), "builtin": None if origin is None else origin.name,
            "differs": differs}


def describe_scenario(sc: Scenario, changes: Mapping[str, Any]) -> str:
    """The scenario's description, with what no longer matches it said next to it.

    Parameters
    ----------
    sc : Scenario
        The scenario that ran.
    changes : mapping
        As :func:`scenario_changes` returns.

    Examples
    --------
    >>> from balsi.scenario import load_scenario
    >>> sc = load_scenario("pendulum").replace("identifier.period", 3.5)
    >>> describe_scenario(sc, scenario_changes(sc, ["identifier.period"])).split(" [")[-1]
    "changed by --set: identifier.period; the description is the built-in's]"
    """
    text = sc.description
    if changes["set"]:
        note = f"changed by --set: {', '.join(changes['set'])}"
        extra = [k for k in changes["differs"] if k not in changes["set"]]
        if extra:
            note += f"; edited from the built-in {changes['builtin']!r} in {', '.join(extra)}"
    elif changes["differs"]:
        note = f"edited from the built-in {changes['builtin']!r} in {', '.join(changes['differs'])}"
    else:
        return text
    if text and changes["builtin"] is not None and "description" not in changes["differs"]:
        note += "; the description is the built-in's"
    return f"{text} [{note}]" if text else f"[{note}]"


def identifier_warnings(case: Case, events: Sequence[Mapping[str, Any]]) -> list[str]:
    """Why θ̂ stayed at θ̂0 in a run with the identifier, or nothing when it was updated.

    Parameters
    ----------
    case : Case
        The run's case.
    events : sequence of mapping
        Its event records (``balsi.cases.report.event_records``).

    Returns
    -------
    list of str
        One warning, or none (no identifier, an update happened, or θ̂0 is already within
        the data's resolution of the truth). A guess equal to the truth
        (:func:`guess_is_truth`) is always said, with or without the identifier.

    Examples
    --------
    >>> from balsi.scenario import load_scenario
    >>> case = load_scenario("pendulum").replace({"identifier.period": "none"}).build()
    >>> identifier_warnings(case, [])
    ['the identifier never updated θ̂: no identifier event in 10 s ...']
    """
    if guess_is_truth(case):
        return [
            f"the initial guess θ̂0 equals the true θ of the unknown parameters {', '.join(case.unknown)} (to "
            f"{TRUTH_RTOL:g} relative): the identifier had nothing to find, so this run shows no identification. "
            "Give identifier.theta_hat0 a guess of your own"
        ]
    if not case.identify or any(ev["changed"] for ev in events):
        return []
    if case.theta_true is not None:
        idx = [list(case.theta_names).index(n) for n in case.unknown]
        if np.allclose(np.asarray(case.theta_hat0)[idx], np.asarray(case.theta_true)[idx], rtol=1e-9, atol=0.0):
            return []  # nothing to correct
    if not events:
        why = ("identifier.period is none" if case.period is None
               else f"identifier.period T = {case.period:g} s is not shorter than the horizon")
        return [
            f"the identifier never updated θ̂: no identifier event in {case.horizon:g} s (the regulation "
            f"trigger never fired and {why}); θ̂ stayed θ̂0 throughout. A finite identifier.period, a smaller "
            "identifier.margin or a longer simulation.horizon gives it events"
        ]
    rank, n = max(int(ev["rank"]) for ev in events), len(case.unknown)
    why = (f"the rank of G reached {rank} of {n} unknowns, so the data do not determine them yet" if rank < n
           else "G had full rank and the data agree with θ̂0 within the identifier's data tolerance")
    return [
        f"the identifier never updated θ̂: {len(events)} identifier event(s), none changed it ({why}); θ̂ "
        "stayed θ̂0 throughout. A longer simulation.horizon, or a richer motion, gives it the data"
    ]


def guess_is_truth(case: Case) -> bool:
    """Whether θ̂0 equals the true θ in every unknown parameter (to :data:`TRUTH_RTOL` relative).

    False when the truth is unknown (an FMU plant that does not declare it).

    Parameters
    ----------
    case : Case
        The run's case.

    Examples
    --------
    >>> from balsi.scenario import load_scenario
    >>> guess_is_truth(load_scenario("pendulum").build())
    False
    >>> guess_is_truth(load_scenario("pendulum").replace("identifier.theta_hat0", "model").build())
    True
    """
    if case.theta_true is None or not case.unknown:
        return False
    idx = [list(case.theta_names).index(n) for n in case.unknown]
    guess, truth = np.asarray(case.theta_hat0, dtype=float)[idx], np.asarray(case.theta_true, dtype=float)[idx]
    return bool(np.all(np.abs(guess - truth) <= TRUTH_RTOL * np.abs(truth)))
