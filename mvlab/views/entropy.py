"""Viewpoint entropy (paper Sec. III-C): H(v) = -sum_k p_k log2 p_k with p = v / sum(v).

Entropy grows with the number of occupied pixels and the evenness of their values, so the view
with the highest entropy covers most of the object's surface; it is the best view for grasping.
"""

from __future__ import annotations

import numpy as np


def viewpoint_entropy(views: np.ndarray) -> np.ndarray:
    """Entropy in bits of each (..., k, k) non-negative view; an empty view has entropy 0."""
    values = np.asarray(views, dtype=np.float64)
    if values.ndim < 2:
        raise ValueError(f"views must have shape (..., k, k), got {values.shape}")
    if np.any(values < 0) or not np.all(np.isfinite(values)):
        raise ValueError("view pixel values must be finite and non-negative")
    flat = values.reshape(*values.shape[:-2], -1)
    total = flat.sum(axis=-1, keepdims=True)
    p = np.divide(flat, total, out=np.zeros_like(flat), where=total > 0)
    terms = np.zeros_like(p)
    np.multiply(p, np.log2(p, out=np.zeros_like(p), where=p > 0), out=terms, where=p > 0)
    return -terms.sum(axis=-1)


def rank_views(views: np.ndarray) -> np.ndarray:
    """Indices of (V, k, k) views by falling entropy; ties keep the lower index first."""
    entropy = viewpoint_entropy(views)
    if entropy.ndim != 1:
        raise ValueError(f"rank_views expects (V, k, k) views, got {np.shape(views)}")
    return np.argsort(-entropy, kind="stable")


def best_view(views: np.ndarray) -> int:
    """Index of the highest-entropy view among (V, k, k) views (the grasp view)."""
    return int(rank_views(views)[0])
