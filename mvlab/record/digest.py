"""Content digests that name cached and recorded files (weights, datasets, recordings) and the
settings that decide a cache entry's content (grasp datasets, feature caches)."""

from __future__ import annotations

import hashlib
import json
from collections.abc import Mapping
from pathlib import Path
from typing import Any

CHUNK_BYTES = 1 << 22


def file_digest(path: str | Path) -> str:
    """SHA-256 of a file's bytes, first 32 hex digits (128 bits)."""
    h = hashlib.sha256()
    with open(path, "rb") as f:
        while block := f.read(CHUNK_BYTES):
            h.update(block)
    return h.hexdigest()[:32]


def settings_digest(settings: Mapping[str, Any], digits: int = 32) -> str:
    """SHA-256 of ``settings`` as JSON with sorted keys (key order does not matter), first
    ``digits`` hex digits; a value JSON cannot hold (an object, NaN) is a ValueError."""
    try:
        blob = json.dumps(settings, sort_keys=True, allow_nan=False)
    except (TypeError, ValueError) as err:
        raise ValueError(f"settings to digest must be plain JSON values: {err}") from err
    return hashlib.sha256(blob.encode()).hexdigest()[:digits]
