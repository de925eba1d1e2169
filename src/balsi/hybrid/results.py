"""Simulation results: a python-control TimeResponseData plus the event log."""

from __future__ import annotations

from collections.abc import Iterator, Mapping
from dataclasses import dataclass, field
from typing import Any

import control as ct
import numpy as np

from ..core.errors import InvalidArgumentError

__all__ = ["EventRecord", "EventLog", "HybridResponse", "Recorder"]


@dataclass(frozen=True)
class EventRecord:
    """One event as it happened.

    Attributes
    ----------
    t : float
        Event time.
    name : str
        Event name.
    block : str or None
        Path of the block that declared it (None for diagram-level events).
    kind : str
        The event's kind label ("trigger", "period", "state", "timed", ...).
    x_before, x_after : ndarray
        Diagram state just before and just after the reset.
    info : dict
        What the reset reported (the identifier: rank, theta_before, theta_after, V, threshold).

    Parameters
    ----------
    t, name, block, kind, x_before, x_after, info
        As the attributes.

    Examples
    --------
    >>> EventRecord(1.0, "impact", "ball", "state", np.zeros(2), np.ones(2)).kind
    'state'
    """

    t: float
    name: str
    block: str | None
    kind: str
    x_before: np.ndarray
    x_after: np.ndarray
    info: Mapping[str, Any] = field(default_factory=dict)


class EventLog:
    """The ordered list of events of a simulation.

    Parameters
    ----------
    records : list of EventRecord, optional
        Initial records.

    Examples
    --------
    >>> log = EventLog([EventRecord(1.0, "trigger", "identifier", "trigger", np.zeros(1), np.ones(1))])
    >>> log.times, len(log.filter(kind="period"))
    (array([1.]), 0)
    """

    def __init__(self, records: list[EventRecord] | None = None) -> None:
        self._records = list(records or [])
        # Batches of many similar events (a co-simulation FMU's communication points, two per
        # step) are kept as arrays and become records when the log is first read: building
        # thousands of records during the run cost more than the compiled run itself.
        self._pending: list[EventRecord | _EventBatch] = []
        self._count = len(self._records)

    def _all(self) -> list[EventRecord]:
        for piece in self._pending:
            if isinstance(piece, _EventBatch):
                self._records.extend(piece.records())
            else:
                self._records.append(piece)
        self._pending.clear()
        return self._records

    def __iter__(self) -> Iterator[EventRecord]:
        return iter(self._all())

    def __len__(self) -> int:
        return self._count

    def __getitem__(self, k: int) -> EventRecord:
        return self._all()[k]

    def __repr__(self) -> str:
        return f"EventLog({len(self)} events)"

    def append(self, record: EventRecord) -> None:
        """Add a record (used by the simulator)."""
        (self._pending if self._pending else self._records).append(record)
        self._count += 1

    def append_batch(
        self, times: np.ndarray, name_codes: np.ndarray, names: tuple[str, ...], block: str | None, kind: str,
        x_before: np.ndarray, x_after: np.ndarray,
    ) -> None:
        """Add events given as arrays (used by the simulator); their records are made when read.

        ``name_codes[i]`` indexes ``names``; ``x_before`` and ``x_after`` have one row per
        event. The arrays are kept, not copied.

        Examples
        --------
        >>> log = EventLog()
        >>> log.append_batch(np.array([0.1, 0.1]), np.array([0, 1]), ("publish", "step"), "plant",
        ...                  "communication", np.zeros((2, 1)), np.ones((2, 1)))
        >>> len(log), [r.name for r in log]
        (2, ['publish', 'step'])
        """
        if len(times):
            self._pending.append(_EventBatch(times, name_codes, names, block, kind, x_before, x_after))
            self._count += len(times)

    @property
    def times(self) -> np.ndarray:
        """Event times."""
        return np.array([r.t for r in self._all()], dtype=float)

    def filter(self, *, block: str | None = None, kind: str | None = None, name: str | None = None) -> EventLog:
        """The records matching every given field."""
        return EventLog(
            [
                r for r in self._all()
                if (block is None or r.block == block)
                and (kind is None or r.kind == kind)
                and (name is None or r.name == name)
            ]
        )

    def to_pandas(self) -> Any:
        """A data frame with one row per event: t, name, block, kind and the info fields."""
        import pandas as pd

        rows = []
        for r in self._all():
            row = {"t": r.t, "name": r.name, "block": r.block, "kind": r.kind}
            for key, val in r.info.items():
                if key != "kind":
                    row[key] = val.tolist() if isinstance(val, np.ndarray) else val
            rows.append(row)
        return pd.DataFrame(rows)


@dataclass(frozen=True)
class _EventBatch:
    times: np.ndarray
    name_codes: np.ndarray
    names: tuple[str, ...]
    block: str | None
    kind: str
    x_before: np.ndarray
    x_after: np.ndarray

    def records(self) -> list[EventRecord]:
        names, block, kind = self.names, self.block, self.kind
        return [
            EventRecord(t, names[c], block, kind, self.x_before[i], self.x_after[i], {})
            for i, (t, c) in enumerate(zip(self.times.tolist(), self.name_codes.tolist()))
        ]


