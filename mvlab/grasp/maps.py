"""Pixel-wise grasp maps ``(Q, cos 2phi, sin 2phi, W)`` drawn from grasp rectangles (as GG-CNN).

Every positive rectangle of a view marks its centre third (along the closing direction, full jaw
size across) with quality 1 (or, with a ``quality_floor`` f, f + (1 - f) x the label's score in
[0, 1], so the maps rank positives as the analytic score does), the doubled-angle encoding of
its angle (continuous under phi -> phi + pi) and its width divided by ``max_width_px``. Where
rectangles overlap, the one of highest ``quality`` wins (they are drawn in ascending quality,
ties in the given order), so a pixel's angle and width are those of its best label. Pixels with
quality 0 carry no angle or width target: training masks those losses to the positive pixels.
An angle-binned network (``GraspNetConfig.angle_bins``) gets a quality and a width map per bin
instead (``draw_binned_maps``).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from mvlab.grasp.representation import Grasp2D, wrap_grasp_angle

CENTRE_FRACTION = 1.0 / 3.0
"""Fraction of a rectangle's length (along the closing direction) marked as graspable."""


@dataclass(frozen=True)
class GraspMaps:
    """Grasp maps of one view, each (H, W): quality in [0, 1], cos 2phi, sin 2phi in [-1, 1],
    width as a fraction of the network's maximum width."""

    quality: np.ndarray
    cos2: np.ndarray
    sin2: np.ndarray
    width: np.ndarray

    def stack(self) -> np.ndarray:
        """The maps as one float32 array (4, H, W) in the order Q, cos, sin, W."""
        return np.stack([self.quality, self.cos2, self.sin2, self.width]).astype(np.float32)

    @classmethod
    def from_stack(cls, stacked: np.ndarray) -> GraspMaps:
        """Maps from a (4, H, W) array in the order Q, cos, sin, W."""
        stacked = np.asarray(stacked)
        if stacked.ndim != 3 or stacked.shape[0] != 4:
            raise ValueError(f"grasp maps must be stacked as (4, H, W), got {stacked.shape}")
        return cls(*stacked)


def draw_grasp_maps(
    grasps: Sequence[Grasp2D],
    shape: tuple[int, int],
    max_width_px: float,
    jaw_px: float | None = None,
    centre_fraction: float = CENTRE_FRACTION,
    quality_floor: float | None = None,
    spot_px: float | None = None,
) -> GraspMaps:
    """Training targets for an (H, W) view from its positive grasps (pixels, radians).

    The pixel nearest each grasp centre is always marked, so small grasps leave a trace.
    quality_floor None: positives are 1; a number f in [0, 1): f + (1 - f) x grasp.quality.
    spot_px: mark a spot_px square (aligned with the grasp) around each centre instead of the
    rectangle's centre third x jaw: dense labels (a candidate every other pixel) then say only
    what was tested, where the rectangle also marks neighbours the labeller found invalid.
    """
    if max_width_px <= 0:
        raise ValueError(f"max_width_px must be positive, got {max_width_px}")
    if quality_floor is not None and not 0 <= quality_floor < 1:
        raise ValueError(f"quality_floor must be None or in [0, 1), got {quality_floor}")
    if not 0 < centre_fraction <= 1:
        raise ValueError(f"centre_fraction must be in (0, 1], got {centre_fraction}")
    if spot_px is not None and not spot_px > 0:
        raise ValueError(f"spot_px must be None or > 0 pixels, got {spot_px}")
    height, width = shape
    quality = np.zeros(shape, np.float32)
    cos2 = np.zeros(shape, np.float32)
    sin2 = np.zeros(shape, np.float32)
    width_map = np.zeros(shape, np.float32)
    rows, cols = np.mgrid[0:height, 0:width].astype(np.float64)
    for grasp in sorted(grasps, key=lambda g: g.quality):
        params = (grasp.u, grasp.v, grasp.angle, grasp.width)
        if not np.all(np.isfinite(params)):
            continue
        du, dv = cols - grasp.u, rows - grasp.v
        along = du * np.cos(grasp.angle) + dv * np.sin(grasp.angle)
        across = -du * np.sin(grasp.angle) + dv * np.cos(grasp.angle)
        if spot_px is None:
            half_along, half_across = grasp.width * centre_fraction / 2.0, grasp.jaw_size(
                jaw_px) / 2.0
        else:
            half_along = half_across = spot_px / 2.0
        mask = (np.abs(along) <= half_along) & (np.abs(across) <= half_across)
        centre_v, centre_u = int(round(grasp.v)), int(round(grasp.u))
        if 0 <= centre_v < height and 0 <= centre_u < width:
            mask[centre_v, centre_u] = True
        quality[mask] = 1.0 if quality_floor is None else (
            quality_floor + (1 - quality_floor) * min(max(grasp.quality, 0.0), 1.0))
        cos2[mask] = np.cos(2.0 * grasp.angle)
        sin2[mask] = np.sin(2.0 * grasp.angle)
        width_map[mask] = min(grasp.width / max_width_px, 1.0)
    return GraspMaps(quality, cos2, sin2, width_map)


def angle_bin(angle: float, bins: int) -> int:
    """Index of the closing-angle bin (of ``bins`` over [-pi/2, pi/2), bin k centred on
    -pi/2 + k pi / bins) nearest to ``angle`` radians, modulo pi."""
    return int(np.round((wrap_grasp_angle(angle) + np.pi / 2) * bins / np.pi)) % bins


def draw_binned_maps(
    grasps: Sequence[Grasp2D],
    shape: tuple[int, int],
    max_width_px: float,
    bins: int,
    jaw_px: float | None = None,
    quality_floor: float | None = None,
    spot_px: float | None = None,
) -> np.ndarray:
    """Targets (2 bins, H, W) of an angle-binned network: the quality maps of each bin, then
    their width maps, each bin drawn (``draw_grasp_maps``) from the positives whose angle falls
    in it, so a pixel may hold positives of several angles."""
    if bins < 1:
        raise ValueError(f"bins must be >= 1, got {bins}")
    by_bin: list[list[Grasp2D]] = [[] for _ in range(bins)]
    for grasp in grasps:
        if np.isfinite(grasp.angle):
            by_bin[angle_bin(grasp.angle, bins)].append(grasp)
    drawn = [draw_grasp_maps(group, shape, max_width_px, jaw_px, quality_floor=quality_floor,
                             spot_px=spot_px) for group in by_bin]
    return np.stack([m.quality for m in drawn] + [m.width for m in drawn]).astype(np.float32)
