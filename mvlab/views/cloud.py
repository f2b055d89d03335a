"""Object point clouds as the views module accepts them: finite xyz (metres) plus optional RGB."""

from __future__ import annotations

import numpy as np

MIN_POINTS = 3


class CloudError(ValueError):
    """An object cloud that cannot be turned into views (empty, too small, malformed)."""


class DegenerateCloudError(CloudError):
    """An object cloud without a 2D spread (all points on a line or at one point)."""


def finite_cloud(
    points: np.ndarray, colors: np.ndarray | None = None
) -> tuple[np.ndarray, np.ndarray | None]:
    """Validate an (N, 3) cloud in metres and drop rows holding NaN or inf.

    Colours, if given, are (N, 3) uint8 or floats in [0, 1]; they are returned as uint8 and
    filtered with their points. Raises CloudError when fewer than three finite points remain.
    """
    pts = np.asarray(points, dtype=np.float64)
    if pts.ndim != 2 or pts.shape[1] != 3:
        raise CloudError(f"object cloud must have shape (N, 3), got {pts.shape}")
    rgb = None if colors is None else _as_uint8_colors(colors, len(pts))
    keep = None if np.isfinite(pts.sum()) else np.isfinite(pts).all(axis=1)
    if keep is not None:
        pts = pts[keep]
        rgb = None if rgb is None else rgb[keep]
    if len(pts) == 0:
        raise CloudError("object cloud is empty (no finite points)")
    if len(pts) < MIN_POINTS:
        raise CloudError(
            f"object cloud has {len(pts)} finite points; at least {MIN_POINTS} are needed"
        )
    return pts, rgb


def _as_uint8_colors(colors: np.ndarray, n_points: int) -> np.ndarray:
    """Colours as (N, 3) uint8; floats are read as [0, 1] intensities."""
    rgb = np.asarray(colors)
    if rgb.shape != (n_points, 3):
        raise CloudError(
            f"colours must have shape ({n_points}, 3) to match the points, got {rgb.shape}"
        )
    if rgb.dtype == np.uint8:
        return rgb
    if np.issubdtype(rgb.dtype, np.floating):
        return np.round(np.clip(np.nan_to_num(rgb), 0.0, 1.0) * 255.0).astype(np.uint8)
    if np.issubdtype(rgb.dtype, np.integer):
        if rgb.min(initial=0) < 0 or rgb.max(initial=0) > 255:
            raise CloudError("integer colours must lie in [0, 255]")
        return rgb.astype(np.uint8)
    raise CloudError(f"colours must be uint8 or float in [0, 1], got dtype {rgb.dtype}")
