"""Output folders that cannot mislead: manifest, replace-or-refuse, staging clean-up, lock, unusable paths."""

import json
import os
import subprocess
import sys
import textwrap

import pytest

from balsi.core import OutputError, SizeLimitError
from balsi.core.checks import MAX_FIGURE_PIXELS, check_figure_size, check_output_size
from balsi.core.files import (
    LOCK_NAME,
    MANIFEST_NAME,
    STAGING_PREFIX,
    atomic_write_text,
    check_output_dir,
    read_manifest,
    staged_output,
)


def write_run(out, files):
    with staged_output(out) as stage:
        for name, text in files.items():
            if name.endswith("/"):
                (stage / name).mkdir()
                atomic_write_text(stage / name / "inner.txt", text)
            else:
                atomic_write_text(stage / name, text)


def listing(out):
    return sorted(p.name for p in out.iterdir())


def test_manifest_lists_what_the_run_wrote(tmp_path):
    out = tmp_path / "res"
    write_run(out, {"a.csv": "1", "fig.png": "2", "maps/": "3"})
    assert listing(out) == sorted([MANIFEST_NAME, "a.csv", "fig.png", "maps"])
    doc = json.loads((out / MANIFEST_NAME).read_text())
    assert doc["files"] == ["a.csv", "fig.png", "maps"] and doc["writer"].startswith("balsi ")
    assert read_manifest(out) == ["a.csv", "fig.png", "maps"]


def test_rerun_replaces_everything_the_previous_manifest_lists(tmp_path):
    out = tmp_path / "res"
    write_run(out, {"a.csv": "old", "stale.png": "old", "maps/": "old"})
    write_run(out, {"a.csv": "new", "maps/": "new"})
    assert listing(out) == sorted([MANIFEST_NAME, "a.csv", "maps"])  # no stale.png next to the new files
    assert (out / "a.csv").read_text() == "new" and (out / "maps" / "inner.txt").read_text() == "new"
    assert read_manifest(out) == ["a.csv", "maps"]


def test_failed_rerun_keeps_the_previous_run_whole(tmp_path):
    out = tmp_path / "res"
    write_run(out, {"a.csv": "old", "b.csv": "old"})
    with pytest.raises(KeyboardInterrupt):
        with staged_output(out) as stage:
            atomic_write_text(stage / "a.csv", "half")
            raise KeyboardInterrupt
    assert listing(out) == sorted([MANIFEST_NAME, "a.csv", "b.csv"])
    assert (out / "a.csv").read_text() == "old" and read_manifest(out) == ["a.csv", "b.csv"]


def test_foreign_non_empty_folder_is_refused(tmp_path):
    out = tmp_path / "thesis"
    out.mkdir()
    (out / "chapter1.tex").write_text("precious")
    with pytest.raises(OutputError, match=r"holds files that no balsi run wrote \(chapter1.tex\).*empty or new folder"):
        check_output_dir(out)
    with pytest.raises(OutputError, match="chapter1.tex"):
        write_run(out, {"a.csv": "1"})
    assert listing(out) == ["chapter1.tex"]


def test_a_file_added_by_hand_next_to_a_run_is_refused(tmp_path):
    out = tmp_path / "res"
    write_run(out, {"a.csv": "1"})
    (out / "notes.txt").write_text("mine")
    with pytest.raises(OutputError, match=r"\(notes.txt\)"):
        write_run(out, {"a.csv": "2"})
    assert (out / "notes.txt").read_text() == "mine" and (out / "a.csv").read_text() == "1"


def test_killed_runs_staging_folder_and_stale_lock_are_cleaned_up(tmp_path):
    out = tmp_path / "res"
    write_run(out, {"a.csv": "1"})
    # A run killed with SIGKILL while staging: its lock and staging folder stay behind.
    script = textwrap.dedent(f"""
        import os, signal
        from balsi.core.files import staged_output, atomic_write_text
        with staged_output({str(out)!r}) as stage:
            atomic_write_text(stage / "a.csv", "half")
            os.kill(os.getpid(), signal.SIGKILL)
    """)
    proc = subprocess.run([sys.executable, "-c", script], env={**os.environ}, capture_output=True)
    assert proc.returncode == -9
    assert (out / LOCK_NAME).exists() and any(p.name.startswith(STAGING_PREFIX) for p in out.iterdir())
    write_run(out, {"a.csv": "2"})
    assert listing(out) == sorted([MANIFEST_NAME, "a.csv"]) and (out / "a.csv").read_text() == "2"


