"""Augmentation moves labels with the image: decode the maps of the moved grasps on the moved
image and find them where the image content went."""

import numpy as np
import pytest

from mvlab.grasp.augment import (
    AugmentSettings,
    random_augmentation,
    transform_down,
    transform_view,
)
from mvlab.grasp.decode import decode_grasps
from mvlab.grasp.maps import draw_grasp_maps
from mvlab.grasp.metrics import angle_difference
from mvlab.grasp.representation import Grasp2D
from mvlab.grasp.samples import GraspSample, synthetic_blob_samples

MAX_WIDTH = 40.0


def _bar_view(angle: float) -> tuple[np.ndarray, Grasp2D]:
    """A thin bar through the image centre along ``angle`` and a grasp across it at its end."""
    size = 64
    rows, cols = np.mgrid[0:size, 0:size].astype(float)
    c = (size - 1) / 2.0
    along = (cols - c) * np.cos(angle) + (rows - c) * np.sin(angle)
    across = -(cols - c) * np.sin(angle) + (rows - c) * np.cos(angle)
    depth = np.where((np.abs(along) <= 20) & (np.abs(across) <= 3), 0.8, 0.0)
    grasp = Grasp2D(c + 12 * np.cos(angle), c + 12 * np.sin(angle), angle + np.pi / 2, 10.0)
    return depth, grasp


def test_rotation_turns_image_and_grasp_together() -> None:
    depth, grasp = _bar_view(0.0)
    theta = np.deg2rad(60)
    moved_depth, moved = transform_view(depth, [grasp], theta, 1.0)
    expected_depth, expected = _bar_view(theta)
    agreement = np.mean((moved_depth > 0) == (expected_depth > 0))
    assert agreement > 0.98
    (g,) = moved
    assert np.hypot(g.u - expected.u, g.v - expected.v) < 1e-9
    assert angle_difference(g.angle, expected.angle) < 1e-9
    maps = draw_grasp_maps(moved, moved_depth.shape, MAX_WIDTH)
    (decoded,) = decode_grasps(maps, MAX_WIDTH)
    assert np.hypot(decoded.u - g.u, decoded.v - g.v) <= 1.0
    assert np.rad2deg(angle_difference(decoded.angle, g.angle)) <= 1.0
    assert moved_depth[int(round(decoded.v)), int(round(decoded.u))] == pytest.approx(0.8)


def test_zoom_scales_width_and_shift_moves_centre() -> None:
    depth, grasp = _bar_view(0.0)
    moved_depth, (g,) = transform_view(depth, [grasp], 0.0, 1.25, (3.0, -2.0))
    c = 31.5
    assert g.u == pytest.approx(c + 12 * 1.25 + 3.0)
    assert g.v == pytest.approx(c - 2.0)
    assert g.width == pytest.approx(12.5)
    assert np.count_nonzero(moved_depth) == pytest.approx(1.25**2 * np.count_nonzero(depth), 0.1)


def test_grasps_leaving_the_image_are_dropped() -> None:
    depth, grasp = _bar_view(0.0)
    _, kept = transform_view(depth, [grasp], 0.0, 1.0, (30.0, 0.0))
    assert kept == []


def test_random_augmentation_is_deterministic_and_keeps_labels_on_the_object() -> None:
    samples = synthetic_blob_samples(8, 64, np.random.default_rng(3))
    settings = AugmentSettings()
    for sample in samples:
        first = random_augmentation(sample, np.random.default_rng(7), settings)
        again = random_augmentation(sample, np.random.default_rng(7), settings)
        np.testing.assert_array_equal(first.depth, again.depth)
        assert first.grasps == again.grasps
        for g in first.grasps:
            assert first.depth[int(round(g.v)), int(round(g.u))] > 0
    with pytest.raises(ValueError, match="zoom_range"):
        AugmentSettings(zoom_range=(1.2, 1.0))


def test_a_mirror_moves_the_grasp_with_the_image_and_negates_its_angle() -> None:
    depth, grasp = _bar_view(np.deg2rad(30))
    for mirror in ((True, False), (False, True), (True, True)):
        moved_depth, (g,) = transform_view(depth, [grasp], 0.0, 1.0, mirror=mirror)
        expected = depth[:, ::-1] if mirror[0] else depth
        expected = expected[::-1] if mirror[1] else expected
        np.testing.assert_array_equal(moved_depth, expected)
        assert moved_depth[int(round(g.v)), int(round(g.u))] == pytest.approx(0.8)
        assert g.u == pytest.approx(63 - grasp.u if mirror[0] else grasp.u)
        assert g.v == pytest.approx(63 - grasp.v if mirror[1] else grasp.v)
        turned = grasp.angle if all(mirror) else -grasp.angle
        assert angle_difference(g.angle, turned) < 1e-9 and g.width == grasp.width
        # the drawn label lies across the mirrored bar as the original lies across the bar
        assert angle_difference(g.angle, np.deg2rad(30 if all(mirror) else -30)
                                + np.pi / 2) < 1e-9


def test_random_mirrors_take_both_sides_and_leave_the_rest_of_the_draw_as_it_was() -> None:
    depth, grasp = _bar_view(0.0)
    plain = AugmentSettings(max_rotation_rad=0.0)
    mirrored = AugmentSettings(max_rotation_rad=0.0, mirror=True)
    sample = GraspSample(depth, [grasp])
    us = {round(random_augmentation(sample, np.random.default_rng(s), mirrored).grasps[0].u)
          > 31.5 for s in range(16)}
    assert us == {True, False}
    rng_a, rng_b = np.random.default_rng(5), np.random.default_rng(5)
    random_augmentation(sample, rng_a, plain)
    rng_b.uniform(size=4)  # rotation, zoom and the two shifts: the draws of a plain augmentation
    assert rng_a.random() == rng_b.random()


def test_the_down_vector_turns_with_the_view_so_a_grasp_keeps_its_tilt_to_gravity() -> None:
    depth, grasp = _bar_view(np.deg2rad(30))
    down = np.array([0.6, -0.48, 0.64])
    sample = GraspSample(depth, [grasp], down)
    settings = AugmentSettings(mirror=True)

    def closing_down(g, d):  # the world z of the closing direction, up to its sign
        return abs(np.cos(g.angle) * d[0] + np.sin(g.angle) * d[1])

    for seed in range(8):
        moved = random_augmentation(sample, np.random.default_rng(seed), settings)
        assert moved.down[2] == pytest.approx(down[2])
        assert np.linalg.norm(moved.down) == pytest.approx(1.0, abs=1e-6)
        assert closing_down(moved.grasps[0], moved.down) == pytest.approx(
            closing_down(grasp, down), abs=1e-6)
    np.testing.assert_allclose(transform_down(down, np.pi / 2), [0.48, 0.6, 0.64], atol=1e-6)
    np.testing.assert_allclose(transform_down(down, 0.0, (True, False)), [-0.6, -0.48, 0.64])
    assert random_augmentation(GraspSample(depth, [grasp]), np.random.default_rng(0)).down is None
