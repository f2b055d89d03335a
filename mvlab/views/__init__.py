"""Multi-view perception core: object frame, viewpoint setups, z-buffer views, viewpoint entropy."""

from mvlab.views.cloud import CloudError, DegenerateCloudError, finite_cloud
from mvlab.views.entropy import best_view, rank_views, viewpoint_entropy
from mvlab.views.frame import ObjectFrame, local_reference_frame
from mvlab.views.multiview import ObjectViews, ProjectionSettings, grasp_views, object_views
from mvlab.views.projection import ViewBatch, ZBuffer
from mvlab.views.viewpoints import (
    SETUPS,
    OrbitSetup,
    OrthographicSetup,
    SphereSetup,
    ViewpointSetup,
    camera_rotations,
    viewpoint_setup,
)

__all__ = [
    "SETUPS",
    "CloudError",
    "DegenerateCloudError",
    "ObjectFrame",
    "ObjectViews",
    "OrbitSetup",
    "OrthographicSetup",
    "ProjectionSettings",
    "SphereSetup",
    "ViewBatch",
    "ViewpointSetup",
    "ZBuffer",
    "best_view",
    "camera_rotations",
    "finite_cloud",
    "grasp_views",
    "local_reference_frame",
    "object_views",
    "rank_views",
    "viewpoint_entropy",
    "viewpoint_setup",
]
