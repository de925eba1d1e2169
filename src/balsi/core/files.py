"""Atomic file output and output folders that cannot mislead.

A file appears complete or not at all, even after Ctrl-C or on a full disk (the error
then names the file and what happened: :func:`write_error`). An output folder written
with :func:`staged_output` carries a manifest (``.balsi-manifest.json``) of what the run
wrote and which kind of result it is (the command that wrote it: ``run``, ``paper``,
``sweep`` ...). A folder belongs to one kind of result: the same kind written again
replaces all of the previous result; another kind is refused unless the caller says
``overwrite``; a folder holding files that no manifest explains is always refused. A
lock file (``.balsi-lock``, with the writer's pid) refuses a second run into the same
folder while the first is alive; a dead writer's lock is taken over and its staging
folder removed.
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
    "read_manifest_kind",
    "write_manifest",
    "check_result_kind",
    "check_new_files",
    "foreign_entries",
    "check_no_foreign",
    "write_error",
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
    try:
        fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".part", dir=path.parent)
    except OSError as exc:
        raise write_error(path, exc) from exc
    writing = True  # an OSError while the caller's block writes or while closing is a write error
    try:
        with os.fdopen(fd, mode, **kwargs) as fh:
            writing = False
            yield fh
            writing = True
            fh.flush()
            os.fsync(fh.fileno())
        os.chmod(tmp, 0o666 & ~_umask())  # mkstemp creates 0600; give the usual mode
        os.replace(tmp, path)
    except BaseException as exc:
        with contextlib.suppress(OSError):
            os.unlink(tmp)
        if isinstance(exc, OSError) and (writing or exc.errno in _WRITE_ERRORS):
            raise write_error(path, exc) from exc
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
    # ".balsi-*": balsi's own bookkeeping (manifest, locks, staging folders, probes).
    return name in _OWN or name.startswith(".balsi-") or (name.startswith(".") and name.endswith(".part"))


#: What an errno of a failed write means, for the message.
_WRITE_ERRORS = {
    errno.ENOSPC: "no space left on the device",
    errno.EDQUOT: "the disk quota is exhausted",
    errno.EROFS: "the file system is read-only",
    errno.EACCES: "permission denied",
    errno.EPERM: "operation not permitted",
    errno.EFBIG: "the file is too large for the file system",
    errno.EIO: "an input/output error on the device",
}


def write_error(path: str | os.PathLike[str], exc: OSError, what: str = "write",
                left: str = "the file is as it was before") -> OutputError:
    """The :class:`OutputError` of a failed write: which file, what happened, what is left.

    Parameters
    ----------
    path : path-like
        The file that could not be written.
    exc : OSError
        The error.
    what : str
        The operation ("write", "append a row to", ...).
    left : str
        What the failure left on disk.

    Examples
    --------
    >>> print(write_error("out/runs.csv", OSError(errno.ENOSPC, "No space left on device")))
    cannot write out/runs.csv: no space left on the device (errno ENOSPC); the file is as it was before
    """
    reason = _WRITE_ERRORS.get(exc.errno or -1) or (os.strerror(exc.errno) if exc.errno else str(exc))
    code = f" (errno {errno.errorcode[exc.errno]})" if exc.errno is not None and exc.errno in errno.errorcode else ""
    return OutputError(f"cannot {what} {path}: {reason}{code}; {left}")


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


def foreign_entries(out: str | os.PathLike[str], also: tuple[str, ...] | list[str] = ()) -> list[str]:
    """The entries of ``out`` that no balsi manifest lists, that are not balsi's bookkeeping
    (``.balsi-*``, ``.*.part``) and not in ``also``: files balsi did not write.

    Parameters
    ----------
    out : path-like
        An existing folder.
    also : sequence of str
        More names to accept.

    Examples
    --------
    >>> import tempfile, pathlib
    >>> out = pathlib.Path(tempfile.mkdtemp())
    >>> _ = (out / "notes.txt").write_text("mine")
    >>> foreign_entries(out), foreign_entries(out, ["notes.txt"])
    (['notes.txt'], [])
    """
    listed = set(read_manifest(out) or ()) | set(also)
    return sorted(p.name for p in Path(out).iterdir() if not _is_own(p.name) and p.name not in listed)


def check_no_foreign(out: str | os.PathLike[str], also: tuple[str, ...] | list[str] = (), what: str = "--out") -> None:
    """Refuse a folder holding :func:`foreign_entries` (files balsi did not write).

    Parameters
    ----------
    out : path-like
        An existing folder.
    also : sequence of str
        More names to accept.
    what : str
        How to name the folder in the message.

    Raises
    ------
    OutputError
        Listing (up to five of) the files.

    Examples
    --------
    >>> import tempfile, pathlib
    >>> check_no_foreign(pathlib.Path(tempfile.mkdtemp()))
    """
    foreign = foreign_entries(out, also)
    if foreign:
        shown = ", ".join(foreign[:5]) + (f" and {len(foreign) - 5} more" if len(foreign) > 5 else "")
        raise OutputError(f"{what} {out} holds files that no balsi run wrote ({shown}); balsi replaces only what "
                          "its manifest lists, so choose an empty or new folder, or remove them")


def read_manifest_kind(out: str | os.PathLike[str]) -> str | None:
    """The kind of result (the command) ``out``'s manifest records; None without one, or for a
    manifest that records none (written by an older balsi).

    Parameters
    ----------
    out : path-like
        An output folder.

    Examples
    --------
    >>> import tempfile, pathlib
    >>> out = pathlib.Path(tempfile.mkdtemp())
    >>> with staged_output(out, kind="run") as stage:
    ...     atomic_write_text(stage / "a.txt", "1")
    >>> read_manifest_kind(out)
    'run'
    """
    if read_manifest(out) is None:
        return None
    doc = json.loads((Path(out) / MANIFEST_NAME).read_text(encoding="utf-8"))
    kind = doc.get("kind")
    return kind if isinstance(kind, str) else None


def _describe_kind(kind: str | None) -> str:
    return f"`balsi {kind}`" if kind else "an earlier balsi version (it records no kind)"


def check_result_kind(out: str | os.PathLike[str], kind: str | None, *, overwrite: bool = False,
                      what: str = "--out") -> None:
    """Refuse to write a result of ``kind`` into a folder holding a result of another kind.

    Parameters
    ----------
    out : path-like
        An existing output folder.
    kind : str or None
        The kind about to be written (the command: ``"run"``, ``"sweep"``, ...); None
        checks nothing.
    overwrite : bool
        The user asked to replace whatever result the folder holds.
    what : str
        How to name the folder in the message.

    Raises
    ------
    OutputError
        Naming the kind found and how to replace it.

    Examples
    --------
    >>> import tempfile, pathlib
    >>> out = pathlib.Path(tempfile.mkdtemp())
    >>> with staged_output(out, kind="run") as stage:
    ...     atomic_write_text(stage / "a.txt", "1")
    >>> try:
    ...     check_result_kind(out, "sweep")
    ... except OutputError as exc:
    ...     print(str(exc).split(", which holds ")[1])
    the result of `balsi run` (a.txt); choose another folder, or pass --overwrite to replace it
    """
    listed = read_manifest(out)
    if kind is None or overwrite or not listed:
        return
    old = read_manifest_kind(out)
    if old != kind:
        shown = ", ".join(listed[:5]) + (f" and {len(listed) - 5} more" if len(listed) > 5 else "")
        raise OutputError(
            f"{what}: expected a new folder or one holding a result of `balsi {kind}`, got {out}, which holds "
            f"the result of {_describe_kind(old)} ({shown}); choose another folder, or pass --overwrite to replace it"
        )


def check_new_files(out: str | os.PathLike[str], names: list[str], *, overwrite: bool = False,
                    what: str = "--out") -> Path:
    """Check a folder that will receive the files ``names`` (added to whatever else it holds).

    Nothing is replaced unless asked: an existing file of one of those names, or a folder
    holding a balsi result (a manifest), is refused unless ``overwrite``. The folder is not
    created (the writer creates it when the files are ready, so a failure leaves none);
    its nearest existing parent must be a folder.

    Parameters
    ----------
    out : path-like
        The folder.
    names : list of str
        The file names about to be written into it.
    overwrite : bool
        The user asked to replace existing files of those names.
    what : str
        How to name the folder in the message.

    Returns
    -------
    pathlib.Path
        The folder.

    Examples
    --------
    >>> import tempfile, pathlib
    >>> out = pathlib.Path(tempfile.mkdtemp())
    >>> _ = (out / "arm.fmu").write_text("old")
    >>> try:
    ...     check_new_files(out, ["arm.fmu"])
    ... except OutputError as exc:
    ...     print(str(exc).split("; ")[1])
    choose another folder, or pass --overwrite to replace it (or remove it)
    """
    if out is None or (isinstance(out, str) and not out.strip()) or str(out).strip() == "":
        raise OutputError(f"{what}: expected a folder, got an empty path")
    path = Path(out)
    if path.exists() and not path.is_dir():
        raise OutputError(f"{what} {path} exists and is not a folder")
    if not overwrite:
        if read_manifest(path) if path.is_dir() else None:
            raise OutputError(f"{what}: {path} holds the result of {_describe_kind(read_manifest_kind(path))}; "
                              "choose another folder, or pass --overwrite to write into it anyway")
        present = [n for n in names if (path / n).exists()]
        if present:
            raise OutputError(f"{what}: {path} already holds {', '.join(present)}; choose another folder, "
                              f"or pass --overwrite to replace {'them' if len(present) > 1 else 'it'} "
                              f"(or remove {'them' if len(present) > 1 else 'it'})")
    parent = path
    while not parent.exists() and parent != parent.parent:
        parent = parent.parent
    if not parent.is_dir():
        raise OutputError(f"{what} {path} cannot be created: {parent} is a file, not a folder")
    return path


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


def check_output_dir(out: Any, *, what: str = "--out", kind: str | None = None, overwrite: bool = False,
                     create: bool = False) -> Path:
    """Check that ``out`` can take a run's output, before any work is done.

    It refuses an empty path, a path whose parent is a file, a place that cannot be
    written, a folder with files that no balsi manifest lists (a foreign, non-empty
    folder), a folder holding a result of another kind than ``kind`` (unless
    ``overwrite``) and a folder that another live run is writing. A missing folder is
    not created unless ``create``: a command that fails later leaves no empty folder
    behind (its nearest existing parent is probed for writing instead).

    Parameters
    ----------
    out : str or path-like
        The output folder.
    what : str
        How to name it in messages (the CLI option).
    kind : str, optional
        The kind of result about to be written (see :func:`check_result_kind`).
    overwrite : bool
        Replace a result of another kind.
    create : bool
        Create the folder (what :func:`staged_output` does when it starts writing).

    Returns
    -------
    pathlib.Path
        The folder (it exists if it did before, or if ``create``).

    Raises
    ------
    OutputError
        When the folder cannot be used; the message says why.

    Examples
    --------
    >>> import tempfile, pathlib
    >>> base = pathlib.Path(tempfile.mkdtemp())
    >>> check_output_dir(base / "new").exists(), check_output_dir(base / "new", create=True).is_dir()
    (False, True)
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
    if path.is_symlink() and not path.exists():  # found now, not when the results are written
        raise OutputError(f"{what} {path} is a link to {os.readlink(path)!r}, which does not exist; "
                          "remove the link or choose another folder")
    parent = path
    while not parent.exists() and parent != parent.parent:
        parent = parent.parent
    if parent.exists() and not parent.is_dir():
        raise OutputError(f"{what} {path} cannot be created: {parent} is a file, not a folder")
    try:
        if create:
            path.mkdir(parents=True, exist_ok=True)
        fd, probe = tempfile.mkstemp(prefix=".balsi-probe-", dir=path if path.is_dir() else parent)
        os.close(fd)
        os.unlink(probe)
    except OSError as exc:
        reason = os.strerror(exc.errno) if exc.errno else str(exc)
        if exc.errno in (errno.EROFS, errno.EACCES, errno.EPERM):
            reason += " (a read-only or protected place)"
        raise OutputError(f"{what} {path} cannot be written: {reason}") from exc
    if not path.is_dir():
        return path  # nothing there yet: no lock, no earlier result, no foreign file
    holder = _lock_holder(path)
    if holder is not None:
        raise OutputError(_in_use_message(path, holder))
    check_result_kind(path, kind, overwrite=overwrite, what=what)
    check_no_foreign(path, what=what)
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


