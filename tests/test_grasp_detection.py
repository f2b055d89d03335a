"""Cloud -> world grasps: grasps sit on the object and approach along the chosen view."""

from pathlib import Path

import numpy as np
from scipy.spatial.transform import Rotation

from mvlab.grasp.checkpoint import load_checkpoint
from mvlab.grasp.detection import GraspDetector
from mvlab.views import OrthographicSetup

SHIPPED = Path(__file__).resolve().parents[1] / "mvlab/models/weights/grasp_net.pt"
BOX_ROTATION = Rotation.from_euler("xyz", [0.3, -0.2, 1.1]).as_matrix()


def box_cloud(rng, size=(0.06, 0.04, 0.10), n=4000):
    """Surface points of a box, rotated and placed on a table at (0.5, 0.1, 0.7)."""
    face = rng.integers(0, 3, n)
    pts = rng.uniform(-0.5, 0.5, (n, 3)) * size
    pts[np.arange(n), face] = np.sign(rng.uniform(-1, 1, n)) * np.array(size)[face] / 2
    return pts @ BOX_ROTATION.T + [0.5, 0.1, 0.7]


def test_detected_grasps_lie_on_the_object_and_approach_along_the_view(rng):
    points = box_cloud(rng)
    detection = GraspDetector(load_checkpoint(SHIPPED)[0], OrthographicSetup())(points)
    assert detection.grasps and detection.grasps[0].is_valid
    view_z = detection.views.grasp.cam_to_world[detection.view][:3, 2]
    tree_distance = np.linalg.norm(points[None] - np.array(
        [g.position for g in detection.grasps if g.is_valid])[:, None], axis=2).min(axis=1)
    assert np.all(tree_distance < 0.03)  # grasp point within the finger radius of the surface
    for g in detection.grasps:
        if g.is_valid:
            approach = Rotation.from_quat(g.quaternion).as_matrix()[:, 2]
            np.testing.assert_allclose(approach, view_z, atol=1e-6)
    assert set(detection.seconds) == {"views", "network", "decode", "total"}
    # the highest-entropy view sees the largest face (6 x 10 cm, 159 pixels against 96 and 60):
    # it looks along the box's 4 cm axis
    assert abs(view_z @ BOX_ROTATION[:, 1]) > 0.99
