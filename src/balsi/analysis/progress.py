"""Progress on stderr: a bar on a terminal, a plain line every few seconds anywhere else.

On a terminal, :class:`Progress` (a batch of runs) draws tqdm's bar when tqdm is installed, else
a minimal one, and :class:`SimulationProgress` (one run) a line redrawn in place. When the
stream is not a terminal (a log file, a CI job, a pipe), both write a plain line every
:data:`PLAIN_INTERVAL` seconds and one at the end, so a long run is never silent and a log has
no carriage returns.
"""

from __future__ import annotations

import sys
import time
from collections.abc import Callable
from typing import IO, Any

__all__ = ["Progress", "SimulationProgress", "PLAIN_INTERVAL"]

#: Seconds of wall-clock time between two plain progress lines (when stderr is not a terminal).
PLAIN_INTERVAL = 10.0


def _is_terminal(stream: IO[str]) -> bool:
    isatty = getattr(stream, "isatty", None)
    return bool(isatty and isatty())


def _duration(seconds: float) -> str:
    if seconds != seconds or seconds == float("inf"):
        return "--"
    return f"{int(seconds // 60)}m{int(seconds % 60):02d}s"


class Progress:
    """Progress of a batch of runs, with a count of failures.

    On a terminal, uses ``tqdm`` if it can be imported; otherwise draws a one-line bar
    (``[#####.....]  45/200  2.3 run/s  ETA 1m07s  failed 0``) with carriage returns.
    Elsewhere it writes a plain line (``runs: 45/200 done, 2.3 run/s, ETA 1m07s, failed 0``)
    every ``interval`` seconds and at the end.

    Parameters
    ----------
    total : int
        Number of runs.
    initial : int
        Runs already done (a resumed sweep).
    desc : str
        Label in front of the bar.
    enabled : bool, optional
        Show progress (default True; False shows nothing). The form follows ``stream``.
    stream : file, optional
        Where to draw (default ``sys.stderr``).
    use_tqdm : bool, optional
        On a terminal, force (True) or forbid (False) tqdm; default: use it if installed.
    interval : float, optional
        Seconds between two plain lines (default :data:`PLAIN_INTERVAL`).
    clock : callable, optional
        The clock (default ``time.monotonic``).

    Examples
    --------
    >>> import io
    >>> buf = io.StringIO()
    >>> bar = Progress(4, desc="runs", stream=buf)
    >>> bar.update(2, failed=1)
    >>> bar.close()
    >>> print(buf.getvalue().splitlines()[-1])
    runs: 2/4 done, ... failed 1
    """

    def __init__(
        self,
        total: int,
        *,
        initial: int = 0,
        desc: str = "runs",
        enabled: bool | None = None,
        stream: IO[str] | None = None,
        use_tqdm: bool | None = None,
        interval: float = PLAIN_INTERVAL,
        clock: Callable[[], float] = time.monotonic,
    ) -> None:
        self.stream = sys.stderr if stream is None else stream
        self.enabled = enabled is not False
        self.terminal = _is_terminal(self.stream)
        self.total, self.done, self.failed = int(total), int(initial), 0
        self.desc = desc
        self._clock, self._interval = clock, float(interval)
        self._start, self._start_done = clock(), self.done
        self._first: tuple[float, int] | None = None  # (time, count) at the first finished runs
        self._prior = 0.0  # runs per second expected before the batch's own pace is measured
        self._ready_at = -float("inf")  # when the expected start-up (of workers) should be over
        self._last_draw = -float("inf")
        self._tqdm: Any = None
        if self.enabled and self.terminal and use_tqdm is not False:
            try:
                from tqdm import tqdm
            except ImportError:
                if use_tqdm:
                    raise
            else:
                self._tqdm = tqdm(total=self.total, initial=self.done, desc=desc, unit="run",
                                  file=self.stream, dynamic_ncols=True)
        if self.enabled and self._tqdm is None:
            self._draw(force=True)

    def update(self, n: int = 1, failed: int = 0, paced: bool = True) -> None:
        """Count ``n`` finished runs, ``failed`` of them failures (``paced=False``: runs that did not run
        at the batch's pace, such as one simulated before the workers started; the rate leaves them out)."""
        self.done += n
        self.failed += failed
        if not paced:
            self._start_done += n
        elif self._first is None:
            self._first = (self._clock(), self.done)
        if not self.enabled:
            return
        if self._tqdm is not None:
            self._tqdm.update(n)
            if failed or self.failed:
                self._tqdm.set_postfix(failed=self.failed, refresh=False)
        else:
            self._draw(force=self.done >= self.total)

    def _draw(self, force: bool = False) -> None:
        now = self._clock()
        if not force and now - self._last_draw < (0.2 if self.terminal else self._interval):  # limit redraws
            return
        self._last_draw = now
        rate = self.rate(now)
        eta = _duration((self.total - self.done) / rate + self._waiting(now) if rate > 0 else float("nan"))
        if not self.terminal:
            self.stream.write(f"{self.desc}: {self.done}/{self.total} done, {rate:.2f} run/s, ETA {eta}, "
                              f"failed {self.failed}\n")
            self.stream.flush()
            return
        width = 30
        frac = self.done / self.total if self.total else 1.0
        fill = int(round(width * frac))
        line = (f"\r{self.desc} [{'#' * fill}{'.' * (width - fill)}] {self.done:>{len(str(self.total))}}/{self.total}"
                f"  {rate:5.2f} run/s  ETA {eta}  failed {self.failed}")
        self.stream.write(line)
        self.stream.flush()

    def expect(self, seconds_per_run: float, startup: float = 0.0) -> None:
        """Take ``seconds_per_run`` (a run measured before the batch spread out, divided by the runs at a
        time) as the pace until the batch's own pace is measured, and ``startup`` seconds (starting the
        workers) as still to come before it, and redraw: the ETA is known from the first run on.

        Examples
        --------
        >>> import io
        >>> buf = io.StringIO()
        >>> bar = Progress(5, stream=buf)
        >>> bar.update(1, paced=False)
        >>> bar.expect(2.0)
        >>> print(buf.getvalue().splitlines()[-1])
        runs: 1/5 done, 0.50 run/s, ETA 0m08s, failed 0
        """
        if seconds_per_run > 0 and seconds_per_run != float("inf"):
            self._prior = 1.0 / seconds_per_run
            self._ready_at = self._clock() + max(0.0, float(startup))
        if self.enabled and self._tqdm is None:
            self._draw(force=True)

    def _waiting(self, now: float) -> float:
        """Seconds of the expected start-up still to come (none once the batch's own runs finish)."""
        return max(0.0, self._ready_at - now) if self._first is None else 0.0

    def rate(self, now: float | None = None) -> float:
        """Runs per second: counted from the first finished runs once later ones finished (what came
        before them, starting the workers and compiling, is not the pace of the runs), else the pace
        :meth:`expect` was given, else from the start."""
        now = self._clock() if now is None else now
        if self._first is not None and self.done > self._first[1] and now > self._first[0]:
            return (self.done - self._first[1]) / (now - self._first[0])
        if self._prior > 0:
            return self._prior
        elapsed = now - self._start
        return (self.done - self._start_done) / elapsed if elapsed > 0 else 0.0

    def note(self, text: str) -> None:
        """Write one line of news (what the batch is doing) above the bar; nothing when disabled."""
        if not self.enabled:
            return
        if self._tqdm is not None:
            self._tqdm.write(f"{self.desc}: {text}", file=self.stream)
            return
        self.stream.write(("\r\033[K" if self.terminal else "") + f"{self.desc}: {text}\n")
        self.stream.flush()
        if self.terminal:
            self._draw(force=True)

    def close(self) -> None:
        """Finish the bar (a newline after the fallback bar)."""
        if not self.enabled:
            return
        if self._tqdm is not None:
            self._tqdm.close()
        else:
            self._draw(force=True)
            if self.terminal:
                self.stream.write("\n")
                self.stream.flush()
        self.enabled = False

    def __enter__(self) -> Progress:
        return self

    def __exit__(self, *exc: Any) -> None:
        self.close()


