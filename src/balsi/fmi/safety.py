"""Safe FMU import: check an archive before any of its native code is loaded.

An FMU is a zip file with a shared library inside. :func:`extract_fmu` refuses, with
an :class:`~balsi.FMUError` naming the file and the reason:

- files that are not zip archives, or archives without ``modelDescription.xml``;
- members whose path escapes the extraction folder (absolute paths, ``..``,
  drive letters, backslashes, symbolic links) and archives that unpack to more than
  ``max_size`` bytes or ``max_members`` files;
- FMI versions other than 2.0 and 3.0;
- model descriptions that do not validate (``fmpy.validation.validate_fmu``);
- a requested interface the FMU does not have, and a missing binary for this platform.

The extraction folder is removed on every error path, Ctrl-C included.
"""

from __future__ import annotations

import contextlib
import os
import shutil
import stat
import tempfile
import weakref
import xml.etree.ElementTree as ET
import zipfile
from dataclasses import dataclass, field
from pathlib import Path, PurePosixPath
from typing import Any

from ..core.errors import FMUError, InvalidArgumentError, WrongTypeError

__all__ = ["ExtractedFMU", "extract_fmu", "opened_fmu", "check_members", "interface_summary", "list_problems",
           "MAX_SIZE", "MAX_MEMBERS", "INTERFACES"]

#: Largest total uncompressed size accepted (bytes).
MAX_SIZE = 2 * 1024**3
#: Largest number of archive members accepted.
MAX_MEMBERS = 100_000
#: Interface names accepted by :func:`extract_fmu` and what fmpy calls them.
INTERFACES = {"me": "Model Exchange", "cs": "Co-Simulation"}


@dataclass
class ExtractedFMU:
    """An FMU unpacked into a private temporary folder (made by :func:`extract_fmu`).

    Parameters
    ----------
    path : pathlib.Path
        The original ``.fmu`` file.
    directory : pathlib.Path
        The extraction folder (removed by :meth:`cleanup`).
    model_description : fmpy.model_description.ModelDescription
        The validated model description.
    fmi_version : str
        ``"2.0"`` or ``"3.0"``.
    interface : str or None
        ``"me"`` or ``"cs"`` (None: unpacked for inspection only).
    model_identifier : str or None
        The identifier of the requested interface (the library's name).
    library : pathlib.Path or None
        The shared library for this platform.
    problems : tuple of str
        What ``fmpy.validation.validate_fmu`` found when it was unpacked with
        ``validate=False`` (empty otherwise: a strict unpack refuses such an FMU).

    Examples
    --------
    >>> with extract_fmu("BouncingBall-fmi2.fmu", "me") as fmu:  # doctest: +SKIP
    ...     print(fmu.fmi_version, fmu.library.name)
    2.0 BouncingBall.so
    """

    path: Path
    directory: Path
    model_description: Any
    fmi_version: str
    interface: str | None
    model_identifier: str | None
    library: Path | None
    problems: tuple[str, ...] = ()
    _finalizer: Any = field(default=None, repr=False)

    def __post_init__(self) -> None:
        self._finalizer = weakref.finalize(self, shutil.rmtree, str(self.directory), True)

    def cleanup(self) -> None:
        """Remove the extraction folder (idempotent)."""
        self._finalizer()

    @property
    def alive(self) -> bool:
        """Whether the extraction folder still exists."""
        return self._finalizer.alive

    def __enter__(self) -> ExtractedFMU:
        return self

    def __exit__(self, *exc: Any) -> None:
        self.cleanup()


def _member_problem(info: zipfile.ZipInfo) -> str | None:
    name = info.filename
    if "\x00" in name:
        return "contains a NUL character"
    if "\\" in name:
        return "contains a backslash"
    if name.startswith("/") or (len(name) > 1 and name[1] == ":"):
        return "is an absolute path"
    parts = PurePosixPath(name).parts
    if any(p == ".." for p in parts):
        return "contains '..'"
    mode = info.external_attr >> 16
    if stat.S_ISLNK(mode):
        return "is a symbolic link"
    if mode and not (stat.S_ISREG(mode) or stat.S_ISDIR(mode)) and stat.S_IFMT(mode):
        return "is not a regular file or folder"
    return None


