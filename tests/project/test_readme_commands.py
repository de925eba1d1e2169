"""Every ``balsi …`` command the README (and the docs' code blocks) shows works as written.

The commands are read from the files, so a command added to the README is checked without
editing this test. Placeholders (``DIR``, ``SCENARIO``, ``PATH``, ``N``, ``KEY=DIST``,
``[optional parts]``) are filled with concrete values. The fast test parses each command with
the real argument parser (a required argument the README leaves out fails it); the slow test
runs every README command in order in an empty folder, as a newcomer would, with one change
to stay fast: a short simulated horizon (``--set simulation.horizon=…``) and, for ``tune``,
a 1×1 grid (and a 10 s horizon, long enough for its recommendation). The two set-up commands
are run by CI itself and left out here.
"""

from __future__ import annotations

import contextlib
import io
import re
import shlex
from pathlib import Path

import pytest

from balsi.cli.main import build_parser, main

ROOT = Path(__file__).resolve().parents[2]
FENCE = re.compile(r"^```[^\n]*\n(.*?)^```", re.S | re.M)
INLINE = re.compile(r"`((?:\.venv/bin/)?balsi [^`]+)`")
COMMANDS = {"run", "scenarios", "paper", "tune", "compare", "sweep", "linearise", "fmu"}
SETUP = "python3 -m venv"
# What the fast run changes: a short horizon, and tune's grids cut to one point each (with a horizon
# long enough for its recommendation: a setting that settles and identifies θ).
SHORT = ["--set", "simulation.horizon=1.5"]
TUNE = ["--set", "simulation.horizon=10", "--alpha-values", "1", "--beta-values", "1", "--period-values", "5",
        "--margin-values", "0.8", "--stability-points", "2", "--workers", "0"]


def _fenced_commands(text: str) -> list[str]:
    out = []
    for block in FENCE.findall(text):
        lines = block.replace("\\\n", " ").splitlines()
        out += [line.strip() for line in lines if line.strip().startswith(("balsi ", "$ balsi "))]
    return [c.removeprefix("$ ") for c in out]


def _is_command(text: str) -> bool:
    words = text.split()
    return len(words) > 1 and words[1] in COMMANDS and not words[1].endswith(":")


def readme_commands() -> list[str]:
    """The README's ``balsi`` commands in reading order (code blocks and inline code), set-up left out."""
    text = (ROOT / "README.md").read_text()
    found = []
    for m in re.finditer(rf"{FENCE.pattern}|{INLINE.pattern}", text, re.S | re.M):
        if m.group(1) is not None:
            found += [c for c in _fenced_commands(m.group(0)) if SETUP not in c]
        else:
            span = " ".join(m.group(2).removeprefix(".venv/bin/").split())
            words = span.split()
            # A bare command name in prose ("`balsi run` writes …") names it; it is not a command line.
            if _is_command(span) and len(words) > (3 if words[1] == "fmu" else 2):
                found.append(span)
    return [c for c in dict.fromkeys(found) if _is_command(c)]


def docs_commands() -> list[str]:
    out: list[str] = []
    for page in sorted((ROOT / "docs").rglob("*.md")):
        out += [c for c in _fenced_commands(page.read_text()) if _is_command(c)]
    return list(dict.fromkeys(out))


def concrete(command: str, work: Path, index: int) -> tuple[list[str], str | None]:
    """argv for ``command`` with its placeholders filled, and the file its stdout goes to (``> FILE``)."""
    command = command.split("  #")[0].strip()
    redirect = None
    if " > " in command:
        command, redirect = (part.strip() for part in command.split(" > ", 1))
    command = command.replace("[options]", "").replace("[SCENARIO]", "paper")
    command = re.sub(r"\[([^\]]*)\]", r"\1", command)  # optional parts: taken
    words = shlex.split(command)[1:]
    fmus = work / "fmus-built"
    fills = {"DIR2": str(work / f"out{index}b"), "SCENARIO": "pendulum", "PATH": str(fmus / "TwoLinkArm-fmi2.fmu"),
             "N": "2", "KEY=DIST": "controller.alpha=values(1,2)", "KEY=VALUE": "controller.alpha=2",
             "NAME": "pendulum"}
    argv = []
    for w in words:
        if w == "DIR":
            w = str(fmus) if words[:2] == ["fmu", "build"] else str(work / f"out{index}")
        elif w.startswith("fmu:DIR/"):
            w = f"fmu:{fmus}/{w[8:]}"
        elif w.startswith("DIR/"):
            w = str(work / f"out{index - 1}" / w[4:])
        argv.append(fills.get(w, w))
    return argv, redirect


def test_the_readme_shows_the_commands_this_test_checks():
    found = readme_commands()
    for expected in ("balsi tune --out DIR", "balsi compare --out DIR", "balsi scenarios show pendulum > mine.toml",
                     "balsi run ur5-payload --out results/ur5", "balsi fmu build --out DIR"):
        assert any(c.startswith(expected) for c in found), (expected, found)
    assert len(found) >= 15


@pytest.mark.parametrize("command", readme_commands() + docs_commands())
def test_every_command_parses_as_written(command, tmp_path):
    argv, _ = concrete(command, tmp_path, 0)
    parser = build_parser()
    err = io.StringIO()
    with contextlib.redirect_stderr(err), contextlib.redirect_stdout(io.StringIO()):
        try:
            parser.parse_args(argv)
        except SystemExit as exc:
            assert exc.code == 0, f"{command!r} does not parse: {err.getvalue()}"


def _fast(argv: list[str]) -> list[str]:
    if "--help" in argv or argv[0] in ("scenarios", "fmu"):
        return argv
    extra = list(TUNE if argv[0] == "tune" else SHORT)
    if argv[0] == "sweep":
        extra += ["--workers", "0", "--no-figures"]
    return argv + extra


@pytest.mark.slow
def test_every_readme_command_runs(tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    failures = []
    for i, command in enumerate(readme_commands()):
        argv, redirect = concrete(command, tmp_path, i)
        argv = _fast(argv)
        capsys.readouterr()
        try:
            rc = main(argv)
        except SystemExit as exc:  # --help
            rc = exc.code
        out, err = capsys.readouterr()
        if rc != 0:
            failures.append(f"{command!r} → {argv}: exit {rc}: {err.strip()[-400:]}")
        elif redirect is not None:
            (tmp_path / redirect).write_text(out)
    assert not failures, "\n".join(failures)
