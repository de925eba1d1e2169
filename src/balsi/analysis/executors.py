"""Where the runs of a study execute: in-process, local processes, or a Dask cluster.

All executors share one small interface, :meth:`Executor.map_unordered`, which yields
``(index, result, exception)`` as runs finish, keeping only a bounded number of runs
in flight (so a 100 000-run sweep does not create 100 000 futures). A task function
should catch its own errors and return them as data (the sweep does); an exception
that still escapes (a crashed worker, an unpicklable result) is yielded, not raised,
so one bad run does not stop a study.

Local worker processes end with their parent: while a pool runs, SIGTERM and SIGHUP
raise :class:`Terminated` in the parent (Ctrl-C raises KeyboardInterrupt), which
terminates the workers before it propagates; each worker also watches its parent and
exits when the parent is gone (killed with SIGKILL), and ignores Ctrl-C, which its parent
handles.
"""

from __future__ import annotations

import concurrent.futures as cf
import contextlib
import importlib
import multiprocessing
import os
import signal
import sys
import threading
import time
from abc import ABC, abstractmethod
from collections.abc import Callable, Iterable, Iterator, Sequence
from concurrent.futures.process import BrokenProcessPool
from typing import Any

from ..core.errors import InvalidArgumentError, SizeLimitError

__all__ = ["Executor", "SerialExecutor", "LocalExecutor", "DaskExecutor", "resolve_executor", "Terminated",
           "PARENT_POLL", "using_executor", "check_workers", "MAX_WORKERS_PER_CORE", "watch_parent"]

Outcome = tuple[int, Any, BaseException | None]

#: How often a worker checks that its parent is alive [s].
PARENT_POLL = 0.5
#: How long the workers get to exit after SIGTERM before they are killed [s].
_TERMINATE_GRACE = 5.0
#: The most local worker processes per core (each imports balsi and its solvers: ~150 MB).
MAX_WORKERS_PER_CORE = 8


def check_workers(workers: Any, what: str = "workers") -> int:
    """A number of local worker processes: a positive int, at most :data:`MAX_WORKERS_PER_CORE` per core.

    Parameters
    ----------
    workers : int
        The number asked for.
    what : str
        How to name it in the message.

    Returns
    -------
    int

    Raises
    ------
    InvalidArgumentError
        Not a positive int.
    SizeLimitError
        More than the limit (each worker is a process of its own).

    Examples
    --------
    >>> check_workers(2)
    2
    """
    if not isinstance(workers, int) or isinstance(workers, bool) or workers < 1:
        raise InvalidArgumentError(f"{what} must be a positive int, got {workers!r}")
    limit = MAX_WORKERS_PER_CORE * (os.cpu_count() or 1)
    if workers > limit:
        raise SizeLimitError(f"{what}: expected at most {limit} local worker processes ({MAX_WORKERS_PER_CORE} per "
                             f"core on this machine), got {workers}")
    return workers


class Terminated(SystemExit):
    """Raised in the main thread by SIGTERM or SIGHUP while local workers run (exit status 128 + signal).

    Examples
    --------
    >>> Terminated(signal.SIGTERM).code
    143
    """

    def __init__(self, signum: int) -> None:
        super().__init__(128 + int(signum))
        self.signum = int(signum)


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:  # pragma: no cover - another user's process of that pid
        return True
    return True


def watch_parent(owner: int, interval: float) -> None:
    """Worker initializer: leave Ctrl-C to the owner of the pool, and exit when it is gone.

    The worker's parent is the owner (spawn, fork) or a forkserver; the worker exits when
    it is re-parented or when the owner process no longer exists. A helper process of a study
    (:mod:`balsi.analysis.background`) calls it too.

    Parameters
    ----------
    owner : int
        The pid of the process the worker serves.
    interval : float
        Seconds between two checks.
    """
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    parent = os.getppid()

    def watch() -> None:
        while os.getppid() == parent and _alive(owner):
            time.sleep(interval)
        os._exit(1)  # orphaned: nobody will read this worker's results

    threading.Thread(target=watch, name="balsi-parent-watch", daemon=True).start()


