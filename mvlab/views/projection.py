"""Orthographic z-buffer projection of an object cloud into k x k depth and RGB views (Sec. III-A).

Image conventions (shared with grasping): a view's camera +Z is the viewing direction, towards the
centroid; column u grows along camera +X, row v along camera +Y; a pixel is side_m / k metres; the
image centre is the projection of the centroid. Normalised depth is nearness within the view's
depth range [near_m, far_m) along camera Z: (far_m - z) / (far_m - near_m), so filled pixels lie in
(0, 1] (nearer = larger) and empty pixels are 0. Each bin keeps its nearest point (z-buffer).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

DEPTH_LEVELS = 1 << 24
ROUNDING_LEVELS = 1 << 8


@dataclass(frozen=True)
class ViewBatch:
    """All V views of one object at one plane size: images, camera poses and depth ranges.

    depth: (V, k, k) float32 normalised depth; rgb: (V, k, k, 3) uint8 colour of the nearest
    point (None when the cloud has no colours); cam_to_object / cam_to_world: (V, 4, 4) camera
    poses; side_m: side of the square projection plane (metres); near_m / far_m: (V,) depth range
    along camera Z (metres) that normalised depth 1 and 0 stand for.
    """

    depth: np.ndarray
    rgb: np.ndarray | None
    cam_to_object: np.ndarray
    cam_to_world: np.ndarray
    side_m: float
    near_m: np.ndarray
    far_m: np.ndarray

    @property
    def view_count(self) -> int:
        return self.depth.shape[0]

    @property
    def resolution(self) -> int:
        """k, the image side in pixels."""
        return self.depth.shape[-1]

    @property
    def pixel_size_m(self) -> float:
        """Side of one square bin in metres."""
        return self.side_m / self.resolution

    @property
    def depth_scale_m(self) -> np.ndarray:
        """(V,) metres of camera-Z travel per unit of normalised depth."""
        return self.far_m - self.near_m

    def camera_depth_m(self, view: np.ndarray | int, depth: np.ndarray) -> np.ndarray:
        """Normalised depth in `view` -> distance along camera Z from the camera (metres)."""
        view = np.asarray(view)
        return self.far_m[view] - np.asarray(depth, dtype=np.float64) * self.depth_scale_m[view]

    def back_project(
        self, view: np.ndarray | int, u: np.ndarray, v: np.ndarray, depth: np.ndarray
    ) -> np.ndarray:
        """Pixels (u = column, v = row; integers = bin centres) + normalised depth -> world xyz.

        All arguments broadcast against each other; returns (..., 3) metres in the world frame.
        """
        view = np.asarray(view)
        half = self.resolution / 2.0
        cam = np.stack(
            np.broadcast_arrays(
                (np.asarray(u, dtype=np.float64) + 0.5 - half) * self.pixel_size_m,
                (np.asarray(v, dtype=np.float64) + 0.5 - half) * self.pixel_size_m,
                self.camera_depth_m(view, depth),
            ),
            axis=-1,
        )
        pose = self.cam_to_world[view]
        return np.einsum("...ij,...j->...i", pose[..., :3, :3], cam) + pose[..., :3, 3]

    def project(
        self, view: np.ndarray | int, xyz: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """World points (..., 3) in metres -> continuous (u, v) and normalised depth in `view`.

        The inverse of back_project: u, v round to bin centres (floor(u + 0.5) is the column);
        depth is not clipped to [0, 1].
        """
        pose = self.cam_to_world[np.asarray(view)]
        offset = np.asarray(xyz, dtype=np.float64) - pose[..., :3, 3]
        cam = np.einsum("...ji,...j->...i", pose[..., :3, :3], offset)
        half = self.resolution / 2.0
        u = cam[..., 0] / self.pixel_size_m + half - 0.5
        v = cam[..., 1] / self.pixel_size_m + half - 0.5
        depth = (self.far_m[view] - cam[..., 2]) / self.depth_scale_m[view]
        return u, v, depth


def pixel_affine(
    rotations: np.ndarray,
    side_m: float,
    resolution: int,
    distance_m: float,
    near_m: np.ndarray,
    far_m: np.ndarray,
) -> np.ndarray:
    """(3V, 4) float32 map from homogeneous object points to each view's (col + k, row + k, level).

    rotations: (V, 3, 3) camera axes (columns) in the object frame, cameras `distance_m` from the
    centroid; level = 1 + (DEPTH_LEVELS - 1) * nearness. Folding scale, offsets and depth range
    into one matrix makes the projection a single matrix product per chunk of views.
    """
    k = resolution
    n_views = rotations.shape[0]
    scale = k / side_m
    level_scale = (DEPTH_LEVELS - 1) / (np.asarray(far_m) - np.asarray(near_m))
    affine = np.empty((n_views, 3, 4))
    affine[:, 0, :3] = scale * rotations[:, :, 0]
    affine[:, 1, :3] = scale * rotations[:, :, 1]
    affine[:, :2, 3] = k / 2.0 + k
    affine[:, 2, :3] = -level_scale[:, None] * rotations[:, :, 2]
    affine[:, 2, 3] = level_scale * (np.asarray(far_m) - distance_m) + 1.0
    return affine.reshape(3 * n_views, 4).astype(np.float32)


class ZBuffer:
    """Orthographic z-buffer over V views of k x k bins, filled chunk by chunk (views x points).

    Each bin keeps its nearest point through one np.maximum.at over int64 keys packing the
    quantised nearness level (steps of 1 / DEPTH_LEVELS) above the point number (index + 1; an
    empty bin holds 0), so depth and colour come from the same point (ties: the higher index).
    """

    def __init__(self, n_views: int, resolution: int, side_m: float, n_points: int) -> None:
        self.n_views, self.resolution, self.side_m = n_views, resolution, side_m
        self.n_points = n_points
        self._index_bits = int(n_points).bit_length()
        self._n_bins = n_views * resolution * resolution
        self._best = np.zeros(self._n_bins + 1, dtype=np.int64)
        self._point_number = np.arange(1, n_points + 1, dtype=np.int64)

    def insert(
        self,
        first_view: int,
        points_h: np.ndarray,
        affine: np.ndarray,
        first_point: int = 0,
        clip_depth: bool = True,
    ) -> None:
        """Add views first_view.. of (4, n) homogeneous object points first_point.. (pixel_affine).

        A point lands in bin (floor(x / s + k/2), floor(y / s + k/2)), s = side_m / k, when it is
        inside the plane and its nearness lies in (0, 1]; float32 rounding is absorbed by
        letting nearness exceed 1 by up to ROUNDING_LEVELS / DEPTH_LEVELS (then counted as 1).
        Any other point gets key 0, which never wins a bin. `clip_depth=False` skips the depth
        test where the range is known to hold every point (recognition views).
        """
        k = self.resolution
        n_chunk = affine.shape[0] // 3
        n_points = points_h.shape[1]
        pixel = np.einsum("rj,jn->rn", affine, points_h).reshape(n_chunk, 3, n_points)
        col = pixel[:, 0].astype(np.int32)
        row = pixel[:, 1].astype(np.int32)
        level = pixel[:, 2].astype(np.int32)
        inside = (col - k).view(np.uint32) < k
        inside &= (row - k).view(np.uint32) < k
        if clip_depth:
            inside &= (level - 1).view(np.uint32) < DEPTH_LEVELS + ROUNDING_LEVELS
        np.clip(level, 1, DEPTH_LEVELS, out=level)
        first_bin = (first_view + np.arange(n_chunk, dtype=np.int32)) * (k * k) - (k * k + k)
        row *= k
        row += col
        row += first_bin[:, None]
        bins = row.view(np.uint32)
        np.minimum(bins, self._n_bins, out=bins)
        keys = level.astype(np.int64)
        keys <<= self._index_bits
        keys |= self._point_number[first_point : first_point + n_points]
        keys *= inside
        np.maximum.at(self._best, bins.astype(np.intp).ravel(), keys.ravel())

    def depth(self) -> np.ndarray:
        """(V, k, k) float32 normalised depth: nearness in (0, 1] of each bin's point, empty 0."""
        levels = (self._best[: self._n_bins] >> self._index_bits).astype(np.float32)
        k = self.resolution
        return (levels * np.float32(1.0 / DEPTH_LEVELS)).reshape(self.n_views, k, k)

    def rgb(self, colors: np.ndarray) -> np.ndarray:
        """(V, k, k, 3) uint8 colour of each bin's nearest point from (N, 3) uint8; empty 0."""
        padded = np.zeros((self.n_points + 1, 3), dtype=np.uint8)
        padded[1:] = colors
        point_number = self._best[: self._n_bins] & ((1 << self._index_bits) - 1)
        rgb = np.take(padded, point_number, axis=0)
        k = self.resolution
        return rgb.reshape(self.n_views, k, k, 3)