class Recorder:
    """Growable row buffers for the samples of a simulation (internal).

    Rows are written in place and handed to :class:`HybridResponse` as views, so a
    simulation holds its samples once: memory beyond the stored output stays constant.
    """

    def __init__(self, nx: int, ny: int, nu: int, capacity: int) -> None:
        self.n = 0
        self._cap = max(int(capacity), 8)
        self.t = np.empty(self._cap)
        self.x = np.empty((self._cap, nx))
        self.y = np.empty((self._cap, ny))
        self.u = np.empty((self._cap, nu))

    def reserve(self, k: int) -> slice:
        """Make room for k more rows; return their slice (not yet counted as written)."""
        if self.n + k > self._cap:
            self._cap = int((self.n + k) * 1.5) + 8
            for name in ("t", "x", "y", "u"):
                old = getattr(self, name)
                new = np.empty((self._cap,) + old.shape[1:])
                new[: self.n] = old[: self.n]
                setattr(self, name, new)
        return slice(self.n, self.n + k)

    def rows(self, times: np.ndarray) -> slice:
        """Reserve rows for the given times; return their slice."""
        sl = self.reserve(len(times))
        self.t[sl] = times
        self.n += len(times)
        return sl

    def truncate_after(self, t: float) -> None:
        """Forget the rows after time t (the rows are in time order)."""
        self.n = int(np.searchsorted(self.t[: self.n], t, side="right"))

    def drop_last(self) -> None:
        """Forget the last row."""
        self.n -= 1

    @property
    def last_time(self) -> float | None:
        """Time of the last row, or None."""
        return float(self.t[self.n - 1]) if self.n else None


class HybridResponse(ct.TimeResponseData):
    """A :class:`control.TimeResponseData` with the hybrid simulation's extras.

    At an event time the response holds two samples with the same time stamp: the
    state just before and just after the reset.

    Attributes
    ----------
    events : EventLog
        Every event, in order.
    stats : dict
        Solver statistics: ``n_steps``, ``n_rhs`` (right-hand-side evaluations), ``n_segments``.
    status : str
        ``"complete"`` (the horizon was reached), ``"terminated"`` (a terminal event
        ended it) or ``"stopped"`` (a run guard or a failure ended it: the response is
        the ``partial`` of the error :func:`balsi.simulate` raised).
    stop_reason : str or None
        Why the run ended early (the error message), None when complete.
    stop_time : float
        The last recorded time.

    Parameters
    ----------
    *args, **kwargs
        As for ``control.TimeResponseData``.
    events : EventLog
        The event log.
    stats : dict
        Solver statistics.
    status : str
        How the run ended.
    stop_reason : str, optional
        Why it ended early.

    Examples
    --------
    >>> import balsi
    >>> res = balsi.simulate(balsi.cases.paper(horizon=3.0))
    >>> res.events[0].kind, res.output("q1").shape == res.t.shape, res.status
    ('trigger', True, 'complete')
    """

    #: The values ``status`` takes.
    STATUSES = ("complete", "terminated", "stopped")

    def __init__(
        self, *args: Any, events: EventLog, stats: dict[str, int], status: str = "complete",
        stop_reason: str | None = None, **kwargs: Any,
    ) -> None:
        super().__init__(*args, **kwargs)
        if status not in self.STATUSES:
            raise InvalidArgumentError(f"status must be one of {self.STATUSES}, got {status!r}")
        self.events = events
        self.stats = stats
        self.status = status
        self.stop_reason = stop_reason

    @property
    def stop_time(self) -> float:
        """The last recorded time."""
        return float(self.t[-1])

    @property
    def complete(self) -> bool:
        """Whether the run reached its horizon or a terminal event (not stopped early)."""
        return self.status != "stopped"

    @classmethod
    def from_recorder(cls, rec: Recorder, **kwargs: Any) -> HybridResponse:
        """Build a response whose arrays are views of the recorder's buffers.

        ``TimeResponseData.__init__`` copies its arrays; initialising it with the first
        sample and then attaching the full views avoids holding every sample twice.
        """
        n = rec.n
        has_u = kwargs.get("input_labels") is not None
        out = cls(
            rec.t[:1].copy(), rec.y[:1].T.copy(), rec.x[:1].T.copy(), rec.u[:1].T.copy() if has_u else None, **kwargs
        )
        out.t = rec.t[:n]
        out.y = rec.y[:n].T
        out.x = rec.x[:n].T
        if has_u:
            out.u = rec.u[:n].T
        return out

    def state(self, name: str) -> np.ndarray:
        """The trajectory of the state with the given label."""
        return self.x[self.state_labels.index(name)]

    def output(self, name: str) -> np.ndarray:
        """The trajectory of the output with the given label."""
        return self.y[self.output_labels.index(name)]
