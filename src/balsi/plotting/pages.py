"""What the HTML pages share: their asset files (package data) and writing them out."""

from __future__ import annotations

from importlib import resources
from pathlib import Path

from ..core.errors import OutputError
from ..core.files import atomic_write_text

__all__ = ["asset", "write_page"]


def asset(name: str) -> str:
    """The text of ``balsi/plotting/assets/NAME``.

    Examples
    --------
    >>> asset("guard.js").startswith("//")
    True
    """
    return resources.files("balsi.plotting").joinpath("assets", name).read_text(encoding="utf-8")


def write_page(path: str | Path, text: str, what: str = "--out") -> Path:
    """Write a page atomically (whole or not at all); returns its path.

    Parameters
    ----------
    path : path-like
    text : str
    what : str
        How the caller names the path in errors.

    Raises
    ------
    OutputError
        If the file cannot be written there (missing folder, no permission).

    Examples
    --------
    >>> write_page("/nonexistent-folder/page.html", "")  # doctest: +ELLIPSIS
    Traceback (most recent call last):
    ...
    balsi.core.errors.OutputError: --out: expected a file in a writable folder, got '/nonexistent-folder/page.html' ...
    """
    p = Path(path)
    try:
        atomic_write_text(p, text)
    except OutputError as exc:  # the atomic writer names the file and the OS's reason
        raise OutputError(f"{what}: expected a file in a writable folder, got {str(p)!r} ({exc})") from exc
    return p
