"""Grasp representation in a view image and its lift to a 6-DoF world grasp (paper III-E).

Image conventions (shared with ``mvlab.views``): pixel ``(u, v)`` = (column, row); ``u`` grows along
camera +X, ``v`` along camera +Y, camera +Z is the viewing (approach) direction. The grasp angle
``phi`` is measured from +u towards +v, i.e. a right-handed rotation about camera +Z, so the
closing direction in the image is ``(cos phi, sin phi)`` in ``(u, v)``.

A grasp rectangle has its *length* ``w`` along the closing direction and its *jaw size* across
it. The jaw size is a setting: ``None`` means ``w / 2`` (the Cornell-style convention used by
GG-CNN), a number means a fixed jaw size in pixels.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from scipy.spatial.transform import Rotation

FINGER_RADIUS_M = 0.025
"""Delta of the paper: the grasp depth is the nearest surface within this distance (metres)."""


def wrap_grasp_angle(angle: float | np.ndarray) -> float | np.ndarray:
    """Grasp angle (radians) in [-pi/2, pi/2): a parallel-jaw grasp is symmetric under pi."""
    return np.mod(np.asarray(angle, dtype=np.float64) + np.pi / 2.0, np.pi) - np.pi / 2.0


@dataclass(frozen=True)
class Grasp2D:
    """Planar grasp ``<(u, v), phi, w, q>`` in a view image.

    ``u``, ``v`` centre in pixels, ``angle`` in radians, ``width`` opening in pixels,
    ``quality`` in [0, 1].
    """

    u: float
    v: float
    angle: float
    width: float
    quality: float = 1.0

    def jaw_size(self, jaw_px: float | None = None) -> float:
        """Rectangle size across the closing direction, pixels (``w / 2`` if ``jaw_px`` is None)."""
        return self.width / 2.0 if jaw_px is None else float(jaw_px)

    def corners(self, jaw_px: float | None = None) -> np.ndarray:
        """Rectangle corners (4, 2) as ``(u, v)`` pixels, in order around the rectangle."""
        return rectangle_corners(np.array([[self.u, self.v, self.angle, self.width]]), jaw_px)[0]


@dataclass(frozen=True)
class Grasp6D:
    """Parallel-jaw grasp in the world frame.

    ``position`` (3,) metres; ``quaternion`` (4,) ``[x, y, z, w]`` of the gripper frame
    (+Z approach, +X closing direction, Y = Z x X); ``width`` opening in metres;
    ``quality`` in [0, 1]. ``position`` is NaN when the view has no surface near the grasp.
    """

    position: np.ndarray
    quaternion: np.ndarray
    width: float
    quality: float

    @property
    def is_valid(self) -> bool:
        """True when position, orientation and width are all finite."""
        return bool(
            np.all(np.isfinite(self.position))
            and np.all(np.isfinite(self.quaternion))
            and np.isfinite(self.width)
        )


def rectangle_corners(params: np.ndarray, jaw_px: float | None = None) -> np.ndarray:
    """Corners (G, 4, 2) in ``(u, v)`` pixels of grasps given as rows ``[u, v, angle, width]``."""
    params = np.asarray(params, dtype=np.float64).reshape(-1, 4)
    centre = params[:, :2]
    angle, width = params[:, 2], params[:, 3]
    jaw = width / 2.0 if jaw_px is None else np.full_like(width, float(jaw_px))
    along = np.stack([np.cos(angle), np.sin(angle)], axis=-1) * (width / 2.0)[:, None]
    across = np.stack([-np.sin(angle), np.cos(angle)], axis=-1) * (jaw / 2.0)[:, None]
    along_sign = np.array([1.0, -1.0, -1.0, 1.0])[None, :, None]
    across_sign = np.array([1.0, 1.0, -1.0, -1.0])[None, :, None]
    return centre[:, None] + along_sign * along[:, None] + across_sign * across[:, None]


def metric_depth_image(
    normalised: np.ndarray,
    to_metric: Callable[[np.ndarray], np.ndarray] | tuple[float, float],
) -> np.ndarray:
    """Metric depth along camera +Z (metres) of a normalised view; NaN where the view is empty.

    ``to_metric`` is the view's map back to metres: a function of the normalised values or an
    affine ``(scale, offset)`` pair with ``metres = scale * normalised + offset``.
    Empty pixels are those that are 0 or not finite.
    """
    normalised = np.asarray(normalised, dtype=np.float64)
    if normalised.ndim != 2:
        raise ValueError(f"normalised depth view must be (H, W), got shape {normalised.shape}")
    filled = np.isfinite(normalised) & (normalised > 0)
    metric = np.full(normalised.shape, np.nan)
    if callable(to_metric):
        metric[filled] = np.asarray(to_metric(normalised[filled]), dtype=np.float64)
    else:
        scale, offset = to_metric
        metric[filled] = scale * normalised[filled] + offset
    return metric


def grasp_depth(
    depth_m: np.ndarray,
    u: float,
    v: float,
    pixel_size_m: float,
    radius_m: float = FINGER_RADIUS_M,
) -> float:
    """Nearest metric depth (metres) among filled pixels within ``radius_m`` of pixel ``(u, v)``.

    ``depth_m`` is (H, W) metric depth along camera +Z with NaN for empty pixels.
    Returns NaN when no filled pixel lies within the radius or the grasp point is not finite.
    """
    if pixel_size_m <= 0 or not np.isfinite(pixel_size_m):
        raise ValueError(f"pixel_size_m must be a positive number, got {pixel_size_m}")
    if not (np.isfinite(u) and np.isfinite(v)):
        return float("nan")
    height, width = depth_m.shape
    radius_px = radius_m / pixel_size_m
    u0, u1 = max(int(np.floor(u - radius_px)), 0), min(int(np.ceil(u + radius_px)) + 1, width)
    v0, v1 = max(int(np.floor(v - radius_px)), 0), min(int(np.ceil(v + radius_px)) + 1, height)
    if u0 >= u1 or v0 >= v1:
        return float("nan")
    window = depth_m[v0:v1, u0:u1]
    rows, cols = np.mgrid[v0:v1, u0:u1]
    inside = ((cols - u) ** 2 + (rows - v) ** 2 <= radius_px**2) & np.isfinite(window)
    return float(window[inside].min()) if inside.any() else float("nan")


def pixel_to_camera(
    u: float, v: float, depth_m: float, pixel_size_m: float, image_shape: tuple[int, int]
) -> np.ndarray:
    """Camera-frame point (metres) of an orthographic view pixel at metric depth ``depth_m``.

    The image centre ``((W - 1) / 2, (H - 1) / 2)`` is the camera's optical axis (the projection of
    the object centroid in ``mvlab.views``).
    """
    height, width = image_shape
    x = (u - (width - 1) / 2.0) * pixel_size_m
    y = (v - (height - 1) / 2.0) * pixel_size_m
    return np.array([x, y, depth_m], dtype=np.float64)


def view_down(cam_to_world: np.ndarray) -> np.ndarray:
    """World down (-Z) in a view's camera frame (..., 3), unit, from view poses (..., 4, 4) or
    their rotations (..., 3, 3): its (x, y) is where gravity points in the image (+u, +v), its
    z how nearly the view looks down (1: straight down)."""
    return -np.asarray(cam_to_world, dtype=np.float64)[..., 2, :3]


def grasp_to_world(
    grasp: Grasp2D,
    cam_to_world: np.ndarray,
    pixel_size_m: float,
    depth_m: np.ndarray,
    radius_m: float = FINGER_RADIUS_M,
) -> Grasp6D:
    """Lift an image grasp to a world grasp through the view's pose.

    ``cam_to_world`` (4, 4) view pose; ``pixel_size_m`` metres per pixel; ``depth_m`` (H, W) metric
    depth along camera +Z, NaN for empty pixels. The grasp depth is the nearest surface within
    ``radius_m`` (paper: Delta = 2.5 cm). The gripper frame is the camera frame rotated by the
    grasp angle about camera +Z. Position is NaN when no surface is near the grasp point.
    """
    cam_to_world = np.asarray(cam_to_world, dtype=np.float64)
    if cam_to_world.shape != (4, 4) or not np.all(np.isfinite(cam_to_world)):
        raise ValueError(f"cam_to_world must be a finite (4, 4) matrix, got {cam_to_world.shape}")
    depth_m = np.asarray(depth_m, dtype=np.float64)
    if depth_m.ndim != 2:
        raise ValueError(f"depth_m must be (H, W), got shape {depth_m.shape}")
    z = grasp_depth(depth_m, grasp.u, grasp.v, pixel_size_m, radius_m)
    point_cam = pixel_to_camera(grasp.u, grasp.v, z, pixel_size_m, depth_m.shape)
    position = cam_to_world[:3, :3] @ point_cam + cam_to_world[:3, 3]
    angle = grasp.angle if np.isfinite(grasp.angle) else 0.0
    gripper_in_cam = Rotation.from_rotvec([0.0, 0.0, angle]).as_matrix()
    rotation = Rotation.from_matrix(cam_to_world[:3, :3] @ gripper_in_cam)
    quaternion = (
        rotation.as_quat(canonical=True) if np.isfinite(grasp.angle) else np.full(4, np.nan)
    )
    return Grasp6D(
        position=position,
        quaternion=quaternion,
        width=float(grasp.width * pixel_size_m),
        quality=float(grasp.quality),
    )


def upright(rotation: np.ndarray, max_tilt_deg: float) -> np.ndarray:
    """A grasp rotation (3, 3; columns: closing X, Y, approach Z in the world) turned to approach
    straight down (world -Z) when its approach is within ``max_tilt_deg`` of it, the closing axis
    projected onto the horizontal plane; any other rotation (and a closing axis within a degree
    of vertical) is returned as it is."""
    rotation = np.asarray(rotation, dtype=np.float64)
    closing = rotation[:, 0] * [1.0, 1.0, 0.0]
    if -rotation[2, 2] < np.cos(np.radians(max_tilt_deg)) or np.linalg.norm(closing) < 0.017:
        return rotation
    closing /= np.linalg.norm(closing)
    down = np.array([0.0, 0.0, -1.0])
    return np.stack([closing, np.cross(down, closing), down], axis=1)
