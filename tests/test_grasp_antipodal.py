"""Antipodal baseline maths: a box's visible top gives grasps across its narrow side."""

import numpy as np

from mvlab.grasp.antipodal import antipodal_grasps


def box_top(size_x: float, size_y: float, top_z: float, step: float = 0.002) -> np.ndarray:
    xs, ys = np.meshgrid(np.arange(-size_x / 2, size_x / 2 + 1e-9, step),
                         np.arange(-size_y / 2, size_y / 2 + 1e-9, step))
    return np.stack([xs.ravel(), ys.ravel(), np.full(xs.size, top_z)], axis=1)


def test_best_grasp_closes_across_the_narrow_side(rng):
    cloud = box_top(0.10, 0.04, 0.06)
    grasps = antipodal_grasps(cloud, stroke_m=0.14, floor_z=0.0, fingertip_m=0.019, rng=rng)
    best = grasps[0]
    assert abs(best.closing[1]) > 0.95  # along y, the 4 cm side
    assert best.width == np.float64(best.width) and 0.035 <= best.width <= 0.05
    assert best.centre[2] == np.float64(0.06 - 0.03)
    assert all(a.quality >= b.quality for a, b in zip(grasps, grasps[1:], strict=False))
    rotation = best.rotation
    assert np.allclose(rotation.T @ rotation, np.eye(3)) and np.isclose(np.linalg.det(rotation), 1)


def test_wider_than_the_stroke_has_no_grasp(rng):
    assert antipodal_grasps(box_top(0.20, 0.18, 0.05), 0.14, 0.0, 0.019, rng) == []
