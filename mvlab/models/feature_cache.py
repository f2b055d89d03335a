"""On-disk feature cache, so repeated experiments and sweeps do not re-run the encoders.

Layout under ``root``: one directory per encoder-settings digest (``settings.json`` inside says
which settings), holding

* ``<item digest>.npy``: one object's features, keyed by a hash of its view data;
* ``pack-<name>.npz``: a consolidated ``keys`` (N,) str array + ``features`` (N, d) matrix for
  a whole data set, the fast path for thousands of objects (one file read per experiment);
* ``pack-<name>.part-<uuid>.npz``: rows of that pack computed since it was last written, one
  file per chunk (the missing rows of at most ``part_rows`` consecutive items) as they come,
  so a job stopped in the middle of encoding a data set (hours for some encoders) keeps what
  it computed; the next computation reads them as part of the pack and folds them in when it
  writes the pack.

Digests are SHA-256 truncated to 128 bits (hardware-accelerated: about twice blake2b's speed
here). Nothing is pickled (``allow_pickle=False``). Every write goes to a unique temporary file
in the same directory followed by ``os.replace``, so concurrent sweep jobs never see a partial
file. Jobs needing the same pack at once split its missing chunks: each chunk is computed
holding its own lock (:mod:`mvlab.data.cache_lock`), taken only if no other job holds it, and a
job with nothing left to take waits for the chunks others hold; the parts are folded into the
pack holding the pack's lock. Two sweep jobs encoding one data set thus use two cores.
An unreadable or malformed entry emits a :class:`CorruptCacheWarning` and is recomputed.
"""

from __future__ import annotations

import hashlib
import itertools
import json
import os
import re
import uuid
import warnings
import zipfile
from collections.abc import Callable, Iterator, Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from mvlab.data.cache_lock import claim, entry_lock
from mvlab.record.digest import settings_digest

_PACK_NAME = re.compile(r"^[A-Za-z0-9_.-]+$")
CHUNKS_PER_PACK = 32  # a pack's items in about this many chunks: work for as many jobs at once
MIN_CHUNK_ROWS = 64  # fewer rows per part file than this only when ``part_rows`` is smaller


class CorruptCacheWarning(UserWarning):
    """A cache file could not be read or failed validation; its features are recomputed."""


def views_digest(views: bytes | Sequence[np.ndarray]) -> str:
    """Digest of raw view bytes, or of arrays including their dtype and shape."""
    h = hashlib.sha256()
    if isinstance(views, bytes | bytearray | memoryview):
        h.update(views)
        return h.hexdigest()[:32]
    for array in views:
        array = np.ascontiguousarray(array)
        h.update(f"{array.dtype.str}{array.shape}".encode())
        h.update(memoryview(array).cast("B"))
    return h.hexdigest()[:32]


def _atomic_write(path: Path, write: Callable[[Any], None]) -> None:
    """Write through ``write(file)`` into a unique temp file beside ``path``, then rename."""
    tmp = path.with_name(f".{path.name}.{os.getpid()}.{uuid.uuid4().hex}.tmp")
    try:
        with open(tmp, "wb") as f:
            write(f)
        os.replace(tmp, path)
    finally:
        tmp.unlink(missing_ok=True)


