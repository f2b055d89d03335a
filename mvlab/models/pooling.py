"""View pooling (paper Sec. III-D, V-C): fuse the V per-view features of one object into one vector.

``max`` and ``avg`` are element-wise over views and keep the feature size d; ``append``
concatenates the views in the order given (the view setups emit a deterministic order) into a
V * d vector.
"""

from __future__ import annotations

import numpy as np

POOLINGS = ("max", "avg", "append")


def pool_views(features: np.ndarray, pooling: str) -> np.ndarray:
    """(V, d) per-view features -> (d,) for ``max``/``avg`` or (V * d,) for ``append``; a stack
    (M, V, d) of M objects gives (M, d) or (M, V * d)."""
    features = np.asarray(features)
    if features.ndim not in (2, 3) or features.shape[-2] == 0:
        raise ValueError(
            f"view features must have shape (V, d) or (M, V, d) with V >= 1, got {features.shape}"
        )
    if pooling == "max":
        return features.max(axis=-2)
    if pooling == "avg":
        return features.mean(axis=-2)
    if pooling == "append":
        return features.reshape(*features.shape[:-2], -1)
    raise ValueError(f"unknown view pooling {pooling!r}; choose one of {POOLINGS}")
