"""Hole filling of sparse orthographic RGB views (recognition views, Sec. III-A).

A cloud from one camera projects into a view with empty bins between its points: salt-like
dropouts on surfaces facing the view and striped gaps on surfaces seen at grazing angles. Those
holes are texture the ImageNet RGB encoder never saw. ``fill_rgb_holes`` fills an empty bin only
where a morphological closing of the filled-pixel mask (3 x 3, ``radius`` iterations) covers it,
so the silhouette does not grow, with the mean colour of its filled 3 x 3 neighbours, one ring
per iteration (normalised convolution). Depth views are left as projected: the grasp network
that encodes them was trained on unfilled views (filling them lowered depth-only recognition).
"""

from __future__ import annotations

import numpy as np
from scipy import ndimage

_RING = (1, 3, 3)  # 3 x 3 within a view, never across views


def fill_rgb_holes(rgb: np.ndarray, filled: np.ndarray, radius: int) -> np.ndarray:
    """Copy of (V, k, k, 3) uint8 views with gaps up to ``radius`` pixels filled.

    ``filled`` (V, k, k) bool marks the bins a point projected into (depth > 0); 0 returns
    ``rgb`` unchanged.
    """
    if isinstance(radius, bool) or not isinstance(radius, int | np.integer) or radius < 0:
        raise ValueError(f"hole filling radius must be an integer >= 0 pixels, got {radius!r}")
    if radius == 0:
        return rgb
    filled = np.asarray(filled, dtype=bool).copy()
    inside = filled | ndimage.binary_closing(filled, structure=np.ones(_RING, dtype=bool),
                                             iterations=int(radius))
    colour = rgb.astype(np.float64)
    for _ in range(int(radius)):
        todo = inside & ~filled
        if not todo.any():
            break
        weight = ndimage.uniform_filter(filled.astype(np.float64), size=_RING, mode="constant")
        new = todo & (weight > 0)
        total = ndimage.uniform_filter(colour * filled[..., None], size=(*_RING, 1),
                                       mode="constant")
        colour[new] = total[new] / weight[new][:, None]
        filled |= new
    return np.clip(np.rint(colour), 0, 255).astype(np.uint8)
