"""Object cloud -> world-frame grasps (paper III-C to III-E).

The object's grasp views are ranked by viewpoint entropy; the best one goes through the grasp
network; its maps are decoded into ranked image grasps, which are lifted to 6-DoF world grasps
through that view's pose. The gripper approaches along the view's direction.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np

from mvlab.grasp.decode import DecodeSettings, decode_grasps, grasps_to_world
from mvlab.grasp.inference import predict_grasp_maps
from mvlab.grasp.maps import GraspMaps
from mvlab.grasp.representation import Grasp2D, Grasp6D, metric_depth_image, view_down
from mvlab.models.grasp_net import GraspNet
from mvlab.views import ObjectViews, ProjectionSettings, ViewpointSetup, object_views


@dataclass(frozen=True)
class GraspDetection:
    """What detection saw and chose: the views, the view used, its maps and ranked grasps."""

    views: ObjectViews
    view: int
    maps: GraspMaps
    image_grasps: list[Grasp2D]
    grasps: list[Grasp6D]
    seconds: dict[str, float]


@dataclass
class GraspDetector:
    net: GraspNet
    setup: ViewpointSetup
    projection: ProjectionSettings = field(default_factory=ProjectionSettings)
    decode: DecodeSettings = field(default_factory=DecodeSettings)

    def __post_init__(self) -> None:
        self.net.eval()

    def __call__(self, points: np.ndarray, colors: np.ndarray | None = None) -> GraspDetection:
        """Ranked grasps of the object cloud (N,3 metres, world frame); best first."""
        start = time.perf_counter()
        views = object_views(points, colors, self.setup, self.projection)
        batch = views.grasp
        best = views.best_grasp_view()
        t_views = time.perf_counter()
        maps, _ = predict_grasp_maps(self.net, batch.depth[best : best + 1],
                                     view_down(batch.cam_to_world[best : best + 1]))
        t_net = time.perf_counter()
        image_grasps = decode_grasps(maps[0], self.net.config.max_width_px, self.decode)
        depth_m = metric_depth_image(batch.depth[best], lambda d: batch.camera_depth_m(best, d))
        grasps = grasps_to_world(image_grasps, depth_m, batch.cam_to_world[best],
                                 batch.pixel_size_m)
        end = time.perf_counter()
        seconds = {"views": t_views - start, "network": t_net - t_views,
                   "decode": end - t_net, "total": end - start}
        return GraspDetection(views, best, maps[0], image_grasps, grasps, seconds)