class SimulationProgress:
    """The simulated time of one run, as ``simulate(..., progress=SimulationProgress(label))`` reports it.

    On a terminal, one line redrawn in place (``balsi run paper: t = 7.3 of 20 s``); elsewhere a
    plain line every ``interval`` seconds of wall-clock time, with the elapsed time, and one at the
    end.

    Parameters
    ----------
    label : str
        Names the run at the start of each line.
    stream : file, optional
        Where to write (default ``sys.stderr``).
    interval : float, optional
        Seconds between two plain lines (default :data:`PLAIN_INTERVAL`).
    clock : callable, optional
        The clock (default ``time.monotonic``).

    Examples
    --------
    >>> import io
    >>> buf = io.StringIO()
    >>> show = SimulationProgress("run", stream=buf)
    >>> show(0.0, 20.0); show(20.0, 20.0)
    >>> print(buf.getvalue().splitlines()[-1])
    run: t = 20 of 20 s (100%), ... elapsed, done
    """

    def __init__(self, label: str, *, stream: IO[str] | None = None, interval: float = PLAIN_INTERVAL,
                 clock: Callable[[], float] = time.monotonic) -> None:
        self.label = label
        self.stream = sys.stderr if stream is None else stream
        self.terminal = _is_terminal(self.stream)
        self._clock, self._interval = clock, float(interval)
        self._start = clock()
        self._last = -float("inf")
        self._open = False  # a terminal line waiting for its newline

    def __call__(self, t: float, t_end: float) -> None:
        """Report that the run has reached ``t`` of ``t_end``."""
        done = t >= t_end
        if self.terminal:
            self.stream.write(f"\r{self.label}: t = {t:.4g} of {t_end:g} s" + ("\n" if done else ""))
            self._open = not done
        else:
            now = self._clock()
            if not done and now - self._last < self._interval:
                return
            self._last = now
            share = 100.0 * t / t_end if t_end > 0 else 100.0
            self.stream.write(f"{self.label}: t = {t:.4g} of {t_end:g} s ({share:.0f}%), "
                              f"{_duration(now - self._start)} elapsed" + (", done\n" if done else "\n"))
        self.stream.flush()

    def close(self) -> None:
        """End a terminal line that a stopped run left open."""
        if self._open:
            self.stream.write("\n")
            self.stream.flush()
            self._open = False