def write_manifest(out: str | os.PathLike[str], names: list[str], kind: str | None = None) -> None:
    """Write ``out``'s manifest: the entries of the result in it and its kind.

    Parameters
    ----------
    out : path-like
        The output folder.
    names : list of str
        Its entries (file and folder names).
    kind : str, optional
        The kind of result (the command that wrote it).

    Examples
    --------
    >>> import tempfile, pathlib
    >>> out = pathlib.Path(tempfile.mkdtemp())
    >>> write_manifest(out, ["runs.csv"], "sweep")
    >>> read_manifest(out), read_manifest_kind(out)
    (['runs.csv'], 'sweep')
    """
    doc: dict[str, Any] = {"files": sorted(names)}
    if kind is not None:
        doc["kind"] = kind
    doc["writer"] = f"balsi {__version__}"
    doc["written"] = datetime.datetime.now(datetime.UTC).isoformat(timespec="seconds")
    atomic_write_text(Path(out) / MANIFEST_NAME, json.dumps(doc, indent=1) + "\n")


@contextlib.contextmanager
def staged_output(out: str | os.PathLike[str], *, kind: str | None = None,
                  overwrite: bool = False) -> Iterator[Path]:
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
    kind : str, optional
        The kind of result (the command), recorded in the manifest; a folder holding
        another kind is refused unless ``overwrite``.
    overwrite : bool
        Replace a result of another kind.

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
    out = check_output_dir(out, kind=kind, overwrite=overwrite, create=True)
    with _locked(out):
        for old in out.glob(STAGING_PREFIX + "*"):  # we hold the lock: these are a killed run's
            shutil.rmtree(old, ignore_errors=True)
        previous = read_manifest(out) or []
        try:
            stage = Path(tempfile.mkdtemp(prefix=STAGING_PREFIX, dir=out))
        except OSError as exc:
            raise write_error(out, exc, "create a staging folder in", "the folder is as it was before") from exc
        try:
            try:
                yield stage
            except OSError as exc:  # a figure or table the block wrote itself (savefig, ...)
                if exc.errno not in _WRITE_ERRORS:
                    raise
                name = Path(exc.filename).name if exc.filename else "a file"
                raise write_error(out / name, exc, left="the folder is as it was before") from exc
            new = sorted(p.name for p in stage.iterdir())
            # The manifest always covers what is in the folder, even if this is killed midway.
            write_manifest(out, sorted(set(previous) | set(new)), read_manifest_kind(out) if previous else kind)
            for name in new:
                target = out / name
                if target.is_dir() and not target.is_symlink():
                    shutil.rmtree(target)
                (stage / name).replace(target)
            for name in set(previous) - set(new):
                _remove(out / name)
            write_manifest(out, new, kind)
        finally:
            shutil.rmtree(stage, ignore_errors=True)
