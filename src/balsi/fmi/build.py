"""Build FMUs from the C sources in ``fmus/``: generate, compile, package.

Each FMU archive holds ``modelDescription.xml`` (generated from ``model.toml``), the
binary for this platform (Model Exchange and Co-Simulation in one library) and its
complete ``sources/`` (FMI 3.0 with ``buildDescription.xml``), so it can be rebuilt
elsewhere. Two compilers back ends: ``"gcc"`` calls the C compiler directly;
``"fmpy"`` uses fmpy's CMake project (``fmpy.build``) on the extracted sources.
Both use the FMI headers that ship with fmpy; nothing is downloaded. Archives are
byte-for-byte reproducible (fixed timestamps, sorted members) and written atomically.
"""

from __future__ import annotations

import logging
import os
import shutil
import subprocess
import tempfile
import warnings
import zipfile
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from ..core.errors import FMUError, InvalidArgumentError
from ..core.files import atomic_write
from .describe import (
    COMMON_SOURCES,
    GLUE_SOURCE,
    build_description,
    config_header,
    config_source,
    instantiation_token,
    model_description,
)
from .equations import generated_headers
from .spec import ModelSpec, read_spec, with_start_values

__all__ = [
    "FMUBuildWarning",
    "BuildResult",
    "sources_root",
    "fmi_include_dir",
    "model_dir",
    "platform_dir",
    "build_fmu",
    "build_fmus",
    "fmu_filename",
    "windows_platform_dir",
    "C_FLAGS",
    "WINDOWS_CC",
    "WINDOWS_FLAGS",
]

#: Flags of the gcc back end (the acceptance requires no warnings at -Wall -Wextra).
C_FLAGS = ("-std=c99", "-O2", "-fPIC", "-shared", "-fvisibility=hidden", "-Wall", "-Wextra")
#: Debian's mingw-w64 cross compiler for the Windows binaries (package gcc-mingw-w64-x86-64).
WINDOWS_CC = "x86_64-w64-mingw32-gcc"
#: Flags of the Windows build: stripped, no time stamp in the PE header (both for reproducible
#: archives: the symbol table would hold the temporary build paths, and the automatic image
#: base is a hash of the output path), no libgcc DLL.
WINDOWS_FLAGS = ("-std=c99", "-O2", "-shared", "-s", "-Wall", "-Wextra", "-static-libgcc",
                 "-Wl,--no-insert-timestamp", "-Wl,--disable-auto-image-base")
_VERSIONS = ("2.0", "3.0")
_log = logging.getLogger("balsi.fmi")


class FMUBuildWarning(UserWarning):
    """The C compiler printed warnings while building an FMU.

    Examples
    --------
    >>> import warnings
    >>> with warnings.catch_warnings():
    ...     warnings.simplefilter("error", FMUBuildWarning)  # make compiler warnings fatal
    """


@dataclass(frozen=True)
class BuildResult:
    """One FMU built.

    Parameters
    ----------
    path : pathlib.Path
        The ``.fmu`` file.
    model : str
        Model name.
    fmi_version : str
        ``"2.0"`` or ``"3.0"``.
    compiler_output : str
        What the compiler printed (empty for a clean build).
    command : tuple of str
        The compile command (gcc back end) or the CMake commands (fmpy back end).
    platforms : tuple of str
        The ``binaries/`` folders in the archive (this platform, and Windows when cross-compiled).
    notes : str
        What was skipped and why (e.g. no Windows cross compiler), empty otherwise.

    Examples
    --------
    >>> r = BuildResult(Path("A-fmi2.fmu"), "A", "2.0", "", ("gcc",))
    >>> r.path.name, r.compiler_output == ""
    ('A-fmi2.fmu', True)
    """

    path: Path
    model: str
    fmi_version: str
    compiler_output: str
    command: tuple[str, ...]
    platforms: tuple[str, ...] = ()
    notes: str = ""


def sources_root(sources: str | os.PathLike[str] | None = None) -> Path:
    """The folder with the FMU sources (``common/``, ``models/``, ``testing/``).

    Parameters
    ----------
    sources : path-like, optional
        An explicit folder; default ``$BALSI_FMU_SOURCES``, else the copy an installed wheel
        carries (``balsi/fmi/fmu_sources``), else the repository's ``fmus/``.

    Raises
    ------
    FMUError
        If the folder does not hold the shared sources.

    Examples
    --------
    >>> (sources_root() / "common" / "model.h").is_file()
    True
    """
    if sources is not None:
        root = Path(sources)
    elif os.environ.get("BALSI_FMU_SOURCES"):
        root = Path(os.environ["BALSI_FMU_SOURCES"])
    else:
        # An installed wheel carries the sources as package data; a clone has them at the top.
        packaged = Path(__file__).resolve().parent / "fmu_sources"
        root = packaged if packaged.is_dir() else Path(__file__).resolve().parents[3] / "fmus"
    if not (root / "common" / "model.h").is_file():
        raise FMUError(
            f"FMU sources not found in {root} (expected common/model.h); pass the repository's fmus/ folder "
            "as sources= (or --sources), or set BALSI_FMU_SOURCES"
        )
    return root


