"""GOOD-like hand-crafted global descriptor (Kasaei et al. 2016), the recognition baseline.

The cloud is put in its local reference frame (mvlab.views.frame: PCA axes, majority signs) and
orthographically projected onto the three planes YoZ, XoZ and XoY (seen along X, Y, Z). Each
projection is a bins x bins distribution histogram over a square of side l = the largest side of
the object's bounding box, centred on the box, so every point counts and the descriptor is
scale-invariant. Each histogram is normalised; their concatenation, divided by 3, is one
probability vector of length 3 * bins^2.
"""

from __future__ import annotations

import numpy as np

from mvlab.views.cloud import finite_cloud
from mvlab.views.frame import frame_and_local_points

PROJECTION_PLANES = ((1, 2), (0, 2), (0, 1))


def good_descriptor(points: np.ndarray, bins: int = 15) -> np.ndarray:
    """Descriptor (3 * bins^2,) float64 summing to 1 of an (N, 3) cloud in metres.

    NaN/inf points are dropped; CloudError / DegenerateCloudError name unusable clouds.
    """
    if isinstance(bins, bool) or not isinstance(bins, int | np.integer) or bins < 1:
        raise ValueError(f"GOOD descriptor: bins must be a positive integer, got {bins!r}")
    pts, _ = finite_cloud(points)
    frame, local_t = frame_and_local_points(pts)
    centre = (frame.bbox_min_m + frame.bbox_max_m) / 2.0
    unit = (local_t - centre[:, None]) / frame.largest_side_m + 0.5
    cell = np.clip(np.floor(unit * bins).astype(np.intp), 0, bins - 1)
    histograms = np.stack([
        np.bincount(cell[u] * bins + cell[v], minlength=bins * bins)
        for u, v in PROJECTION_PLANES
    ]).astype(np.float64)
    return (histograms / (3.0 * len(pts))).ravel()