def test_two_runs_into_one_folder_are_refused(tmp_path):
    out = tmp_path / "res"
    with staged_output(out) as stage:
        atomic_write_text(stage / "a.csv", "1")
        lock = json.loads((out / LOCK_NAME).read_text())
        assert lock["pid"] == os.getpid()
        pid = os.getpid()
        with pytest.raises(OutputError, match=rf"in use by another balsi run \(pid {pid} on .*choose another folder"):
            check_output_dir(out)
        with pytest.raises(OutputError, match="in use by another balsi run"):
            with staged_output(out):
                pass
    assert not (out / LOCK_NAME).exists()
    assert listing(out) == sorted([MANIFEST_NAME, "a.csv"])


def test_lock_of_a_live_other_process_is_respected(tmp_path):
    out = tmp_path / "res"
    out.mkdir()
    sleeper = subprocess.Popen([sys.executable, "-c", "import time; time.sleep(60)"])
    try:
        import socket

        (out / LOCK_NAME).write_text(json.dumps({"pid": sleeper.pid, "host": socket.gethostname()}))
        with pytest.raises(OutputError, match=f"pid {sleeper.pid}"):
            write_run(out, {"a.csv": "1"})
    finally:
        sleeper.kill()
        sleeper.wait()
    write_run(out, {"a.csv": "1"})  # its pid is dead now: the lock is taken over
    assert (out / "a.csv").read_text() == "1"


@pytest.mark.parametrize("bad", ["", "   ", None])
def test_empty_out_is_refused(bad):
    with pytest.raises(OutputError, match="must name a folder"):
        check_output_dir(bad)


def test_file_as_parent_is_refused(tmp_path):
    (tmp_path / "file").write_text("x")
    with pytest.raises(OutputError, match=r"cannot be created: .*file is a file, not a folder"):
        check_output_dir(tmp_path / "file" / "deeper" / "out")
    with pytest.raises(OutputError, match="exists and is not a folder"):
        check_output_dir(tmp_path / "file")


def test_unwritable_place_is_refused():
    # Root ignores file modes, so use a place no one can write: /proc.
    with pytest.raises(OutputError, match=r"/proc/balsi-out cannot be written: "):
        check_output_dir("/proc/balsi-out")


@pytest.mark.skipif(os.geteuid() == 0, reason="root ignores file modes")
def test_read_only_folder_is_refused(tmp_path):  # pragma: no cover - runs as a normal user only
    ro = tmp_path / "ro"
    ro.mkdir()
    ro.chmod(0o500)
    with pytest.raises(OutputError, match="cannot be written"):
        check_output_dir(ro / "out")


def test_corrupt_manifest_is_reported(tmp_path):
    out = tmp_path / "res"
    out.mkdir()
    (out / MANIFEST_NAME).write_bytes(b"\x00\xff garbage")
    with pytest.raises(OutputError, match="manifest .* cannot be read"):
        check_output_dir(out)
    (out / MANIFEST_NAME).write_text(json.dumps({"files": ["../../etc/passwd"]}))
    with pytest.raises(OutputError, match="not a balsi manifest"):
        check_output_dir(out)


# -- sizes that cannot fit ------------------------------------------------------------------


def test_huge_output_grid_is_refused_with_the_size():
    assert check_output_size(20.0, 0.01, 49) == 2001
    # 1e4 s every 1e-6 s: 1e10 samples x 49 values x 8 bytes = 3.92e12 bytes = 3.57 TiB.
    with pytest.raises(SizeLimitError, match=r"1e\+10 samples of 49 values: 3.57 TiB.*limit of 4 GiB.*at least 0.0009"):
        check_output_size(1e4, 1e-6, 49)
    with pytest.raises(SizeLimitError, match="1 KiB"):
        check_output_size(1.0, 0.001, 1, limit=1024)
    assert issubclass(SizeLimitError, ValueError)


@pytest.mark.parametrize("args, match", [((0.0, 0.01, 4), "horizon must be a positive"),
                                         ((1.0, float("nan"), 4), "--output-step must be a positive"),
                                         ((1.0, 0.1, 0), "n_signals must be a positive int")])
def test_output_size_argument_errors(args, match):
    with pytest.raises(ValueError, match=match):
        check_output_size(*args)


def test_huge_dpi_is_refused_with_the_pixels():
    assert check_figure_size(8.0, 4.5, 150) == (1200, 675)
    with pytest.raises(SizeLimitError, match=r"80000 x 45000 pixels .*use --dpi 1666 or less"):
        check_figure_size(8.0, 4.5, 10000)
    w, h = check_figure_size(10.0, 10.0, 1000)  # exactly at the limit
    assert w * h == MAX_FIGURE_PIXELS
    with pytest.raises(ValueError, match="--dpi must be a positive"):
        check_figure_size(8.0, 4.5, -1)
