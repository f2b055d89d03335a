"""One writer at a time for a cache entry that several jobs of a sweep may build at once.

Cache files are written atomically (a temporary file, then ``os.replace``), which already keeps
readers from seeing half a file; the lock also stops two jobs from computing the same entry
twice: the second waits, then finds the first one's result. The lock is an advisory ``flock``
on a small file beside the entry (never removed: removing it would let a third job lock a new
file while the second still holds the old one); the kernel drops it when its holder dies.
``claim`` is the non-blocking form, for work split between jobs: each takes the parts no other
job holds.
"""

from __future__ import annotations

import fcntl
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path


def lock_path(entry: Path) -> Path:
    """The lock file of cache entry ``entry``: ``.<name>.lock`` beside it."""
    entry = Path(entry)
    return entry.with_name(f".{entry.name}.lock")


@contextmanager
def entry_lock(entry: Path) -> Iterator[bool]:
    """Hold the exclusive lock of ``entry`` for the block; yields whether it is held.

    On a file system without locks (``flock`` fails) the block runs unlocked: the atomic writes
    keep the entry whole, at the cost of a duplicate computation.
    """
    path = lock_path(entry)
    path.parent.mkdir(parents=True, exist_ok=True)
    with open(path, "a+b") as handle:
        try:
            fcntl.flock(handle, fcntl.LOCK_EX)
            held = True
        except OSError:
            held = False
        try:
            yield held
        finally:
            if held:
                fcntl.flock(handle, fcntl.LOCK_UN)


@contextmanager
def claim(entry: Path) -> Iterator[bool]:
    """Hold the exclusive lock of ``entry`` for the block unless another process holds it.

    Yields False (and holds nothing) when the lock is taken, True when it is held, or when the
    file system has no locks (the caller computes, at worst twice).
    """
    path = lock_path(entry)
    path.parent.mkdir(parents=True, exist_ok=True)
    with open(path, "a+b") as handle:
        try:
            fcntl.flock(handle, fcntl.LOCK_EX | fcntl.LOCK_NB)
            held = True
        except BlockingIOError:
            yield False
            return
        except OSError:
            held = False
        try:
            yield True
        finally:
            if held:
                fcntl.flock(handle, fcntl.LOCK_UN)
