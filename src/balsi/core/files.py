"""Atomic file output and output folders that cannot mislead.

A file appears complete or not at all, even after Ctrl-C. An output folder written with
:func:`staged_output` carries a manifest (``.balsi-manifest.json``) of what the run wrote;
the next run into it replaces all of that, and refuses a folder holding files that no
manifest explains. A lock file (``.balsi-lock``, with the writer's pid) refuses a second
run into the same folder while the first is alive; a dead writer's lock is taken over and
its staging folder removed.
"""

from __future__ import annotations

import contextlib
import datetime
import errno
import json
import os
import shutil
import socket
import tempfile
from collections.abc import Iterator
from pathlib import Path
from typing import IO, Any

from .errors import OutputError
from .version import __version__

__all__ = [
    "atomic_write",
    "atomic_write_text",
    "atomic_write_bytes",
    "staged_output",
    "check_output_dir",
    "read_manifest",
    "MANIFEST_NAME",
    "LOCK_NAME",
    "STAGING_PREFIX",
]

#: The manifest a staged run leaves in its output folder.
MANIFEST_NAME = ".balsi-manifest.json"
#: The lock file held while a run writes a folder.
LOCK_NAME = ".balsi-lock"
#: Prefix of the staging folder inside the output folder.
STAGING_PREFIX = ".balsi-staging-"
_OWN = (MANIFEST_NAME, LOCK_NAME)


@contextlib.contextmanager
def atomic_write(path: str | os.PathLike[str], mode: str = "w", **kwargs: Any) -> Iterator[IO[Any]]:
    """Open a temporary file next to ``path``; move it into place only if the block succeeds.

    Parameters
    ----------
    path : path-like
        Destination; its folder must exist.
    mode : {"w", "wb"}
        Text or binary.
    **kwargs
        Passed to :func:`open` (for example ``encoding`` or ``newline``).

    Examples
    --------
    >>> import tempfile, pathlib
    >>> target = pathlib.Path(tempfile.mkdtemp()) / "out.txt"
    >>> with atomic_write(target) as fh:
    ...     _ = fh.write("done")
    >>> target.read_text()
    'done'
    """
    if mode not in ("w", "wb"):
        raise ValueError(f"mode must be 'w' or 'wb', got {mode!r}")
    path = Path(path)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".part", dir=path.parent)
    try:
        with os.fdopen(fd, mode, **kwargs) as fh:
            yield fh
            fh.flush()
            os.fsync(fh.fileno())
        os.chmod(tmp, 0o666 & ~_umask())  # mkstemp creates 0600; give the usual mode
        os.replace(tmp, path)
    except BaseException:
        with contextlib.suppress(FileNotFoundError):
            os.unlink(tmp)
        raise


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


def atomic_write_text(path: str | os.PathLike[str], text: str, encoding: str = "utf-8") -> None:
    """Write ``text`` to ``path`` atomically.

    Parameters
    ----------
    path : path-like
        Destination.
    text : str
        Content.
    encoding : str
        Text encoding.

    Examples
    --------
    >>> import tempfile, pathlib
    >>> target = pathlib.Path(tempfile.mkdtemp()) / "note.txt"
    >>> atomic_write_text(target, "hello")
    >>> target.read_text()
    'hello'
    """
    with atomic_write(path, "w", encoding=encoding) as fh:
        fh.write(text)


def atomic_write_bytes(path: str | os.PathLike[str], data: bytes) -> None:
    """Write ``data`` to ``path`` atomically.

    Parameters
    ----------
    path : path-like
        Destination.
    data : bytes
        Content.

    Examples
    --------
    >>> import tempfile, pathlib
    >>> target = pathlib.Path(tempfile.mkdtemp()) / "blob.bin"
    >>> atomic_write_bytes(target, b"BaLSI")
    >>> target.read_bytes()
    b'BaLSI'
    """
    with atomic_write(path, "wb") as fh:
        fh.write(data)


def _is_own(name: str) -> bool:
    return name in _OWN or name.startswith(STAGING_PREFIX) or (name.startswith(".") and name.endswith(".part"))