def fmi_include_dir() -> Path:
    """fmpy's bundled FMI 2.0 and 3.0 headers.

    Examples
    --------
    >>> (fmi_include_dir() / "fmi3Functions.h").is_file()
    True
    """
    import fmpy

    path = Path(fmpy.__file__).parent / "c-code"
    if not (path / "fmi2Functions.h").is_file() or not (path / "fmi3Functions.h").is_file():
        raise FMUError(f"fmpy's FMI headers are missing in {path}")
    return path


def platform_dir(fmi_version: str) -> str:
    """The ``binaries/`` sub-folder of this platform for an FMI version.

    Examples
    --------
    >>> platform_dir("2.0") in ("linux64", "darwin64", "win64")
    True
    """
    import fmpy

    if fmi_version not in _VERSIONS:
        raise InvalidArgumentError(f"fmi_version must be '2.0' or '3.0', got {fmi_version!r}")
    return fmpy.platform if fmi_version == "2.0" else fmpy.platform_tuple


def windows_platform_dir(fmi_version: str) -> str:
    """The ``binaries/`` sub-folder of 64-bit Windows: ``win64`` (FMI 2.0), ``x86_64-windows`` (FMI 3.0).

    Examples
    --------
    >>> windows_platform_dir("3.0")
    'x86_64-windows'
    """
    if fmi_version not in _VERSIONS:
        raise InvalidArgumentError(f"fmi_version must be '2.0' or '3.0', got {fmi_version!r}")
    return "win64" if fmi_version == "2.0" else "x86_64-windows"


def _compile_windows(cc: str, src: Path, c_files: list[str], dll: Path) -> str:
    cmd = (cc, *WINDOWS_FLAGS, f"-I{src}", f"-I{fmi_include_dir()}", *[str(src / f) for f in c_files],
           "-o", str(dll), "-lm")
    proc = subprocess.run(cmd, capture_output=True, text=True)
    output = (proc.stdout + proc.stderr).strip()
    if proc.returncode != 0:
        raise FMUError(f"cross-compiling {dll.name} for Windows failed ({' '.join(cmd)}):\n{output}")
    return output


def model_dir(model: str | os.PathLike[str], sources: str | os.PathLike[str] | None = None) -> Path:
    """The folder of a model: a name under ``models/`` or ``testing/``, or a path.

    Examples
    --------
    >>> model_dir("BouncingBall").name
    'BouncingBall'
    """
    path = Path(model)
    if (path / "model.toml").is_file():
        return path
    root = sources_root(sources)
    for sub in ("models", "testing"):
        if (root / sub / str(model) / "model.toml").is_file():
            return root / sub / str(model)
    names = sorted(p.parent.name for p in root.glob("*/*/model.toml"))
    raise InvalidArgumentError(f"model must be one of {names} or a folder with model.toml, got {model!r}")


def fmu_filename(model: str, fmi_version: str) -> str:
    """``<model>-fmi2.fmu`` or ``<model>-fmi3.fmu``.

    Parameters
    ----------
    model : str
        Model name.
    fmi_version : {"2.0", "3.0"}
        The standard.

    Examples
    --------
    >>> fmu_filename("TwoLinkArm", "3.0")
    'TwoLinkArm-fmi3.fmu'
    """
    return f"{model}-fmi{fmi_version[0]}.fmu"


def _stage_sources(spec: ModelSpec, fmi_version: str, root: Path, dest: Path) -> tuple[list[str], str]:
    """Copy and generate every source into ``dest``; return (C files, hash input)."""
    dest.mkdir(parents=True)
    common = root / "common"
    files: dict[str, Path] = {"model.h": common / "model.h"}
    for name in COMMON_SOURCES + (GLUE_SOURCE[fmi_version],):
        files[name] = common / name
    for path in sorted(spec.directory.glob("*.h")):
        files[path.name] = path
    for name in spec.sources:
        if name in files:
            raise FMUError(f"model {spec.name}: source {name} clashes with a shared file")
        files[name] = spec.directory / name
    contents = {name: path.read_text(encoding="utf-8") for name, path in files.items()}
    for name, content in generated_headers(spec).items():  # the model's equations, translated to C
        if name in contents:
            raise FMUError(f"model {spec.name}: generated header {name} clashes with a source file")
        contents[name] = content
    text = ""
    for name, content in sorted(contents.items()):
        text += name + content
        (dest / name).write_text(content, encoding="utf-8")
    c_files = [n for n in sorted(contents) if n.endswith(".c")] + ["model_config.c"]
    return c_files, text