@contextlib.contextmanager
def _signals_raise() -> Iterator[None]:
    """While the block runs in the main thread, SIGTERM and SIGHUP raise :class:`Terminated`."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return

    def handler(signum: int, frame: Any) -> None:
        raise Terminated(signum)

    old = {s: signal.signal(s, handler) for s in (signal.SIGTERM, signal.SIGHUP)}
    try:
        yield
    finally:
        for s, h in old.items():
            signal.signal(s, h)


def _warm(modules: Sequence[str], pause: float) -> int:
    """Import ``modules`` in a worker (and wait a little so every worker gets one)."""
    for name in modules:
        importlib.import_module(name)
    time.sleep(pause)
    return os.getpid()


class Executor(ABC):
    """Interface of an executor.

    Attributes
    ----------
    workers : int
        How many runs execute at the same time.
    flexible : bool
        The number of workers was left to balsi (``workers=None``): a study whose runs would not
        repay starting worker processes may run them in the calling process instead
        (:mod:`balsi.analysis.ahead`).

    Examples
    --------
    >>> class Inline(Executor):
    ...     def map_unordered(self, fn, items):
    ...         return ((i, fn(x), None) for i, x in enumerate(items))
    >>> list(Inline().map_unordered(str, [1]))
    [(0, '1', None)]
    """

    workers: int = 1
    flexible: bool = False

    @abstractmethod
    def map_unordered(self, fn: Callable[[Any], Any], items: Iterable[Any]) -> Iterator[Outcome]:
        """Apply ``fn`` to every item; yield ``(index, result, exception)`` in completion order."""

    def warm_up(self, modules: Sequence[str] = ()) -> None:
        """Start the workers and import ``modules`` in each (excluded from timings)."""
        return None  # optional hook: executors without workers to start need not override it

    def start(self, modules: Sequence[str] = ()) -> None:
        """Begin starting the workers and importing ``modules`` in each, without waiting for them
        (so they start while this process prepares the study)."""
        return None  # optional hook: executors without workers to start need not override it

    def close(self) -> None:
        """Release the workers."""
        return None  # optional hook: executors holding no resources need not override it

    def __enter__(self) -> Executor:
        return self

    def __exit__(self, *exc: Any) -> None:
        self.close()


class SerialExecutor(Executor):
    """Run everything in this process, one run at a time (debugging, tiny studies).

    Examples
    --------
    >>> list(SerialExecutor().map_unordered(abs, [-1, 2]))
    [(0, 1, None), (1, 2, None)]
    """

    workers = 1

    def map_unordered(self, fn: Callable[[Any], Any], items: Iterable[Any]) -> Iterator[Outcome]:
        for i, item in enumerate(items):
            try:
                yield i, fn(item), None
            except Exception as exc:  # noqa: BLE001 - reported, not raised (module docstring)
                yield i, None, exc


class LocalExecutor(Executor):
    """A pool of local worker processes (``concurrent.futures.ProcessPoolExecutor``).

    Parameters
    ----------
    workers : int, optional
        Number of processes (default ``os.cpu_count()``, and :attr:`~Executor.flexible`: a study
        too short to repay starting them runs in the calling process).
    start_method : {"spawn", "forkserver", "fork"}
        How workers start. "spawn" (default) is safe in programs that hold threads
        (a Dask client, a GUI); workers then import balsi once each.
    in_flight : int, optional
        Runs submitted ahead (default 4 per worker, so short runs keep the workers busy
        even when this process is briefly descheduled on a loaded machine).

    Examples
    --------
    >>> with LocalExecutor(2) as ex:
    ...     sorted(r for _, r, _ in ex.map_unordered(abs, [-1, -2, 3]))
    [1, 2, 3]
    """

    def __init__(self, workers: int | None = None, *, start_method: str = "spawn",
                 in_flight: int | None = None) -> None:
        self.flexible = workers is None
        workers = check_workers((os.cpu_count() or 1) if workers is None else workers)
        if start_method not in multiprocessing.get_all_start_methods():
            raise InvalidArgumentError(
                f"start_method must be one of {multiprocessing.get_all_start_methods()}, got {start_method!r}"
            )
        self.workers = workers
        self.in_flight = 4 * workers if in_flight is None else int(in_flight)
        if self.in_flight < 1:
            raise InvalidArgumentError(f"in_flight must be positive, got {in_flight!r}")
        self._ctx = multiprocessing.get_context(start_method)
        self._pool: cf.ProcessPoolExecutor | None = None

    def _get_pool(self) -> cf.ProcessPoolExecutor:
        if self._pool is None:
            self._check_main()
            self._pool = cf.ProcessPoolExecutor(max_workers=self.workers, mp_context=self._ctx,
                                                initializer=watch_parent, initargs=(os.getpid(), PARENT_POLL))
        return self._pool

    def _check_main(self) -> None:
        """Spawned workers re-import the main script; a script read from stdin cannot be."""
        if self._ctx.get_start_method() == "fork":
            return
        main = sys.modules.get("__main__")
        path = getattr(main, "__file__", None)
        if path is not None and getattr(main, "__spec__", None) is None and not os.path.exists(path):
            raise InvalidArgumentError(
                f"local worker processes cannot start from a main script that is not a file ({path!r}); "
                "run it from a file, a notebook or the balsi command, or use executor='serial' or a Dask client"
            )

    def warm_up(self, modules: Sequence[str] = ()) -> None:
        pool = self._get_pool()
        futures = [pool.submit(_warm, tuple(modules), 0.2) for _ in range(self.workers)]
        cf.wait(futures)

    def start(self, modules: Sequence[str] = ()) -> None:
        pool = self._get_pool()
        for _ in range(self.workers):
            pool.submit(_warm, tuple(modules), 0.0)

    def map_unordered(self, fn: Callable[[Any], Any], items: Iterable[Any]) -> Iterator[Outcome]:
        todo = iter(enumerate(items))
        running: dict[cf.Future, int] = {}

        def submit_next() -> None:
            nxt = next(todo, None)
            if nxt is None:
                return
            try:
                fut = self._get_pool().submit(fn, nxt[1])
            except BrokenProcessPool:
                # A worker died (its runs are reported as failed); start a fresh pool.
                if self._pool is not None:
                    self._pool.shutdown(wait=False, cancel_futures=True)
                self._pool = None
                fut = self._get_pool().submit(fn, nxt[1])
            running[fut] = nxt[0]

        with _signals_raise():
            try:
                for _ in range(self.in_flight):
                    submit_next()
                while running:
                    done, _ = cf.wait(list(running), return_when=cf.FIRST_COMPLETED)
                    for fut in done:
                        i = running.pop(fut)
                        exc = fut.exception()
                        yield i, (None if exc is not None else fut.result()), exc
                        submit_next()
            except GeneratorExit:  # the caller stopped early: drop what has not started
                for fut in running:
                    fut.cancel()
                raise
            except BaseException:  # Ctrl-C, SIGTERM, an error of the caller: no worker outlives this
                self.terminate()
                raise

    def terminate(self) -> None:
        """End the workers now (SIGTERM, then SIGKILL after a grace period); runs in flight are lost."""
        pool, self._pool = self._pool, None
        if pool is None:
            return
        procs = list((getattr(pool, "_processes", None) or {}).values())
        for p in procs:
            with contextlib.suppress(Exception):
                p.terminate()
        pool.shutdown(wait=False, cancel_futures=True)
        deadline = time.monotonic() + _TERMINATE_GRACE
        for p in procs:
            with contextlib.suppress(Exception):
                p.join(max(0.0, deadline - time.monotonic()))
                if p.is_alive():
                    p.kill()
                    p.join(1.0)

    def close(self) -> None:
        if self._pool is not None:
            self._pool.shutdown(wait=True, cancel_futures=True)
            self._pool = None


class DaskExecutor(Executor):
    """Runs on a Dask ``distributed`` cluster.

    Parameters
    ----------
    client : distributed.Client or str
        A client, or a scheduler address (``tcp://host:8786``) to connect to; a client
        made here is closed by :meth:`close`, a given one is left open.
    in_flight : int, optional
        Runs submitted ahead (default 4 per worker thread).

    Examples
    --------
    >>> from distributed import Client, LocalCluster
    >>> with LocalCluster(n_workers=1, threads_per_worker=1, processes=False,
    ...                   dashboard_address=None) as cluster, Client(cluster) as client:
    ...     sorted(r for _, r, _ in DaskExecutor(client).map_unordered(abs, [-1, 2]))
    [1, 2]
    """

    def __init__(self, client: Any, *, in_flight: int | None = None) -> None:
        try:
            import distributed
        except ImportError as exc:  # pragma: no cover - depends on the environment
            raise InvalidArgumentError(
                "a Dask executor needs the 'distributed' package (pip install 'balsi[dask]')"
            ) from exc
        self._own = False
        if isinstance(client, str):
            address = client
            try:
                client = distributed.Client(address, timeout="20s")
            except (OSError, ValueError, TypeError) as exc:  # unreachable, or not an address at all
                raise InvalidArgumentError(
                    f"dask: expected the address of a running scheduler (e.g. tcp://10.0.0.5:8786), got {address!r}: "
                    f"{type(exc).__name__}: {exc}"
                ) from exc
            self._own = True
        elif not isinstance(client, distributed.Client):
            raise InvalidArgumentError(
                f"client must be a distributed.Client or an address, got {type(client).__name__}"
            )
        self.client = client
        self._as_completed = distributed.as_completed
        info = client.scheduler_info()
        threads = sum(w.get("nthreads", 1) for w in info.get("workers", {}).values())
        self.workers = max(1, threads)
        self.in_flight = 4 * self.workers if in_flight is None else int(in_flight)
        if self.in_flight < 1:
            raise InvalidArgumentError(f"in_flight must be positive, got {in_flight!r}")

    def warm_up(self, modules: Sequence[str] = ()) -> None:
        self.client.wait_for_workers(1)
        self.client.run(_warm, tuple(modules), 0.0)

    def map_unordered(self, fn: Callable[[Any], Any], items: Iterable[Any]) -> Iterator[Outcome]:
        client = self.client
        todo = iter(enumerate(items))
        running: dict[Any, int] = {}
        queue = self._as_completed()

        def submit_next() -> None:
            nxt = next(todo, None)
            if nxt is not None:
                fut = client.submit(fn, nxt[1], pure=False)
                running[fut] = nxt[0]
                queue.add(fut)

        try:
            for _ in range(self.in_flight):
                submit_next()
            for fut in queue:
                i = running.pop(fut)
                try:
                    result, exc = fut.result(), None
                except Exception as err:  # noqa: BLE001 - reported, not raised
                    result, exc = None, err
                fut.release()
                yield i, result, exc
                submit_next()
        finally:
            if running:
                client.cancel(list(running))

    def close(self) -> None:
        if self._own:
            self.client.close()
            self._own = False


def resolve_executor(executor: Any = None, *, workers: int | None = None) -> Executor:
    """Turn an executor specification into an :class:`Executor`.

    Parameters
    ----------
    executor : None, int, str, Executor or distributed.Client
        None: local processes (``workers`` of them, default all cores); an int: that
        many local processes (0 or ``"serial"``: in this process); a string other than
        "serial" or "local": a Dask scheduler address; a ``distributed.Client``: that
        cluster; an :class:`Executor`: itself.
    workers : int, optional
        Local processes when ``executor`` is None or "local".

    Examples
    --------
    >>> type(resolve_executor(0)).__name__, type(resolve_executor("local", workers=2)).__name__
    ('SerialExecutor', 'LocalExecutor')
    """
    if isinstance(executor, Executor):
        return executor
    if executor is None or executor == "local":
        return LocalExecutor(workers)
    if executor == "serial" or (isinstance(executor, int) and not isinstance(executor, bool) and executor == 0):
        return SerialExecutor()
    if isinstance(executor, int) and not isinstance(executor, bool):
        return LocalExecutor(executor)
    if isinstance(executor, str):
        return DaskExecutor(executor)
    if hasattr(executor, "submit") and hasattr(executor, "scheduler_info"):
        return DaskExecutor(executor)
    raise InvalidArgumentError(
        f"executor must be None, a worker count, 'serial', 'local', a Dask address, a distributed.Client "
        f"or an Executor, got {executor!r}"
    )


@contextlib.contextmanager
def using_executor(executor: Any = None, *, workers: int | None = None) -> Iterator[Executor]:
    """:func:`resolve_executor` for a block: an executor made here is closed after it, and
    terminated (no worker outlives it) when the block ends by an exception (Ctrl-C, SIGTERM).

    An :class:`Executor` or ``distributed.Client`` the caller gave is left as it is.

    Parameters
    ----------
    executor, workers
        As for :func:`resolve_executor`.

    Examples
    --------
    >>> with using_executor("serial") as ex:
    ...     [r for _, r, _ in ex.map_unordered(abs, [-3])]
    [3]
    """
    given_client = hasattr(executor, "submit") and hasattr(executor, "scheduler_info")
    own = not isinstance(executor, Executor) and not given_client
    ex = resolve_executor(executor, workers=workers)
    try:
        yield ex
    except BaseException:
        if own:
            getattr(ex, "terminate", ex.close)()
        raise
    if own:
        ex.close()
