"""``fmu = "builtin:NAME-fmi2"``: FMUs of this repository's models, built once into a cache.

A scenario file cannot ship a binary, so a built-in FMU is compiled from the C sources
in the repository's ``fmus/models/NAME`` (see :func:`balsi.fmi.build.sources_root`;
``$BALSI_FMU_SOURCES`` points elsewhere) on first use, into
``$BALSI_CACHE_DIR/fmus/<hash>/`` (default ``$XDG_CACHE_HOME/balsi`` or ``~/.cache/balsi``).
The hash covers the sources, the FMI version and the platform, so editing a model's C
code builds a fresh FMU; a build is moved into place atomically, so concurrent runs
never see half an archive.
"""

from __future__ import annotations

import hashlib
import os
import re
import shutil
import tempfile
from pathlib import Path

from ..core.errors import FMUError, ScenarioError
from ..core.files import write_error
from .spec import BUILTIN_PREFIX

__all__ = ["cache_dir", "builtin_fmu", "PREFIX"]

#: How a scenario names a built-in FMU.
PREFIX = BUILTIN_PREFIX

_NAME = re.compile(r"^(?P<model>[A-Za-z][A-Za-z0-9_]*)-fmi(?P<version>[23])$")


def cache_dir() -> Path:
    """balsi's cache folder (``$BALSI_CACHE_DIR``, else ``$XDG_CACHE_HOME/balsi`` or ``~/.cache/balsi``).

    Examples
    --------
    >>> cache_dir().name in ("balsi",) or "BALSI_CACHE_DIR" in os.environ
    True
    """
    env = os.environ.get("BALSI_CACHE_DIR")
    if env:
        return Path(env)
    base = os.environ.get("XDG_CACHE_HOME") or str(Path.home() / ".cache")
    return Path(base) / "balsi"


def _sources_digest(model_dir: Path, common: Path, version: str, platform: str) -> str:
    h = hashlib.sha256(f"{version}\0{platform}\0".encode())
    for root in (common, model_dir):
        for path in sorted(p for p in root.rglob("*") if p.is_file()):
            h.update(str(path.relative_to(root.parent)).encode() + b"\0" + path.read_bytes() + b"\0")
    return h.hexdigest()[:16]


def builtin_fmu(spec: str, key: str = "plant.fmu") -> Path:
    """The path of built-in FMU ``"builtin:NAME-fmi2"`` (or ``-fmi3``), built if not cached.

    Parameters
    ----------
    spec : str
        ``"builtin:TwoLinkArm-fmi2"`` and the like.
    key : str
        The scenario key, for error messages.

    Raises
    ------
    ScenarioError
        A malformed name, or sources that cannot be found or built.

    Examples
    --------
    >>> try:
    ...     builtin_fmu("builtin:TwoLinkArm")
    ... except ScenarioError as exc:
    ...     print(str(exc)[:52])
    plant.fmu: expected "builtin:NAME-fmi2" or "builtin:
    """
    from ..fmi.build import build_fmu, fmu_filename, model_dir, platform_dir, sources_root

    match = _NAME.match(spec[len(PREFIX):]) if spec.startswith(PREFIX) else None
    if match is None:
        raise ScenarioError(f'{key}: expected "builtin:NAME-fmi2" or "builtin:NAME-fmi3", got "{spec}"')
    model, version = match.group("model"), match.group("version") + ".0"
    try:
        root = sources_root()
        folder = model_dir(model, root)
    except (FMUError, ValueError) as exc:
        raise ScenarioError(f"{key}: cannot build {spec!r}: {exc}") from exc
    digest = _sources_digest(folder, root / "common", version, platform_dir(version))
    target_dir = cache_dir() / "fmus" / digest
    target = target_dir / fmu_filename(model, version)
    if target.is_file():
        return target
    try:
        target_dir.mkdir(parents=True, exist_ok=True)
        work = Path(tempfile.mkdtemp(prefix=".build-", dir=target_dir))
    except OSError as exc:  # a full disk, a read-only home: say which folder
        reason = write_error(target_dir, exc, "write into", "nothing was built")
        raise ScenarioError(f"{key}: cannot build {spec!r}: {reason}") from exc
    try:
        result = build_fmu(folder, work, version, sources=root)
        os.replace(result.path, target)  # atomic: a concurrent build just wins or loses the race
    except FMUError as exc:
        raise ScenarioError(f"{key}: cannot build {spec!r}: {exc}") from exc
    except OSError as exc:
        reason = write_error(target, exc, left="nothing was built")
        raise ScenarioError(f"{key}: cannot build {spec!r}: {reason}") from exc
    finally:
        shutil.rmtree(work, ignore_errors=True)
    return target
