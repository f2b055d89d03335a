"""Local reference frame: principal axes of analytic shapes, sign stability, bad input."""

import numpy as np
import pytest

from mvlab.views import CloudError, DegenerateCloudError, local_reference_frame


def random_pose(rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
    rotation, _ = np.linalg.qr(rng.normal(size=(3, 3)))
    if np.linalg.det(rotation) < 0:
        rotation[:, 0] *= -1
    return rotation, rng.uniform(-1.0, 1.0, 3)


def box_surface(sides: tuple[float, float, float], n: int, rng: np.random.Generator) -> np.ndarray:
    """Uniform samples on the surface of an axis-aligned box centred at the origin."""
    sides = np.asarray(sides)
    areas = np.array([sides[1] * sides[2], sides[0] * sides[2], sides[0] * sides[1]])
    axis = rng.choice(3, size=n, p=np.repeat(areas, 1) / areas.sum())
    points = rng.uniform(-0.5, 0.5, (n, 3)) * sides
    points[np.arange(n), axis] = np.where(rng.random(n) < 0.5, -0.5, 0.5) * sides[axis]
    return points


def cylinder_side(radius: float, height: float, n: int, rng: np.random.Generator) -> np.ndarray:
    theta = rng.uniform(0, 2 * np.pi, n)
    return np.stack([rng.uniform(-height / 2, height / 2, n), radius * np.cos(theta),
                     radius * np.sin(theta)], axis=1)


def l_shape(n: int, rng: np.random.Generator) -> np.ndarray:
    """A long bar along x with a shorter leg along y at its +x end (an asymmetric L)."""
    bar = rng.uniform([-0.15, -0.02, -0.02], [0.15, 0.02, 0.02], (2 * n // 3, 3))
    leg = rng.uniform([0.11, 0.02, -0.02], [0.15, 0.14, 0.02], (n - len(bar), 3))
    return np.concatenate([bar, leg])


def assert_same_frame(axes_a: np.ndarray, axes_b: np.ndarray, atol: float = 1e-6) -> None:
    np.testing.assert_allclose(axes_a, axes_b, atol=atol)


def test_box_axes_follow_its_sides(rng):
    rotation, translation = random_pose(rng)
    points = box_surface((0.3, 0.2, 0.1), 20000, rng) @ rotation.T + translation
    frame = local_reference_frame(points)
    alignment = np.abs(frame.axes.T @ rotation)
    np.testing.assert_allclose(alignment, np.eye(3), atol=0.02)
    np.testing.assert_allclose(frame.origin, translation, atol=2e-3)
    np.testing.assert_allclose(frame.bbox_max_m - frame.bbox_min_m, [0.3, 0.2, 0.1], atol=6e-3)
    assert frame.largest_side_m == pytest.approx(0.3, abs=6e-3)


def test_cylinder_x_axis_is_its_axis(rng):
    rotation, translation = random_pose(rng)
    points = cylinder_side(0.03, 0.3, 5000, rng) @ rotation.T + translation
    frame = local_reference_frame(points)
    assert abs(frame.axes[:, 0] @ rotation[:, 0]) > 0.999


def test_sphere_gets_an_orthonormal_right_handed_frame_at_its_centre(rng):
    directions = rng.normal(size=(5000, 3))
    points = 0.05 * directions / np.linalg.norm(directions, axis=1, keepdims=True) + [1, 2, 3]
    frame = local_reference_frame(points)
    np.testing.assert_allclose(frame.axes.T @ frame.axes, np.eye(3), atol=1e-12)
    assert np.linalg.det(frame.axes) == pytest.approx(1.0)
    np.testing.assert_allclose(frame.origin, [1, 2, 3], atol=3e-3)


def test_axes_point_to_the_majority_side(rng):
    points = l_shape(6000, rng)
    frame = local_reference_frame(points)
    local = frame.to_object(points)
    assert abs(frame.axes[0, 0]) > 0.95
    lead = np.sum(np.sign(local) * local**2, axis=0) / np.sum(local**2, axis=0)
    assert lead[0] > 0.05
    assert np.linalg.det(frame.axes) == pytest.approx(1.0)
    np.testing.assert_allclose(frame.to_world(frame.to_object([[1.0, 2.0, 3.0]])), [[1, 2, 3]])


@pytest.mark.parametrize("shape", ["l_shape", "partial_box"])
def test_frame_moves_with_the_object(shape, rng):
    if shape == "l_shape":
        points = l_shape(4000, rng)
    else:
        points = box_surface((0.2, 0.12, 0.07), 6000, rng)
        points = points[(points[:, 0] > -0.05) & (points[:, 1] > -0.03)]
    reference = local_reference_frame(points)
    for _ in range(5):
        rotation, translation = random_pose(rng)
        moved = local_reference_frame(points @ rotation.T + translation)
        assert_same_frame(moved.axes, rotation @ reference.axes)
        np.testing.assert_allclose(moved.bbox_min_m, reference.bbox_min_m, atol=1e-9)


def test_mirror_symmetric_half_cylinder_keeps_its_decisive_axis(rng):
    """Symmetric along X and Y, asymmetric along Z: Z is fixed, X and Y may turn together."""
    points = cylinder_side(0.04, 0.15, 4000, rng)
    points = points[points[:, 2] > 0]
    reference = local_reference_frame(points)
    assert abs(reference.axes[2, 2]) > 0.99
    for _ in range(5):
        rotation, translation = random_pose(rng)
        moved = local_reference_frame(points @ rotation.T + translation)
        expected = rotation @ reference.axes
        np.testing.assert_allclose(moved.axes[:, 2], expected[:, 2], atol=1e-6)
        turn = np.sign(moved.axes[:, 0] @ expected[:, 0])
        np.testing.assert_allclose(moved.axes[:, :2], turn * expected[:, :2], atol=1e-6)


def test_planar_plate_has_a_stable_frame_with_z_normal(rng):
    corner = rng.uniform(0, 1, (3000, 2))
    inside = corner.sum(axis=1) < 1
    triangle = corner[inside] * [0.2, 0.1]
    plate = np.column_stack([triangle, np.zeros(len(triangle))])
    reference = local_reference_frame(plate)
    assert abs(reference.axes[2, 2]) == pytest.approx(1.0)
    for _ in range(5):
        rotation, translation = random_pose(rng)
        moved = local_reference_frame(plate @ rotation.T + translation)
        assert_same_frame(moved.axes, rotation @ reference.axes)


def test_noise_does_not_flip_a_decided_axis(rng):
    points = l_shape(4000, rng)
    reference = local_reference_frame(points)
    for seed in range(5):
        noisy = points + np.random.default_rng(seed).normal(0, 5e-4, points.shape)
        np.testing.assert_allclose(local_reference_frame(noisy).axes, reference.axes, atol=0.02)


def test_non_finite_points_are_dropped(rng):
    points = l_shape(1000, rng)
    dirty = np.concatenate([points, [[np.nan, 0, 0], [np.inf, 1, 1], [0, -np.inf, 2]]])
    clean, with_nan = local_reference_frame(points), local_reference_frame(dirty)
    np.testing.assert_allclose(with_nan.axes, clean.axes)
    np.testing.assert_allclose(with_nan.origin, clean.origin)


@pytest.mark.parametrize(
    ("points", "error", "message"),
    [
        (np.empty((0, 3)), CloudError, "empty"),
        (np.full((4, 3), np.nan), CloudError, "empty"),
        (np.ones((2, 3)), CloudError, "at least 3"),
        (np.ones((10, 2)), CloudError, r"shape \(N, 3\)"),
        (np.tile([0.2, 0.1, 0.3], (50, 1)), DegenerateCloudError, "coincide"),
        (np.outer(np.linspace(0, 1, 50), [1.0, 2.0, 0.5]), DegenerateCloudError, "line"),
    ],
)
def test_unusable_clouds_raise_clear_errors(points, error, message):
    with pytest.raises(error, match=message):
        local_reference_frame(points)


def test_sign_margin_is_checked():
    with pytest.raises(ValueError, match="sign_margin"):
        local_reference_frame(np.eye(3), sign_margin=1.5)
