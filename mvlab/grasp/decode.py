"""Decoding grasp maps into ranked grasps and lifting them to the world (paper III-E).

The quality map is smoothed with a Gaussian, its local maxima are the grasp candidates, ranked
by smoothed quality; angle is read from the smoothed cos/sin maps and width from the width map
as it is (smoothing would blend the peak's width with the background's, which the network is
not trained on) at each peak. NaN in any map counts as "no grasp" (quality 0).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from scipy.ndimage import gaussian_filter
from skimage.feature import peak_local_max

from mvlab.grasp.maps import GraspMaps
from mvlab.grasp.representation import FINGER_RADIUS_M, Grasp2D, Grasp6D, grasp_to_world


@dataclass(frozen=True)
class DecodeSettings:
    """Peak decoding settings: smoothing sigmas (pixels), minimum peak spacing (pixels),
    minimum smoothed quality for a peak, and how many grasps to return."""

    quality_sigma_px: float = 1.0
    angle_sigma_px: float = 1.0
    width_sigma_px: float = 0.0
    min_distance_px: int = 2
    min_quality: float = 0.05
    top_k: int = 1

    def __post_init__(self) -> None:
        if min(self.quality_sigma_px, self.angle_sigma_px, self.width_sigma_px) < 0:
            raise ValueError("DecodeSettings: smoothing sigmas must be >= 0 pixels")
        if self.min_distance_px < 1 or self.top_k < 1:
            raise ValueError("DecodeSettings: min_distance_px and top_k must be >= 1")


def _clean(values: np.ndarray) -> np.ndarray:
    """float64 copy with non-finite values replaced by 0."""
    return np.nan_to_num(np.asarray(values, dtype=np.float64), nan=0.0, posinf=0.0, neginf=0.0)


def _smooth(values: np.ndarray, sigma: float) -> np.ndarray:
    return gaussian_filter(values, sigma, mode="nearest") if sigma > 0 else values


def decode_grasps(
    maps: GraspMaps, max_width_px: float, settings: DecodeSettings | None = None
) -> list[Grasp2D]:
    """Top-k grasps (best first) of one view's maps; ``max_width_px`` undoes the W normalisation.

    Returns an empty list when no peak reaches ``settings.min_quality``.
    """
    settings = settings or DecodeSettings()
    if max_width_px <= 0:
        raise ValueError(f"max_width_px must be positive, got {max_width_px}")
    quality = np.clip(_smooth(_clean(maps.quality), settings.quality_sigma_px), 0.0, 1.0)
    cos2 = _smooth(_clean(maps.cos2), settings.angle_sigma_px)
    sin2 = _smooth(_clean(maps.sin2), settings.angle_sigma_px)
    width = _smooth(_clean(maps.width), settings.width_sigma_px)
    peaks = peak_local_max(
        quality,
        min_distance=settings.min_distance_px,
        threshold_abs=settings.min_quality,
        num_peaks=settings.top_k,
        exclude_border=False,
    )
    if len(peaks) == 0:
        return []
    rows, cols = peaks[:, 0], peaks[:, 1]
    order = np.argsort(-quality[rows, cols], kind="stable")
    rows, cols = rows[order], cols[order]
    angles = 0.5 * np.arctan2(sin2[rows, cols], cos2[rows, cols])
    widths = np.clip(width[rows, cols], 0.0, None) * max_width_px
    return [
        Grasp2D(u=float(c), v=float(r), angle=float(a), width=float(w), quality=float(q))
        for r, c, a, w, q in zip(rows, cols, angles, widths, quality[rows, cols], strict=True)
    ]


def grasps_to_world(
    grasps: Sequence[Grasp2D],
    depth_m: np.ndarray,
    cam_to_world: np.ndarray,
    pixel_size_m: float,
    radius_m: float = FINGER_RADIUS_M,
) -> list[Grasp6D]:
    """World-frame grasps of one view, in the same order; invalid ones (no surface) keep NaN.

    ``depth_m`` (H, W) metric depth along camera +Z (NaN = empty, see
    ``representation.metric_depth_image``), ``cam_to_world`` (4, 4) the view pose,
    ``pixel_size_m`` metres per pixel.
    """
    return [grasp_to_world(g, cam_to_world, pixel_size_m, depth_m, radius_m) for g in grasps]
