"""A terminal progress bar: tqdm when it is installed, else a minimal one on stderr."""

from __future__ import annotations

import sys
import time
from typing import IO, Any

__all__ = ["Progress"]


class Progress:
    """Progress of a batch of runs, with a count of failures.

    Uses ``tqdm`` if it can be imported; otherwise draws a one-line bar
    (``[#####.....]  45/200  2.3 run/s  ETA 1m07s  failed 0``) with carriage returns.

    Parameters
    ----------
    total : int
        Number of runs.
    initial : int
        Runs already done (a resumed sweep).
    desc : str
        Label in front of the bar.
    enabled : bool, optional
        Draw the bar; default: only when ``stream`` is a terminal.
    stream : file, optional
        Where to draw (default ``sys.stderr``).
    use_tqdm : bool, optional
        Force (True) or forbid (False) tqdm; default: use it if installed.

    Examples
    --------
    >>> import io
    >>> buf = io.StringIO()
    >>> bar = Progress(4, desc="runs", enabled=True, stream=buf, use_tqdm=False)
    >>> bar.update(2, failed=1)
    >>> bar.close()
    >>> "2/4" in buf.getvalue() and "failed 1" in buf.getvalue()
    True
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
    ) -> None:
        self.stream = sys.stderr if stream is None else stream
        if enabled is None:
            isatty = getattr(self.stream, "isatty", None)
            enabled = bool(isatty and isatty())
        self.enabled = enabled
        self.total, self.done, self.failed = int(total), int(initial), 0
        self.desc = desc
        self._start, self._start_done = time.monotonic(), self.done
        self._last_draw = 0.0
        self._tqdm: Any = None
        if enabled and use_tqdm is not False:
            try:
                from tqdm import tqdm
            except ImportError:
                if use_tqdm:
                    raise
            else:
                self._tqdm = tqdm(total=self.total, initial=self.done, desc=desc, unit="run",
                                  file=self.stream, dynamic_ncols=True)
        if enabled and self._tqdm is None:
            self._draw(force=True)

    def update(self, n: int = 1, failed: int = 0) -> None:
        """Count ``n`` finished runs, ``failed`` of them failures."""
        self.done += n
        self.failed += failed
        if not self.enabled:
            return
        if self._tqdm is not None:
            self._tqdm.update(n)
            if failed or self.failed:
                self._tqdm.set_postfix(failed=self.failed, refresh=False)
        else:
            self._draw(force=self.done >= self.total)

    def _draw(self, force: bool = False) -> None:
        now = time.monotonic()
        if not force and now - self._last_draw < 0.2:  # limit redraws
            return
        self._last_draw = now
        width = 30
        frac = self.done / self.total if self.total else 1.0
        fill = int(round(width * frac))
        elapsed = now - self._start
        rate = (self.done - self._start_done) / elapsed if elapsed > 0 else 0.0
        eta = (self.total - self.done) / rate if rate > 0 else float("nan")
        eta_txt = "--" if eta != eta else f"{int(eta // 60)}m{int(eta % 60):02d}s"
        line = (f"\r{self.desc} [{'#' * fill}{'.' * (width - fill)}] {self.done:>{len(str(self.total))}}/{self.total}"
                f"  {rate:5.2f} run/s  ETA {eta_txt}  failed {self.failed}")
        self.stream.write(line)
        self.stream.flush()

    def close(self) -> None:
        """Finish the bar (a newline after the fallback bar)."""
        if not self.enabled:
            return
        if self._tqdm is not None:
            self._tqdm.close()
        else:
            self._draw(force=True)
            self.stream.write("\n")
            self.stream.flush()
        self.enabled = False

    def __enter__(self) -> Progress:
        return self

    def __exit__(self, *exc: Any) -> None:
        self.close()