def _compile_gcc(
    compiler: str, src: Path, c_files: list[str], lib: Path, cflags: Sequence[str]
) -> tuple[str, tuple[str, ...]]:
    cc = shutil.which(compiler)
    if cc is None:
        raise FMUError(f"C compiler {compiler!r} not found; install gcc or pass compiler=")
    cmd = (cc, *C_FLAGS, *cflags, f"-I{src}", f"-I{fmi_include_dir()}", *[str(src / f) for f in c_files],
           "-o", str(lib), "-lm")
    proc = subprocess.run(cmd, capture_output=True, text=True)
    output = (proc.stdout + proc.stderr).strip()
    if proc.returncode != 0:
        raise FMUError(f"compiling {lib.name} failed ({' '.join(cmd)}):\n{output}")
    return output, cmd


def _compile_fmpy(unzipdir: Path, build_dir: Path) -> tuple[str, tuple[str, ...]]:
    import fmpy
    from fmpy.build import create_cmake_settings

    cmake = shutil.which("cmake")
    if cmake is None:
        raise FMUError("the fmpy back end needs cmake; install it or use backend='gcc'")
    create_cmake_settings(unzipdir, build_dir, configuration="Release", all_warnings=True)
    source_dir = Path(fmpy.__file__).parent / "c-code"
    cmds = [(cmake, "-S", str(source_dir), "-B", str(build_dir)),
            (cmake, "--build", str(build_dir), "--target", "install", "--config", "Release")]
    output = ""
    for cmd in cmds:
        proc = subprocess.run(cmd, capture_output=True, text=True)
        if proc.returncode != 0:
            raise FMUError(f"fmpy.build failed ({' '.join(cmd)}):\n{(proc.stdout + proc.stderr).strip()}")
        output += proc.stderr
    warnings_only = "\n".join(line for line in output.splitlines() if "warning" in line.lower())
    return warnings_only, tuple(" ".join(c) for c in cmds)


def _zip_tree(tree: Path, target: Path) -> None:
    files = sorted(p for p in tree.rglob("*") if p.is_file())
    with atomic_write(target, "wb") as fh:
        with zipfile.ZipFile(fh, "w", compression=zipfile.ZIP_DEFLATED) as zf:
            for path in files:
                info = zipfile.ZipInfo(path.relative_to(tree).as_posix(), date_time=(1980, 1, 1, 0, 0, 0))
                info.compress_type = zipfile.ZIP_DEFLATED
                info.external_attr = (0o755 if path.suffix in (".so", ".dylib", ".dll") else 0o644) << 16
                zf.writestr(info, path.read_bytes())


