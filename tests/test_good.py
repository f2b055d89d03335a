"""GOOD-like descriptor: a probability vector, invariant to pose and scale, shape-discriminative."""

import numpy as np
import pytest

from mvlab.models.good import good_descriptor
from mvlab.views import CloudError, DegenerateCloudError


def random_pose(rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
    rotation, _ = np.linalg.qr(rng.normal(size=(3, 3)))
    if np.linalg.det(rotation) < 0:
        rotation[:, 0] *= -1
    return rotation, rng.uniform(-1.0, 1.0, 3)


def mug_like(n: int, rng: np.random.Generator) -> np.ndarray:
    """Half of a cylinder's side plus a handle near its top: an asymmetric partial cloud."""
    theta = rng.uniform(-np.pi / 2, np.pi / 2, n)
    body = np.stack([0.04 * np.cos(theta), 0.04 * np.sin(theta), rng.uniform(0, 0.1, n)], axis=1)
    handle = rng.uniform([0.04, -0.005, 0.05], [0.07, 0.005, 0.095], (n // 4, 3))
    return np.concatenate([body, handle])


def box(n: int, rng: np.random.Generator) -> np.ndarray:
    return rng.uniform([-0.1, -0.05, -0.02], [0.1, 0.05, 0.02], (n, 3))


def test_descriptor_is_a_probability_vector(rng):
    descriptor = good_descriptor(mug_like(3000, rng), bins=15)
    assert descriptor.shape == (3 * 15 * 15,) and descriptor.dtype == np.float64
    assert descriptor.sum() == pytest.approx(1.0)
    assert np.all(descriptor >= 0)
    np.testing.assert_allclose(descriptor.reshape(3, -1).sum(axis=1), 1 / 3)


def test_descriptor_is_invariant_to_pose_and_scale(rng):
    points = mug_like(4000, rng)
    reference = good_descriptor(points, bins=10)
    for _ in range(4):
        rotation, translation = random_pose(rng)
        moved = good_descriptor(points @ rotation.T + translation, bins=10)
        assert np.abs(moved - reference).sum() < 1e-3
    assert np.abs(good_descriptor(3.0 * points, bins=10) - reference).sum() < 1e-3


def test_descriptor_tells_shapes_apart(rng):
    mug_a, mug_b = (good_descriptor(mug_like(8000, rng), bins=10) for _ in range(2))
    slab = good_descriptor(box(8000, rng), bins=10)
    assert np.abs(mug_a - slab).sum() > 3 * np.abs(mug_a - mug_b).sum()


def test_bad_input():
    with pytest.raises(ValueError, match="bins must be a positive integer"):
        good_descriptor(np.eye(3), bins=0)
    with pytest.raises(CloudError, match="empty"):
        good_descriptor(np.empty((0, 3)))
    with pytest.raises(DegenerateCloudError, match="line"):
        good_descriptor(np.outer(np.arange(5.0), [0, 1, 0]))
