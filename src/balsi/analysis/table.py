"""An append-only CSV table of runs that survives being killed at any moment.

Each finished run is one line, written with a single ``write`` on a file opened for
appending, then flushed and fsync'ed: after a crash the file holds every finished row
and at most one torn last line (no trailing newline), which :meth:`RunTable.open`
cuts off before appending again. Floats are written with ``repr`` (shortest
round-trip form), so a table re-read and re-written is byte-identical, and
:meth:`RunTable.finalise` rewrites the file sorted by ``run_id`` (atomically), which
makes the finished table independent of the order the runs completed in.
"""

from __future__ import annotations

import contextlib
import csv
import errno
import io
import math
import os
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

from ..core.errors import DataError, InvalidArgumentError
from ..core.files import atomic_write, write_error

__all__ = ["RunTable", "CorruptTableError", "format_value"]


class CorruptTableError(DataError):
    """A run table that cannot be trusted: not text, a foreign header, or a bad row.

    The message names the file, the line and what was expected there; the table is
    left as it is (nothing is counted or overwritten).

    Examples
    --------
    >>> issubclass(CorruptTableError, ValueError)
    True
    """


def format_value(value: Any) -> str:
    """A cell's text: ``repr`` for floats (nan, inf as such), one line for strings.

    Examples
    --------
    >>> format_value(0.1), format_value(float("nan")), format_value(None), format_value("a\\nb")
    ('0.1', 'nan', '', 'a b')
    """
    if value is None:
        return ""
    if isinstance(value, bool):
        return "1" if value else "0"
    if isinstance(value, int):
        return str(value)
    if isinstance(value, float) or hasattr(value, "dtype"):
        f = float(value)
        if math.isnan(f):
            return "nan"
        if math.isinf(f):
            return "inf" if f > 0 else "-inf"
        if hasattr(value, "dtype") and getattr(value.dtype, "kind", "f") in "iu":
            return str(int(value))
        return repr(f)
    return " ".join(str(value).split())  # no newlines or tabs inside a cell


def _line(values: Sequence[str]) -> str:
    buf = io.StringIO()
    csv.writer(buf, lineterminator="\n").writerow(values)
    return buf.getvalue()


