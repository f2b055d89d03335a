"""A scene-level top-down grasp view (the GG-CNN-style baseline's input): the whole scene around
one target, not the target's own views.

The view is a metric grasp view (``grasp_views``: same resolution, plane side l_g, depth range
and normalisation as the object grasp views, so the same grasp network applies) of the cloud of
every segmented object on the table (neighbours included; the table and the baskets are left
out, so empty pixels are 0 as in the object views) seen straight down: camera +Z = world -Z,
+X = world +X, +Y = world -Y, the image centre above the target's centroid. Points outside the
l_g cube around the centroid are left out, as in the object views.
"""

from __future__ import annotations

import numpy as np

from mvlab.views.cloud import finite_cloud
from mvlab.views.frame import ObjectFrame
from mvlab.views.multiview import ProjectionSettings, grasp_views
from mvlab.views.projection import ViewBatch

TOP_DOWN = np.diag([1.0, -1.0, -1.0])
"""Camera axes (columns X, Y, Z) in the world frame of a view looking straight down."""


def scene_topdown_view(scene_points: np.ndarray, centre: np.ndarray,
                       settings: ProjectionSettings | None = None) -> ViewBatch:
    """The top-down grasp view (one view) of an (N, 3) world scene cloud (metres) centred on
    ``centre`` (3,) metres, the target's centroid; its ``cam_to_world`` lifts image grasps to
    world grasps (``mvlab.grasp.decode.grasps_to_world``)."""
    pts, _ = finite_cloud(scene_points, None)
    centre = np.asarray(centre, dtype=np.float64).reshape(3)
    if not np.all(np.isfinite(centre)):
        raise ValueError(f"scene view: the centre must be finite, got {centre.tolist()}")
    local = pts - centre
    frame = ObjectFrame(origin=centre, axes=np.eye(3), bbox_min_m=local.min(axis=0),
                        bbox_max_m=local.max(axis=0))
    return grasp_views(pts, frame, TOP_DOWN[None], settings)
