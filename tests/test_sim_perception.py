"""Perception: frames to per-object clouds by instance mask and by geometry; cloud filters."""

import numpy as np
import pytest

from mvlab.sim.perception import (
    CloudFilter,
    GeometricSegmentation,
    euclidean_clusters,
    fit_plane_ransac,
    segment_by_mask,
    segment_geometric,
    statistical_inliers,
    voxel_downsample,
)
from mvlab.sim.world import World

BOXES = {"red": ((0.45, -0.15, 0.74), (0.08, 0.08, 0.08), (1.0, 0.0, 0.0, 1.0)),
         "green": ((0.65, 0.15, 0.76), (0.06, 0.10, 0.12), (0.0, 1.0, 0.0, 1.0))}


@pytest.fixture(scope="module")
def two_box_scene():
    with World() as world:
        ids = {name: world.add_box(*box) for name, box in BOXES.items()}
        yield world, ids, world.render(np.random.default_rng(0))


def box_bounds(name: str) -> tuple[np.ndarray, np.ndarray]:
    centre, size, _ = BOXES[name]
    return np.array(centre) - np.array(size) / 2, np.array(centre) + np.array(size) / 2


def test_mask_segmentation_gives_each_body_its_cloud(two_box_scene):
    world, ids, frame = two_box_scene
    clouds = segment_by_mask(frame, list(ids.values()) + [world.table_id])
    assert set(clouds) == set(ids.values()) | {world.table_id}
    for name, body in ids.items():
        cloud = clouds[body]
        lo, hi = box_bounds(name)
        assert cloud.points.dtype == np.float32 and cloud.colors.dtype == np.uint8
        assert np.all(cloud.points >= lo - 0.012) and np.all(cloud.points <= hi + 0.012)
    assert np.all(clouds[ids["red"]].colors[:, 0] > clouds[ids["red"]].colors[:, 1])
    assert set(segment_by_mask(frame)) >= set(ids.values())


@pytest.mark.parametrize("table_height", [0.70, None])
def test_geometric_segmentation_separates_two_well_apart_objects(two_box_scene, table_height):
    world, _, frame = two_box_scene
    settings = GeometricSegmentation(table_height=table_height, crop=tuple(map(tuple,
                                                                               world.workspace)))
    clouds = segment_geometric(frame, settings, rng=np.random.default_rng(1))
    assert len(clouds) == 2
    found = {("red" if c.colors[:, 0].mean() > c.colors[:, 1].mean() else "green"): c
             for c in clouds}
    assert set(found) == {"red", "green"}
    for name, cloud in found.items():
        lo, hi = box_bounds(name)
        assert np.all(cloud.points >= lo - 0.015) and np.all(cloud.points <= hi + 0.015)
        assert np.allclose(cloud.centroid[:2], (lo + hi)[:2] / 2, atol=0.03)
    with pytest.raises(ValueError, match="needs an rng"):
        segment_geometric(frame, GeometricSegmentation(table_height=None))


def test_ransac_finds_a_noisy_plane_among_outliers():
    rng = np.random.default_rng(4)
    xy = rng.uniform(-1, 1, size=(3000, 2))
    plane_pts = np.column_stack([xy, 0.3 + 0.1 * xy[:, 0] + rng.normal(0, 0.002, 3000)])
    outliers = rng.uniform(-1, 1, size=(1000, 3))
    plane = fit_plane_ransac(np.vstack([plane_pts, outliers]), 0.01, np.random.default_rng(0))
    expected = np.array([-0.1, 0.0, 1.0]) / np.linalg.norm([-0.1, 0.0, 1.0])
    assert abs(abs(plane[:3] @ expected) - 1) < 1e-3
    assert abs(plane[3] / plane[2] + 0.3) < 0.005


def test_voxel_downsample_averages_points_and_colours():
    pts = np.array([[0.001, 0.001, 0.001], [0.003, 0.003, 0.003], [0.051, 0.0, 0.0]])
    colors = np.array([[0, 0, 0], [100, 50, 20], [255, 255, 255]], dtype=np.uint8)
    out_p, out_c = voxel_downsample(pts, colors, 0.01)
    order = np.argsort(out_p[:, 0])
    assert np.allclose(out_p[order], [[0.002, 0.002, 0.002], [0.051, 0.0, 0.0]], atol=1e-6)
    assert np.array_equal(out_c[order], [[50, 25, 10], [255, 255, 255]])
    with pytest.raises(ValueError, match="voxel_size"):
        voxel_downsample(pts, colors, 0.0)


def test_statistical_outliers_and_clusters():
    rng = np.random.default_rng(0)
    blob_a = rng.normal(0.0, 0.005, size=(300, 3))
    blob_b = rng.normal(0.0, 0.005, size=(300, 3)) + [0.2, 0.0, 0.0]
    stray = np.array([[0.1, 0.1, 0.1]])
    pts = np.vstack([blob_a, blob_b, stray])
    keep = statistical_inliers(pts, 8, 2.0)
    assert not keep[-1] and keep[:-1].mean() > 0.95
    labels = euclidean_clusters(pts[keep], 0.02)
    assert len(np.unique(labels)) == 2
    filt = CloudFilter(voxel_size=0.004, outlier_neighbors=8)
    fp, fc = filt.apply(pts, np.zeros_like(pts, dtype=np.uint8))
    assert len(fp) < len(pts) and fc.dtype == np.uint8
    assert not np.any(np.all(np.isclose(fp, stray, atol=1e-6), axis=1))