def check_members(zf: zipfile.ZipFile, where: str, max_size: int = MAX_SIZE, max_members: int = MAX_MEMBERS) -> None:
    """Refuse unsafe archive members (see the module docstring).

    Parameters
    ----------
    zf : zipfile.ZipFile
        The open archive.
    where : str
        The file name used in messages.
    max_size, max_members : int
        Limits on the unpacked size and the number of members.

    Raises
    ------
    FMUError
        On the first unsafe member.

    Examples
    --------
    >>> import io, zipfile
    >>> buf = io.BytesIO()
    >>> with zipfile.ZipFile(buf, "w") as zf:
    ...     zf.writestr("../evil.so", b"")
    >>> check_members(zipfile.ZipFile(buf), "evil.fmu")
    Traceback (most recent call last):
    ...
    balsi.core.errors.FMUError: evil.fmu: archive member '../evil.so' contains '..'; refusing to extract it
    """
    infos = zf.infolist()
    if len(infos) > max_members:
        raise FMUError(f"{where}: the archive has {len(infos)} members (more than {max_members})")
    total = 0
    for info in infos:
        problem = _member_problem(info)
        if problem:
            raise FMUError(f"{where}: archive member {info.filename!r} {problem}; refusing to extract it")
        total += info.file_size
        if total > max_size:
            raise FMUError(f"{where}: the archive unpacks to more than {max_size} bytes")


def _extract(zf: zipfile.ZipFile, root: Path, where: str, max_size: int) -> None:
    base = root.resolve()
    written = 0
    for info in zf.infolist():
        target = (base / info.filename).resolve()
        if target != base and base not in target.parents:
            raise FMUError(f"{where}: archive member {info.filename!r} escapes the extraction folder")
        if info.is_dir():
            target.mkdir(parents=True, exist_ok=True)
            continue
        target.parent.mkdir(parents=True, exist_ok=True)
        with zf.open(info) as src, open(target, "wb") as dst:
            while True:
                chunk = src.read(1 << 20)
                if not chunk:
                    break
                written += len(chunk)
                if written > max_size:  # the sizes in the directory can lie
                    raise FMUError(f"{where}: the archive unpacks to more than {max_size} bytes")
                dst.write(chunk)


def _fmi_version(md_path: Path, where: str) -> str:
    try:
        root = ET.parse(md_path).getroot()
    except ET.ParseError as exc:
        raise FMUError(f"{where}: modelDescription.xml is not well-formed XML: {exc}") from exc
    version = root.get("fmiVersion")
    if root.tag != "fmiModelDescription" or version is None:
        raise FMUError(f"{where}: modelDescription.xml has no fmiModelDescription element with an fmiVersion")
    if version.startswith("1."):
        raise FMUError(f"{where}: FMI {version} is not supported; balsi imports FMI 2.0 and 3.0 FMUs")
    if version != "2.0" and not version.startswith("3."):
        raise FMUError(f"{where}: unsupported FMI version {version!r}; balsi imports FMI 2.0 and 3.0 FMUs")
    return "2.0" if version == "2.0" else "3.0"


