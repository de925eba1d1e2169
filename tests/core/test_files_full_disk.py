"""A full (or read-only) disk: every writer names the file and what happened, and leaves no half file or row."""

from __future__ import annotations

import errno
import os
import tempfile

import pytest

from balsi.analysis import RunTable, load_table
from balsi.cli.main import main
from balsi.core.errors import OutputError
from balsi.core.files import MANIFEST_NAME, atomic_write, atomic_write_text

COLUMNS = ["run_id", "status", "x"]


def _full_disk_after(monkeypatch, module, fraction: float) -> None:
    """``module.os.write`` writes only ``fraction`` of what it is given (a disk that fills up)."""
    real = os.write

    def write(fd, data):
        return real(fd, bytes(data)[: int(len(data) * fraction)])

    monkeypatch.setattr(module.os, "write", write)


def test_a_row_that_does_not_fit_is_not_left_half_written(tmp_path, monkeypatch):
    import balsi.analysis.table as table_module

    path = tmp_path / "runs.csv"
    table = RunTable(path, COLUMNS).open()
    table.append({"run_id": 0, "status": "ok", "x": 1.5})
    before = path.read_bytes()
    _full_disk_after(monkeypatch, table_module, 0.5)
    with pytest.raises(OutputError, match=rf"^cannot append a row to {path}: no space left on the device "
                                          r"\(errno ENOSPC\); the file is as it was before"):
        table.append({"run_id": 1, "status": "ok", "x": 2.5})
    assert path.read_bytes() == before  # whole rows only
    monkeypatch.undo()
    table.append({"run_id": 2, "status": "ok", "x": 3.5})  # the disk has room again: appending goes on
    table.close()
    assert load_table(path)["run_id"].tolist() == [0, 2]


def test_a_row_whose_fsync_fails_is_cut_off(tmp_path, monkeypatch):
    path = tmp_path / "runs.csv"
    table = RunTable(path, COLUMNS).open()
    before = path.read_bytes()

    def fsync(fd):
        raise OSError(errno.EDQUOT, "Disk quota exceeded")

    monkeypatch.setattr(os, "fsync", fsync)
    with pytest.raises(OutputError, match="the disk quota is exhausted"):
        table.append({"run_id": 0, "status": "ok", "x": 1.0})
    monkeypatch.undo()
    table.close()
    assert path.read_bytes() == before


def test_atomic_writers_keep_the_previous_file_and_name_it(tmp_path, monkeypatch):
    path = tmp_path / "summary.json"
    atomic_write_text(path, "previous")

    def fsync(fd):
        raise OSError(errno.ENOSPC, "No space left on device")

    monkeypatch.setattr(os, "fsync", fsync)
    with pytest.raises(OutputError, match=rf"^cannot write {path}: no space left on the device"):
        atomic_write_text(path, "new text" * 1000)
    with pytest.raises(OutputError, match="no space left"):
        with atomic_write(path, "wb") as fh:
            fh.write(b"x")
    monkeypatch.undo()
    assert path.read_text() == "previous" and sorted(p.name for p in tmp_path.iterdir()) == ["summary.json"]

    def read_only(*args, **kwargs):
        raise OSError(errno.EROFS, "Read-only file system")

    monkeypatch.setattr(tempfile, "mkstemp", read_only)
    with pytest.raises(OutputError, match=rf"^cannot write {path}: the file system is read-only \(errno EROFS\)"):
        atomic_write_text(path, "new")


def test_cli_run_on_a_full_disk_says_so_and_keeps_the_previous_result(tmp_path, monkeypatch, capsys):
    out = tmp_path / "run"
    argv = ["run", "pendulum", "--out", str(out), "--no-figures", "--quiet", "--set", "simulation.horizon=1"]
    assert main(argv) == 0
    capsys.readouterr()  # the first run's own messages (its identifier never updates in 1 s)
    before = {p.name: p.read_bytes() for p in out.iterdir()}

    def fsync(fd):
        raise OSError(errno.ENOSPC, "No space left on device")

    monkeypatch.setattr(os, "fsync", fsync)
    assert main([*argv, "--set", "simulation.horizon=2"]) == 2
    err = capsys.readouterr().err
    assert err.startswith(f"balsi run: error: cannot write {out}/") and "no space left on the device" in err
    assert "Traceback" not in err
    monkeypatch.undo()
    assert {p.name: p.read_bytes() for p in out.iterdir()} == before and MANIFEST_NAME in before


def test_cli_sweep_on_a_full_disk_keeps_whole_rows(tmp_path, monkeypatch, capsys):
    import balsi.analysis.table as table_module

    out = tmp_path / "sweep"
    argv = ["sweep", "pendulum", "--n", "3", "--out", str(out), "--workers", "0", "--no-figures", "--quiet",
            "--set", "simulation.horizon=0.5", "--vary", "controller.alpha=uniform(1, 2)"]
    real, calls = os.write, []

    def write(fd, data):  # the second row finds the disk full after 10 bytes
        calls.append(fd)
        return real(fd, bytes(data)[:10] if len(calls) == 2 else data)

    monkeypatch.setattr(table_module.os, "write", write)
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert err.startswith(f"balsi sweep: error: cannot append a row to {out / 'runs.csv'}: no space left")
    monkeypatch.undo()
    text = (out / "runs.csv").read_text()
    assert text.endswith("\n") and len(load_table(out)) == 1
    assert main([*argv, "--resume"]) == 0  # space again: the sweep resumes from the whole rows
    assert load_table(out)["status"].tolist() == ["ok"] * 3


def test_building_a_builtin_fmu_on_a_read_only_cache_says_where(tmp_path, monkeypatch):
    from balsi.core.errors import ScenarioError
    from balsi.scenario.fmu_cache import builtin_fmu

    monkeypatch.setenv("BALSI_CACHE_DIR", str(tmp_path / "cache"))

    def read_only(*args, **kwargs):
        raise OSError(errno.EROFS, "Read-only file system")

    monkeypatch.setattr(tempfile, "mkdtemp", read_only)
    with pytest.raises(ScenarioError, match=r"^plant.fmu: cannot build 'builtin:TwoLinkArm-fmi2': cannot write into "
                                            r".*cache/fmus/\w+: the file system is read-only \(errno EROFS\); "
                                            "nothing was built"):
        builtin_fmu("builtin:TwoLinkArm-fmi2")