def read_manifest(out: str | os.PathLike[str]) -> list[str] | None:
    """The names the last staged run listed in ``out``'s manifest (None without a manifest).

    Parameters
    ----------
    out : path-like
        An output folder.

    Raises
    ------
    OutputError
        The manifest exists but cannot be read as one.

    Examples
    --------
    >>> import tempfile, pathlib
    >>> out = pathlib.Path(tempfile.mkdtemp())
    >>> with staged_output(out) as stage:
    ...     atomic_write_text(stage / "a.txt", "1")
    >>> read_manifest(out)
    ['a.txt']
    """
    path = Path(out) / MANIFEST_NAME
    try:
        doc = json.loads(path.read_text(encoding="utf-8"))
    except FileNotFoundError:
        return None
    except (OSError, ValueError) as exc:
        raise OutputError(f"the manifest {path} cannot be read ({exc}); remove it and the files of that run") from exc
    files = doc.get("files") if isinstance(doc, dict) else None
    if not isinstance(files, list) or not all(isinstance(f, str) and f and "/" not in f for f in files):
        raise OutputError(f"the manifest {path} is not a balsi manifest (no list of file names)")
    return files


def _pid_alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:  # exists, another user's
        return True
    return True


def _lock_holder(out: Path) -> tuple[int, str] | None:
    """(pid, host) of a live lock on ``out``, or None (no lock, or a stale one)."""
    try:
        doc = json.loads((out / LOCK_NAME).read_text(encoding="utf-8"))
        pid, host = int(doc["pid"]), str(doc["host"])
    except FileNotFoundError:
        return None
    except (OSError, ValueError, KeyError, TypeError):
        return None  # unreadable: a writer killed while writing it
    if host == socket.gethostname() and not _pid_alive(pid):
        return None
    return pid, host


def _in_use_message(out: Path, holder: tuple[int, str]) -> str:
    return (
        f"output folder {out} is in use by another balsi run (pid {holder[0]} on {holder[1]}); "
        f"wait for it to finish or choose another folder (if no such run exists, remove {out / LOCK_NAME})"
    )


def check_output_dir(out: Any, *, what: str = "--out") -> Path:
    """Check that ``out`` can take a run's output, before any work is done; create it.

    It refuses an empty path, a path whose parent is a file, a place that cannot be
    written, a folder with files that no balsi manifest lists (a foreign, non-empty
    folder) and a folder that another live run is writing.

    Parameters
    ----------
    out : str or path-like
        The output folder.
    what : str
        How to name it in messages (the CLI option).

    Returns
    -------
    pathlib.Path
        The folder, which now exists.

    Raises
    ------
    OutputError
        When the folder cannot be used; the message says why.

    Examples
    --------
    >>> import tempfile, pathlib
    >>> base = pathlib.Path(tempfile.mkdtemp())
    >>> check_output_dir(base / "new").is_dir()
    True
    >>> (base / "file").write_text("x")
    1
    >>> try:
    ...     check_output_dir(base / "file" / "out")
    ... except OutputError as exc:
    ...     print("is a file" in str(exc))
    True
    """
    if out is None or (isinstance(out, str) and not out.strip()):
        raise OutputError(f"{what} must name a folder, got {out!r}")
    try:
        path = Path(out)
    except TypeError as exc:
        raise OutputError(f"{what} must be a path, got {out!r}") from exc
    if path.exists() and not path.is_dir():
        raise OutputError(f"{what} {path} exists and is not a folder")
    parent = path
    while not parent.exists() and parent != parent.parent:
        parent = parent.parent
    if parent.exists() and not parent.is_dir():
        raise OutputError(f"{what} {path} cannot be created: {parent} is a file, not a folder")
    try:
        path.mkdir(parents=True, exist_ok=True)
        fd, probe = tempfile.mkstemp(prefix=".balsi-probe-", dir=path)
        os.close(fd)
        os.unlink(probe)
    except OSError as exc:
        reason = os.strerror(exc.errno) if exc.errno else str(exc)
        if exc.errno in (errno.EROFS, errno.EACCES, errno.EPERM):
            reason += " (a read-only or protected place)"
        raise OutputError(f"{what} {path} cannot be written: {reason}") from exc
    holder = _lock_holder(path)
    if holder is not None:
        raise OutputError(_in_use_message(path, holder))
    listed = set(read_manifest(path) or ())
    foreign = sorted(p.name for p in path.iterdir() if not _is_own(p.name) and p.name not in listed)
    if foreign:
        shown = ", ".join(foreign[:5]) + (f" and {len(foreign) - 5} more" if len(foreign) > 5 else "")
        raise OutputError(
            f"{what} {path} holds files that no balsi run wrote ({shown}); balsi replaces only what its "
            "manifest lists, so choose an empty or new folder, or remove them"
        )
    return path


