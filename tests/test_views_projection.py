"""Z-buffer views: expected areas, colours, invariance, back-projection round trip, bad input."""

import numpy as np
import pytest
from scipy.ndimage import binary_erosion
from scipy.spatial import cKDTree

from mvlab.views import (
    CloudError,
    DegenerateCloudError,
    OrbitSetup,
    OrthographicSetup,
    ProjectionSettings,
    SphereSetup,
    object_views,
)


def random_pose(rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
    rotation, _ = np.linalg.qr(rng.normal(size=(3, 3)))
    if np.linalg.det(rotation) < 0:
        rotation[:, 0] *= -1
    return rotation, rng.uniform(-1.0, 1.0, 3)


def box_surface(sides, n: int, rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
    """Box surface samples centred at the origin and the face (0..5: -x,+x,-y,+y,-z,+z) of each."""
    sides = np.asarray(sides, dtype=float)
    areas = np.array([sides[1] * sides[2], sides[0] * sides[2], sides[0] * sides[1]])
    axis = rng.choice(3, size=n, p=areas / areas.sum())
    positive = rng.random(n) < 0.5
    points = rng.uniform(-0.5, 0.5, (n, 3)) * sides
    points[np.arange(n), axis] = np.where(positive, 0.5, -0.5) * sides[axis]
    return points, 2 * axis + positive


def partial_object(n: int, rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
    """An asymmetric partial cloud (three faces of a box plus a handle), colours by height."""
    points, face = box_surface((0.16, 0.1, 0.06), n, rng)
    keep = np.isin(face, [1, 3, 5])
    handle = rng.uniform([0.08, -0.01, -0.02], [0.12, 0.01, 0.02], (n // 5, 3))
    points = np.concatenate([points[keep], handle])
    colors = np.column_stack([
        (points[:, 2] + 0.03) / 0.06 * 255, np.full(len(points), 80.0), (points[:, 0] + 0.08) * 1e3
    ]).clip(0, 255).astype(np.uint8)
    return points, colors


SETTINGS = ProjectionSettings(recognition_resolution=30, grasp_resolution=40, grasp_side_m=0.45)


def test_box_orthographic_views_fill_its_faces(rng):
    points, _ = box_surface((0.3, 0.2, 0.1), 40000, rng)
    rotation, translation = random_pose(rng)
    views = object_views(points @ rotation.T + translation, None, OrthographicSetup(), SETTINGS)
    depth = views.recognition.depth
    assert views.recognition.pixel_size_m == pytest.approx(0.01, abs=2e-4)
    # +X sees the 0.2 x 0.1 face (columns along Y), +Y 0.3 x 0.1, +Z 0.2 x 0.3 (1 cm pixels)
    for view, (cols, rows) in enumerate([(20, 10), (30, 10), (20, 30)]):
        filled = depth[view] > 0
        filled_rows, filled_cols = np.nonzero(filled)
        # a face a hair wider than `cols` pixels may touch one more bin on each side
        assert cols <= np.ptp(filled_cols) + 1 <= cols + 2
        assert rows <= np.ptp(filled_rows) + 1 <= rows + 2
        assert cols * rows <= filled.sum() <= (cols + 2) * (rows + 2)
        assert np.all(depth[view][binary_erosion(filled)] > 0.99)
    assert views.recognition.rgb is None


def test_z_buffer_keeps_the_nearest_face_colour(rng):
    points, face = box_surface((0.3, 0.2, 0.1), 30000, rng)
    colors = np.zeros((len(points), 3), dtype=np.uint8)
    colors[:, 0] = 40 * face
    views = object_views(points, colors, OrthographicSetup(), SETTINGS)
    local = views.frame.to_object(points)
    for view in range(3):
        face_depth = [local[face == f, view].mean() for f in range(6)]
        near_face = int(np.argmax(face_depth))
        interior = binary_erosion(views.recognition.depth[view] > 0)
        assert interior.sum() > 100
        assert np.all(views.recognition.rgb[view][interior][:, 0] == 40 * near_face)
        assert np.all(views.recognition.rgb[view][views.recognition.depth[view] == 0] == 0)


def reference_zbuffer(world: np.ndarray, cam_to_world: np.ndarray, side_m: float, k: int):
    """Nearest camera-z (metres) per bin, by sorting: an independent reference for the views."""
    nearest = np.full((len(cam_to_world), k, k), np.inf)
    for view, pose in enumerate(cam_to_world):
        cam = (world - pose[:3, 3]) @ pose[:3, :3]
        col = np.floor(cam[:, 0] / side_m * k + k / 2).astype(int)
        row = np.floor(cam[:, 1] / side_m * k + k / 2).astype(int)
        ok = (col >= 0) & (col < k) & (row >= 0) & (row < k)
        order = np.lexsort((cam[ok, 2], row[ok] * k + col[ok]))
        flat, first = np.unique((row[ok] * k + col[ok])[order], return_index=True)
        nearest[view].ravel()[flat] = cam[ok, 2][order][first]
    return nearest


def test_depth_is_normalised_as_documented(rng):
    points, colors = partial_object(5000, rng)
    views = object_views(points, colors, SphereSetup(5, 4), SETTINGS)
    for batch in (views.recognition, views.grasp):
        assert batch.depth.dtype == np.float32 and batch.rgb.dtype == np.uint8
        filled = batch.depth[batch.depth > 0]
        assert filled.max() <= 1.0 and filled.min() > 0.0
    # the nearest point of each view, where it falls inside the plane, has depth 1
    pose = views.recognition.cam_to_world
    cam = np.einsum("vji,vnj->vni", pose[:, :3, :3], points[None] - pose[:, None, :3, 3])
    nearest = cam[np.arange(20), np.argmin(cam[..., 2], axis=1)]
    in_plane = np.all(np.abs(nearest[:, :2]) < views.recognition.side_m / 2, axis=1)
    assert in_plane.sum() >= 10
    np.testing.assert_allclose(views.recognition.depth.max(axis=(1, 2))[in_plane], 1.0, atol=1e-6)
    np.testing.assert_allclose(views.grasp.depth_scale_m, 0.45)
    centre_depth = views.grasp.camera_depth_m(np.arange(20), 0.5)
    np.testing.assert_allclose(centre_depth, 0.45)
    assert views.recognition.depth.shape == (20, 30, 30)
    assert views.grasp.depth.shape == (20, 40, 40) and views.grasp.rgb.shape == (20, 40, 40, 3)


def test_cameras_look_at_the_centroid(rng):
    points, colors = partial_object(3000, rng)
    views = object_views(points, colors, OrbitSetup(12, 45.0), SETTINGS)
    for batch in (views.recognition, views.grasp):
        pose = batch.cam_to_world
        to_centroid = views.frame.origin - pose[:, :3, 3]
        distance = np.linalg.norm(to_centroid, axis=1)
        np.testing.assert_allclose(distance, batch.side_m)
        np.testing.assert_allclose(pose[:, :3, 2], to_centroid / distance[:, None], atol=1e-12)
        np.testing.assert_allclose(np.linalg.det(pose[:, :3, :3]), 1.0)
        np.testing.assert_allclose(
            views.frame.object_to_world @ batch.cam_to_object, pose, atol=1e-12
        )
        # the centroid projects to the image centre
        k = batch.resolution
        centre = batch.back_project(np.arange(12), k / 2 - 0.5, k / 2 - 0.5, 0.0)
        along = np.einsum("vi,vi->v", views.frame.origin - centre, pose[:, :3, 2])
        np.testing.assert_allclose(views.frame.origin - centre, along[:, None] * pose[:, :3, 2],
                                   atol=1e-9)


@pytest.mark.parametrize("setup", [OrthographicSetup(), OrbitSetup(20, 60.0), SphereSetup(7, 4)])
def test_back_projection_lands_on_the_cloud(setup, rng):
    points, colors = partial_object(6000, rng)
    rotation, translation = random_pose(rng)
    world = points @ rotation.T + translation
    views = object_views(world, colors, setup, SETTINGS)
    tree = cKDTree(world)
    for batch in (views.recognition, views.grasp):
        view, row, col = np.nonzero(batch.depth > 0)
        xyz = batch.back_project(view, col, row, batch.depth[view, row, col])
        distance, _ = tree.query(xyz)
        assert np.all(distance <= batch.pixel_size_m / np.sqrt(2) + 1e-6)
        u, v, d = batch.project(view, xyz)
        np.testing.assert_allclose(u, col, atol=1e-6)
        np.testing.assert_allclose(v, row, atol=1e-6)
        np.testing.assert_allclose(d, batch.depth[view, row, col], atol=1e-6)
        # each pixel's depth is its bin's nearest point along the viewing axis
        cam_z = np.einsum("ni,ni->n", xyz - batch.cam_to_world[view, :3, 3],
                          batch.cam_to_world[view, :3, 2])
        expected = reference_zbuffer(world, batch.cam_to_world, batch.side_m, batch.resolution)
        in_range = expected < batch.far_m[:, None, None]
        assert np.mean((batch.depth > 0) == in_range) > 0.999
        close = np.abs(cam_z - expected[view, row, col]) < 1e-6
        assert close.mean() > 0.999


def test_recognition_views_are_pose_invariant(rng):
    points, colors = partial_object(8000, rng)
    reference = object_views(points, colors, SphereSetup(7, 4), SETTINGS)
    for _ in range(3):
        rotation, translation = random_pose(rng)
        moved = object_views(points @ rotation.T + translation, colors, SphereSetup(7, 4), SETTINGS)
        same = np.abs(moved.recognition.depth - reference.recognition.depth) < 1e-4
        assert same.mean() > 0.999
        assert (moved.recognition.rgb == reference.recognition.rgb).all(axis=-1).mean() > 0.999
        np.testing.assert_allclose(moved.grasp.depth, reference.grasp.depth, atol=1e-4)
        np.testing.assert_allclose(
            moved.recognition.cam_to_world[:, :3, :3],
            rotation @ reference.recognition.cam_to_world[:, :3, :3], atol=1e-9,
        )


def test_recognition_views_are_scale_invariant_grasp_views_metric(rng):
    points, colors = partial_object(8000, rng)
    small = object_views(points, colors, OrbitSetup(20, 60.0), SETTINGS)
    large = object_views(2.5 * points, colors, OrbitSetup(20, 60.0), SETTINGS)
    same = np.abs(large.recognition.depth - small.recognition.depth) < 1e-4
    assert same.mean() > 0.999
    assert large.recognition.side_m == pytest.approx(2.5 * small.recognition.side_m)
    assert (large.grasp.depth > 0).sum() > 4 * (small.grasp.depth > 0).sum()


def test_grasp_plane_crops_to_its_cube(rng):
    long_bar, _ = box_surface((0.8, 0.05, 0.04), 20000, rng)
    views = object_views(long_bar, None, OrthographicSetup(), SETTINGS)
    # seen from +Z (rows along the object's X) the 0.8 m bar spans the whole 0.45 m plane
    rows, cols = np.nonzero(views.grasp.depth[2] > 0)
    assert rows.min() == 0 and rows.max() == SETTINGS.grasp_resolution - 1
    assert np.ptp(cols) + 1 <= 6
    # seen from +X, along the bar, only the part within 0.225 m of the centroid is kept
    kept = views.grasp.back_project(0, *np.nonzero(views.grasp.depth[0] > 0)[::-1],
                                    views.grasp.depth[0][views.grasp.depth[0] > 0])
    assert np.all(np.abs(views.frame.to_object(kept)[:, 0]) <= 0.225 + 1e-6)


def test_non_finite_points_are_dropped_with_their_colours(rng):
    points, colors = partial_object(2000, rng)
    dirty = np.concatenate([points, [[np.nan, 0, 0], [0, np.inf, 0]]])
    dirty_colors = np.concatenate([colors, [[255, 255, 255], [255, 255, 255]]]).astype(np.uint8)
    clean = object_views(points, colors, OrthographicSetup(), SETTINGS)
    with_nan = object_views(dirty, dirty_colors, OrthographicSetup(), SETTINGS)
    np.testing.assert_array_equal(with_nan.recognition.depth, clean.recognition.depth)
    np.testing.assert_array_equal(with_nan.recognition.rgb, clean.recognition.rgb)


def test_float_colours_are_read_as_unit_intensities(rng):
    points, colors = partial_object(2000, rng)
    as_uint8 = object_views(points, colors, OrthographicSetup(), SETTINGS)
    as_float = object_views(points, colors / 255.0, OrthographicSetup(), SETTINGS)
    np.testing.assert_array_equal(as_float.recognition.rgb, as_uint8.recognition.rgb)


def test_bad_input_raises_clear_errors(rng):
    points, colors = partial_object(500, rng)
    with pytest.raises(CloudError, match="empty"):
        object_views(np.empty((0, 3)), None, OrthographicSetup())
    with pytest.raises(DegenerateCloudError, match="line"):
        object_views(np.outer(np.arange(10.0), [1, 0, 0]), None, OrthographicSetup())
    with pytest.raises(CloudError, match="colours must have shape"):
        object_views(points, colors[:-1], OrthographicSetup())
    with pytest.raises(ValueError, match="grasp_resolution"):
        ProjectionSettings(grasp_resolution=0)
    with pytest.raises(ValueError, match="grasp_side_m"):
        ProjectionSettings(grasp_side_m=-0.1)


def test_chunking_over_views_and_points_does_not_change_the_views(rng, monkeypatch):
    import mvlab.views.multiview as multiview

    points, colors = partial_object(3000, rng)
    whole = object_views(points, colors, SphereSetup(5, 4), SETTINGS)
    monkeypatch.setattr(multiview, "CHUNK_POINTS", 700)
    chunked = object_views(points, colors, SphereSetup(5, 4), SETTINGS)
    for a, b in ((whole.recognition, chunked.recognition), (whole.grasp, chunked.grasp)):
        np.testing.assert_array_equal(a.depth, b.depth)
        np.testing.assert_array_equal(a.rgb, b.rgb)
        np.testing.assert_array_equal(a.far_m, b.far_m)
