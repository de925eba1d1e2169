"""RunTable reads a large table row by row on resume, and repairs a torn last line from the end."""

from __future__ import annotations

import csv
import tracemalloc

import pytest

from balsi.analysis import CorruptTableError, RunTable

COLUMNS = ["run_id", "status", "note", "x"]


def _write(path, n):  # type: ignore[no-untyped-def]
    with path.open("w", newline="") as fh:
        w = csv.writer(fh, lineterminator="\n")
        w.writerow(COLUMNS)
        for i in range(n):
            w.writerow([i, "ok" if i % 7 else "failed", "a note, with a comma\nand a newline" if i % 5 == 0 else "-",
                        f"{i * 0.5:.17g}"])


def test_done_streams_the_rows_and_agrees_with_the_csv_module(tmp_path):
    path = tmp_path / "runs.csv"
    _write(path, 30_000)
    with path.open(newline="") as fh:
        expected = {int(r["run_id"]): r["status"] for r in csv.DictReader(fh)}
    table = RunTable(path, COLUMNS, statuses=("ok", "failed"))
    tracemalloc.start()
    done = table.done()
    _, peak_done = tracemalloc.get_traced_memory()
    tracemalloc.stop()
    assert done == expected
    tracemalloc.start()
    rows = table.rows()
    _, peak_rows = tracemalloc.get_traced_memory()
    tracemalloc.stop()
    assert len(rows) == 30_000
    # done() keeps (run_id, status) pairs only; the whole table as dicts is several times that
    assert peak_done < peak_rows / 4, (peak_done, peak_rows)


def test_a_torn_last_line_longer_than_a_read_block_is_cut_back_to_the_whole_rows(tmp_path):
    path = tmp_path / "runs.csv"
    _write(path, 50)
    whole = path.read_bytes()
    path.write_bytes(whole + b"50,ok," + b"y" * 200_000)  # killed while writing a very long row
    with RunTable(path, COLUMNS, statuses=("ok", "failed")).open():
        pass
    assert path.read_bytes() == whole


def test_a_table_without_a_torn_line_is_left_as_it_is(tmp_path):
    path = tmp_path / "runs.csv"
    _write(path, 10)
    whole = path.read_bytes()
    with RunTable(path, COLUMNS).open():
        pass
    assert path.read_bytes() == whole


def test_a_corrupt_row_far_down_is_reported_by_its_line(tmp_path):
    path = tmp_path / "runs.csv"
    _write(path, 2000)
    with path.open("a") as fh:
        fh.write("abc,ok,-,1\n")
    lines = path.read_text().count("\n")
    with pytest.raises(CorruptTableError, match=f"line {lines}: run_id must be a non-negative integer"):
        RunTable(path, COLUMNS).done()
