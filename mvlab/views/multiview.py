"""All virtual views of one object for a viewpoint setup: recognition and grasp batches.

Recognition views are scale-invariant: plane side l_p = the largest side of the object's bounding
box in its own frame, camera at l_p from the centroid, depth normalised over the object's extent
along each viewing axis (far end padded by one bin, so every filled pixel is > 0). Grasp views are
metric: plane side l_g (default 0.45 m) centred on the centroid, camera at l_g, depth normalised
over the fixed range l_g centred on the centroid (points outside that cube are left out).
Both planes are centred on the centroid (the paper's camera centre), so parts of an asymmetric
object lying more than l_p / 2 from the centroid across a view fall outside its recognition view.
The work runs in chunks of about CHUNK_POINTS point-views, which keeps numpy's temporaries in the
CPU cache; every chunk is vectorised over its views and points.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from mvlab.views.cloud import finite_cloud
from mvlab.views.entropy import best_view
from mvlab.views.frame import SIGN_MARGIN, ObjectFrame, frame_and_local_points
from mvlab.views.holes import fill_rgb_holes
from mvlab.views.projection import ViewBatch, ZBuffer, pixel_affine
from mvlab.views.viewpoints import ViewpointSetup, camera_rotations

# point-views z-buffered per step: small enough for the CPU cache, large enough for numpy
CHUNK_POINTS = 1 << 15


@dataclass(frozen=True)
class ProjectionSettings:
    """Image resolutions (pixels) of both view kinds, grasp plane side l_g (metres), sign margin,
    and the widest gap (pixels) :func:`fill_rgb_holes` closes in RGB recognition views (0: none)."""

    recognition_resolution: int = 64
    grasp_resolution: int = 64
    grasp_side_m: float = 0.45
    sign_margin: float = SIGN_MARGIN
    hole_radius: int = 2

    def __post_init__(self) -> None:
        for field in ("recognition_resolution", "grasp_resolution", "hole_radius"):
            value = getattr(self, field)
            lowest = 0 if field == "hole_radius" else 1
            if isinstance(value, bool) or not isinstance(value, int | np.integer) or value < lowest:
                raise ValueError(f"projection settings: {field} must be an integer >= {lowest}")
        if not np.isfinite(self.grasp_side_m) or self.grasp_side_m <= 0:
            raise ValueError(
                f"projection settings: grasp_side_m must be positive, got {self.grasp_side_m}"
            )
        if not 0.0 <= self.sign_margin < 1.0:
            raise ValueError(
                f"projection settings: sign_margin must lie in [0, 1), got {self.sign_margin}"
            )


@dataclass(frozen=True)
class ObjectViews:
    """Everything the views stage yields for one object: its frame and both view batches."""

    frame: ObjectFrame
    setup: ViewpointSetup
    recognition: ViewBatch
    grasp: ViewBatch

    def best_grasp_view(self) -> int:
        """Index of the grasp view with the highest viewpoint entropy."""
        return best_view(self.grasp.depth)


def object_views(
    points: np.ndarray,
    colors: np.ndarray | None,
    setup: ViewpointSetup,
    settings: ProjectionSettings | None = None,
) -> ObjectViews:
    """Views of an (N, 3) world cloud (metres) with optional (N, 3) colours for a setup.

    NaN/inf points are dropped; CloudError / DegenerateCloudError name unusable clouds.
    """
    settings = settings or ProjectionSettings()
    pts, rgb = finite_cloud(points, colors)
    frame, local_t = frame_and_local_points(pts, settings.sign_margin)
    rotations = camera_rotations(setup)
    n_views, n_points = rotations.shape[0], pts.shape[0]
    points_h = np.empty((4, n_points), dtype=np.float32)
    points_h[:3] = local_t
    points_h[3] = 1.0
    view_z = rotations[:, :, 2].astype(np.float32)

    side_p, k_p = frame.largest_side_m, settings.recognition_resolution
    side_g, k_g = settings.grasp_side_m, settings.grasp_resolution
    recognition = ZBuffer(n_views, k_p, side_p, n_points)
    grasp = ZBuffer(n_views, k_g, side_g, n_points)
    near_p, far_p = np.empty(n_views), np.empty(n_views)
    near_g, far_g = np.full(n_views, side_g / 2.0), np.full(n_views, 1.5 * side_g)
    view_step = max(1, CHUNK_POINTS // n_points)
    point_step = -(-n_points // -(-n_points // CHUNK_POINTS))
    for first in range(0, n_views, view_step):
        views = slice(first, min(first + view_step, n_views))
        depth_along_view = np.einsum("vj,jn->vn", view_z[views], points_h[:3])
        near_p[views] = depth_along_view.min(axis=1) + side_p
        far_p[views] = depth_along_view.max(axis=1) + side_p + side_p / k_p
        affine_p = pixel_affine(rotations[views], side_p, k_p, side_p, near_p[views], far_p[views])
        affine_g = pixel_affine(rotations[views], side_g, k_g, side_g, near_g[views], far_g[views])
        for start in range(0, n_points, point_step):
            chunk = points_h[:, start : start + point_step]
            recognition.insert(first, chunk, affine_p, start, clip_depth=False)
            grasp.insert(first, chunk, affine_g, start)
    return ObjectViews(
        frame=frame,
        setup=setup,
        recognition=_batch(frame, rotations, recognition, rgb, near_p, far_p,
                           settings.hole_radius),
        grasp=_batch(frame, rotations, grasp, rgb, near_g, far_g),
    )


def grasp_views(
    points: np.ndarray, frame: ObjectFrame, rotations: np.ndarray,
    settings: ProjectionSettings | None = None,
) -> ViewBatch:
    """Metric grasp views (no RGB) of an (N, 3) world cloud (metres) from camera rotations
    (V, 3, 3) given in ``frame`` (columns camera X, Y, Z), as :func:`object_views` makes them;
    for viewing directions that are not those of a setup (a flipped or a world top-down view)."""
    settings = settings or ProjectionSettings()
    pts, _ = finite_cloud(points, None)
    rotations = np.asarray(rotations, dtype=np.float64).reshape(-1, 3, 3)
    n_views, n_points = rotations.shape[0], pts.shape[0]
    points_h = np.ones((4, n_points), dtype=np.float32)
    points_h[:3] = frame.to_object(pts).T
    side_g, k_g = settings.grasp_side_m, settings.grasp_resolution
    grasp = ZBuffer(n_views, k_g, side_g, n_points)
    near_g, far_g = np.full(n_views, side_g / 2.0), np.full(n_views, 1.5 * side_g)
    view_step = max(1, CHUNK_POINTS // n_points)
    point_step = -(-n_points // -(-n_points // CHUNK_POINTS))
    for first in range(0, n_views, view_step):
        views = slice(first, min(first + view_step, n_views))
        affine = pixel_affine(rotations[views], side_g, k_g, side_g, near_g[views], far_g[views])
        for start in range(0, n_points, point_step):
            grasp.insert(first, points_h[:, start : start + point_step], affine, start)
    return _batch(frame, rotations, grasp, None, near_g, far_g)


def _batch(
    frame: ObjectFrame,
    rotations: np.ndarray,
    zbuffer: ZBuffer,
    colors: np.ndarray | None,
    near_m: np.ndarray,
    far_m: np.ndarray,
    hole_radius: int = 0,
) -> ViewBatch:
    """Views of a filled z-buffer; the cameras sit side_m from the centroid (outside the cube).
    RGB gaps up to ``hole_radius`` pixels wide are filled (:func:`fill_rgb_holes`)."""
    cam_to_object = np.tile(np.eye(4), (rotations.shape[0], 1, 1))
    cam_to_object[:, :3, :3] = rotations
    cam_to_object[:, :3, 3] = -zbuffer.side_m * rotations[:, :, 2]
    depth = zbuffer.depth()
    rgb = None if colors is None else fill_rgb_holes(zbuffer.rgb(colors), depth > 0, hole_radius)
    return ViewBatch(
        depth=depth,
        rgb=rgb,
        cam_to_object=cam_to_object,
        cam_to_world=frame.object_to_world @ cam_to_object,
        side_m=zbuffer.side_m,
        near_m=near_m,
        far_m=far_m,
    )
