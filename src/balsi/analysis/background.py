"""Compile a study's loop shape in a background process while its runs go on on the Python path.

The process simulates one run of the study on the compiled backend, which compiles the shape and
caches it on disk (:mod:`balsi.hybrid.compiled.ledger` records it); the study polls it between
runs and switches the runs that start afterwards to the compiled backend. The process ends with
its parent, as the study's workers do, and is stopped when the study ends first.
"""

from __future__ import annotations

import contextlib
import dataclasses
import multiprocessing
import os
import threading
import time
from typing import Any

from . import worker_guard
from .design import RunSpec
from .executors import PARENT_POLL

__all__ = ["BackgroundCompile"]

#: How long a stopped background compile gets to exit before it is killed [s].
_STOP_GRACE = 5.0


def _compile_shape(task: Any, spec: RunSpec, owner: int, kernel: bool, conn: Any) -> None:
    """The background process: one compiled run of ``spec`` (compiling its shape); sends the run's error."""
    from ..hybrid.backends import compile_notices

    worker_guard.guard(owner, direct=True, interval=PARENT_POLL, kernel=kernel)
    with compile_notices(lambda text: None):  # the study said it already
        row = dataclasses.replace(task, backend="compiled")(spec)
    conn.send(str(row.get("error", "")) if row.get("status") != "ok" else "")
    conn.close()


class BackgroundCompile:
    """A compilation of the loop shape of ``task``'s run ``spec``, in a process of its own.

    Parameters
    ----------
    task : ScenarioTask
        The study's task.
    spec : RunSpec
        A run of the study (simulated there on the compiled backend; its row is dropped).
    module : str
        The name of the shape's fused module (what :func:`~balsi.hybrid.compiled.ledger.is_compiled` checks).
    """

    def __init__(self, task: Any, spec: RunSpec, module: str) -> None:
        ctx = multiprocessing.get_context("spawn")
        self.module = module
        self._recv, send = ctx.Pipe(duplex=False)
        # The kernel's parent-death signal follows the starting thread: asked for only from the main one.
        kernel = threading.current_thread() is threading.main_thread()
        self._proc = ctx.Process(target=_compile_shape, args=(task, spec, os.getpid(), kernel, send), daemon=True,
                                 name="balsi-background-compile")
        self._t0 = time.perf_counter()
        self._proc.start()
        send.close()
        self._ready: bool | None = None  # None: still compiling
        self.error = ""
        self.seconds = 0.0

    def poll(self) -> bool:
        """Whether the shape is compiled now (the process ended and the module is on disk)."""
        if self._ready is None and self._proc.exitcode is not None:
            from ..hybrid.compiled.ledger import is_compiled

            self.seconds = time.perf_counter() - self._t0
            with contextlib.suppress(EOFError, OSError):
                if self._recv.poll():
                    self.error = self._recv.recv()
            self._ready = self._proc.exitcode == 0 and not self.error and is_compiled(self.module)
            if not self._ready and not self.error:
                self.error = f"the compiling process ended with exit code {self._proc.exitcode}"
        return bool(self._ready)

    @property
    def finished(self) -> bool:
        """Whether the process has ended (compiled or not)."""
        self.poll()
        return self._ready is not None

    def outcome(self) -> str:
        """One line on what the compilation did (once :attr:`finished`)."""
        if self._ready:
            return f"compiled in the background in {self.seconds:.1f} s; the runs that start now run compiled"
        return f"compiling in the background failed ({self.error}); the runs stay on the Python path"

    def wait(self, timeout: float | None = None) -> bool:
        """Wait for the process to end (at most ``timeout`` s); whether the shape is compiled."""
        self._proc.join(timeout)
        return self.poll()

    def stop(self) -> None:
        """End the process if it still runs (SIGTERM, then SIGKILL after a grace period)."""
        if self._proc.is_alive():
            self._proc.terminate()
            self._proc.join(_STOP_GRACE)
            if self._proc.is_alive():
                self._proc.kill()
                self._proc.join(1.0)
        self._recv.close()
