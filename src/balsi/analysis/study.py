"""One run of a study: a base scenario plus overrides by dotted key, and its result row.

A :class:`~balsi.analysis.design.RunSpec` (a ``run_id`` and the overrides) together
with the base scenario fully determines a run, so a run gives the same row wherever
and whenever it executes. :class:`ScenarioTask` is the picklable task the executors
call: it carries the base scenario as its TOML text (plus the folder that relative
paths resolve against), and each worker parses it once and rebuilds the run's case
from it. A task never raises for a failing run: the failure becomes a row with
``status = "failed"`` and the error.

A row has the columns of :func:`row_columns`: ``run_id``, ``status``, ``error``,
``scenario_digest`` (of the base scenario), ``run_digest`` (of the scenario the run
simulated: base plus overrides), ``backend`` (the one that ran it, ``python`` or
``compiled``: with ``auto`` a study chooses by its expected work, see
:mod:`balsi.analysis.ahead`), one column per varied key (named by the key), the
:class:`~balsi.analysis.metrics.ResponseMetrics` and the final estimate
``theta_{p}`` of every parameter.
"""

from __future__ import annotations

import functools
import json
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, fields
from typing import Any

import numpy as np

from .design import RunSpec
from .metrics import ResponseMetrics

__all__ = ["ScenarioTask", "row_columns", "override_cell", "specs_of", "METRIC_COLUMNS", "STATUSES", "RunSpec",
           "STUDY_BACKEND"]

#: Columns of a row that come from :class:`~balsi.analysis.metrics.ResponseMetrics`.
METRIC_COLUMNS = tuple(f.name for f in fields(ResponseMetrics))
#: The values of a row's ``status``: the run's result, its own failure, or lost by the executor
#: (a worker died: not the run's fault; a resumed sweep runs it again).
STATUSES = ("ok", "failed", "lost")
#: The simulation backend of sweeps and tuning runs whose scenario does not choose one
#: (``simulation.backend``): compiled wherever every block has a kernel.
STUDY_BACKEND = "auto"


def override_cell(value: Any) -> Any:
    """A value as a table cell: numbers and strings as they are, vectors and tables as JSON.

    Parameters
    ----------
    value : object
        An override's value.

    Examples
    --------
    >>> override_cell(2.0), override_cell([0.5, 1.0]), override_cell("none")
    (2.0, '[0.5, 1.0]', 'none')
    """
    if isinstance(value, np.ndarray):
        value = value.tolist()
    if isinstance(value, (list, tuple, dict)):
        return json.dumps(value, sort_keys=True)
    return value


def row_columns(keys: Sequence[str], theta_names: Sequence[str]) -> list[str]:
    """The columns of a result row.

    Parameters
    ----------
    keys : sequence of str
        The varied dotted keys (one column each).
    theta_names : sequence of str
        Parameter names (one ``theta_`` column each: the final estimate).

    Examples
    --------
    >>> row_columns(["identifier.period"], ["m"])[:7]
    ['run_id', 'status', 'error', 'scenario_digest', 'run_digest', 'backend', 'identifier.period']
    """
    return (["run_id", "status", "error", "scenario_digest", "run_digest", "backend"] + list(keys)
            + list(METRIC_COLUMNS) + [f"theta_{p}" for p in theta_names])


@functools.lru_cache(maxsize=8)
def _parse(text: str, base_dir: str | None) -> Any:
    """The scenario of a TOML text, parsed once per process."""
    from ..scenario import Scenario

    return Scenario.from_toml_text(text, base_dir=base_dir)


