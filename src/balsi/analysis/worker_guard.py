"""A local worker process ends with the process that owns its pool.

This file imports nothing but the standard library, and a pool runs it *by path*
(``runpy.run_path``, see :func:`initializer`) as its worker initializer. A spawned worker
therefore guards itself before it imports balsi, numpy or numba (seconds of import, and a
numba compile, are exactly when a parent may be killed), and the guard does not depend on the
worker's interpreter being free to run Python:

- on Linux, when the pool's workers are started by the owner's main thread, the kernel sends
  the worker SIGKILL the moment its parent dies (``PR_SET_PDEATHSIG``), whatever the worker is
  doing, even inside native code that holds the GIL;
- everywhere, a daemon thread polls the parent and calls ``os._exit`` once the worker is
  re-parented or the owner is gone, a zombie counting as gone (a killed owner stays a zombie
  while whoever started it waits for its pipes to close, and those pipes are what the
  workers hold);
- a worker that finds its owner already dead when the guard starts exits at once. Which
  parent to expect is passed in, never read at start: a worker whose owner died while it was
  starting has already been re-parented, and would take its new parent for the owner.

Ctrl-C is ignored in the worker: the owner handles it and ends the pool.
"""

from __future__ import annotations

import os
import signal
import sys
import threading
import time
from typing import Any

__all__ = ["RUN_NAME", "initializer", "owner_alive", "guard", "parent_death_signal"]

#: The ``__name__`` the guard runs under when a pool executes this file by path.
RUN_NAME = "balsi_worker_guard"
_PR_SET_PDEATHSIG = 1


def owner_alive(pid: int) -> bool:
    """Whether process ``pid`` exists and is not a zombie.

    Examples
    --------
    >>> owner_alive(os.getpid())
    True
    """
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:  # pragma: no cover - another user's process of that pid
        return True
    try:
        with open(f"/proc/{pid}/stat", "rb") as f:
            state = f.read().rsplit(b")", 1)[1].split()[0]
    except (OSError, IndexError):  # no /proc (macOS), or it ended meanwhile
        return True
    return state not in (b"Z", b"X")


def parent_death_signal(signum: int = signal.SIGKILL) -> bool:
    """Ask the kernel to send ``signum`` to this process when its parent thread ends (Linux).

    Returns
    -------
    bool
        Whether the request was made (False on other systems).
    """
    if not sys.platform.startswith("linux"):
        return False
    import ctypes

    try:
        libc = ctypes.CDLL(None, use_errno=True)
        return int(libc.prctl(_PR_SET_PDEATHSIG, int(signum), 0, 0, 0)) == 0
    except (OSError, AttributeError):  # pragma: no cover - a libc without prctl
        return False


def guard(owner: int, direct: bool, interval: float, kernel: bool) -> None:
    """Make this worker end with ``owner`` (module docstring).

    Parameters
    ----------
    owner : int
        The pid of the process that owns the pool.
    direct : bool
        Whether ``owner`` is this worker's parent (spawn, fork; a forkserver is not).
    interval : float
        How often the watching thread polls [s].
    kernel : bool
        Whether to ask for ``PR_SET_PDEATHSIG`` too (only right when the thread that started
        the worker lives as long as the owner: its main thread).
    """
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    if kernel and direct:
        parent_death_signal()
    parent = owner if direct else os.getppid()
    # After the request, so that a parent that died before it is seen here instead.
    if os.getppid() != parent or not owner_alive(owner):
        os._exit(1)

    # Everything the thread calls is bound now: run by path, this file's globals may be cleared
    # once runpy's temporary module is gone.
    def watch(alive: Any = owner_alive, getppid: Any = os.getppid, sleep: Any = time.sleep,
              leave: Any = os._exit) -> None:
        while getppid() == parent and alive(owner):
            sleep(interval)
        leave(1)  # orphaned: nobody will read this worker's results

    threading.Thread(target=watch, name="balsi-parent-watch", daemon=True).start()


def initializer(owner: int, direct: bool, interval: float, kernel: bool) -> tuple[Any, tuple[Any, ...]]:
    """The ``(initializer, initargs)`` of a pool whose workers run :func:`guard` by path.

    Examples
    --------
    >>> fn, args = initializer(os.getpid(), True, 0.5, False)
    >>> fn.__module__, args[2]
    ('runpy', 'balsi_worker_guard')
    """
    import runpy

    settings = {"owner": owner, "direct": direct, "interval": interval, "kernel": kernel}
    return runpy.run_path, (os.path.abspath(__file__), {"GUARD_SETTINGS": settings}, RUN_NAME)


if __name__ == RUN_NAME:  # executed by path in a new worker (see initializer)
    guard(**globals()["GUARD_SETTINGS"])
