"""RunTable reads a large table row by row on resume, and repairs a torn last line from the end."""

from __future__ import annotations

import csv
import io
import random
import tracemalloc

import pytest

from balsi.analysis import CorruptTableError, RunTable, spill_sort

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


def _expected_finalised(path) -> bytes:  # type: ignore[no-untyped-def]
    """What finalise must write, by the csv module: last row of each run_id wins, sorted by run_id."""
    with path.open(newline="", encoding="utf-8") as fh:
        reader = csv.reader(fh)
        header = next(reader)
        last = {int(r[0]): r for r in reader}
    out = io.StringIO()
    w = csv.writer(out, lineterminator="\n")
    w.writerow(header)
    for k in sorted(last):
        w.writerow(last[k])
    return out.getvalue().encode("utf-8")


def _write_shuffled(path, n, seed=3):  # type: ignore[no-untyped-def]
    """n runs in random order, a tenth of them written twice (a retried run: the second row wins)."""
    rng = random.Random(seed)
    order = list(range(n)) + rng.sample(range(n), n // 10)
    rng.shuffle(order)
    with path.open("w", newline="") as fh:
        w = csv.writer(fh, lineterminator="\n")
        w.writerow(COLUMNS)
        for seq, i in enumerate(order):
            w.writerow([i, "ok" if i % 7 else "failed", "a note, with a comma\nand a newline" if i % 5 == 0 else "-",
                        f"{seq * 0.5:.17g}"])


@pytest.mark.parametrize("chunk", [None, 700])
def test_finalise_sorts_with_last_row_winning_as_the_csv_module_does(tmp_path, monkeypatch, chunk):
    if chunk is not None:  # many spilled runs, merged in several rounds
        monkeypatch.setattr(spill_sort, "SORT_CHUNK", chunk)
        monkeypatch.setattr(spill_sort, "SORT_FAN_IN", 4)
    path = tmp_path / "runs.csv"
    _write_shuffled(path, 5000)
    expected = _expected_finalised(path)
    RunTable(path, COLUMNS, statuses=("ok", "failed")).finalise()
    assert path.read_bytes() == expected
    assert sorted(p.name for p in tmp_path.iterdir()) == ["runs.csv"]  # no temporary file left


def test_finalise_streams_in_bounded_memory(tmp_path, monkeypatch):
    monkeypatch.setattr(spill_sort, "SORT_CHUNK", 400)
    monkeypatch.setattr(spill_sort, "SORT_FAN_IN", 8)
    peaks = {}
    for n in (6_000, 12_000):
        path = tmp_path / f"runs-{n}.csv"
        _write_shuffled(path, n)
        expected = _expected_finalised(path)
        table = RunTable(path, COLUMNS, statuses=("ok", "failed"))
        tracemalloc.start()
        table.finalise()
        _, peaks[n] = tracemalloc.get_traced_memory()
        tracemalloc.stop()
        assert path.read_bytes() == expected
    tracemalloc.start()
    rows = table.rows()
    _, peak_rows = tracemalloc.get_traced_memory()
    tracemalloc.stop()
    assert len(rows) == 12_000
    # Twice the rows, not twice the memory; and far below holding the table as dicts.
    assert peaks[12_000] < 1.3 * peaks[6_000], peaks
    assert peaks[12_000] < peak_rows / 4, (peaks, peak_rows)


def test_a_corrupt_row_stops_finalise_and_leaves_the_table_as_it_was(tmp_path, monkeypatch):
    monkeypatch.setattr(spill_sort, "SORT_CHUNK", 100)
    path = tmp_path / "runs.csv"
    _write_shuffled(path, 1000)
    with path.open("a") as fh:
        fh.write("abc,ok,-,1\n")
    before = path.read_bytes()
    with pytest.raises(CorruptTableError, match="run_id must be a non-negative integer"):
        RunTable(path, COLUMNS).finalise()
    assert path.read_bytes() == before
    assert sorted(p.name for p in tmp_path.iterdir()) == ["runs.csv"]
