"""A worker ends with the owner of its pool: a zombie owner, an owner dead before the guard, native code."""

from __future__ import annotations

import subprocess
import sys
import textwrap
import time
from pathlib import Path

import psutil
import pytest

from balsi.analysis import worker_guard
from balsi.analysis.worker_guard import owner_alive

GUARD = str(Path(worker_guard.__file__).resolve())

# An owner that starts a worker running the guard by path (as a pool does), says the worker's pid
# on stdout and, once the worker is ready (a marker file), dies with SIGKILL. The worker then runs
# a regular expression whose backtracking takes minutes inside the re engine, which holds the GIL:
# no Python thread of the worker runs meanwhile.
WORKER = textwrap.dedent("""
    import os, runpy, sys, time
    guard, marker, owner = sys.argv[1], sys.argv[2], int(sys.argv[3])
    kernel, before = sys.argv[4] == "1", sys.argv[5] == "1"
    if before:  # the owner dies while this worker is still starting
        while os.getppid() == owner:
            time.sleep(0.01)
    settings = {"owner": owner, "direct": True, "interval": 0.05, "kernel": kernel}
    runpy.run_path(guard, {"GUARD_SETTINGS": settings}, "balsi_worker_guard")
    open(marker, "w").close()
    import re
    re.match(r"(a+)+$", "a" * 40 + "b")
""")
OWNER = textwrap.dedent("""
    import os, signal, subprocess, sys, time
    worker_code, guard, marker, kernel, before = sys.argv[1:6]
    worker = subprocess.Popen([sys.executable, "-c", worker_code, guard, marker, str(os.getpid()), kernel, before],
                              stdout=subprocess.DEVNULL)
    print(worker.pid, flush=True)
    if before != "1":
        while not os.path.exists(marker):
            time.sleep(0.01)
    os.kill(os.getpid(), signal.SIGKILL)
""")


def _orphan(tmp_path: Path, kernel: bool, before: bool) -> tuple[psutil.Process | None, subprocess.Popen]:
    """Run OWNER; return its worker (None when it is already gone) and the owner's Popen (not reaped)."""
    marker = tmp_path / "ready"
    argv = [OWNER, WORKER, GUARD, str(marker), str(int(kernel)), str(int(before))]
    owner = subprocess.Popen([sys.executable, "-c", *argv], stdout=subprocess.PIPE)
    assert owner.stdout is not None
    pid = int(owner.stdout.readline())
    deadline = time.monotonic() + 60
    while owner_alive(owner.pid) and time.monotonic() < deadline:  # the owner kills itself
        time.sleep(0.01)
    try:
        return psutil.Process(pid), owner
    except psutil.NoSuchProcess:
        return None, owner


def _ended_within(proc: psutil.Process | None, seconds: float) -> bool:
    """Whether the process is gone (or a zombie: its new parent may be slow to reap it) within ``seconds``."""
    deadline = time.monotonic() + seconds
    while proc is not None:
        try:
            if proc.status() == psutil.STATUS_ZOMBIE:
                return True
        except psutil.NoSuchProcess:
            return True
        if time.monotonic() > deadline:
            return False
        time.sleep(0.02)
    return True


def test_a_zombie_is_not_alive():
    child = subprocess.Popen([sys.executable, "-c", "pass"])
    ps = psutil.Process(child.pid)
    deadline = time.monotonic() + 30
    while ps.status() != psutil.STATUS_ZOMBIE and time.monotonic() < deadline:  # exited, not reaped
        time.sleep(0.01)
    assert ps.status() == psutil.STATUS_ZOMBIE
    assert not owner_alive(child.pid)
    child.wait()
    assert not owner_alive(child.pid)  # reaped: no such process


@pytest.mark.parametrize("kernel", [False, True])
def test_a_worker_whose_owner_died_before_its_guard_exits(tmp_path, kernel):
    # The flake of a killed sweep: a worker still starting when its owner died took its new parent for
    # the owner (and the unreaped owner for alive) and outlived it, holding the sweep's pipes.
    worker, owner = _orphan(tmp_path, kernel=kernel, before=True)
    try:
        assert _ended_within(worker, 10)
        assert not (tmp_path / "ready").exists()  # it exited in the guard, before any work
    finally:
        if worker is not None and worker.is_running():
            worker.kill()
        owner.wait()


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="PR_SET_PDEATHSIG is Linux's")
def test_a_worker_in_native_code_that_holds_the_gil_ends_with_its_owner(tmp_path):
    worker, owner = _orphan(tmp_path, kernel=True, before=False)
    try:
        assert (tmp_path / "ready").exists()
        assert _ended_within(worker, 10)
    finally:
        if worker is not None and worker.is_running():
            worker.kill()
        owner.wait()


def test_without_the_kernel_signal_the_gil_holder_outlives_its_owner(tmp_path):
    # The control of the test above: the watching thread alone cannot run while the re engine holds
    # the GIL, so the kernel's signal is what ends that worker.
    worker, owner = _orphan(tmp_path, kernel=False, before=False)
    try:
        assert worker is not None and not _ended_within(worker, 3)
    finally:
        if worker is not None and worker.is_running():
            worker.kill()
        owner.wait()
