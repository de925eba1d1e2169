"""The check of a bad-input case of the command line, shared by the matrix files.

A case must fail in validation: exit status 2, one line ``balsi CMD: error: ...`` (after
argparse's usage lines for a malformed option; ``balsi fmu build: error: ...`` for a command
with actions) naming the option or key and what it expected, no traceback, and nothing
written to the working folder.
"""

from __future__ import annotations

import os
from collections.abc import Callable, Sequence
from pathlib import Path

from balsi.cli.main import COMMAND_MODULES, main

__all__ = ["make_inputs", "tree", "check_case", "ACTION_COMMANDS"]

#: Commands whose first argument is an action with its own parser.
ACTION_COMMANDS = ("fmu", "robot")


def make_inputs(folder: Path) -> None:
    """The files a confused user points commands at."""
    (folder / "notes.txt").write_text("not a scenario\n")
    (folder / "bad.toml").write_text("this is = = not toml\n")
    (folder / "empty.toml").write_text("")
    (folder / "noplant.toml").write_text('name = "x"\n')
    (folder / "binary.toml").write_bytes(b"\x89PNG\r\n\x1a\n\x00\x00\x00")
    (folder / "adir").mkdir()
    (folder / "adir.toml").mkdir()
    os.symlink(folder / "nowhere.toml", folder / "dangling.toml")
    (folder / "fake.fmu").write_bytes(b"PK\x03\x04 not really a zip")


def tree(folder: Path) -> set[str]:
    """Every path under ``folder``, relative to it."""
    return {str(p.relative_to(folder)) for p in folder.rglob("*")}


def _prefix(argv: Sequence[str]) -> str:
    command = argv[0] if argv and argv[0] in COMMAND_MODULES else None
    if command in ACTION_COMMANDS and len(argv) > 1 and not argv[1].startswith("-") and argv[1] != "nosuch":
        command = f"{command} {argv[1]}"  # its action, as argparse names it too: "balsi fmu build: error: ..."
    return "balsi: error: " if command is None else f"balsi {command}: "


def check_case(argv: Sequence[str], shown: str, folder: Path, read_err: Callable[[], str],
               extra_inputs: Callable[[Path], None] | None = None) -> None:
    """Run ``balsi argv`` in ``folder`` (the working folder) and assert the case's rules (module docstring).

    ``read_err`` returns what the command wrote on stderr (pytest's ``capsys``).
    """
    make_inputs(folder)
    if extra_inputs is not None:
        extra_inputs(folder)
    before = tree(folder)
    try:
        status = main(list(argv))
    except SystemExit as exc:  # argparse's own errors (a malformed option)
        status = exc.code
    err = read_err()
    lines = err.strip().splitlines()
    assert status == 2, err
    assert "Traceback" not in err
    # (an unknown option is reported by the top-level parser, as "balsi: error: unrecognized arguments")
    prefix = _prefix(argv)
    assert lines and (lines[-1].startswith(prefix) or lines[-1].startswith("balsi: error: unrecognized")), err
    assert shown in lines[-1], lines[-1]
    if "usage:" not in err:  # argparse prints its usage before the error line; balsi's own errors are one line
        assert len(lines) == 1, err
    assert tree(folder) == before  # nothing written, no empty folder