@dataclass(frozen=True)
class ScenarioTask:
    """Simulate runs of a base scenario (picklable: it holds the scenario's TOML text).

    Parameters
    ----------
    text : str
        The base scenario's TOML text (:meth:`Scenario.to_toml`).
    base_dir : str or None
        Folder that relative paths in the text resolve against.
    digest : str
        The base scenario's digest (recorded in every row).
    keys : tuple of str
        The varied keys (the row's override columns).
    trust : bool
        Whether the base scenario may run code that is not balsi's
        (:attr:`Scenario.trusted <balsi.scenario.Scenario.trusted>`, which its TOML text
        does not carry).
    backend : str or None
        The simulation backend of every run (None: the scenario's ``simulation.backend``,
        else :data:`STUDY_BACKEND`).

    Examples
    --------
    >>> task = ScenarioTask("name = 'x'", None, "abc", ("identifier.period",))
    >>> task.keys
    ('identifier.period',)
    """

    text: str
    base_dir: str | None
    digest: str
    keys: tuple[str, ...] = ()
    trust: bool = False
    backend: str | None = None

    @classmethod
    def of(cls, scenario: Any, keys: Sequence[str] = ()) -> ScenarioTask:
        """The task of a :class:`~balsi.scenario.Scenario`.

        Parameters
        ----------
        scenario : Scenario
            The base scenario.
        keys : sequence of str
            The varied keys.

        Examples
        --------
        >>> from balsi.scenario import load_scenario
        >>> ScenarioTask.of(load_scenario("pendulum")).digest == load_scenario("pendulum").digest
        True
        """
        base = getattr(scenario, "base_dir", None)
        return cls(scenario.to_toml(), None if base is None else str(base), scenario.digest, tuple(keys),
                   bool(getattr(scenario, "trusted", False)))

    @property
    def scenario(self) -> Any:
        """The base scenario (parsed once per process)."""
        return _parse(self.text, self.base_dir).trust(self.trust)

    def scenario_of(self, spec: RunSpec) -> Any:
        """The scenario a run simulates: the base with the run's overrides."""
        sc = self.scenario
        return sc.replace(dict(spec.overrides)) if spec.overrides else sc

    def input_row(self, spec: RunSpec) -> dict[str, Any]:
        """The columns that say what the run was (id, digests, overrides)."""
        row: dict[str, Any] = {"run_id": spec.run_id, "status": "ok", "error": "", "scenario_digest": self.digest}
        values = spec.as_dict()
        for key in self.keys:
            row[key] = override_cell(values.get(key))
        return row

    def failed_row(self, spec: RunSpec, exc: BaseException) -> dict[str, Any]:
        """The row of a run that failed with ``exc``."""
        row = self.input_row(spec)
        row.update(status="failed", error=f"{type(exc).__name__}: {exc}")
        return row

    def __call__(self, spec: RunSpec) -> dict[str, Any]:
        """Simulate one run and return its row (never raises for a failing run)."""
        from ..hybrid.simulator import simulate
        from .metrics import estimates, response_metrics

        row = self.input_row(spec)
        try:
            sc = self.scenario_of(spec)
            row["run_digest"] = sc.digest
            case = sc.build()
            res = simulate(case, backend=self.backend or sc.simulation.backend or STUDY_BACKEND)
            row["backend"] = res.stats["backend"]
            row.update(response_metrics(case, res).as_dict())
            final = estimates(case, res, case.theta_names)[:, -1]
            row.update({f"theta_{p}": float(v) for p, v in zip(case.theta_names, final)})
        except Exception as exc:  # noqa: BLE001 - a failing run is data, the study goes on
            row["status"] = "failed"
            row["error"] = f"{type(exc).__name__}: {exc}"
        return row


def specs_of(overrides: Sequence[Mapping[str, Any]]) -> list[RunSpec]:
    """Specs with ids 0, 1, ... for a list of override mappings.

    Parameters
    ----------
    overrides : sequence of mapping
        One mapping of dotted key to value per run.

    Examples
    --------
    >>> [s.as_dict() for s in specs_of([{"a.b": 1}, {"a.b": 2}])]
    [{'a.b': 1}, {'a.b': 2}]
    """
    return [RunSpec(k, tuple(dict(o).items())) for k, o in enumerate(overrides)]