def build_fmu(
    model: str | os.PathLike[str],
    out_dir: str | os.PathLike[str],
    fmi_version: str = "2.0",
    *,
    sources: str | os.PathLike[str] | None = None,
    start_values: Mapping[str, Any] | None = None,
    filename: str | None = None,
    compiler: str | None = None,
    backend: str = "gcc",
    cflags: Sequence[str] = (),
    windows: bool | None = None,
    **kwargs: Any,
) -> BuildResult:
    """Build one FMU of one model for one FMI version.

    Parameters
    ----------
    model : str or path-like
        A model name under ``fmus/models`` or ``fmus/testing``, or a folder with ``model.toml``.
    out_dir : path-like
        Output folder (created if missing).
    fmi_version : {"2.0", "3.0"}
        The standard.
    sources : path-like, optional
        The ``fmus/`` folder (see :func:`sources_root`).
    start_values : mapping, optional
        New start values for parameters, inputs or states (baked into the FMU).
    filename : str, optional
        Archive name (default :func:`fmu_filename`).
    compiler : str, optional
        C compiler of the gcc back end (default ``$CC`` or ``gcc``).
    backend : {"gcc", "fmpy"}
        Compile directly, or with fmpy's CMake project (``fmpy.build``).
    cflags : sequence of str
        Extra compiler flags (gcc back end).
    windows : bool or None
        Also cross-compile the 64-bit Windows DLL (``binaries/win64`` or
        ``binaries/x86_64-windows``) with :data:`WINDOWS_CC`: None (default) when that
        compiler is installed, otherwise skip it and say so in ``BuildResult.notes``
        (and the log); True requires it; False skips it.

    Returns
    -------
    BuildResult

    Raises
    ------
    FMUError
        If the sources are inconsistent or the compiler fails.

    Examples
    --------
    >>> import tempfile
    >>> res = build_fmu("LinearSystem", tempfile.mkdtemp(), "3.0")
    >>> res.path.name, res.compiler_output
    ('LinearSystem-fmi3.fmu', '')
    """
    if kwargs:
        raise TypeError(f"build_fmu got unexpected keyword argument(s): {', '.join(sorted(kwargs))}")
    if fmi_version not in _VERSIONS:
        raise InvalidArgumentError(f"fmi_version must be '2.0' or '3.0', got {fmi_version!r}")
    if backend not in ("gcc", "fmpy"):
        raise InvalidArgumentError(f"backend must be 'gcc' or 'fmpy', got {backend!r}")
    root = sources_root(sources)
    spec = read_spec(model_dir(model, root))
    if start_values:
        spec = with_start_values(spec, start_values)
    out = Path(out_dir)
    if out.exists() and not out.is_dir():
        raise InvalidArgumentError(f"out_dir {out} exists and is not a folder")
    target = out / (filename or fmu_filename(spec.name, fmi_version))
    import fmpy

    with tempfile.TemporaryDirectory(prefix="balsi-fmu-build-") as tmp:
        tree = Path(tmp) / "fmu"
        src = tree / "sources"
        c_files, text = _stage_sources(spec, fmi_version, root, src)
        token = instantiation_token(spec, fmi_version + text)
        (src / "model_config.h").write_text(config_header(spec, token), encoding="utf-8")
        (src / "model_config.c").write_text(config_source(spec), encoding="utf-8")
        (tree / "modelDescription.xml").write_text(
            model_description(spec, fmi_version, token, c_files if fmi_version == "2.0" else None), encoding="utf-8"
        )
        if fmi_version == "3.0":
            (src / "buildDescription.xml").write_text(build_description(spec, c_files), encoding="utf-8")
        bindir = tree / "binaries" / platform_dir(fmi_version)
        bindir.mkdir(parents=True)
        lib = bindir / (spec.name + fmpy.sharedLibraryExtension)
        if backend == "gcc":
            output, cmd = _compile_gcc(compiler or os.environ.get("CC", "gcc"), src, c_files, lib, cflags)
        else:
            build_dir = Path(tmp) / "cmake"
            build_dir.mkdir()
            output, cmd = _compile_fmpy(tree, build_dir)
            if not lib.is_file():
                raise FMUError(f"fmpy.build did not produce {lib.relative_to(tree)}")
        platforms = [platform_dir(fmi_version)]
        notes = ""
        cross = shutil.which(WINDOWS_CC) if windows is not False else None
        if cross is None and windows:
            raise FMUError(f"windows=True needs the cross compiler {WINDOWS_CC} (Debian: apt-get install "
                           "gcc-mingw-w64-x86-64)")
        if cross is None and windows is None:
            notes = (f"Windows binary skipped: {WINDOWS_CC} not found (Debian: apt-get install gcc-mingw-w64-x86-64; "
                     "or rebuild from the archive's sources/ on Windows)")
            _log.warning("%s: %s", target.name, notes)
        if cross is not None and windows_platform_dir(fmi_version) != platforms[0]:
            windir = tree / "binaries" / windows_platform_dir(fmi_version)
            windir.mkdir(parents=True)
            win_out = _compile_windows(cross, src, c_files, windir / (spec.name + ".dll"))
            output = "\n".join(o for o in (output, win_out) if o)
            platforms.append(windows_platform_dir(fmi_version))
        if output:
            warnings.warn(f"compiler output while building {target.name}:\n{output}", FMUBuildWarning, stacklevel=2)
        out.mkdir(parents=True, exist_ok=True)  # only now: a build that fails leaves no empty folder
        _zip_tree(tree, target)
    return BuildResult(target, spec.name, fmi_version, output, tuple(cmd), tuple(platforms), notes)


def build_fmus(
    out_dir: str | os.PathLike[str],
    *,
    models: Iterable[str] = ("TwoLinkArm",),
    fmi_versions: Iterable[str] = _VERSIONS,
    **kwargs: Any,
) -> list[BuildResult]:
    """Build several models for several FMI versions (default: the arm, FMI 2.0 and 3.0).

    Parameters
    ----------
    out_dir : path-like
        Output folder; files are named by :func:`fmu_filename`.
    models : iterable of str
        Model names (see :func:`build_fmu`).
    fmi_versions : iterable of str
        ``"2.0"`` and/or ``"3.0"``.
    **kwargs
        Passed to :func:`build_fmu` (``sources``, ``compiler``, ``backend``, ``cflags``).

    Examples
    --------
    >>> import tempfile
    >>> [r.path.name for r in build_fmus(tempfile.mkdtemp())]  # doctest: +SKIP
    ['TwoLinkArm-fmi2.fmu', 'TwoLinkArm-fmi3.fmu']
    """
    return [build_fmu(m, out_dir, v, **kwargs) for m in models for v in fmi_versions]
