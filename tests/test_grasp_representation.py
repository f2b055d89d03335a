"""Grasp rectangles, grasp depth within Delta, and the lift of an image grasp to a world pose."""

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from mvlab.grasp.representation import (
    Grasp2D,
    grasp_depth,
    grasp_to_world,
    metric_depth_image,
    upright,
)

K = 64
PIXEL_M = 0.005


def test_rectangle_corners_follow_angle_and_jaw() -> None:
    corners = Grasp2D(10.0, 20.0, np.pi / 2, 8.0).corners()
    # Closing direction along +v: the rectangle spans v 16..24 and u 8..12 (jaw = w / 2).
    assert corners[:, 1].min() == pytest.approx(16.0)
    assert corners[:, 1].max() == pytest.approx(24.0)
    assert corners[:, 0].min() == pytest.approx(8.0)
    assert corners[:, 0].max() == pytest.approx(12.0)
    fixed = Grasp2D(10.0, 20.0, 0.0, 8.0).corners(jaw_px=2.0)
    assert np.ptp(fixed[:, 0]) == pytest.approx(8.0)
    assert np.ptp(fixed[:, 1]) == pytest.approx(2.0)


def test_metric_depth_from_affine_and_callable() -> None:
    normalised = np.array([[0.0, 1.0], [0.5, np.nan]])
    affine = metric_depth_image(normalised, (-0.2, 1.0))
    assert np.isnan(affine[0, 0]) and np.isnan(affine[1, 1])
    assert affine[0, 1] == pytest.approx(0.8)
    assert affine[1, 0] == pytest.approx(0.9)
    called = metric_depth_image(normalised, lambda n: 1.0 - 0.2 * n)
    np.testing.assert_allclose(called, affine, equal_nan=True)


def test_grasp_depth_is_nearest_surface_within_delta() -> None:
    depth = np.full((K, K), np.nan)
    depth[30:34, 30:34] = 0.50
    depth[32, 36] = 0.40  # 4 px = 2 cm from (32, 32): inside Delta = 2.5 cm
    depth[32, 40] = 0.30  # 8 px = 4 cm away: outside
    assert grasp_depth(depth, 32.0, 32.0, PIXEL_M) == pytest.approx(0.40)
    assert grasp_depth(depth, 32.0, 32.0, PIXEL_M, radius_m=0.045) == pytest.approx(0.30)
    assert np.isnan(grasp_depth(depth, 5.0, 5.0, PIXEL_M))
    assert np.isnan(grasp_depth(depth, np.nan, 5.0, PIXEL_M))
    with pytest.raises(ValueError, match="pixel_size_m"):
        grasp_depth(depth, 32.0, 32.0, 0.0)


def test_centre_grasp_with_identity_pose() -> None:
    depth = np.full((K, K), np.nan)
    depth[28:36, 28:36] = 0.7
    centre = (K - 1) / 2.0
    grasp = Grasp2D(centre, centre, 0.0, 10.0, quality=0.9)
    world = grasp_to_world(grasp, np.eye(4), PIXEL_M, depth)
    np.testing.assert_allclose(world.position, [0.0, 0.0, 0.7], atol=1e-12)
    np.testing.assert_allclose(world.quaternion, [0.0, 0.0, 0.0, 1.0], atol=1e-12)
    assert world.width == pytest.approx(0.05)
    assert world.quality == pytest.approx(0.9)
    assert world.is_valid


def test_grasp_pose_through_a_rotated_translated_view() -> None:
    # A camera 1 m above the origin looking down (-Z world): camera X = world X, Y = -world Y.
    cam_to_world = np.eye(4)
    cam_to_world[:3, :3] = np.diag([1.0, -1.0, -1.0])
    cam_to_world[:3, 3] = [0.1, 0.2, 1.0]
    depth = np.full((K, K), 0.9)
    centre = (K - 1) / 2.0
    grasp = Grasp2D(centre + 10.0, centre, np.pi / 2, 8.0)
    world = grasp_to_world(grasp, cam_to_world, PIXEL_M, depth)
    np.testing.assert_allclose(world.position, [0.1 + 10 * PIXEL_M, 0.2, 0.1], atol=1e-12)
    rotation = Rotation.from_quat(world.quaternion).as_matrix()
    np.testing.assert_allclose(rotation[:, 2], [0.0, 0.0, -1.0], atol=1e-12)  # approach
    np.testing.assert_allclose(rotation[:, 0], [0.0, -1.0, 0.0], atol=1e-12)  # camera +Y
    np.testing.assert_allclose(rotation[:, 1], np.cross(rotation[:, 2], rotation[:, 0]))


def test_grasp_without_surface_is_nan_not_an_error() -> None:
    world = grasp_to_world(Grasp2D(3.0, 3.0, 0.0, 5.0), np.eye(4), PIXEL_M, np.full((K, K), np.nan))
    assert np.all(np.isnan(world.position))
    assert not world.is_valid


def test_bad_pose_is_rejected() -> None:
    with pytest.raises(ValueError, match="cam_to_world"):
        grasp_to_world(Grasp2D(3.0, 3.0, 0.0, 5.0), np.eye(3), PIXEL_M, np.zeros((K, K)))


def test_upright_turns_a_near_vertical_approach_straight_down_and_keeps_the_closing_heading():
    down = Rotation.from_euler("x", np.pi)  # approach -Z, closing +X
    tilted = (Rotation.from_euler("z", 0.7) * Rotation.from_euler("y", np.radians(20))
              * down).as_matrix()
    turned = upright(tilted, 30.0)
    np.testing.assert_allclose(turned[:, 2], [0.0, 0.0, -1.0], atol=1e-12)
    assert abs(turned[2, 0]) < 1e-12  # the closing axis is horizontal
    heading = tilted[:2, 0] / np.linalg.norm(tilted[:2, 0])
    np.testing.assert_allclose(turned[:2, 0], heading, atol=1e-12)
    np.testing.assert_allclose(turned @ turned.T, np.eye(3), atol=1e-12)
    assert np.linalg.det(turned) == pytest.approx(1.0)
    steep = (Rotation.from_euler("y", np.radians(40)) * down).as_matrix()
    np.testing.assert_array_equal(upright(steep, 30.0), steep)  # beyond the limit: unchanged
