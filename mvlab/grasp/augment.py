"""Training augmentation of depth views by mirroring, rotation, zoom and crop (paper V-B), the
labels moved along.

An optional mirror of the u and / or v axis comes first (a grasp's angle phi becomes -phi per
mirrored axis: mirrors keep the closing angles a view in the object's PCA frame has, where
rotations bring new ones), then one similarity transform about the image centre ``c`` maps a
pixel ``p`` (as ``(u, v)``) to ``zoom * R(angle) (p - c) + c + shift``; the view keeps its
size, so zooming in crops it. A grasp moves with its centre, turns by ``angle`` (wrapped to
[-pi/2, pi/2)) and its width scales by ``zoom``. Depth values are resampled by nearest
neighbour so no depth is blended with empty pixels; uncovered pixels are empty (0).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, replace

import numpy as np
from scipy.ndimage import affine_transform

from mvlab.grasp.representation import Grasp2D, wrap_grasp_angle
from mvlab.grasp.samples import GraspSample


@dataclass(frozen=True)
class AugmentSettings:
    """Ranges of the random transform: rotation (radians, symmetric), zoom factor, shift (pixels,
    per axis, symmetric); ``mirror``: mirror each image axis with probability 1/2."""

    max_rotation_rad: float = float(np.pi)
    zoom_range: tuple[float, float] = (1.0, 1.25)
    max_shift_px: float = 4.0
    mirror: bool = False

    def __post_init__(self) -> None:
        low, high = self.zoom_range
        if not 0 < low <= high:
            raise ValueError(f"AugmentSettings.zoom_range must be 0 < low <= high, got {low, high}")
        if self.max_rotation_rad < 0 or self.max_shift_px < 0:
            raise ValueError("AugmentSettings: max_rotation_rad and max_shift_px must be >= 0")


def transform_view(
    depth: np.ndarray,
    grasps: Sequence[Grasp2D],
    angle: float,
    zoom: float,
    shift: tuple[float, float] = (0.0, 0.0),
    mirror: tuple[bool, bool] = (False, False),
) -> tuple[np.ndarray, list[Grasp2D]]:
    """Mirror ``(u, v)`` axes, then rotate (radians, +u towards +v), zoom and shift ``(du, dv)``
    pixels a view and its grasps.

    Grasps whose centre leaves the image are dropped.
    """
    depth = np.asarray(depth)
    if depth.ndim != 2:
        raise ValueError(f"depth view must be (H, W), got shape {depth.shape}")
    if zoom <= 0:
        raise ValueError(f"zoom must be positive, got {zoom}")
    height, width = depth.shape
    depth, grasps = _mirror(depth, grasps, *mirror)
    centre = np.array([(width - 1) / 2.0, (height - 1) / 2.0])
    offset = np.asarray(shift, dtype=np.float64)
    cos, sin = np.cos(angle), np.sin(angle)
    forward = zoom * np.array([[cos, -sin], [sin, cos]])
    # affine_transform maps output (row, col) to input (row, col): swap axes of the inverse.
    inverse_uv = np.linalg.inv(forward)
    inverse_vu = inverse_uv[::-1, ::-1]
    centre_vu, offset_vu = centre[::-1], offset[::-1]
    image = affine_transform(
        depth,
        inverse_vu,
        offset=centre_vu - inverse_vu @ (centre_vu + offset_vu),
        order=0,
        mode="constant",
        cval=0.0,
    )
    if not grasps:
        return image, []
    points = np.array([[g.u, g.v] for g in grasps], dtype=np.float64)
    moved = (points - centre) @ forward.T + centre + offset
    inside = (
        (moved[:, 0] >= -0.5)
        & (moved[:, 0] < width - 0.5)
        & (moved[:, 1] >= -0.5)
        & (moved[:, 1] < height - 0.5)
    )
    kept = [
        replace(
            g,
            u=float(p[0]),
            v=float(p[1]),
            angle=float(wrap_grasp_angle(g.angle + angle)),
            width=float(g.width * zoom),
        )
        for g, p, ok in zip(grasps, moved, inside, strict=True)
        if ok
    ]
    return image, kept


def _mirror(depth: np.ndarray, grasps: Sequence[Grasp2D], mirror_u: bool, mirror_v: bool
            ) -> tuple[np.ndarray, Sequence[Grasp2D]]:
    """The view and its grasps with the u (columns) and / or v (rows) axis mirrored."""
    height, width = depth.shape
    for flip, axis in ((mirror_u, 1), (mirror_v, 0)):
        if flip:
            depth = np.flip(depth, axis=axis)
            grasps = [replace(g, u=float(width - 1 - g.u) if axis == 1 else g.u,
                              v=float(height - 1 - g.v) if axis == 0 else g.v,
                              angle=float(wrap_grasp_angle(-g.angle))) for g in grasps]
    return np.ascontiguousarray(depth), grasps


def transform_down(down: np.ndarray, angle: float,
                   mirror: tuple[bool, bool] = (False, False)) -> np.ndarray:
    """World down (3,) in the camera frame of a view mirrored, then rotated by ``angle`` radians
    as ``transform_view`` does it: its image part (x, y) turns with the image, z stays."""
    x, y, z = np.asarray(down, dtype=np.float64)
    x, y = (-x if mirror[0] else x), (-y if mirror[1] else y)
    cos, sin = np.cos(angle), np.sin(angle)
    return np.array([cos * x - sin * y, sin * x + cos * y, z], dtype=np.float32)


def random_augmentation(
    sample: GraspSample,
    rng: np.random.Generator,
    settings: AugmentSettings | None = None,
) -> GraspSample:
    """A random mirror, rotation, zoom and shift (drawn from ``rng`` within ``settings``) of a
    view, its grasps and its down vector."""
    settings = settings or AugmentSettings()
    angle = rng.uniform(-settings.max_rotation_rad, settings.max_rotation_rad)
    zoom = rng.uniform(*settings.zoom_range)
    shift = rng.uniform(-settings.max_shift_px, settings.max_shift_px, size=2)
    mirror = (False, False)
    if settings.mirror:
        flips = rng.random(2) < 0.5
        mirror = (bool(flips[0]), bool(flips[1]))
    depth, grasps = transform_view(sample.depth, sample.grasps, angle, zoom,
                                   (float(shift[0]), float(shift[1])), mirror)
    down = None if sample.down is None else transform_down(sample.down, angle, mirror)
    return GraspSample(depth, grasps, down)
