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
import sys
from collections.abc import Iterator, Mapping, Sequence
from pathlib import Path
from typing import Any

from ..core.errors import DataError, InvalidArgumentError
from ..core.files import atomic_write, write_error
from .spill_sort import sorted_last_wins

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
            end = fh.seek(0, os.SEEK_END)
            pos, block = end, 1 << 16
            while pos > 0:  # from the end backwards to the last newline: never the whole file
                start = max(0, pos - block)
                fh.seek(start)
                chunk = fh.read(pos - start)
                if pos == end and chunk.endswith(b"\n"):
                    return
                cut = chunk.rfind(b"\n")
                if cut >= 0:
                    pos = start + cut + 1
                    break
                pos = start
            fh.truncate(pos)
            fh.flush()
            os.fsync(fh.fileno())

    def _lines(self, fh: Any) -> Iterator[str]:
        """The file's complete lines as text, one at a time; a torn last line (a run killed
        mid-write) is left out. Binary data and text that is not UTF-8 are refused by line."""
        number = 0
        for raw in fh:
            number += 1
            if not raw.endswith(b"\n"):
                if number == 1:  # the header is written whole (atomically): this is not one
                    raise CorruptTableError(f"{self.path}: no complete header line; not a run table")
                if b"\x00" in raw:
                    raise CorruptTableError(f"{self.path}: its last line holds binary data (a NUL byte); "
                                            "not a run table")
                return
            if b"\x00" in raw:
                raise CorruptTableError(f"{self.path}: line {number} holds binary data (a NUL byte); not a run table")
            try:
                yield raw.decode("utf-8")
            except UnicodeDecodeError:
                if b"\x00" in fh.read(1 << 16):  # an image or archive, not a table with one bad line
                    raise CorruptTableError(f"{self.path}: holds binary data (a NUL byte); not a run table") from None
                raise CorruptTableError(f"{self.path}: line {number} is not UTF-8 text; not a run table") from None

    def iter_rows(self) -> Iterator[dict[str, str]]:
        """The complete rows in the file (as text), in file order, read one at a time.

        Raises
        ------
        CorruptTableError
            If the file is not UTF-8 text, its header is not this table's, or a complete
            row has the wrong number of cells, a ``run_id`` that is not a non-negative
            integer, a status not in ``statuses`` or a ``fixed`` column of another value.
        """
        if not self.path.exists():
            return
        with open(self.path, "rb") as fh:
            reader = csv.reader(self._lines(fh))
            try:
                header = next(reader, None)
                if header is None:
                    return
                if header != self.columns:
                    extra = [c for c in header if c not in self.columns]
                    missing = [c for c in self.columns if c not in header]
                    raise CorruptTableError(
                        f"{self.path}: its columns differ from this study's (was it written by other settings or "
                        f"another scenario?); columns only in the file: {extra[:5]}, only in this study: {missing[:5]}"
                    )
                for rec in reader:
                    yield self._checked(dict(zip(header, rec)), len(rec), reader.line_num)
            except csv.Error as exc:
                raise CorruptTableError(f"{self.path}: line {reader.line_num}: not CSV ({exc})") from None

    def _checked(self, row: dict[str, str], n_cells: int, line: int) -> dict[str, str]:
        if n_cells != len(self.columns):
            raise CorruptTableError(f"{self.path}: line {line} has {n_cells} cells, expected {len(self.columns)}")
        rid = row["run_id"]
        if not rid.isdigit():
            raise CorruptTableError(f"{self.path}: line {line}: run_id must be a non-negative integer, got {rid!r}")
        if self.statuses is not None and "status" in row and row["status"] not in self.statuses:
            raise CorruptTableError(f"{self.path}: line {line}: status must be one of {list(self.statuses)}, "
                                    f"got {row['status']!r}")
        for col, val in self.fixed.items():
            if row.get(col) != val:
                raise CorruptTableError(f"{self.path}: line {line}: {col} is {row.get(col)!r}, this study's is "
                                        f"{val!r} (a row of another scenario)")
        return row

    def rows(self) -> list[dict[str, str]]:
        """The complete rows in the file, as a list (see :meth:`iter_rows`)."""
        return list(self.iter_rows())

    def done(self) -> dict[int, str]:
        """``run_id`` to ``status`` of the rows already in the file (streamed: only these two
        values of each row are kept, so resuming a large sweep does not hold its table)."""
        return {int(r["run_id"]): sys.intern(r.get("status", "")) for r in self.iter_rows()}

    # -- writing ------------------------------------------------------------------

    def open(self) -> RunTable:
        """Open for appending: create with the header, or repair a torn last line."""
        if self.path.exists() and self.path.stat().st_size > 0:
            for _ in self.iter_rows():  # checks the file (streamed) before anything is cut off
                pass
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
        """Rewrite the file sorted by ``run_id`` (last row wins for a repeated id), atomically.

        The rows are streamed through an external merge sort
        (:func:`~balsi.analysis.spill_sort.sorted_last_wins`, temporary files next to the
        table), so a table of any length is sorted in bounded memory.
        """
        self.close()
        lines = ((int(r["run_id"]), _line([r[c] for c in self.columns])) for r in self.iter_rows())
        with atomic_write(self.path, newline="", encoding="utf-8") as fh:
            fh.write(_line(self.columns))
            for line in sorted_last_wins(lines, self.path.parent):
                fh.write(line)

    def __enter__(self) -> RunTable:
        return self

    def __exit__(self, *exc: Any) -> None:
        self.close()