def extract_fmu(
    path: str | os.PathLike[str],
    interface: str | None,
    *,
    workdir: str | os.PathLike[str] | None = None,
    validate: bool = True,
    max_size: int = MAX_SIZE,
    max_members: int = MAX_MEMBERS,
) -> ExtractedFMU:
    """Check and unpack an FMU for one interface; nothing native is loaded.

    Parameters
    ----------
    path : path-like
        The ``.fmu`` file.
    interface : {"me", "cs"} or None
        Model Exchange or Co-Simulation; None skips the interface and binary checks
        (to inspect the model description only).
    workdir : path-like, optional
        Folder in which the private extraction folder is created (default: the
        system's temporary folder).
    validate : bool
        Run ``fmpy.validation.validate_fmu`` and refuse on any problem (default True);
        with False the problems are recorded in :attr:`ExtractedFMU.problems` instead.
    max_size, max_members : int
        Limits on the unpacked archive.

    Returns
    -------
    ExtractedFMU
        Call :meth:`ExtractedFMU.cleanup` (or use it as a context manager) when done.

    Raises
    ------
    FMUError
        For every reason listed in the module docstring; the extraction folder is removed.
    InvalidArgumentError
        For a bad ``interface`` or ``workdir``.

    Examples
    --------
    >>> extract_fmu("missing.fmu", "me")
    Traceback (most recent call last):
    ...
    balsi.core.errors.FMUError: FMU file missing.fmu does not exist
    """
    if interface is not None and interface not in INTERFACES:
        raise InvalidArgumentError(f"interface must be 'me' or 'cs', got {interface!r}")
    if not isinstance(path, (str, os.PathLike)):
        raise WrongTypeError(f"path: expected the path of an .fmu file, got {type(path).__name__}")
    path = Path(path)
    where = str(path)
    if not path.is_file():
        raise FMUError(f"FMU file {where} does not exist" if not path.exists() else f"FMU {where} is not a file")
    if not zipfile.is_zipfile(path):
        raise FMUError(f"{where} is not an FMU: not a zip archive")
    if workdir is not None and not Path(workdir).is_dir():
        raise InvalidArgumentError(f"workdir {workdir} is not a folder")
    directory = Path(tempfile.mkdtemp(prefix="balsi-fmu-", dir=workdir))
    try:
        try:
            with zipfile.ZipFile(path) as zf:
                check_members(zf, where, max_size, max_members)
                if "modelDescription.xml" not in zf.namelist():
                    raise FMUError(f"{where} is not an FMU: it has no modelDescription.xml at the top level")
                _extract(zf, directory, where, max_size)
        except (zipfile.BadZipFile, zipfile.LargeZipFile, OSError, RuntimeError, EOFError) as exc:
            raise FMUError(f"{where}: cannot read the archive: {exc}") from exc
        version = _fmi_version(directory / "modelDescription.xml", where)
        return _describe(path, directory, version, interface, validate)
    except BaseException:
        shutil.rmtree(directory, ignore_errors=True)
        raise


def _describe(path: Path, directory: Path, version: str, interface: str | None, validate: bool) -> ExtractedFMU:
    import fmpy
    from fmpy import read_model_description
    from fmpy.validation import validate_fmu

    where = str(path)
    problems = tuple(str(p) for p in validate_fmu(str(directory)))
    if validate and problems:
        raise FMUError(f"{where}: the model description does not validate: {list_problems(problems)}; "
                       "validate=False (plant.validate = false in a scenario) loads it with a warning")
    try:
        md = read_model_description(str(directory), validate=False)
    except Exception as exc:  # noqa: BLE001 - fmpy raises plain exceptions for bad XML
        raise FMUError(f"{where}: cannot read the model description: {exc}") from exc
    if interface is None:
        return ExtractedFMU(path, directory, md, version, None, None, None, problems)
    kind = md.modelExchange if interface == "me" else md.coSimulation
    if kind is None:
        has = [INTERFACES[k] for k, v in (("me", md.modelExchange), ("cs", md.coSimulation)) if v is not None]
        raise FMUError(f"{where} has no {INTERFACES[interface]} interface (it has: {', '.join(has) or 'none'})")
    platform = fmpy.platform if version == "2.0" else fmpy.platform_tuple
    library = directory / "binaries" / platform / (kind.modelIdentifier + fmpy.sharedLibraryExtension)
    if not library.is_file():
        binaries = directory / "binaries"
        found = sorted(p.name for p in binaries.iterdir() if p.is_dir()) if binaries.is_dir() else []
        hint = ""
        if (directory / "sources").is_dir():
            hint = " (it has sources/: build a binary with fmpy.build or 'balsi fmu build')"
        raise FMUError(
            f"{where} has no binary for this platform: binaries/{platform}/{library.name} is missing; "
            f"binaries present for: {found or 'none'}{hint}"
        )
    _check_library_format(library, f"{where}: binaries/{platform}/{library.name}")
    return ExtractedFMU(path, directory, md, version, interface, kind.modelIdentifier, library, problems)