class FeatureCache:
    """Features on disk under ``root``, keyed by encoder settings and view content.

    ``hits`` and ``misses`` count objects served from disk and computed; ``part_rows``: the
    most rows of a pack computation kept on disk at a time (a part file, one chunk) before the
    pack is written.
    """

    def __init__(self, root: str | Path, part_rows: int = 512) -> None:
        if part_rows < 1:
            raise ValueError(f"part_rows must be >= 1, got {part_rows}")
        self.root = Path(root)
        self.part_rows = part_rows
        self.hits = 0
        self.misses = 0

    def chunk_rows(self, items: int) -> int:
        """Rows per chunk of a pack of ``items`` items: about CHUNKS_PER_PACK chunks, each of
        at least MIN_CHUNK_ROWS and at most ``part_rows`` rows."""
        return min(self.part_rows, max(MIN_CHUNK_ROWS, -(-items // CHUNKS_PER_PACK)))

    def directory(self, key_parts: Mapping[str, Any]) -> Path:
        """The settings directory for ``key_parts``, created with its ``settings.json``."""
        directory = self.root / settings_digest(key_parts)
        settings_file = directory / "settings.json"
        if not settings_file.is_file():
            directory.mkdir(parents=True, exist_ok=True)
            text = json.dumps(key_parts, sort_keys=True, indent=1).encode()
            _atomic_write(settings_file, lambda f: f.write(text))
        return directory

    def get_or_compute(
        self,
        key_parts: Mapping[str, Any],
        views: bytes | Sequence[np.ndarray],
        fn: Callable[[], np.ndarray],
        expected_shape: tuple[int, ...] | None = None,
    ) -> np.ndarray:
        """Features of one object: read from disk, or ``fn()`` computed and stored.

        ``views`` is the object's view data (bytes or arrays) whose hash keys the entry;
        ``expected_shape`` (if given) also validates what is read back.
        """
        path = self.directory(key_parts) / f"{views_digest(views)}.npy"
        if path.is_file():
            cached = self._read_entry(path, expected_shape)
            if cached is not None:
                self.hits += 1
                return cached
        features = _checked(np.asarray(fn()), f"features computed for {path}")
        self.misses += 1
        _atomic_write(path, lambda f: np.save(f, features, allow_pickle=False))
        return features

    def get_or_compute_many(
        self,
        key_parts: Mapping[str, Any],
        pack: str,
        item_keys: Sequence[str],
        fn: Callable[[list[int]], np.ndarray],
    ) -> np.ndarray:
        """(N, d) features for ``item_keys`` from the consolidated pack ``pack``.

        ``item_keys`` are per-object identities (e.g. :func:`views_digest`, or a data set item id
        when the data set itself is content-addressed). Missing rows are computed by
        ``fn(positions)``, with positions into ``item_keys``, returning the (M, d) rows or
        yielding them in that order as (m, d) blocks. ``fn`` is called once per chunk: the
        missing positions of ``chunk_rows(N)`` consecutive items, in increasing order; each is
        saved as a part file, and the pack is written with all of them at the end. Jobs asking
        for the same pack at once share its chunks (each computes those no other job holds).
        """
        if not _PACK_NAME.match(pack):
            raise ValueError(f"feature cache pack name {pack!r} must match {_PACK_NAME.pattern}")
        item_keys = [str(k) for k in item_keys]
        path = self.directory(key_parts) / f"pack-{pack}.npz"
        keys, features, rows, missing = self._lookup(path, item_keys)
        if missing.size:
            computed = self._compute_chunks(path, item_keys, fn,
                                            features.shape[1] if keys.size else None)
            with entry_lock(path):  # one job at a time folds the parts into the pack
                keys, features = self._merge_parts(path)
            index = {k: i for i, k in enumerate(keys.tolist())}
            rows = np.array([index.get(k, -1) for k in item_keys], dtype=np.int64)
            if (rows < 0).any():
                raise RuntimeError(f"feature cache pack {path} lacks {int((rows < 0).sum())} "
                                   "rows after computing them (parts of another width?)")
            self.misses += computed
            self.hits += len(item_keys) - computed
        else:
            self.hits += len(item_keys)
        # the whole pack in its own order is returned without a copy
        in_order = rows.size == len(keys) and np.array_equal(rows, np.arange(rows.size))
        return features if in_order else features[rows]

    def known_keys(self, key_parts: Mapping[str, Any], pack: str) -> set[str]:
        """Item keys that pack ``pack`` and its part files hold (reads keys only)."""
        return self._known_keys(self.directory(key_parts) / f"pack-{pack}.npz")

    def _lookup(self, path: Path, item_keys: list[str]) -> tuple[np.ndarray, ...]:
        """The pack on disk with its part files (keys, features), each item's row in it (-1:
        none), the missing."""
        keys, features = self._read_with_parts(path, self._parts(path))
        index = {k: i for i, k in enumerate(keys.tolist())}
        rows = np.array([index.get(k, -1) for k in item_keys], dtype=np.int64)
        return keys, features, rows, np.flatnonzero(rows < 0)

    def _read_with_parts(self, path: Path, parts: list[Path]) -> tuple[np.ndarray, np.ndarray]:
        """The pack's rows followed by the rows of ``parts`` not already in it, joined once; a
        part another job folded into the pack meanwhile is read from the pack again."""
        keys, features = self._read_pack(path)
        key_blocks, feature_blocks = [keys], [features]
        seen = set(keys.tolist())
        width = features.shape[1] if keys.size else None
        for part in parts:
            try:
                part_keys, part_features = self._read_pack(part, vanished_ok=True)
            except FileNotFoundError:
                return self._read_with_parts(path, self._parts(path))
            if not part_keys.size:
                continue
            if width is not None and part_features.shape[1] != width:
                warnings.warn(f"feature cache part {part} does not match its pack's width; "
                              "recomputing its rows", CorruptCacheWarning, stacklevel=4)
                continue
            width = part_features.shape[1]
            fresh = np.array([k not in seen for k in part_keys.tolist()], dtype=bool)
            seen.update(part_keys.tolist())
            key_blocks.append(part_keys[fresh])
            feature_blocks.append(part_features[fresh])
        if len(key_blocks) == 1 or width is None:
            return keys, features
        if not keys.size:  # no pack yet: the parts alone, in the first part's dtype
            key_blocks, feature_blocks = key_blocks[1:], feature_blocks[1:]
        dtype = feature_blocks[0].dtype
        return (np.concatenate(key_blocks),
                np.concatenate([b.astype(dtype, copy=False) for b in feature_blocks]))

    def _known_keys(self, path: Path) -> set[str]:
        """Keys of the pack and its part files, without reading their features."""
        known: set[str] = set()
        for file in [path, *self._parts(path)]:
            try:
                with np.load(file, allow_pickle=False) as data:
                    known.update(data["keys"].tolist())
            except FileNotFoundError:
                if file != path:  # folded into the pack meanwhile
                    return self._known_keys(path)
            except (OSError, ValueError, EOFError, KeyError, zipfile.BadZipFile):
                continue  # the full read warns about it and recomputes its rows
        return known

    @staticmethod
    def _parts(path: Path) -> list[Path]:
        """The part files of pack ``path``, oldest first."""
        parts = []
        for part in path.parent.glob(f"{path.stem}.part-*.npz"):
            try:
                parts.append((part.stat().st_mtime, part))
            except FileNotFoundError:
                continue
        return [part for _, part in sorted(parts)]

    def _compute_chunks(self, path: Path, item_keys: list[str], fn: Callable,
                        width: int | None) -> int:
        """Compute every missing chunk no other job holds, save each as a part file, wait for
        those others hold, until the pack and its parts hold every item; rows computed here."""
        computed = 0
        while True:
            known = self._known_keys(path)
            missing = [i for i, k in enumerate(item_keys) if k not in known]
            if not missing:
                return computed
            busy: list[Path] = []
            size = self.chunk_rows(len(item_keys))
            chunks = list(_chunks(missing, size))
            for chunk in chunks:
                lock = path.with_name(f"{path.stem}.rows-{chunk[0] // size}")
                with claim(lock) as mine:
                    if not mine:
                        busy.append(lock)
                        continue
                    known = self._known_keys(path)  # another job may have done it meanwhile
                    chunk = [i for i in chunk if item_keys[i] not in known]
                    if not chunk:
                        continue
                    rows = self._rows_of(fn, chunk, path)
                    if width is not None and rows.shape[1] != width:
                        raise ValueError(f"pack {path} holds {width}-d features, "
                                         f"the feature function returned {rows.shape[1]}-d")
                    width = rows.shape[1]
                    self._write_part(path, [item_keys[i] for i in chunk], [rows])
                    computed += len(chunk)
            if busy and len(busy) == len(chunks):
                with entry_lock(busy[0]):  # every chunk left is another job's: wait for one
                    pass

    @staticmethod
    def _rows_of(fn: Callable, positions: list[int], path: Path) -> np.ndarray:
        """``fn(positions)``'s rows as one checked (len(positions), d) array."""
        result = fn(positions)
        blocks = [result] if isinstance(result, np.ndarray) else result
        done: list[np.ndarray] = []
        count = 0
        for block in blocks:
            block = _checked(np.asarray(block), f"features computed for {path}")
            if block.ndim != 2 or count + block.shape[0] > len(positions):
                raise ValueError(f"feature function for pack {path} must give ({len(positions)}, "
                                 f"d) rows, got a block of {block.shape} after {count} rows")
            done.append(block)
            count += block.shape[0]
        if count != len(positions):
            raise ValueError(f"feature function for pack {path} must give ({len(positions)}, d) "
                             f"rows, gave {count}")
        return np.concatenate(done) if len(done) > 1 else done[0]

    def _write_part(self, path: Path, keys: list[str], blocks: list[np.ndarray]) -> None:
        part = path.with_name(f"{path.stem}.part-{uuid.uuid4().hex}.npz")
        rows, names = np.concatenate(blocks), np.array(keys).astype(str)
        _atomic_write(part, lambda f: np.savez(f, keys=names, features=rows, allow_pickle=False))

    def _read_entry(self, path: Path, expected_shape: tuple[int, ...] | None) -> np.ndarray | None:
        try:
            features = _checked(np.load(path, allow_pickle=False), str(path))
            if expected_shape is not None and features.shape != tuple(expected_shape):
                raise ValueError(f"shape {features.shape}, expected {tuple(expected_shape)}")
        except (OSError, ValueError, EOFError) as err:
            warnings.warn(
                f"feature cache entry {path} is corrupt ({err}); recomputing",
                CorruptCacheWarning,
                stacklevel=3,
            )
            return None
        return features

    def _read_pack(self, path: Path, vanished_ok: bool = False) -> tuple[np.ndarray, np.ndarray]:
        """(keys, features) of a pack or part file; empty if it is absent or corrupt (with a
        warning). ``vanished_ok``: a file that disappears while it is read raises
        FileNotFoundError (a part another job just folded into the pack)."""
        empty = (np.empty(0, dtype=str), np.empty((0, 0)))
        if not path.is_file() and not vanished_ok:
            return empty
        try:
            with np.load(path, allow_pickle=False) as data:
                keys, features = data["keys"], data["features"]
            _checked(features, str(path))
            if keys.ndim != 1 or keys.dtype.kind != "U":
                raise ValueError(f"keys must be a 1-D str array, got {keys.dtype} {keys.shape}")
            if features.ndim != 2 or features.shape[0] != keys.shape[0]:
                raise ValueError(f"features {features.shape} do not match {keys.shape[0]} keys")
        except FileNotFoundError:
            if vanished_ok:
                raise
            return empty
        except (OSError, ValueError, EOFError, KeyError, zipfile.BadZipFile) as err:
            warnings.warn(
                f"feature cache pack {path} is corrupt ({err}); recomputing",
                CorruptCacheWarning,
                stacklevel=3,
            )
            return empty
        return keys, features

    def _merge_parts(self, path: Path) -> tuple[np.ndarray, np.ndarray]:
        """Fold the part files on disk now into the pack (under the pack's lock), remove them;
        the pack's keys and features. Parts written while it runs stay for the next merge."""
        parts = self._parts(path)
        if not parts:
            return self._read_pack(path)
        keys, features = self._read_with_parts(path, parts)
        keys = keys.astype(str)
        _atomic_write(path, lambda f: np.savez(f, keys=keys, features=features, allow_pickle=False))
        for part in parts:
            part.unlink(missing_ok=True)
        return keys, features


def _chunks(positions: list[int], size: int) -> Iterator[list[int]]:
    """``positions`` (increasing) grouped by the block of ``size`` consecutive items they
    fall in: the same chunks in every job that asks for the same items."""
    for _, chunk in itertools.groupby(positions, key=lambda i: i // size):
        yield list(chunk)


def _checked(features: np.ndarray, what: str) -> np.ndarray:
    """Reject features that are not a finite numeric array."""
    if not isinstance(features, np.ndarray) or features.dtype.kind not in "fiu":
        raise ValueError(f"{what}: expected a numeric array, got {type(features).__name__}")
    if features.size == 0:
        raise ValueError(f"{what}: features are empty")
    if not np.isfinite(features).all():
        raise ValueError(f"{what}: features contain NaN or inf")
    return features
