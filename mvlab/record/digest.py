"""Content digests that name cached and recorded files (weights, datasets, recordings)."""

from __future__ import annotations

import hashlib
from pathlib import Path

CHUNK_BYTES = 1 << 22


def file_digest(path: str | Path) -> str:
    """SHA-256 of a file's bytes, first 32 hex digits (128 bits)."""
    h = hashlib.sha256()
    with open(path, "rb") as f:
        while block := f.read(CHUNK_BYTES):
            h.update(block)
    return h.hexdigest()[:32]