def list_problems(problems: tuple[str, ...] | list[str], limit: int = 10) -> str:
    """The first ``limit`` validation problems on one line, and how many more there are.

    Examples
    --------
    >>> list_problems(["a", "b", "c"], limit=2)
    'a; b (and 1 more)'
    """
    listed = "; ".join(str(p) for p in problems[:limit])
    return listed + (f" (and {len(problems) - limit} more)" if len(problems) > limit else "")


#: How a shared library of each platform's kind begins (its magic number), by file extension.
_LIBRARY_MAGIC = {".so": (b"\x7fELF",), ".dll": (b"MZ",),
                  ".dylib": (b"\xcf\xfa\xed\xfe", b"\xce\xfa\xed\xfe", b"\xca\xfe\xba\xbe")}


def _check_library_format(library: Path, what: str) -> None:
    """Refuse, without loading it, a binary that is not a shared library of this platform's kind."""
    magics = _LIBRARY_MAGIC.get(library.suffix)
    if magics is None:
        return
    with open(library, "rb") as fh:
        head = fh.read(8)
    if not head.startswith(magics):
        raise FMUError(f"{what} is not a shared library: it does not begin as one ({head[:4]!r}); "
                       "the FMU's binary is corrupt or of another platform")


@contextlib.contextmanager
def opened_fmu(path: str | os.PathLike[str], interface: str, **kwargs: Any) -> Any:
    """Context-manager form of :func:`extract_fmu`: the folder is removed on exit.

    Parameters
    ----------
    path : path-like
        The ``.fmu`` file.
    interface : {"me", "cs"} or None
        As for :func:`extract_fmu`.
    **kwargs
        Passed to :func:`extract_fmu`.

    Examples
    --------
    >>> with opened_fmu("missing.fmu", "cs") as fmu:  # doctest: +SKIP
    ...     print(fmu.fmi_version)
    """
    fmu = extract_fmu(path, interface, **kwargs)
    try:
        yield fmu
    finally:
        fmu.cleanup()



def interface_summary(fmu: ExtractedFMU) -> dict[str, Any]:
    """What an extracted FMU's model description declares, read without loading its binary.

    Parameters
    ----------
    fmu : ExtractedFMU
        From :func:`extract_fmu` (with an interface).

    Returns
    -------
    dict
        ``inputs`` and ``outputs`` (variable names by causality), ``states`` (continuous
        states: the declared derivatives) and ``event_indicators``.

    Examples
    --------
    >>> with extract_fmu("TwoLinkArm-fmi2.fmu", "me") as fmu:  # doctest: +SKIP
    ...     interface_summary(fmu)["outputs"]
    ['q1', 'q2', 'qd1', 'qd2']
    """
    md = fmu.model_description
    variables = list(getattr(md, "modelVariables", []) or [])
    indicators = getattr(md, "eventIndicators", None)
    n_events = len(indicators) if indicators else int(getattr(md, "numberOfEventIndicators", 0) or 0)
    return {
        "inputs": [v.name for v in variables if v.causality == "input"],
        "outputs": [v.name for v in variables if v.causality == "output"],
        "states": len(getattr(md, "derivatives", []) or []),
        "event_indicators": n_events,
    }
