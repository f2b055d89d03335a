"""grasp_views: metric grasp views from given camera rotations, as object_views makes them."""

import numpy as np

from mvlab.views import grasp_views, object_views
from mvlab.views.frame import local_reference_frame
from mvlab.views.viewpoints import OrthographicSetup, camera_rotations


def test_setup_rotations_give_the_object_views_grasp_batch(rng):
    points = rng.normal(size=(2000, 3)) * [0.05, 0.03, 0.02] + [0.5, 0.1, 0.8]
    setup = OrthographicSetup()
    expected = object_views(points, None, setup).grasp
    frame = local_reference_frame(points)
    batch = grasp_views(points, frame, camera_rotations(setup))
    assert np.array_equal(batch.depth, expected.depth)
    assert np.allclose(batch.cam_to_world, expected.cam_to_world)
    flipped = grasp_views(points, frame, camera_rotations(setup) @ np.diag([1.0, -1.0, -1.0]))
    assert np.allclose(flipped.cam_to_world[:, :3, 2], -expected.cam_to_world[:, :3, 2])
    assert flipped.depth.shape == expected.depth.shape and (flipped.depth > 0).any()