class RunTable:
    """A CSV file with a fixed header and one row per run, keyed by ``run_id``.

    Parameters
    ----------
    path : path-like
        The CSV file.
    columns : sequence of str
        Column names; the first must be ``run_id``.
    statuses : sequence of str, optional
        The allowed values of a ``status`` column (checked when reading).
    fixed : mapping of str to str, optional
        Columns whose value must be the same in every row (a scenario digest), checked
        when reading.

    Examples
    --------
    >>> import tempfile, pathlib
    >>> path = pathlib.Path(tempfile.mkdtemp()) / "runs.csv"
    >>> with RunTable(path, ["run_id", "x"]).open() as tab:
    ...     tab.append({"run_id": 1, "x": 0.5})
    ...     tab.append({"run_id": 0, "x": 0.25})
    >>> RunTable(path, ["run_id", "x"]).finalise()
    >>> path.read_text()
    'run_id,x\\n0,0.25\\n1,0.5\\n'
    """

    def __init__(self, path: str | os.PathLike[str], columns: Sequence[str], *,
                 statuses: Sequence[str] | None = None, fixed: Mapping[str, str] | None = None) -> None:
        self.path = Path(path)
        self.columns = list(columns)
        self.statuses = None if statuses is None else tuple(statuses)
        self.fixed = dict(fixed or {})
        if not self.columns or self.columns[0] != "run_id":
            raise InvalidArgumentError(f"columns must start with 'run_id', got {self.columns[:1]}")
        if len(set(self.columns)) != len(self.columns):
            raise InvalidArgumentError("columns must be unique")
        self._fd: int | None = None

    # -- reading ------------------------------------------------------------------

    def _repair(self) -> None:
        """Cut a torn last line (no trailing newline) off the file, in place."""
        with open(self.path, "rb+") as fh:
            data = fh.read()
            if data and not data.endswith(b"\n"):
                fh.truncate(data.rfind(b"\n") + 1)
                fh.flush()
                os.fsync(fh.fileno())

    def rows(self) -> list[dict[str, str]]:
        """The complete rows in the file (as text), in file order.

        Raises
        ------
        CorruptTableError
            If the file is not UTF-8 text, its header is not this table's, or a complete
            row has the wrong number of cells, a ``run_id`` that is not a non-negative
            integer, a status not in ``statuses`` or a ``fixed`` column of another value.
        """
        if not self.path.exists():
            return []
        data = self.path.read_bytes()
        if data and b"\n" not in data:  # the header is written whole (atomically): this is not one
            raise CorruptTableError(f"{self.path}: no complete header line; not a run table")
        if b"\x00" in data[data.rfind(b"\n") + 1 :]:
            raise CorruptTableError(f"{self.path}: its last line holds binary data (a NUL byte); not a run table")
        if data and not data.endswith(b"\n"):
            data = data[: data.rfind(b"\n") + 1]  # ignore a torn last line (a run killed mid-write)
        if b"\x00" in data:
            line = data[: data.index(b"\x00")].count(b"\n") + 1
            raise CorruptTableError(f"{self.path}: line {line} holds binary data (a NUL byte); not a run table")
        try:
            text = data.decode("utf-8")
        except UnicodeDecodeError as exc:
            line = data[: exc.start].count(b"\n") + 1
            raise CorruptTableError(f"{self.path}: line {line} is not UTF-8 text; not a run table") from None
        reader = csv.reader(io.StringIO(text))
        try:
            header = next(reader, None)
            if header is None:
                return []
            if header != self.columns:
                extra = [c for c in header if c not in self.columns]
                missing = [c for c in self.columns if c not in header]
                raise CorruptTableError(
                    f"{self.path}: its columns differ from this study's (was it written by other settings or another "
                    f"scenario?); columns only in the file: {extra[:5]}, only in this study: {missing[:5]}"
                )
            rows = []
            for rec in reader:
                line = reader.line_num
                if len(rec) != len(header):
                    raise CorruptTableError(f"{self.path}: line {line} has {len(rec)} cells, expected {len(header)}")
                row = dict(zip(header, rec))
                rid = row["run_id"]
                if not rid.isdigit():
                    raise CorruptTableError(f"{self.path}: line {line}: run_id must be a non-negative integer, "
                                            f"got {rid!r}")
                if self.statuses is not None and "status" in row and row["status"] not in self.statuses:
                    raise CorruptTableError(f"{self.path}: line {line}: status must be one of {list(self.statuses)}, "
                                            f"got {row['status']!r}")
                for col, val in self.fixed.items():
                    if row.get(col) != val:
                        raise CorruptTableError(f"{self.path}: line {line}: {col} is {row.get(col)!r}, this study's is "
                                                f"{val!r} (a row of another scenario)")
                rows.append(row)
        except csv.Error as exc:
            raise CorruptTableError(f"{self.path}: line {reader.line_num}: not CSV ({exc})") from None
        return rows

    def done(self) -> dict[int, str]:
        """``run_id`` to ``status`` of the rows already in the file."""
        return {int(r["run_id"]): r.get("status", "") for r in self.rows()}

    # -- writing ------------------------------------------------------------------

    def open(self) -> RunTable:
        """Open for appending: create with the header, or repair a torn last line."""
        if self.path.exists() and self.path.stat().st_size > 0:
            self.rows()  # checks the file before anything is cut off
            self._repair()
        else:
            with atomic_write(self.path, newline="") as fh:
                fh.write(_line(self.columns))
        self._fd = os.open(self.path, os.O_WRONLY | os.O_APPEND)
        return self

    def append(self, row: Mapping[str, Any]) -> None:
        """Write one row durably (one write, then fsync): the whole row or nothing.

        Raises
        ------
        OutputError
            If the row cannot be written (a full disk, ...); the file is cut back to its
            rows before this one.
        """
        if self._fd is None:
            raise InvalidArgumentError("the table is not open; call open() first")
        unknown = set(row) - set(self.columns)
        if unknown:
            raise InvalidArgumentError(f"row has columns not in the table: {sorted(unknown)}")
        data = _line([format_value(row.get(c)) for c in self.columns]).encode("utf-8")
        start = os.fstat(self._fd).st_size
        try:
            written = os.write(self._fd, data)
            if written != len(data):  # a full disk takes part of the row
                raise OSError(errno.ENOSPC, f"short write: {written} of {len(data)} bytes")
            os.fsync(self._fd)
        except OSError as exc:
            with contextlib.suppress(OSError):
                os.ftruncate(self._fd, start)  # no half row: the table stays as it was
            raise write_error(self.path, exc, "append a row to") from exc

    def close(self) -> None:
        """Close the file."""
        if self._fd is not None:
            os.close(self._fd)
            self._fd = None

    def finalise(self) -> None:
        """Rewrite the file sorted by ``run_id`` (last row wins for a repeated id), atomically."""
        self.close()
        rows = {int(r["run_id"]): r for r in self.rows()}
        with atomic_write(self.path, newline="", encoding="utf-8") as fh:
            fh.write(_line(self.columns))
            for k in sorted(rows):
                fh.write(_line([rows[k][c] for c in self.columns]))

    def __enter__(self) -> RunTable:
        return self

    def __exit__(self, *exc: Any) -> None:
        self.close()
