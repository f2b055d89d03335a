"""Antipodal baseline maths: a box's visible top gives grasps across its narrow side; pairs with
normals need two opposite seen faces."""

import numpy as np

from mvlab.grasp.antipodal import antipodal_3d_grasps, antipodal_grasps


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


def box_sides(size_x: float, size_y: float, height: float, step: float = 0.003) -> np.ndarray:
    """The top and the two faces at -y and +y of a box standing on z = 0 (what a camera looking
    along x sees of a box turned side on; the x faces stay unseen)."""
    xs, zs = np.meshgrid(np.arange(-size_x / 2, size_x / 2 + 1e-9, step),
                         np.arange(step, height + 1e-9, step))
    sides = [np.stack([xs.ravel(), np.full(xs.size, y), zs.ravel()], axis=1)
             for y in (-size_y / 2, size_y / 2)]
    return np.concatenate([box_top(size_x, size_y, height, step), *sides])


def test_3d_pairs_close_across_two_seen_faces_and_approach_from_above(rng):
    grasps = antipodal_3d_grasps(box_sides(0.10, 0.05, 0.08), stroke_m=0.14, floor_z=0.0,
                                 fingertip_m=0.019, rng=rng)
    best = grasps[0]
    assert abs(best.closing[1]) > 0.95 and 0.045 <= best.width <= 0.055
    assert best.approach[2] < -0.95  # perpendicular to the closing line, nearest to straight down
    assert np.allclose(best.contacts[:, 1], [-0.025, 0.025]) or np.allclose(
        best.contacts[:, 1], [0.025, -0.025])
    rotation = best.rotation
    assert np.allclose(rotation.T @ rotation, np.eye(3)) and np.isclose(np.linalg.det(rotation), 1)
    assert best.centre[2] + 0.019 * best.approach[2] >= 0.005  # fingertips above the floor


def test_3d_pairs_need_two_opposite_faces(rng):
    # the top alone has normals all pointing up: no pair lies in both friction cones
    assert antipodal_3d_grasps(box_top(0.10, 0.04, 0.06), 0.14, 0.0, 0.019, rng) == []