@contextlib.contextmanager
def _locked(out: Path) -> Iterator[None]:
    """Hold ``out``'s lock file for the block; take over a dead writer's lock."""
    lock = out / LOCK_NAME
    record = json.dumps({"pid": os.getpid(), "host": socket.gethostname()})
    for attempt in range(2):
        try:
            fd = os.open(lock, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o644)
        except FileExistsError:
            holder = _lock_holder(out)
            if holder is not None or attempt:
                raise OutputError(_in_use_message(out, holder or (-1, "?"))) from None
            with contextlib.suppress(FileNotFoundError):
                lock.unlink()  # stale: its writer is dead
            continue
        with os.fdopen(fd, "w", encoding="utf-8") as fh:
            fh.write(record)
        break
    try:
        yield
    finally:
        with contextlib.suppress(OSError):
            if lock.read_text(encoding="utf-8") == record:
                lock.unlink()


def _remove(path: Path) -> None:
    if path.is_dir() and not path.is_symlink():
        shutil.rmtree(path)
    else:
        with contextlib.suppress(FileNotFoundError):
            path.unlink()


def _write_manifest(out: Path, names: list[str]) -> None:
    doc = {
        "files": sorted(names),
        "writer": f"balsi {__version__}",
        "written": datetime.datetime.now(datetime.UTC).isoformat(timespec="seconds"),
    }
    atomic_write_text(out / MANIFEST_NAME, json.dumps(doc, indent=1) + "\n")


@contextlib.contextmanager
def staged_output(out: str | os.PathLike[str]) -> Iterator[Path]:
    """A staging folder inside ``out`` whose files replace the previous run's only if the block succeeds.

    ``out`` is checked first (:func:`check_output_dir`) and locked for the block. After
    the block, each staged entry moves into ``out`` with an atomic rename, the entries of
    the previous run's manifest that this run did not write are removed, and the
    manifest then lists exactly this run's entries. After an error or Ctrl-C ``out``
    holds its previous files, never a half-written one; a staging folder left by a
    killed run is removed by the next run.

    Parameters
    ----------
    out : path-like
        The output folder (created if missing).

    Raises
    ------
    OutputError
        If ``out`` cannot be used (see :func:`check_output_dir`) or another run holds it.

    Examples
    --------
    >>> import tempfile, pathlib
    >>> out = pathlib.Path(tempfile.mkdtemp()) / "results"
    >>> with staged_output(out) as stage:
    ...     atomic_write_text(stage / "a.txt", "1")
    >>> with staged_output(out) as stage:  # a rerun replaces everything the first one wrote
    ...     atomic_write_text(stage / "b.txt", "2")
    >>> sorted(p.name for p in out.iterdir())
    ['.balsi-manifest.json', 'b.txt']
    """
    out = check_output_dir(out)
    with _locked(out):
        for old in out.glob(STAGING_PREFIX + "*"):  # we hold the lock: these are a killed run's
            shutil.rmtree(old, ignore_errors=True)
        previous = read_manifest(out) or []
        stage = Path(tempfile.mkdtemp(prefix=STAGING_PREFIX, dir=out))
        try:
            yield stage
            new = sorted(p.name for p in stage.iterdir())
            # The manifest always covers what is in the folder, even if this is killed midway.
            _write_manifest(out, sorted(set(previous) | set(new)))
            for name in new:
                target = out / name
                if target.is_dir() and not target.is_symlink():
                    shutil.rmtree(target)
                (stage / name).replace(target)
            for name in set(previous) - set(new):
                _remove(out / name)
            _write_manifest(out, new)
        finally:
            shutil.rmtree(stage, ignore_errors=True)
