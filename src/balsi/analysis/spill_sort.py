"""Sort a stream too large to hold by an integer key, in bounded memory (an external merge sort).

At most ``chunk`` items are held in memory: each full chunk is sorted and spilled to an
unnamed temporary file (deleted by the system when closed, even if this process is killed),
and the sorted files are merged, at most ``fan_in`` at a time, so the open files and their
buffers stay bounded too. Of several items with the same key, the one given last is kept.
"""

from __future__ import annotations

import heapq
import itertools
import pickle
import tempfile
from collections.abc import Iterable, Iterator
from contextlib import ExitStack
from pathlib import Path
from typing import IO, Any

__all__ = ["sorted_last_wins", "SORT_CHUNK", "SORT_FAN_IN"]

#: Items held in memory at once.
SORT_CHUNK = 20_000
#: Sorted files merged at once.
SORT_FAN_IN = 32

_Entry = tuple[int, int, Any]  # (key, position in the input, item): ties broken by the position


def _spill(entries: Iterable[_Entry], folder: Path | None) -> IO[bytes]:
    fh = tempfile.TemporaryFile(dir=folder)
    for entry in entries:  # one pickle each: a shared (un)pickler's memo would keep every entry alive
        pickle.dump(entry, fh, protocol=pickle.HIGHEST_PROTOCOL)
    fh.flush()
    fh.seek(0)
    return fh


def _read(fh: IO[bytes]) -> Iterator[_Entry]:
    while True:
        try:
            yield pickle.load(fh)  # only files this module wrote itself are unpickled
        except EOFError:
            return


def _last_of_each(entries: Iterable[_Entry]) -> Iterator[Any]:
    """Of consecutive entries with one key (sorted by key, then position), the last one's item."""
    for _, group in itertools.groupby(entries, key=lambda e: e[0]):
        *_, last = group
        yield last[2]


def sorted_last_wins(items: Iterable[tuple[int, Any]], folder: str | Path | None = None, *,
                     chunk: int | None = None, fan_in: int | None = None) -> Iterator[Any]:
    """The items of ``(key, item)`` pairs, sorted by key; of equal keys, the item given last.

    Parameters
    ----------
    items : iterable of (int, object)
        The keys and the (picklable) items, read once.
    folder : path-like, optional
        Where the temporary files go (default the system's temporary folder).
    chunk, fan_in : int, optional
        Items held in memory, files merged at once (default :data:`SORT_CHUNK`, :data:`SORT_FAN_IN`).

    Yields
    ------
    object
        The items in key order.

    Raises
    ------
    OSError
        If a temporary file cannot be written (a full disk).

    Examples
    --------
    >>> list(sorted_last_wins([(2, "b"), (1, "a"), (2, "B")], chunk=2))
    ['a', 'B']
    """
    chunk = SORT_CHUNK if chunk is None else max(1, int(chunk))
    fan_in = SORT_FAN_IN if fan_in is None else max(2, int(fan_in))
    where = None if folder is None else Path(folder)
    numbered = ((key, pos, item) for pos, (key, item) in enumerate(items))
    with ExitStack() as stack:
        files: list[IO[bytes]] = []
        while block := list(itertools.islice(numbered, chunk)):
            block.sort(key=lambda e: (e[0], e[1]))
            if not files and len(block) < chunk:  # everything fitted in one chunk: no file needed
                yield from _last_of_each(block)
                return
            files.append(stack.enter_context(_spill(block, where)))
            del block
        while len(files) > fan_in:  # merge the oldest into one, until few enough are left
            group, files = files[:fan_in], files[fan_in:]
            merged = _spill(heapq.merge(*map(_read, group), key=lambda e: (e[0], e[1])), where)
            for fh in group:
                fh.close()
            files.append(stack.enter_context(merged))
        yield from _last_of_each(heapq.merge(*map(_read, files), key=lambda e: (e[0], e[1])))
